// granula::io — H5Writer's XDMF 3 sidecar: DIR/granula.xdmf, which rank 0 rewrites after
// every frame so that ParaView sees every frame written so far (the data stay in granula.h5).
#include "granula/io/h5_writer.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "granula/core/error.hpp"
#include "h5_writer_internal.hpp"

namespace granula::io {

using detail::frame_name;
using detail::kH5Name;

namespace {

// ---- XDMF helpers ------------------------------------------------------------------------

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string shortest(double v) {
  std::array<char, 32> buf{};
  auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

/// XDMF AttributeType for a field of the given number of components.
const char* attribute_type(int comps) {
  switch (comps) {
    case 1:
      return "Scalar";
    case 2:
    case 3:
      return "Vector";
    case 6:
      return "Tensor6";
    case 9:
      return "Tensor";
    default:
      return "Matrix";
  }
}

}  // namespace

void H5Writer::write_xdmf() {
  const std::string tmp = xdmf_path_ + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) throw RunError("XDMF output '" + tmp + "': cannot open for writing: " + std::strerror(errno));
    errno = 0;  // (a failed write below leaves its reason here)
    out << "<?xml version=\"1.0\" ?>\n"
           "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
           "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n"
           "  <Domain>\n"
           "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (std::size_t i = 0; i < info_.size(); ++i) {
      const FrameInfo& fr = info_[i];
      const auto pos =
          std::find_if(fr.fields.begin(), fr.fields.end(), [](const auto& p) { return p.first == "position"; });
      // Frames without particles (or positions) are left out, they stay in granula.h5:
      // ParaView's XDMFReader errors on a zero-point grid. An empty collection is fine for
      // the Xdmf3 readers (ParaView 5.11).
      if (fr.count == 0 || pos == fr.fields.end() || pos->second < 2 || pos->second > 3) continue;
      const std::string n = std::to_string(fr.count);
      const std::string ref = std::string(kH5Name) + ":/frames/" + frame_name(static_cast<int>(i)) + "/";
      auto item = [&](const std::string& name, int comps, bool is_int) {
        out << "          <DataItem Dimensions=\"" << n;
        if (comps > 1) out << ' ' << comps;
        out << "\" NumberType=\"" << (is_int ? "Int" : "Float") << "\" Precision=\"8\" Format=\"HDF\">"
            << xml_escape(ref + name) << "</DataItem>\n";
      };
      out << "      <Grid Name=\"frame_" << frame_name(static_cast<int>(i)) << "\" GridType=\"Uniform\">\n"
          << "        <Time Value=\"" << shortest(fr.time) << "\"/>\n"
          << "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n << "\" NodesPerElement=\"1\"/>\n"
          << "        <Geometry GeometryType=\"" << (pos->second == 3 ? "XYZ" : "XY") << "\">\n";
      item(pos->first, pos->second, false);
      out << "        </Geometry>\n";
      for (const auto& name : fr.int_fields) {
        out << "        <Attribute Name=\"" << xml_escape(name) << "\" AttributeType=\"Scalar\" Center=\"Node\">\n";
        item(name, 1, true);
        out << "        </Attribute>\n";
      }
      for (const auto& [name, comps] : fr.fields) {
        if (name == "position") continue;
        out << "        <Attribute Name=\"" << xml_escape(name) << "\" AttributeType=\"" << attribute_type(comps)
            << "\" Center=\"Node\">\n";
        item(name, comps, false);
        out << "        </Attribute>\n";
      }
      out << "      </Grid>\n";
    }
    out << "    </Grid>\n  </Domain>\n</Xdmf>\n";
    out.close();
    if (!out) {
      // The stream keeps no reason: errno of the failed write or close (a full disk: ENOSPC).
      const int err = errno;
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);  // no half-written .tmp left behind
      throw RunError("XDMF output '" + tmp +
                     "': " + (err != 0 ? std::string(std::strerror(err)) : std::string("write failed")) +
                     " (the temporary file is removed; the previous granula.xdmf is kept)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, xdmf_path_, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw RunError("XDMF output '" + xdmf_path_ + "': rename failed: " + ec.message());
  }
}

}  // namespace granula::io
