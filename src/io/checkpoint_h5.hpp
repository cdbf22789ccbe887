// granula::io, private to checkpoint.cpp and checkpoint_read.cpp: the HDF5 helpers both sides
// of a checkpoint use (errors as H5Fail, handles, attributes, checksummed datasets, the tables
// of grains, bodies and contact records, the agreement of the ranks on an outcome).
#pragma once
#include <fcntl.h>
#include <hdf5.h>
#include <mpi.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <type_traits>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/checkpoint.hpp"

namespace granula::io::checkpoint_h5 {

namespace fs = std::filesystem;

// ---- helpers -------------------------------------------------------------------------------

inline std::string h5_error() {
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

inline std::string field_name(int k) {
  char b[24];  // (room for any int: GCC's -Wformat-truncation counts the widest)
  std::snprintf(b, sizeof b, "field_%02d", k);
  return b;
}

inline void attr_write(hid_t loc, const char* name, hid_t type, const void* v, hsize_t n = 0) {
  Handle sp(ok(n == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), name), H5Sclose);
  Handle a(ok(H5Acreate2(loc, name, type, sp, H5P_DEFAULT, H5P_DEFAULT), std::string("attribute ") + name), H5Aclose);
  ok(H5Awrite(a, type, v), std::string("attribute ") + name);
}

inline void attr_string(hid_t loc, const char* name, const std::string& v) {
  Handle t(ok(H5Tcopy(H5T_C_S1), "H5Tcopy"), H5Tclose);
  ok(H5Tset_size(t, std::max<std::size_t>(v.size(), 1)), "H5Tset_size");
  const std::string p = v.empty() ? std::string(1, '\0') : v;
  attr_write(loc, name, t, p.data());
}

inline bool attr_exists(hid_t loc, const char* name) { return ok(H5Aexists(loc, name), name) > 0; }

template <class T>
T attr_read(hid_t loc, const char* name) {
  T v{};
  Handle a(ok(H5Aopen(loc, name, H5P_DEFAULT), std::string("attribute '") + name + "'"), H5Aclose);
  ok(H5Aread(a, native<T>(), &v), std::string("attribute '") + name + "'");
  return v;
}

inline std::string attr_read_string(hid_t loc, const char* name) {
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
inline void set_checksummed(hid_t dcpl, int ndims, const hsize_t* dims, std::size_t elem_bytes,
                            const std::string& name) {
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
inline void read_verified(hid_t d, hid_t mem_type, void* buf, const std::string& name) {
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
inline void string_dataset(hid_t file, const char* name, const std::string& v, bool root, hid_t dxpl) {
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
inline std::string string_dataset_read(hid_t file, const char* name) {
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
inline void rows_dataset(hid_t loc, const std::string& name, hid_t type, const void* data, hsize_t n, hsize_t offset,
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

inline std::string bcast(MPI_Comm comm, std::string s) {
  unsigned long long n = s.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm);
  s.resize(n);
  if (n) MPI_Bcast(s.data(), static_cast<int>(n), MPI_CHAR, 0, comm);
  return s;
}

/// The first non-empty message of any rank (lowest rank), on every rank.
inline std::string first_error(MPI_Comm comm, const std::string& mine) {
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

inline void fsync_path(const std::string& p, bool dir) {
  const int fd = ::open(p.c_str(), dir ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

inline int kill_hook_countdown() {
  static int left = [] {
    const char* e = std::getenv("GRANULA_TEST_KILL_IN_CHECKPOINT");
    return e ? std::atoi(e) : 0;
  }();
  return left > 0 ? --left : -1;  // 0: this write
}

inline std::string prev_hint(const std::string& path) {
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

/// The contact records as a table: owner, partner, then one column per state component.
template <class Fn>
void for_each_record_column(particles::ContactRecords& r, std::vector<std::vector<Real>>& cols, Fn&& fn) {
  fn(r.owner);
  fn(r.partner);
  for (auto& c : cols) fn(c);
}

}  // namespace granula::io::checkpoint_h5
