// granula::io — checkpoint files (see checkpoint.hpp for the protocol).
#include "granula/io/checkpoint.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <type_traits>

#include "granula/core/error.hpp"

namespace granula::io {
namespace {

namespace fs = std::filesystem;

// ---- helpers -------------------------------------------------------------------------------

std::string h5_error() {
  std::string out;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_DOWNWARD,
      [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
        auto* s = static_cast<std::string*>(data);
        if (n == 0 || s->empty()) {
          std::string m = e->func_name ? e->func_name : "?";
          if (e->desc && *e->desc) m += ": " + std::string(e->desc);
          *s = s->empty() ? m : *s + " (" + m + ")";
        }
        return 0;
      },
      &out);
  H5Eclear2(H5E_DEFAULT);
  return out.empty() ? "" : ": " + out;
}

struct H5Fail {
  std::string what;
};

template <class T>
T ok(T rc, const std::string& what) {
  if (rc < 0) throw H5Fail{what + h5_error()};
  return rc;
}

class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle(hid_t id, Closer c) : id_(id), c_(c) {}
  ~Handle() {
    if (id_ >= 0) c_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  operator hid_t() const { return id_; }
  hid_t release() {
    hid_t i = id_;
    id_ = -1;
    return i;
  }

 private:
  hid_t id_;
  Closer c_;
};

/// The element type of a store field: scalar type and components.
template <class T, class = void>
struct Elem {
  using S = T;
  static constexpr int n = 1;
};
template <class T>
struct Elem<T, std::void_t<typename T::Scalar, decltype(T::SizeAtCompileTime)>> {
  using S = typename T::Scalar;
  static constexpr int n = T::SizeAtCompileTime;
};

template <class S>
hid_t native() {
  if constexpr (std::is_same_v<S, double>)
    return H5T_NATIVE_DOUBLE;
  else if constexpr (std::is_same_v<S, float>)
    return H5T_NATIVE_FLOAT;
  else if constexpr (std::is_same_v<S, std::int64_t>)
    return H5T_NATIVE_INT64;
  else if constexpr (std::is_same_v<S, std::int32_t>)
    return H5T_NATIVE_INT32;
  else if constexpr (std::is_same_v<S, std::uint64_t>)
    return H5T_NATIVE_UINT64;
  else if constexpr (std::is_same_v<S, std::uint32_t>)
    return H5T_NATIVE_UINT32;
  else if constexpr (std::is_same_v<S, std::uint8_t>)
    return H5T_NATIVE_UINT8;
  else if constexpr (std::is_same_v<S, std::int8_t>)
    return H5T_NATIVE_INT8;
  else
    static_assert(sizeof(S) == 0, "checkpoint: a Store field of a type without an HDF5 mapping");
}

template <class S>
const char* type_tag() {
  if constexpr (std::is_floating_point_v<S>)
    return sizeof(S) == 8 ? "f64" : "f32";
  else if constexpr (std::is_signed_v<S>)
    return sizeof(S) == 8 ? "i64" : sizeof(S) == 4 ? "i32" : "i8";
  else
    return sizeof(S) == 8 ? "u64" : sizeof(S) == 4 ? "u32" : "u8";
}

std::string field_name(int k) {
  char b[24];  // (room for any int: GCC's -Wformat-truncation counts the widest)
  std::snprintf(b, sizeof b, "field_%02d", k);
  return b;
}

void attr_write(hid_t loc, const char* name, hid_t type, const void* v, hsize_t n = 0) {
  Handle sp(ok(n == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), name), H5Sclose);
  Handle a(ok(H5Acreate2(loc, name, type, sp, H5P_DEFAULT, H5P_DEFAULT), std::string("attribute ") + name), H5Aclose);
  ok(H5Awrite(a, type, v), std::string("attribute ") + name);
}

void attr_string(hid_t loc, const char* name, const std::string& v) {
  Handle t(ok(H5Tcopy(H5T_C_S1), "H5Tcopy"), H5Tclose);
  ok(H5Tset_size(t, std::max<std::size_t>(v.size(), 1)), "H5Tset_size");
  const std::string p = v.empty() ? std::string(1, '\0') : v;
  attr_write(loc, name, t, p.data());
}

