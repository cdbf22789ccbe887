// granula::io — H5Writer: collective parallel HDF5 frames (MPI-IO driver, collective
// transfers), flushed at the run's checkpoints (or every frame), and the XDMF 3 sidecar that
// rank 0 brings up to date at each flush (xdmf.cpp).
#include "granula/io/h5_writer.hpp"

#include <hdf5.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <optional>
#include <system_error>

#include "granula/core/error.hpp"
#include "granula/io/h5_reader.hpp"
#include "h5_util.hpp"
#include "h5_writer_internal.hpp"
#include "undo_journal.hpp"

namespace granula::io {

using detail::all_true;
using detail::bcast_string;
using detail::check;
using detail::collective_dxpl;
using detail::fail;
using detail::frame_name;
using detail::h5_detail;
using detail::Handle;
using detail::kH5Name;
using detail::link_exists;
using detail::no_fill_dcpl;
using detail::set_driver;
using detail::write_attr;
using detail::write_root_rows;
using detail::write_rows;
using detail::write_string_attr;

namespace {

constexpr const char* kXdmfName = "granula.xdmf";
/// The most metadata (bytes of HDF5's cache, as stored in the file) that frames gather before a
/// flush: some 1 200 frames (a frame's metadata, 3.5 kB of 7 datasets and 11 attributes, does
/// not grow with its grains; in memory it takes about 18 times as much: some 75 MB).
constexpr std::size_t kMaxMetadataBytes = std::size_t{4} << 20;

/// One dataset of a frame.
struct FrameDataset {
  const FrameGroup* group = nullptr;  ///< its sub-group, or nullptr: the frame's own (particles)
  /// 'i' int64 rows, 'd' double rows, 'g' rank 0's doubles, 'G' the sub-group itself (its
  /// datasets follow it)
  char kind = 'd';
  const std::string* name = nullptr;
  int components = 1;
  const void* data = nullptr;                   ///< 'i', 'd': this rank's rows
  const std::vector<double>* values = nullptr;  ///< 'g'
  const IntFieldRef* filled = nullptr;          ///< 'i' without data: rows of one value
};

/// Every dataset of a frame, in the order they are written: the one list that the frame's
/// layout (its attribute "layout", the check that the ranks agree), its HDF5 writes and its
/// XDMF entry follow. A new per-frame dataset is a new entry of io::Frame (a field, a global
/// or a group), listed here once.
std::vector<FrameDataset> frame_datasets(const Frame& f) {
  std::vector<FrameDataset> out;
  for (const auto& fi : f.int_fields)
    out.push_back({nullptr, 'i', &fi.name, fi.components, fi.data, nullptr, fi.filled ? &fi : nullptr});
  for (const auto& fd : f.fields) out.push_back({nullptr, 'd', &fd.name, fd.components, fd.data, nullptr});
  for (const auto& g : f.globals) out.push_back({nullptr, 'g', &g.first, 1, nullptr, &g.second});
  for (const auto& sub : f.groups) {
    out.push_back({&sub, 'G', &sub.name, 1, nullptr, nullptr});
    for (const auto& fi : sub.int_fields)
      out.push_back({&sub, 'i', &fi.name, fi.components, fi.data, nullptr, fi.filled ? &fi : nullptr});
    for (const auto& fd : sub.fields) out.push_back({&sub, 'd', &fd.name, fd.components, fd.data, nullptr});
  }
  return out;
}

/// The frame's layout, e.g. "i:id;d:radius:1;d:position:3;g:wall_offset:3;G:bodies;Gi:id;":
/// the same on every rank (else the collective calls would hang) and stored with the frame
/// for a restart's reopen. ok: false when a rank with rows has a null field or a field has no
/// components.
std::string frame_layout(const Frame& f, const std::vector<FrameDataset>& sets, bool& ok) {
  std::string sig;
  ok = true;
  for (const FrameDataset& d : sets) {
    const std::size_t n = d.group ? d.group->n_local : f.n_local;
    if (d.kind == 'G') {
      sig += "G:" + *d.name + ";";
      continue;
    }
    if (d.kind == 'g') {
      sig += "g:" + *d.name + ":" + std::to_string(d.values->size()) + ";";
      continue;
    }
    sig += std::string(d.group ? "G" : "") + d.kind + ":" + *d.name;
    if (d.kind == 'd' || (d.kind == 'i' && d.components > 1)) sig += ":" + std::to_string(d.components);
    sig += ";";
    ok &= d.components >= 1 && (n == 0 || d.data != nullptr || (d.filled && d.components == 1));
  }
  return sig;
}

}  // namespace

std::string detail::frame_name(int i) {
  std::array<char, 16> buf{};
  std::snprintf(buf.data(), buf.size(), "%06d", i);
  return buf.data();
}

// ---- H5Writer ----------------------------------------------------------------------------

void H5Writer::open_file(bool create) {
  // MPI_File_open is collective; agree on the outcome anyway.
  const std::string what = create ? "create file" : "reopen it to continue the run";
  const std::string what_some = create ? "create file" : "reopen it";
  hid_t file = -1;
  std::string err;
  {
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    // One rank: our POSIX driver, which journals every overwrite; several: MPI-IO, whose
    // writes to this file the journal's MPI wrappers catch (undo_journal.hpp).
    // Several ranks: no small-data block either (its unused tail lies below the flushed end,
    // and the ranks' small raw writes there would each need a journal): raw data at the end.
    if (journal_ && size_ > 1) journal_->watch_mpi_open(h5_path_);
    if (fapl < 0 || (journal_ && size_ == 1 ? journal_->set_driver(fapl) : set_driver(fapl, comm_)) < 0 ||
        (size_ > 1 && H5Pset_small_data_block_size(fapl, 0) < 0) ||
        (file = create ? H5Fcreate(h5_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl)
                       : H5Fopen(h5_path_.c_str(), H5F_ACC_RDWR, fapl)) < 0)
      err = "HDF5 output '" + h5_path_ + "': cannot " + what + h5_detail();
  }
  // No metadata written between flushes: an evicted object header or group node written
  // before the flush that makes it consistent can leave the file unreadable after a kill
  // (seen: a run killed 2.5 s after a checkpoint, /frames unreadable from frame 126 on).
  // The cache grows instead, and is bounded by flushing (kMaxMetadataBytes). Several ranks:
  // their caches' sync points (a flush of dirty entries each dirty_bytes_threshold bytes of
  // new metadata) come after kMaxMetadataBytes, so the flushes below come first.
  if (err.empty()) {
    H5AC_cache_config_t mdc{};
    mdc.version = H5AC__CURR_CACHE_CONFIG_VERSION;
    if (H5Fget_mdc_config(file, &mdc) < 0) {
      err = "HDF5 output '" + h5_path_ + "': H5Fget_mdc_config failed" + h5_detail();
    } else {
      mdc.incr_mode = H5C_incr__off;
      mdc.flash_incr_mode = H5C_flash_incr__off;
      mdc.decr_mode = H5C_decr__off;
      mdc.evictions_enabled = false;
      mdc.dirty_bytes_threshold = 2 * kMaxMetadataBytes;
      // Rank 0 alone writes the metadata: the bytes a flush overwrites are in one journal.
      mdc.metadata_write_strategy = H5AC_METADATA_WRITE_STRATEGY__PROCESS_0_ONLY;
      if (H5Fset_mdc_config(file, &mdc) < 0)
        err = "HDF5 output '" + h5_path_ + "': H5Fset_mdc_config failed" + h5_detail();
    }
  }
  if (!all_true(comm_, err.empty())) {
    // A rank that did open the file cannot close it alone (collective); leave it open.
    if (err.empty()) err = "HDF5 output '" + h5_path_ + "': cannot " + what_some + " on some rank";
    MPI_Comm_free(&comm_);
    throw RunError(err);
  }
  file_ = file;
}

H5Writer::H5Writer(MPI_Comm comm, const std::string& dir, int dimension, const std::string& case_text,
                   const std::string& case_file)
    : comm_(MPI_COMM_NULL), dim_(dimension), dir_(dir) {
  MPI_Comm_dup(comm, &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::filesystem::path d(dir);
  h5_path_ = (d / kH5Name).string();
  xdmf_path_ = (d / kXdmfName).string();

  // The directory: rank 0 creates it, every rank learns the outcome.
  std::string err;
  if (rank_ == 0) {
    std::error_code ec;
    std::filesystem::create_directories(d, ec);
    if (ec)
      err = "cannot create output directory '" + dir + "': " + ec.message();
    else if (!std::filesystem::is_directory(d, ec))
      err = "output path '" + dir + "' is not a directory";
  }
  err = bcast_string(comm_, err);
  MPI_Barrier(comm_);
  if (!err.empty()) {
    MPI_Comm_free(&comm_);
    throw RunError(err);
  }

  // Journals of an earlier run here guard a file this one replaces: removed first.
  on_rank0([&] { detail::remove_journals(h5_path_); });
  open_journal(true);
  open_file(true);
  const hid_t file = file_;

  try {
    const int d32 = dimension;
    write_attr(file, "dimension", H5T_STD_I32LE, H5T_NATIVE_INT, &d32, h5_path_);
    write_string_attr(file, "granula_version", GRANULA_VERSION, h5_path_);
    if (!case_file.empty()) write_string_attr(file, "case_file", case_file, h5_path_);

    // "/case": scalar fixed-length string dataset (no 64 KiB attribute limit); rank 0 writes.
    Handle type(check(H5Tcopy(H5T_C_S1), h5_path_, "H5Tcopy"), H5Tclose);
    check(H5Tset_size(type, std::max<std::size_t>(case_text.size(), 1)), h5_path_, "H5Tset_size");
    check(H5Tset_strpad(type, H5T_STR_NULLPAD), h5_path_, "H5Tset_strpad");
    Handle fspace(check(H5Screate(H5S_SCALAR), h5_path_, "dataset '/case'"), H5Sclose);
    Handle mspace(check(H5Screate(H5S_SCALAR), h5_path_, "dataset '/case'"), H5Sclose);
    Handle dset(check(H5Dcreate2(file, "/case", type, fspace, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), h5_path_,
                      "create dataset '/case'"),
                H5Dclose);
    if (rank_ != 0) {
      check(H5Sselect_none(fspace), h5_path_, "dataset '/case'");
      check(H5Sselect_none(mspace), h5_path_, "dataset '/case'");
    }
    const std::string padded = case_text.empty() ? std::string(1, '\0') : case_text;
    Handle dxpl = collective_dxpl(h5_path_, serial());
    check(H5Dwrite(dset, type, mspace, fspace, dxpl, padded.data()), h5_path_, "write dataset '/case'");

    Handle frames(
        check(H5Gcreate2(file, "/frames", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), h5_path_, "create group '/frames'"),
        H5Gclose);
  } catch (...) {
    try {
      close();
    } catch (...) {
    }
    throw;
  }
}

H5Writer::H5Writer(MPI_Comm comm, const std::string& dir, int dimension, long long keep_through_step)
    : comm_(MPI_COMM_NULL), dim_(dimension), dir_(dir) {
  MPI_Comm_dup(comm, &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const std::filesystem::path d(dir);
  h5_path_ = (d / kH5Name).string();
  xdmf_path_ = (d / kXdmfName).string();
  // A kill during a flush of the killed run left granula.h5 half rewritten: rolled back first.
  on_rank0([&] { detail::undo_journals(h5_path_); });
  open_journal(false);
  std::string err;
  open_file(false);
  try {
    int total = 0;
    while (H5Lexists(file_, ("/frames/" + frame_name(total)).c_str(), H5P_DEFAULT) > 0) ++total;
    for (int i = 0; i < total; ++i) {
      const std::string gname = "/frames/" + frame_name(i);
      Handle g(check(H5Gopen2(file_, gname.c_str(), H5P_DEFAULT), h5_path_, "open " + gname), H5Gclose);
      double time = 0;
      std::int64_t step = 0;
      std::uint64_t count = 0;
      auto read = [&](const char* name, hid_t type, void* v) {
        Handle a(check(H5Aopen(g, name, H5P_DEFAULT), h5_path_, gname + " attribute " + name), H5Aclose);
        check(H5Aread(a, type, v), h5_path_, gname + " attribute " + name);
      };
      read("time", H5T_NATIVE_DOUBLE, &time);
      read("step", H5T_NATIVE_INT64, &step);
      read("count", H5T_NATIVE_UINT64, &count);
      int off_grid = 0;
      if (H5Aexists(g, "off_grid") > 0) read("off_grid", H5T_NATIVE_INT, &off_grid);
      if (step > keep_through_step || (step == keep_through_step && off_grid)) break;
      FrameInfo fi{time, count, {}, {}};
      std::string layout = "i:id;d:radius:1;d:position:" + std::to_string(dim_) +
                           ";d:velocity:" + std::to_string(dim_) +
                           ";d:angular_velocity:" + std::to_string(dim_ == 2 ? 1 : 3) + ";";
      if (H5Aexists(g, "layout") > 0) {
        Handle a(check(H5Aopen(g, "layout", H5P_DEFAULT), h5_path_, gname + " layout"), H5Aclose);
        Handle t(check(H5Aget_type(a), h5_path_, "layout type"), H5Tclose);
        layout.assign(H5Tget_size(t), '\0');
        check(H5Aread(a, t, layout.data()), h5_path_, gname + " layout");
        layout.resize(std::min(layout.size(), layout.find('\0')));
      }
      for (std::size_t p = 0; p < layout.size();) {
        std::size_t e = layout.find(';', p);
        if (e == std::string::npos) e = layout.size();
        const std::string item = layout.substr(p, e - p);
        p = e + 1;
        if (item.rfind("i:", 0) == 0) {
          const std::size_t c = item.find(':', 2);  // "i:NAME" or "i:NAME:COMPONENTS"
          fi.int_fields.emplace_back(item.substr(2, c == std::string::npos ? std::string::npos : c - 2),
                                     c == std::string::npos ? 1 : std::atoi(item.c_str() + c + 1));
        } else if (item.rfind("d:", 0) == 0) {
          const std::size_t c = item.rfind(':');
          fi.fields.emplace_back(item.substr(2, c - 2), std::atoi(item.c_str() + c + 1));
        }
      }
      info_.push_back(std::move(fi));
    }
    frames_ = static_cast<int>(info_.size());
    for (int i = frames_; i < total; ++i)
      check(H5Ldelete(file_, ("/frames/" + frame_name(i)).c_str(), H5P_DEFAULT), h5_path_, "delete a later frame");
    if (H5Lexists(file_, "/counters", H5P_DEFAULT) > 0)
      check(H5Ldelete(file_, "/counters", H5P_DEFAULT), h5_path_, "delete /counters");
    check(H5Fflush(file_, H5F_SCOPE_GLOBAL), h5_path_, "H5Fflush");
    commit_journal();
  } catch (...) {
    try {
      close();
    } catch (...) {
    }
    throw;
  }
  err.clear();
  if (rank_ == 0) {
    try {
      write_xdmf();
    } catch (const std::exception& e) {
      err = e.what();
    }
  }
  err = bcast_string(comm_, err);
  if (!err.empty()) throw RunError(err);
}

std::vector<double> H5Writer::frame_global(int i, const std::string& name) const {
  const std::string path = "/frames/" + frame_name(i) + "/" + name;
  std::vector<double> out;
  if (file_ < 0 || !link_exists(file_, path, h5_path_)) return out;
  Handle dset(check(H5Dopen2(file_, path.c_str(), H5P_DEFAULT), h5_path_, "open " + path), H5Dclose);
  Handle sp(check(H5Dget_space(dset), h5_path_, path), H5Sclose);
  const hssize_t n = H5Sget_simple_extent_npoints(sp);
  out.resize(static_cast<std::size_t>(std::max<hssize_t>(n, 0)));
  if (n > 0)
    check(H5Dread(dset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), h5_path_, "read " + path);
  return out;
}

H5Writer::~H5Writer() {
  try {
    close();
  } catch (...) {
  }
}

void H5Writer::write_frame(const Frame& f) {
  if (file_ < 0) throw RunError("HDF5 output '" + h5_path_ + "': write_frame after close");

  const std::vector<FrameDataset> sets = frame_datasets(f);
  bool local_ok = true;
  const std::string sig = frame_layout(f, sets, local_ok);
  const unsigned long long h = std::hash<std::string>{}(sig);
  unsigned long long hmin = 0, hmax = 0;
  MPI_Allreduce(&h, &hmin, 1, MPI_UNSIGNED_LONG_LONG, MPI_MIN, comm_);
  MPI_Allreduce(&h, &hmax, 1, MPI_UNSIGNED_LONG_LONG, MPI_MAX, comm_);
  if (!all_true(comm_, local_ok))
    throw RunError("HDF5 output '" + h5_path_ + "': write_frame: null field data or bad components");
  if (hmin != hmax) throw RunError("HDF5 output '" + h5_path_ + "': write_frame: ranks disagree on the field list");

  // Rows of this rank in the frame's own datasets (or a sub-group's): [offset, offset + n) of total.
  struct Rows {
    unsigned long long n = 0, offset = 0, total = 0;
  };
  auto rows_of = [&](std::size_t n_local) {
    Rows r;
    r.n = n_local;
    MPI_Exscan(&r.n, &r.offset, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
    if (rank_ == 0) r.offset = 0;  // MPI_Exscan leaves rank 0's result undefined
    MPI_Allreduce(&r.n, &r.total, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm_);
    return r;
  };
  const Rows own = rows_of(f.n_local);

  const std::string gname = "/frames/" + frame_name(frames_);
  {  // (every handle in the file closed before a flush: it may reopen the file)
    Handle group(check(H5Gcreate2(file_, gname.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), h5_path_,
                       "create group '" + gname + "'"),
                 H5Gclose);
    const std::int64_t step = f.step;
    const std::uint64_t count = own.total;
    write_attr(group, "time", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &f.time, h5_path_);
    write_attr(group, "step", H5T_STD_I64LE, H5T_NATIVE_INT64, &step, h5_path_);
    write_attr(group, "count", H5T_STD_U64LE, H5T_NATIVE_UINT64, &count, h5_path_);
    write_string_attr(group, "layout", sig, h5_path_);  // the field list, for a restart's reopen
    if (f.off_grid) {
      const int one = 1;
      write_attr(group, "off_grid", H5T_STD_I32LE, H5T_NATIVE_INT, &one, h5_path_);
    }

    Handle dxpl = collective_dxpl(h5_path_, serial());
    Handle dcpl = no_fill_dcpl(h5_path_);
    FrameInfo info{f.time, own.total, {}, {}};
    std::optional<Handle> sub_group;  // the sub-group being written, and its rows
    Rows sub_rows;
    for (const FrameDataset& d : sets) {
      if (d.kind == 'G') {  // a sub-group: its rows and its attribute "count"
        sub_rows = rows_of(d.group->n_local);
        const std::string sname = gname + "/" + d.group->name;
        sub_group.reset();
        sub_group.emplace(check(H5Gcreate2(file_, sname.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), h5_path_,
                                "create group '" + sname + "'"),
                          H5Gclose);
        const std::uint64_t scount = sub_rows.total;
        write_attr(*sub_group, "count", H5T_STD_U64LE, H5T_NATIVE_UINT64, &scount, h5_path_);
        continue;
      }
      const bool sub = d.group != nullptr;
      const hid_t loc = sub ? static_cast<hid_t>(*sub_group) : static_cast<hid_t>(group);
      const Rows& r = sub ? sub_rows : own;
      if (d.kind == 'g') {
        write_root_rows(loc, *d.name, *d.values, 1, rank_ == 0, H5P_DEFAULT, dcpl, dxpl, comm_, h5_path_);
      } else if (d.kind == 'i') {
        if (d.filled)
          detail::write_filled_rows(loc, *d.name, d.filled->fill, r.n, r.offset, r.total, dcpl, dxpl, comm_, h5_path_);
        else
          write_rows(loc, *d.name, H5T_STD_I64LE, H5T_NATIVE_INT64, d.data, r.n, r.offset, r.total,
                     static_cast<hsize_t>(d.components), dcpl, dxpl, comm_, h5_path_);
        if (!sub) info.int_fields.emplace_back(*d.name, d.components);
      } else {
        write_rows(loc, *d.name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, d.data, r.n, r.offset, r.total,
                   static_cast<hsize_t>(d.components), dcpl, dxpl, comm_, h5_path_);
        if (!sub) info.fields.emplace_back(*d.name, d.components);
      }
    }
    info_.push_back(std::move(info));
  }
  ++frames_;
  // The file's first frame is flushed at once (granula.xdmf appears with it); the others at
  // the next flush(): a checkpoint, the end, here with flush_every_frame, or here when the
  // frames since the last flush hold kMaxMetadataBytes of metadata in the cache.
  if (flush_every_frame_ || frames_ == 1 || !all_true(comm_, metadata_bytes() < kMaxMetadataBytes)) flush();
}

void H5Writer::write_global(const std::string& path, const std::vector<double>& data, int columns) {
  if (file_ < 0) throw RunError("HDF5 output '" + h5_path_ + "': write_global after close");
  const bool shape_ok =
      !path.empty() && path != "/" && columns >= 1 && data.size() % static_cast<std::size_t>(columns) == 0;
  if (!all_true(comm_, shape_ok))
    throw RunError("HDF5 output '" + h5_path_ + "': write_global '" + path + "': " + std::to_string(data.size()) +
                   " values do not form rows of " + std::to_string(columns) +
                   " columns (or the path is empty) on some rank");

  if (link_exists(file_, path, h5_path_)) {
    Handle obj(check(H5Oopen(file_, path.c_str(), H5P_DEFAULT), h5_path_, "open '" + path + "'"), H5Oclose);
    if (H5Iget_type(obj) != H5I_DATASET)
      throw RunError("HDF5 output '" + h5_path_ + "': write_global: '" + path + "' exists and is not a dataset");
    check(H5Ldelete(file_, path.c_str(), H5P_DEFAULT), h5_path_, "delete '" + path + "'");
  }
  Handle lcpl(check(H5Pcreate(H5P_LINK_CREATE), h5_path_, "H5Pcreate(lcpl)"), H5Pclose);
  check(H5Pset_create_intermediate_group(lcpl, 1), h5_path_, "H5Pset_create_intermediate_group");
  Handle dxpl = collective_dxpl(h5_path_, serial());
  Handle dcpl = no_fill_dcpl(h5_path_);
  write_root_rows(file_, path, data, static_cast<hsize_t>(columns), rank_ == 0, lcpl, dcpl, dxpl, comm_, h5_path_);
}

void H5Writer::set_case_attribute(const std::string& name, const std::string& value) {
  if (file_ < 0) throw RunError("HDF5 output '" + h5_path_ + "': set_case_attribute after close");
  Handle dset(check(H5Dopen2(file_, "/case", H5P_DEFAULT), h5_path_, "open dataset '/case'"), H5Dclose);
  if (H5Aexists(dset, name.c_str()) > 0)
    check(H5Adelete(dset, name.c_str()), h5_path_, "delete attribute '" + name + "' of '/case'");
  write_string_attr(dset, name.c_str(), value, h5_path_);
}

std::size_t H5Writer::metadata_bytes() const {
  std::size_t max_size = 0, min_clean = 0, cur_size = 0;
  int entries = 0;
  check(H5Fget_mdc_size(file_, &max_size, &min_clean, &cur_size, &entries), h5_path_, "H5Fget_mdc_size");
  return cur_size;
}

void H5Writer::flush() {
  if (file_ < 0) throw RunError("HDF5 output '" + h5_path_ + "': flush after close");
  if (H5Fflush(file_, H5F_SCOPE_GLOBAL) < 0) {
    // (A full disk: the flush stopped part way, and the undo journal holds what it overwrote.)
    const std::string dir = std::filesystem::path(h5_path_).parent_path().string();
    throw RunError("HDF5 output '" + h5_path_ + "': H5Fflush failed" + h5_detail() +
                   "; the file may be left half flushed: `granula recover " + (dir.empty() ? "." : dir) +
                   "` rolls it back to its last complete flush (a --restart from its checkpoint does so itself)");
  }
  // The cache evicts nothing (open_file): past half its bound, the file is closed and opened
  // again, which empties it (every entry is clean now).
  const bool alone = H5Fget_obj_count(file_, H5F_OBJ_ALL | H5F_OBJ_LOCAL) == 1;  // (no open object)
  if (!all_true(comm_, !alone || metadata_bytes() < kMaxMetadataBytes / 2)) {
    check(H5Fclose(file_), h5_path_, "close");
    file_ = -1;
    open_file(false);
  }
  commit_journal();
  std::string err;
  if (rank_ == 0 && !xdmf_failed_) {
    try {
      append_xdmf();
    } catch (const std::exception& e) {
      xdmf_failed_ = true;  // (not tried again: the error ends the run)
      err = e.what();
      if (err.empty()) err = "XDMF output '" + xdmf_path_ + "' failed";
    }
  }
  err = bcast_string(comm_, err);
  if (!err.empty()) throw RunError(err);
}

void H5Writer::close() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) {  // too late for collective calls: nothing can be done
    file_ = -1;
    return;
  }
  herr_t rc = 0;
  if (file_ >= 0) {
    try {
      flush();  // (the frames since the last flush into granula.xdmf)
    } catch (...) {
      H5Fclose(file_);
      file_ = -1;
      if (comm_ != MPI_COMM_NULL) MPI_Comm_free(&comm_);
      throw;
    }
    rc = H5Fclose(file_);
    file_ = -1;
    if (rc >= 0 && journal_) journal_->finish();  // (closed whole: nothing to undo)
  }
  if (journal_) journal_->unwatch_mpi();
  if (comm_ != MPI_COMM_NULL) MPI_Comm_free(&comm_);
  if (rc < 0) fail(h5_path_, "close");
}

void H5Writer::on_rank0(const std::function<void()>& step) {
  std::string err;
  if (rank_ == 0) {
    try {
      step();
    } catch (const std::exception& e) {
      err = e.what();
    }
  }
  err = bcast_string(comm_, err);
  if (!err.empty()) {
    MPI_Comm_free(&comm_);
    throw RunError(err);
  }
}

void H5Writer::open_journal(bool fresh) {
  journal_ = std::make_unique<detail::UndoJournal>();
  std::string err;
  try {
    journal_->open(h5_path_, detail::journal_path(h5_path_, rank_), fresh);
    journal_->keep_truncations(rank_ == 0);
  } catch (const std::exception& e) {
    err = e.what();
  }
  if (!all_true(comm_, err.empty())) {
    if (err.empty()) err = "HDF5 output '" + h5_path_ + "': its undo journal failed on some rank";
    journal_.reset();
    MPI_Comm_free(&comm_);
    throw RunError(err);
  }
}

void H5Writer::commit_journal() {
  if (!journal_) return;
  std::uint64_t end = journal_->data_size();
  MPI_Allreduce(MPI_IN_PLACE, &end, 1, MPI_UINT64_T, MPI_MAX, comm_);
  std::string err;
  try {
    journal_->commit(end);
  } catch (const std::exception& e) {
    err = e.what();
  }
  if (!all_true(comm_, err.empty()))
    throw RunError(err.empty() ? "HDF5 output '" + h5_path_ + "': its undo journal failed on some rank" : err);
}

std::string recover_h5(const std::string& dir) {
  return detail::undo_journals((std::filesystem::path(dir) / kH5Name).string());
}

}  // namespace granula::io
