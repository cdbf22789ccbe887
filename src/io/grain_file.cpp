// A [[particles]] block's `file` (generator = "file"): grains from a CSV table or an HDF5
// file, so that a bed of a million grains (or the settled bed of an earlier run) need not be
// a TOML list, whose document tree costs ~280 bytes a grain while the case is parsed.
//
// CSV: '#' lines and blank lines are skipped; the first other line names the columns, comma
// separated (or, without a comma in it, separated by blanks, as in a whitespace table), in
// any order: x, y, z (3D), radius (or r), vx, vy, vz, w (2D) or wx, wy, wz (3D).
// Positions are required; radius unless the block gives `radius`; velocities and spins all
// or none (the block's `velocity` applies without them). Every row holds one number a column.
//
// HDF5: a granula output (granula.h5: the frame `frame` of /frames, default the last: a run
// continued from the grains of another, e.g. a settled bed) or a file with the datasets
// position (N x D), radius (N), and optionally velocity (N x D), angular_velocity (N x 1 or 3)
// at its root.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <numeric>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/h5_reader.hpp"

namespace granula::io {
namespace {

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

/// The fields of a line: comma separated, or (blanks) separated by spaces and tabs.
std::vector<std::string> split(const std::string& line, bool blanks) {
  std::vector<std::string> out;
  if (blanks) {
    std::size_t a = line.find_first_not_of(" \t\r");
    while (a != std::string::npos) {
      const std::size_t b = line.find_first_of(" \t\r", a);
      out.push_back(line.substr(a, b == std::string::npos ? std::string::npos : b - a));
      a = b == std::string::npos ? b : line.find_first_not_of(" \t\r", b);
    }
    return out;
  }
  std::size_t a = 0;
  for (;;) {
    const std::size_t b = line.find(',', a);
    out.push_back(trim(line.substr(a, b == std::string::npos ? std::string::npos : b - a)));
    if (b == std::string::npos) return out;
    a = b + 1;
  }
}

void read_csv(const std::string& path, int dim, BlockCfg& b, const std::string& key) {
  std::ifstream in(path);
  if (!in) throw InputError(b.origin.file, b.origin.line, key, "cannot open the grain file '" + path + "'");
  const int adim = dim == 2 ? 1 : 3;
  const std::vector<std::string> pos_names =
      dim == 2 ? std::vector<std::string>{"x", "y"} : std::vector<std::string>{"x", "y", "z"};
  const std::vector<std::string> vel_names =
      dim == 2 ? std::vector<std::string>{"vx", "vy"} : std::vector<std::string>{"vx", "vy", "vz"};
  const std::vector<std::string> spin_names =
      dim == 2 ? std::vector<std::string>{"w"} : std::vector<std::string>{"wx", "wy", "wz"};
  // column index of each quantity, -1 where absent
  std::vector<int> pos(dim, -1), vel(dim, -1), spin(adim, -1);
  int rad = -1;
  std::size_t ncol = 0;
  std::string line;
  int ln = 0;
  bool header = false, blanks = false;
  auto fail = [&](int at, const std::string& what) { throw InputError(path, at, key, what); };
  while (std::getline(in, line)) {
    ++ln;
    if (ln == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte order mark
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    if (!header) blanks = t.find(',') == std::string::npos;
    const std::vector<std::string> f = split(t, blanks);
    if (!header) {
      header = true;
      ncol = f.size();
      for (std::size_t c = 0; c < f.size(); ++c) {
        const std::string& n = f[c];
        auto find = [&](const std::vector<std::string>& names, std::vector<int>& idx) {
          for (std::size_t k = 0; k < names.size(); ++k)
            if (n == names[k]) {
              if (idx[k] >= 0) fail(ln, "column '" + n + "' named twice");
              idx[k] = static_cast<int>(c);
              return true;
            }
          return false;
        };
        if (n == "radius" || n == "r") {
          if (rad >= 0) fail(ln, "column 'radius' named twice");
          rad = static_cast<int>(c);
        } else if (!find(pos_names, pos) && !find(vel_names, vel) && !find(spin_names, spin)) {
          fail(ln, "unknown column '" + n + "' (" + std::to_string(dim) + "D: " +
                       (dim == 2 ? "x, y, radius, vx, vy, w" : "x, y, z, radius, vx, vy, vz, wx, wy, wz") + ")");
        }
      }
      for (int d = 0; d < dim; ++d)
        if (pos[d] < 0) fail(ln, "no column '" + pos_names[d] + "' in the header");
      auto all_or_none = [&](const std::vector<int>& idx, const std::string& what) {
        int n = 0;
        for (int i : idx) n += i >= 0;
        if (n != 0 && n != static_cast<int>(idx.size())) fail(ln, what + " needs all of its columns or none");
      };
      all_or_none(vel, "the velocity");
      all_or_none(spin, "the angular velocity");
      if (rad < 0 && b.size.radius <= 0) fail(ln, "no column 'radius', and the block gives no 'radius'");
      continue;
    }
    if (f.size() != ncol)
      fail(ln, std::to_string(f.size()) + " values where the header names " + std::to_string(ncol) + " columns");
    std::vector<double> v(ncol);
    for (std::size_t c = 0; c < ncol; ++c) {
      const char* s = f[c].data();
      const char* e = s + f[c].size();
      if (s != e && *s == '+') ++s;
      const auto r = std::from_chars(s, e, v[c]);
      if (r.ec != std::errc() || r.ptr != e || f[c].empty())
        fail(ln, "column " + std::to_string(c + 1) + ": '" + f[c] + "' is not a number");
      if (!std::isfinite(v[c])) fail(ln, "column " + std::to_string(c + 1) + ": not finite");
    }
    for (int d = 0; d < dim; ++d) b.file_x.push_back(v[pos[d]]);
    if (vel[0] >= 0)
      for (int d = 0; d < dim; ++d) b.file_v.push_back(v[vel[d]]);
    if (spin[0] >= 0)
      for (int d = 0; d < adim; ++d) b.file_w.push_back(v[spin[d]]);
    if (rad >= 0) {
      if (!(v[rad] > 0)) fail(ln, "radius " + f[rad] + " must be > 0");
      b.radii.push_back(v[rad]);
    }
  }
  if (in.bad()) throw InputError(path, ln, key, "cannot read the grain file");
  if (!header) throw InputError(path, 0, key, "no header line (the column names, e.g. x,y,z,radius)");
  if (b.file_x.empty()) throw InputError(path, ln, key, "no grains: the table has a header only");
}

void read_h5(const std::string& path, int dim, long long frame, BlockCfg& b, const std::string& key) {
  const H5In h(path, "");
  std::string g = "/";
  if (h.exists("/frames")) {  // a granula output
    if (h.dimension() != dim)
      throw InputError(b.origin.file, b.origin.line, key,
                       "'" + path + "' holds a " + std::to_string(h.dimension()) + "D run; this case is " +
                           std::to_string(dim) + "D");
    const auto frames = h.frames();
    const long long n = static_cast<long long>(frames.size());
    const long long k = frame < 0 ? n + frame : frame;
    if (k < 0 || k >= n)
      throw InputError(b.origin.file, b.frame_line > 0 ? b.frame_line : b.origin.line, b.origin.key + ".frame",
                       "'" + path + "' has " + std::to_string(n) + " frames (0 .. " + std::to_string(n - 1) +
                           ", or -1 for the last)");
    g = "/frames/" + frames[static_cast<std::size_t>(k)] + "/";
  } else if (frame != -1) {
    throw InputError(b.origin.file, b.frame_line > 0 ? b.frame_line : b.origin.line, b.origin.key + ".frame",
                     "only applies to a granula output (with /frames)");
  }
  int cols = 0;
  b.file_x = h.doubles(g + "position", &cols);
  if (cols != dim) h.bad("'" + g + "position' has " + std::to_string(cols) + " columns, not " + std::to_string(dim));
  const std::size_t n = b.file_x.size() / static_cast<std::size_t>(dim);
  if (n == 0) h.bad("'" + g + "position' holds no grains");
  auto rows = [&](const std::string& name, int want, std::vector<double>& out) {
    if (!h.exists(g + name)) return;
    int c = 0;
    out = h.doubles(g + name, &c);
    if (c != want || out.size() != n * static_cast<std::size_t>(want))
      h.bad("'" + g + name + "' is not " + std::to_string(n) + " x " + std::to_string(want));
    for (std::size_t i = 0; i < out.size(); ++i)
      if (!std::isfinite(out[i])) h.bad("'" + g + name + "' row " + std::to_string(i / want) + ": not finite");
  };
  for (std::size_t i = 0; i < b.file_x.size(); ++i)
    if (!std::isfinite(b.file_x[i])) h.bad("'" + g + "position' row " + std::to_string(i / dim) + ": not finite");
  rows("velocity", dim, b.file_v);
  rows("angular_velocity", dim == 2 ? 1 : 3, b.file_w);
  if (h.exists(g + "radius")) {
    b.radii = h.doubles(g + "radius");
    if (b.radii.size() != n)
      h.bad("'" + g + "radius' has " + std::to_string(b.radii.size()) + " values for " + std::to_string(n) +
            " positions");
    for (std::size_t i = 0; i < n; ++i)
      if (!(b.radii[i] > 0) || !std::isfinite(b.radii[i]))
        h.bad("'" + g + "radius' row " + std::to_string(i) + ": must be > 0");
  } else if (b.size.radius <= 0) {
    h.bad("no dataset '" + g + "radius', and the block gives no 'radius'");
  }
  // A granula frame's rows in the order of their ids (the frame's own order is its writers':
  // it depends on the rank count of the run that wrote it): the grains take their new ids in
  // the old ones' order, the same ids where that run kept every grain and this block is the
  // case's first.
  if (g != "/" && h.exists(g + "id")) {  // (a granula frame's int64 ids; another file's are its own)
    const std::vector<std::int64_t> id = h.ints(g + "id");
    if (id.size() != n)
      h.bad("'" + g + "id' has " + std::to_string(id.size()) + " values for " + std::to_string(n) + " positions");
    std::vector<std::size_t> order(n);
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t c) { return id[a] < id[c]; });
    auto permute = [&](std::vector<double>& v) {
      if (v.empty()) return;
      const std::size_t w = v.size() / n;
      std::vector<double> out(v.size());
      for (std::size_t r = 0; r < n; ++r)
        for (std::size_t k = 0; k < w; ++k) out[r * w + k] = v[order[r] * w + k];
      v.swap(out);
    };
    permute(b.file_x);
    permute(b.file_v);
    permute(b.file_w);
    if (b.radii.size() == n) permute(b.radii);
  }
}

}  // namespace

void read_grain_file(const std::string& path, int dim, long long frame, BlockCfg& b) {
  const std::string key = b.origin.key + ".file";
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  const bool h5 = ext == ".h5" || ext == ".hdf5";
  if (!h5 && frame != -1)
    throw InputError(b.origin.file, b.frame_line > 0 ? b.frame_line : b.origin.line, b.origin.key + ".frame",
                     "only applies to an HDF5 file");
  if (std::filesystem::is_directory(path))
    throw InputError(b.origin.file, b.origin.line, key, "'" + path + "' is a directory, not a grain file");
  if (!std::filesystem::is_regular_file(path))
    throw InputError(b.origin.file, b.origin.line, key, "no grain file '" + path + "'");
  if (h5) {
    try {
      read_h5(path, dim, frame, b, key);
    } catch (const InputError& e) {
      if (e.line() > 0) throw;  // already names the case file's line
      throw InputError(b.origin.file, b.origin.line, key, e.what());
    }
  } else {
    read_csv(path, dim, b, key);
  }
}

}  // namespace granula::io