bool attr_exists(hid_t loc, const char* name) { return ok(H5Aexists(loc, name), name) > 0; }

template <class T>
T attr_read(hid_t loc, const char* name) {
  T v{};
  Handle a(ok(H5Aopen(loc, name, H5P_DEFAULT), std::string("attribute '") + name + "'"), H5Aclose);
  ok(H5Aread(a, native<T>(), &v), std::string("attribute '") + name + "'");
  return v;
}

std::string attr_read_string(hid_t loc, const char* name) {
  Handle a(ok(H5Aopen(loc, name, H5P_DEFAULT), std::string("attribute '") + name + "'"), H5Aclose);
  Handle t(ok(H5Aget_type(a), name), H5Tclose);
  const std::size_t n = H5Tget_size(t);
  std::string s(n, '\0');
  Handle mt(ok(H5Tcopy(H5T_C_S1), "H5Tcopy"), H5Tclose);
  ok(H5Tset_size(mt, n), "H5Tset_size");
  ok(H5Aread(a, mt, s.data()), name);
  s.resize(s.find('\0') == std::string::npos ? n : s.find('\0'));
  return s;
}

/// Chunked storage with HDF5's Fletcher32 checksum filter (checked by every read) for a
/// dataset of the given shape (at least one element): chunks of whole rows, at most 1 MiB,
/// of equal size (the filter pads the last chunk to a full one).
void set_checksummed(hid_t dcpl, int ndims, const hsize_t* dims, std::size_t elem_bytes, const std::string& name) {
  constexpr hsize_t kChunkBytes = 1 << 20;
  const hsize_t cols = ndims == 2 ? dims[1] : 1;
  const hsize_t row_bytes = std::max<hsize_t>(1, elem_bytes * cols);
  const hsize_t per_chunk = std::max<hsize_t>(1, kChunkBytes / row_bytes);
  const hsize_t chunks = (dims[0] + per_chunk - 1) / per_chunk;
  const hsize_t chunk[2] = {std::max<hsize_t>(1, (dims[0] + chunks - 1) / chunks), cols};
  ok(H5Pset_chunk(dcpl, ndims, chunk), "H5Pset_chunk " + name);
  ok(H5Pset_fletcher32(dcpl), "H5Pset_fletcher32 " + name);
  ok(H5Pset_fill_time(dcpl, H5D_FILL_TIME_NEVER), "H5Pset_fill_time " + name);
}

/// H5Dread of the whole dataset. A read that fails with the checksum verified and succeeds
/// without it is a checksum mismatch: said so, naming the dataset.
void read_verified(hid_t d, hid_t mem_type, void* buf, const std::string& name) {
  if (H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf) >= 0) return;
  const std::string detail = h5_error();
  Handle dxpl(ok(H5Pcreate(H5P_DATASET_XFER), "H5Pcreate"), H5Pclose);
  ok(H5Pset_edc_check(dxpl, H5Z_DISABLE_EDC), "H5Pset_edc_check");
  if (H5Dread(d, mem_type, H5S_ALL, H5S_ALL, dxpl, buf) >= 0)
    throw H5Fail{"dataset " + name + " fails its Fletcher32 checksum (its bytes changed after it was written)"};
  h5_error();
  throw H5Fail{"read " + name + detail};
}

/// A string as a 1-D dataset of bytes (no 64 KiB attribute limit; chunked, so it carries a
/// checksum); only rank 0's data is written.
void string_dataset(hid_t file, const char* name, const std::string& v, bool root, hid_t dxpl) {
  const std::string p = v.empty() ? std::string(1, '\0') : v;
  const hsize_t n = p.size();
  Handle fs_(ok(H5Screate_simple(1, &n, nullptr), name), H5Sclose);
  Handle ms(ok(H5Screate_simple(1, &n, nullptr), name), H5Sclose);
  Handle dcpl(ok(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate"), H5Pclose);
  set_checksummed(dcpl, 1, &n, 1, name);
  Handle d(ok(H5Dcreate2(file, name, H5T_STD_U8LE, fs_, H5P_DEFAULT, dcpl, H5P_DEFAULT), std::string("create ") + name),
           H5Dclose);
  if (!root) {
    ok(H5Sselect_none(fs_), name);
    ok(H5Sselect_none(ms), name);
  }
  ok(H5Dwrite(d, H5T_NATIVE_UCHAR, ms, fs_, dxpl, p.data()), std::string("write ") + name);
}

/// A string written by string_dataset (or, by older versions, as a scalar fixed-length string).
std::string string_dataset_read(hid_t file, const char* name) {
  Handle d(ok(H5Dopen2(file, name, H5P_DEFAULT), std::string("dataset '") + name + "'"), H5Dclose);
  Handle sp(ok(H5Dget_space(d), name), H5Sclose);
  std::string s;
  if (H5Sget_simple_extent_ndims(sp) == 1) {
    s.resize(static_cast<std::size_t>(std::max<hssize_t>(0, H5Sget_simple_extent_npoints(sp))));
    if (!s.empty()) read_verified(d, H5T_NATIVE_UCHAR, s.data(), name);
  } else {
    Handle t(ok(H5Dget_type(d), name), H5Tclose);
    const std::size_t n = H5Tget_size(t);
    s.assign(n, '\0');
    Handle mt(ok(H5Tcopy(H5T_C_S1), "H5Tcopy"), H5Tclose);
    ok(H5Tset_size(mt, n), "H5Tset_size");
    ok(H5Tset_strpad(mt, H5T_STR_NULLPAD), "H5Tset_strpad");
    ok(H5Dread(d, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data()), std::string("read ") + name);
  }
  const auto z = s.find('\0');
  if (z != std::string::npos) s.resize(z);
  return s;
}

/// Global [total, comps] dataset; this rank writes rows [offset, offset + n).
void rows_dataset(hid_t loc, const std::string& name, hid_t type, const void* data, hsize_t n, hsize_t offset,
                  hsize_t total, hsize_t comps, hid_t dxpl) {
  const hsize_t dims[2] = {total, comps};
  Handle fsp(ok(H5Screate_simple(2, dims, nullptr), name), H5Sclose);
  Handle dcpl(ok(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate"), H5Pclose);
  if (total > 0 && comps > 0) set_checksummed(dcpl, 2, dims, H5Tget_size(type), name);
  Handle d(ok(H5Dcreate2(loc, name.c_str(), type, fsp, H5P_DEFAULT, dcpl, H5P_DEFAULT), "create " + name), H5Dclose);
  if (total == 0) return;
  const hsize_t mdims[2] = {std::max<hsize_t>(n, 1), comps};
  Handle msp(ok(H5Screate_simple(2, mdims, nullptr), name), H5Sclose);
  if (n == 0) {
    ok(H5Sselect_none(msp), name);
    ok(H5Sselect_none(fsp), name);
  } else {
    const hsize_t start[2] = {offset, 0}, count[2] = {n, comps};
    ok(H5Sselect_hyperslab(fsp, H5S_SELECT_SET, start, nullptr, count, nullptr), name);
  }
  static const double dummy[8] = {};
  ok(H5Dwrite(d, type, msp, fsp, dxpl, n ? data : dummy), "write " + name);
}

std::string bcast(MPI_Comm comm, std::string s) {
  unsigned long long n = s.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm);
  s.resize(n);
  if (n) MPI_Bcast(s.data(), static_cast<int>(n), MPI_CHAR, 0, comm);
  return s;
}

/// The first non-empty message of any rank (lowest rank), on every rank.
std::string first_error(MPI_Comm comm, const std::string& mine) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  int who = mine.empty() ? size : rank, first = size;
  MPI_Allreduce(&who, &first, 1, MPI_INT, MPI_MIN, comm);
  if (first == size) return {};
  unsigned long long n = mine.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, first, comm);
  std::string s = rank == first ? mine : std::string(n, '\0');
  MPI_Bcast(s.data(), static_cast<int>(n), MPI_CHAR, first, comm);
  return s;
}

void fsync_path(const std::string& p, bool dir) {
  const int fd = ::open(p.c_str(), dir ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

int kill_hook_countdown() {
  static int left = [] {
    const char* e = std::getenv("GRANULA_TEST_KILL_IN_CHECKPOINT");
    return e ? std::atoi(e) : 0;
  }();
  return left > 0 ? --left : -1;  // 0: this write
}

std::string prev_hint(const std::string& path) {
  const fs::path p(path);
  const fs::path prev = p.parent_path() / kCheckpointPrevName;
  std::error_code ec;
  if (p.filename() != kCheckpointPrevName && fs::exists(prev, ec))
    return "; restart from the previous checkpoint instead: granula run --restart " + prev.string();
  return "";
}

/// A table group: one [rows, comps] dataset per field (field_00, ...; each with its type tag),
/// this rank's n rows after those of the lower ranks (collective).
template <class ForEach>
void write_table(hid_t file, const char* group, std::size_t n_local, MPI_Comm comm, hid_t dxpl, ForEach&& for_each) {
  int rank = 0;
  MPI_Comm_rank(comm, &rank);
  unsigned long long n = n_local, offset = 0, total = 0;
  MPI_Exscan(&n, &offset, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm);
  if (rank == 0) offset = 0;
  MPI_Allreduce(&n, &total, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm);
  Handle gg(ok(H5Gcreate2(file, group, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), std::string("create ") + group),
            H5Gclose);
  int k = 0;
  for_each([&](auto& vec) {
    using T = typename std::decay_t<decltype(vec)>::value_type;
    using E = Elem<T>;
    static_assert(sizeof(T) == sizeof(typename E::S) * E::n, "checkpoint: a padded field");
    const std::string name = field_name(k++);
    rows_dataset(gg, name, native<typename E::S>(), vec.data(), n, offset, total, E::n, dxpl);
    Handle d(ok(H5Dopen2(gg, name.c_str(), H5P_DEFAULT), name), H5Dclose);
    attr_string(d, "type", type_tag<typename E::S>());
  });
  const long long nfields = k;
  attr_write(gg, "fields", H5T_NATIVE_LLONG, &nfields);
}

/// Reads every row of a table group written by write_table into the fields (resized);
/// returns the row count. The field list must match (count, types, components).
template <class ForEach>
std::size_t read_table(hid_t file, const std::string& group, ForEach&& for_each) {
  Handle gg(ok(H5Gopen2(file, group.c_str(), H5P_DEFAULT), "group " + group), H5Gclose);
  const long long nfields = attr_read<std::int64_t>(gg, "fields");
  int k = 0;
  long long rows = -1;
  for_each([&](auto&) { ++k; });
  if (nfields != k)
    throw H5Fail{group + " stores " + std::to_string(nfields) + " fields per row, this build has " + std::to_string(k) +
                 " (written by another granula version)"};
  k = 0;
  for_each([&](auto& vec) {
    using T = typename std::decay_t<decltype(vec)>::value_type;
    using E = Elem<T>;
    const std::string name = group + "/" + field_name(k++);
    Handle d(ok(H5Dopen2(file, name.c_str(), H5P_DEFAULT), "dataset " + name), H5Dclose);
    if (attr_read_string(d, "type") != type_tag<typename E::S>())
      throw H5Fail{name + " has type " + attr_read_string(d, "type") + ", this build " + type_tag<typename E::S>()};
    Handle sp(ok(H5Dget_space(d), name), H5Sclose);
    hsize_t dims[2] = {0, 0};
    if (H5Sget_simple_extent_ndims(sp) != 2) throw H5Fail{name + " is not a table"};
    ok(H5Sget_simple_extent_dims(sp, dims, nullptr), name);
    if (dims[1] != static_cast<hsize_t>(E::n))
      throw H5Fail{name + " has " + std::to_string(dims[1]) + " components, this build " + std::to_string(E::n)};
    if (rows < 0) rows = static_cast<long long>(dims[0]);
    if (static_cast<long long>(dims[0]) != rows) throw H5Fail{name + ": row count differs"};
    vec.resize(dims[0]);
    if (dims[0] > 0) read_verified(d, native<typename E::S>(), vec.data(), name);
  });
  return rows < 0 ? 0 : static_cast<std::size_t>(rows);
}

}  // namespace

/// The contact records as a table: owner, partner, then one column per state component.
template <class Fn>
void for_each_record_column(particles::ContactRecords& r, std::vector<std::vector<Real>>& cols, Fn&& fn) {
  fn(r.owner);
  fn(r.partner);
  for (auto& c : cols) fn(c);
}

template <int D>
void write_checkpoint(MPI_Comm comm, const std::string& dir, CheckpointState st, particles::Store<D>& s,
                      clumps::Bodies<D>* bodies, const particles::ContactRecords* contacts) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  const std::string final_path = (fs::path(dir) / kCheckpointName).string();
  const std::string tmp = final_path + ".tmp";
  const std::string prev = (fs::path(dir) / kCheckpointPrevName).string();
  const bool kill_now = kill_hook_countdown() == 0;

  unsigned long long n = s.n_owned, total = 0;
  MPI_Allreduce(&n, &total, 1, MPI_UNSIGNED_LONG_LONG, MPI_SUM, comm);
  st.ranks = size;
  st.version = GRANULA_VERSION;
  st.grains = static_cast<long long>(total);

  std::string err;
  hid_t file = -1;
  {
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    if (fapl < 0 || (size == 1 ? H5Pset_fapl_sec2(fapl) : H5Pset_fapl_mpio(fapl, comm, MPI_INFO_NULL)) < 0 ||
        (file = H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl)) < 0)
      err = "checkpoint '" + tmp + "': cannot create the file" + h5_error();
  }
  err = first_error(comm, err);
  if (!err.empty()) {
    if (file >= 0) H5Fclose(file);
    throw RunError(err);
  }
  try {
    Handle dxpl(ok(H5Pcreate(H5P_DATASET_XFER), "H5Pcreate"), H5Pclose);
    if (size > 1) ok(H5Pset_dxpl_mpio(dxpl, H5FD_MPIO_COLLECTIVE), "H5Pset_dxpl_mpio");
    const int fmt = 1;
    attr_write(file, "granula_checkpoint", H5T_NATIVE_INT, &fmt);
    attr_write(file, "dimension", H5T_NATIVE_INT, &st.dimension);
    attr_write(file, "ranks", H5T_NATIVE_INT, &st.ranks);
    attr_string(file, "granula_version", st.version);
    attr_string(file, "case_file", st.case_file);
    string_dataset(file, "/case", st.case_text, rank == 0, dxpl);
    Handle sg(ok(H5Gcreate2(file, "/state", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), "create /state"), H5Gclose);
    attr_write(sg, "time", H5T_NATIVE_DOUBLE, &st.t);
    attr_write(sg, "dt", H5T_NATIVE_DOUBLE, &st.dt);
    attr_write(sg, "last_dt", H5T_NATIVE_DOUBLE, &st.last_dt);
    attr_write(sg, "max_overlap_shell", H5T_NATIVE_DOUBLE, &st.max_overlap_shell);
    attr_write(sg, "skin", H5T_NATIVE_DOUBLE, &st.skin);
    attr_write(sg, "r_max", H5T_NATIVE_DOUBLE, &st.r_max);
    attr_write(sg, "guard_max_speed", H5T_NATIVE_DOUBLE, &st.guard_max_speed);
    attr_write(sg, "step", H5T_NATIVE_LLONG, &st.step);
    attr_write(sg, "rejected", H5T_NATIVE_LLONG, &st.rejected);
    attr_write(sg, "removed", H5T_NATIVE_LLONG, &st.removed);
    attr_write(sg, "next_id", H5T_NATIVE_LLONG, &st.next_id);
    attr_write(sg, "grains", H5T_NATIVE_LLONG, &st.grains);
    const long long nh = static_cast<long long>(st.hole_counts.size()), nf = static_cast<long long>(st.feeders.size());
    attr_write(sg, "holes", H5T_NATIVE_LLONG, &nh);
    attr_write(sg, "feeders", H5T_NATIVE_LLONG, &nf);
    if (nh) attr_write(sg, "hole_counts", H5T_NATIVE_LLONG, st.hole_counts.data(), static_cast<hsize_t>(nh));
    if (nf) attr_write(sg, "feeder_state", H5T_NATIVE_LLONG, st.feeders.data(), static_cast<hsize_t>(4 * nf));
    if (!st.measures.empty()) {  // (the same size on every rank; rank 0's values)
      const auto nm = static_cast<hsize_t>(st.measures.size());
      rows_dataset(sg, "measures", H5T_NATIVE_LLONG, st.measures.data(), rank == 0 ? nm : 0, 0, nm, 1, dxpl);
    }

    write_table(file, "/grains", s.n_owned, comm, dxpl, [&](auto&& fn) { s.for_each_stored_field(fn); });
    if (bodies)
      write_table(file, "/bodies", bodies->size(), comm, dxpl, [&](auto&& fn) { bodies->for_each_field(fn); });
    if (contacts) {  // the contact history (particles::ContactRecords), one column per component
      particles::ContactRecords r = *contacts;
      std::vector<std::vector<Real>> cols(static_cast<std::size_t>(r.width), std::vector<Real>(r.size()));
      for (std::size_t k = 0; k < r.size(); ++k)
        for (std::size_t c = 0; c < cols.size(); ++c) cols[c][k] = r.state_of(k)[c];
      write_table(file, "/contacts", r.size(), comm, dxpl, [&](auto&& fn) { for_each_record_column(r, cols, fn); });
      Handle cg(ok(H5Gopen2(file, "/contacts", H5P_DEFAULT), "/contacts"), H5Gclose);
      const long long width = r.width;
      attr_write(cg, "width", H5T_NATIVE_LLONG, &width);
    }
    ok(H5Fflush(file, H5F_SCOPE_GLOBAL), "H5Fflush");
    if (kill_now && rank == 0) std::raise(SIGKILL);  // test hook: a crash in mid-write
    const int complete = 1;
    attr_write(file, "complete", H5T_NATIVE_INT, &complete);
    ok(H5Fflush(file, H5F_SCOPE_GLOBAL), "H5Fflush");
  } catch (const H5Fail& f) {
    err = "checkpoint '" + tmp + "': " + f.what;
  }
  // Collective close even after a failure (a rank alone would hang the others).
  if (H5Fclose(file) < 0 && err.empty()) err = "checkpoint '" + tmp + "': close failed" + h5_error();
  err = first_error(comm, err);
  if (!err.empty()) throw RunError(err + " (the previous checkpoint is kept)");

  MPI_Barrier(comm);
  if (rank == 0) {
    fsync_path(tmp, false);
    std::error_code ec;
    if (fs::exists(final_path, ec)) {
      fs::remove(prev, ec);
      ec.clear();
      fs::create_hard_link(final_path, prev, ec);
      if (ec) {  // no hard links here: copy instead
        ec.clear();
        fs::copy_file(final_path, prev, fs::copy_options::overwrite_existing, ec);
      }
      if (ec) err = "checkpoint: cannot keep the previous one as '" + prev + "': " + ec.message();
    }
    if (err.empty()) {
      fs::rename(tmp, final_path, ec);
      if (ec) err = "checkpoint: cannot rename '" + tmp + "' to '" + final_path + "': " + ec.message();
    }
    fsync_path(dir.empty() ? "." : dir, true);
  }
  err = bcast(comm, err);
  if (!err.empty()) throw RunError(err);
}

CheckpointState read_checkpoint_state(MPI_Comm comm, const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  CheckpointState st;
  std::string err;
  std::error_code ec;
  // A path that names no file is a mistake of the path, not a damaged checkpoint.
  if (fs::is_directory(path, ec)) {
    const fs::path in = fs::path(path) / kCheckpointName;
    err = "--restart '" + path + "' is a directory: give its checkpoint file" +
          (fs::exists(in, ec) ? ", granula run --restart " + in.string()
                              : std::string(" (it holds no ") + kCheckpointName + ")");
  } else if (!fs::exists(path, ec)) {
    const fs::path beside = fs::path(path).parent_path() / kCheckpointName;
    err = "--restart: no such file '" + path + "'" +
          (fs::exists(beside, ec) && fs::path(path).filename() != kCheckpointName
               ? "; the checkpoint there is " + beside.string()
               : std::string());
  }
  if (err.empty()) try {
      if (H5Fis_hdf5(path.c_str()) <= 0) throw H5Fail{"not an HDF5 file, or cut short" + h5_error()};
      Handle f(ok(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "cannot open"), H5Fclose);
      if (!attr_exists(f, "granula_checkpoint")) throw H5Fail{"not a granula checkpoint"};
      if (!attr_exists(f, "complete") || attr_read<int>(f, "complete") != 1)
        throw H5Fail{"incomplete (the run stopped while writing it)"};
      st.dimension = attr_read<int>(f, "dimension");
      st.ranks = attr_read<int>(f, "ranks");
      st.version = attr_read_string(f, "granula_version");
      st.case_file = attr_read_string(f, "case_file");
      st.case_text = string_dataset_read(f, "/case");
      Handle sg(ok(H5Gopen2(f, "/state", H5P_DEFAULT), "group /state"), H5Gclose);
      st.t = attr_read<double>(sg, "time");
      st.dt = attr_read<double>(sg, "dt");
      st.last_dt = attr_read<double>(sg, "last_dt");
      st.max_overlap_shell = attr_read<double>(sg, "max_overlap_shell");
      st.skin = attr_read<double>(sg, "skin");
      st.r_max = attr_read<double>(sg, "r_max");
      st.guard_max_speed = attr_exists(sg, "guard_max_speed") ? attr_read<double>(sg, "guard_max_speed") : 0;
      st.step = attr_read<std::int64_t>(sg, "step");
      st.rejected = attr_read<std::int64_t>(sg, "rejected");
      st.removed = attr_read<std::int64_t>(sg, "removed");
      st.next_id = attr_read<std::int64_t>(sg, "next_id");
      st.grains = attr_read<std::int64_t>(sg, "grains");
      const long long nh = attr_read<std::int64_t>(sg, "holes"), nf = attr_read<std::int64_t>(sg, "feeders");
      if (nh < 0 || nf < 0 || nh > 1000000 || nf > 1000000) throw H5Fail{"bad counter sizes"};
      st.hole_counts.resize(static_cast<std::size_t>(nh));
      st.feeders.resize(static_cast<std::size_t>(nf));
      if (nh) {
        Handle a(ok(H5Aopen(sg, "hole_counts", H5P_DEFAULT), "hole_counts"), H5Aclose);
        ok(H5Aread(a, H5T_NATIVE_LLONG, st.hole_counts.data()), "hole_counts");
      }
      if (nf) {
        Handle a(ok(H5Aopen(sg, "feeder_state", H5P_DEFAULT), "feeder_state"), H5Aclose);
        ok(H5Aread(a, H5T_NATIVE_LLONG, st.feeders.data()), "feeder_state");
      }
      if (ok(H5Lexists(sg, "measures", H5P_DEFAULT), "/state/measures") > 0) {
        Handle d(ok(H5Dopen2(sg, "measures", H5P_DEFAULT), "/state/measures"), H5Dclose);
        Handle sp(ok(H5Dget_space(d), "/state/measures"), H5Sclose);
        const hssize_t n = H5Sget_simple_extent_npoints(sp);
        if (n < 0 || n > (1LL << 30)) throw H5Fail{"bad /state/measures size"};
        st.measures.resize(static_cast<std::size_t>(n));
        if (n > 0) read_verified(d, H5T_NATIVE_LLONG, st.measures.data(), "/state/measures");
      }
    } catch (const H5Fail& e) {
      err = "checkpoint '" + path + "' is damaged or incomplete: " + e.what + prev_hint(path);
    }
  // Agree (every rank read the same file; a rank-local failure must not leave others waiting).
  err = first_error(comm, err);
  if (!err.empty()) throw InputError(err);
  return st;
}

template <int D>
void read_checkpoint_grains(MPI_Comm comm, const std::string& path, particles::Store<D>& all) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::string err;
  all = particles::Store<D>{};
  try {
    Handle f(ok(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "cannot open"), H5Fclose);
    read_table(f, "/grains", [&](auto&& fn) { all.for_each_stored_field(fn); });
    all.n_owned = all.size();
  } catch (const H5Fail& e) {
    err = "checkpoint '" + path + "' is damaged or does not fit this build: " + e.what + prev_hint(path);
  }
  err = first_error(comm, err);
  if (!err.empty()) throw InputError(err);
}

void read_checkpoint_contacts(MPI_Comm comm, const std::string& path, int width, particles::ContactRecords& all) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::string err;
  all = particles::ContactRecords{};
  all.width = width;
  try {
    Handle f(ok(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "cannot open"), H5Fclose);
    if (ok(H5Lexists(f, "/contacts", H5P_DEFAULT), "/contacts") > 0) {
      {
        Handle cg(ok(H5Gopen2(f, "/contacts", H5P_DEFAULT), "/contacts"), H5Gclose);
        const long long w = attr_read<std::int64_t>(cg, "width");
        if (w != width)
          throw H5Fail{"its contact history has " + std::to_string(w) + " values a contact, the case's " +
                       std::to_string(width) + " (written by another case?)"};
      }
      std::vector<std::vector<Real>> cols(static_cast<std::size_t>(width));
      read_table(f, "/contacts", [&](auto&& fn) { for_each_record_column(all, cols, fn); });
      all.state.resize(all.owner.size() * static_cast<std::size_t>(width));
      for (std::size_t k = 0; k < all.owner.size(); ++k)
        for (std::size_t c = 0; c < cols.size(); ++c) all.state[k * cols.size() + c] = cols[c][k];
    } else if (width > 0) {
      throw H5Fail{"it holds no contact history and the case keeps one (written by another case?)"};
    }
  } catch (const H5Fail& e) {
    err = "checkpoint '" + path + "' is damaged or does not fit this build: " + e.what + prev_hint(path);
  }
  err = first_error(comm, err);
  if (!err.empty()) throw InputError(err);
}

template <int D>
void read_checkpoint_bodies(MPI_Comm comm, const std::string& path, clumps::Bodies<D>& all) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  std::string err;
  all = clumps::Bodies<D>{};
  try {
    Handle f(ok(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), "cannot open"), H5Fclose);
    if (ok(H5Lexists(f, "/bodies", H5P_DEFAULT), "/bodies") <= 0)
      throw H5Fail{"it holds no clump bodies and the case has clumps (written by another case?)"};
    read_table(f, "/bodies", [&](auto&& fn) { all.for_each_field(fn); });
  } catch (const H5Fail& e) {
    err = "checkpoint '" + path + "' is damaged or does not fit this build: " + e.what + prev_hint(path);
  }
  err = first_error(comm, err);
  if (!err.empty()) throw InputError(err);
}

template void write_checkpoint<2>(MPI_Comm, const std::string&, CheckpointState, particles::Store<2>&,
                                  clumps::Bodies<2>*, const particles::ContactRecords*);
template void write_checkpoint<3>(MPI_Comm, const std::string&, CheckpointState, particles::Store<3>&,
                                  clumps::Bodies<3>*, const particles::ContactRecords*);
template void read_checkpoint_bodies<2>(MPI_Comm, const std::string&, clumps::Bodies<2>&);
template void read_checkpoint_bodies<3>(MPI_Comm, const std::string&, clumps::Bodies<3>&);
template void read_checkpoint_grains<2>(MPI_Comm, const std::string&, particles::Store<2>&);
template void read_checkpoint_grains<3>(MPI_Comm, const std::string&, particles::Store<3>&);

}  // namespace granula::io
