// granula::io — the HDF5 helpers of H5Writer (h5_writer.cpp): error messages from HDF5's
// error stack, collective flags, property lists, attributes and the collective row writes
// that carry each dataset's checksum.
#include "h5_util.hpp"

#include <algorithm>
#include <array>
#include <vector>

#include "granula/io/h5_reader.hpp"

namespace granula::io::detail {

// ---- errors ------------------------------------------------------------------------------

namespace {

herr_t collect_error(unsigned /*n*/, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::vector<std::string>*>(data);
  std::string s = e->func_name ? e->func_name : "?";
  if (e->desc && *e->desc) s += ": " + std::string(e->desc);
  out->push_back(std::move(s));
  return 0;
}

}  // namespace

/// The API-level and the innermost message of the current HDF5 error stack; clears it.
std::string h5_detail() {
  std::vector<std::string> msgs;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collect_error, &msgs);
  H5Eclear2(H5E_DEFAULT);
  if (msgs.empty()) return {};
  std::string s = ": " + msgs.front();
  if (msgs.size() > 1) s += " (" + msgs.back() + ")";
  return s;
}

[[noreturn]] void fail(const std::string& file, const std::string& op) {
  throw RunError("HDF5 output '" + file + "': " + op + " failed" + h5_detail());
}

// ---- MPI helpers -------------------------------------------------------------------------

bool all_true(MPI_Comm comm, bool local) {
  int in = local ? 1 : 0, out = 0;
  MPI_Allreduce(&in, &out, 1, MPI_INT, MPI_MIN, comm);
  return out == 1;
}

/// Broadcasts rank 0's string (an error message, empty when fine).
std::string bcast_string(MPI_Comm comm, std::string s) {
  unsigned long long n = s.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm);
  s.resize(n);
  if (n > 0) MPI_Bcast(s.data(), static_cast<int>(n), MPI_CHAR, 0, comm);
  return s;
}

// ---- HDF5 helpers ------------------------------------------------------------------------

/// Collective MPI-IO transfers; a one-rank run writes through the POSIX driver (serial).
Handle collective_dxpl(const std::string& file, bool serial) {
  Handle dxpl(check(H5Pcreate(H5P_DATASET_XFER), file, "H5Pcreate(xfer)"), H5Pclose);
  if (!serial) check(H5Pset_dxpl_mpio(dxpl, H5FD_MPIO_COLLECTIVE), file, "H5Pset_dxpl_mpio");
  return dxpl;
}

/// The file driver: MPI-IO on several ranks; on one rank the POSIX (sec2) driver, which
/// skips the MPI-IO layer (measured: 56 % of dd through MPI-IO at 1 rank).
herr_t set_driver(hid_t fapl, MPI_Comm comm) {
  int size = 1;
  MPI_Comm_size(comm, &size);
  return size == 1 ? H5Pset_fapl_sec2(fapl) : H5Pset_fapl_mpio(fapl, comm, MPI_INFO_NULL);
}

Handle no_fill_dcpl(const std::string& file) {
  Handle dcpl(check(H5Pcreate(H5P_DATASET_CREATE), file, "H5Pcreate(dcpl)"), H5Pclose);
  check(H5Pset_fill_time(dcpl, H5D_FILL_TIME_NEVER), file, "H5Pset_fill_time");
  return dcpl;
}

void write_attr(hid_t loc, const char* name, hid_t file_type, hid_t mem_type, const void* value,
                const std::string& file) {
  const std::string op = std::string("attribute '") + name + "'";
  Handle space(check(H5Screate(H5S_SCALAR), file, op), H5Sclose);
  Handle attr(check(H5Acreate2(loc, name, file_type, space, H5P_DEFAULT, H5P_DEFAULT), file, op), H5Aclose);
  check(H5Awrite(attr, mem_type, value), file, op);
}

/// The attribute "sum64" of a dataset of 8-byte elements (io::sum64; io::H5In checks it):
/// local is the sum of this rank's terms; the ranks' sums are added (collective).
void write_sum64(hid_t dset, std::uint64_t local, MPI_Comm comm, const std::string& file) {
  std::uint64_t total = 0;
  MPI_Allreduce(&local, &total, 1, MPI_UINT64_T, MPI_SUM, comm);
  write_attr(dset, "sum64", H5T_STD_U64LE, H5T_NATIVE_UINT64, &total, file);
}

void write_string_attr(hid_t loc, const char* name, const std::string& value, const std::string& file) {
  Handle type(check(H5Tcopy(H5T_C_S1), file, "H5Tcopy"), H5Tclose);
  check(H5Tset_size(type, std::max<std::size_t>(value.size(), 1)), file, "H5Tset_size");
  check(H5Tset_strpad(type, H5T_STR_NULLPAD), file, "H5Tset_strpad");
  const std::string padded = value.empty() ? std::string(1, '\0') : value;
  write_attr(loc, name, type, type, padded.data(), file);
}

namespace {

/// Rows [start, start + rows) of dset (file space fspace, comps columns) from buf, collectively
/// (rows == 0: empty selections).
void write_row_range(hid_t dset, hid_t fspace, hid_t mem_type, const void* buf, hsize_t start, hsize_t rows,
                     hsize_t comps, hid_t dxpl, const std::string& file, const std::string& op) {
  const int rank = comps == 1 ? 1 : 2;
  const std::array<hsize_t, 2> mdims{std::max<hsize_t>(rows, 1), comps};
  Handle mspace(check(H5Screate_simple(rank, mdims.data(), nullptr), file, op), H5Sclose);
  if (rows == 0) {
    check(H5Sselect_none(mspace), file, op);
    check(H5Sselect_none(fspace), file, op);
  } else {
    const std::array<hsize_t, 2> at{start, 0}, count{rows, comps};
    check(H5Sselect_hyperslab(fspace, H5S_SELECT_SET, at.data(), nullptr, count.data(), nullptr), file, op);
  }
  static const double dummy = 0;  // H5Dwrite rejects a null buffer even for empty selections
  check(H5Dwrite(dset, mem_type, mspace, fspace, dxpl, buf ? buf : &dummy), file, "write " + op);
}

}  // namespace

/// Creates a dataset of global shape [total] or [total, comps]; this rank writes rows
/// [offset, offset + n_local) collectively (n_local == 0: empty selections).
/// The dataset carries its checksum (attribute sum64; its elements are 8 bytes).
void write_rows(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type, const void* data, hsize_t n_local,
                hsize_t offset, hsize_t total, hsize_t comps, hid_t dcpl, hid_t dxpl, MPI_Comm comm,
                const std::string& file) {
  const std::string op = "dataset '" + name + "'";
  const std::array<hsize_t, 2> dims{total, comps};
  Handle fspace(check(H5Screate_simple(comps == 1 ? 1 : 2, dims.data(), nullptr), file, op), H5Sclose);
  Handle dset(
      check(H5Dcreate2(loc, name.c_str(), file_type, fspace, H5P_DEFAULT, dcpl, H5P_DEFAULT), file, "create " + op),
      H5Dclose);
  if (total == 0) return;  // no storage to write to (same on every rank)
  write_row_range(dset, fspace, mem_type, data, offset, n_local, comps, dxpl, file, op);
  write_sum64(dset, n_local ? sum64(data, n_local * comps, offset * comps) : 0, comm, file);
}

/// write_rows of n_local int64 rows that all hold `value` (one column), from a buffer of at most
/// 64 Ki rows written piece by piece (as many collective writes on every rank: the most pieces
/// a rank needs), not from n_local values made for it.
void write_filled_rows(hid_t loc, const std::string& name, std::int64_t value, hsize_t n_local, hsize_t offset,
                       hsize_t total, hid_t dcpl, hid_t dxpl, MPI_Comm comm, const std::string& file) {
  constexpr hsize_t kPiece = hsize_t{1} << 16;
  const std::string op = "dataset '" + name + "'";
  Handle fspace(check(H5Screate_simple(1, &total, nullptr), file, op), H5Sclose);
  Handle dset(
      check(H5Dcreate2(loc, name.c_str(), H5T_STD_I64LE, fspace, H5P_DEFAULT, dcpl, H5P_DEFAULT), file, "create " + op),
      H5Dclose);
  if (total == 0) return;  // (the same on every rank)
  unsigned long long mine = (n_local + kPiece - 1) / kPiece, pieces = 0;
  MPI_Allreduce(&mine, &pieces, 1, MPI_UNSIGNED_LONG_LONG, MPI_MAX, comm);
  const std::vector<std::int64_t> buf(static_cast<std::size_t>(std::min(n_local, kPiece)) + 1, value);
  std::uint64_t sum = 0;
  for (hsize_t p = 0; p < pieces; ++p) {
    const hsize_t at = std::min(n_local, p * kPiece), rows = std::min(n_local, at + kPiece) - at;
    write_row_range(dset, fspace, H5T_NATIVE_INT64, buf.data(), offset + at, rows, 1, dxpl, file, op);
    if (rows > 0) sum += sum64(buf.data(), rows, offset + at);
  }
  write_sum64(dset, sum, comm, file);
}

/// Dataset [rows] or [rows, cols] of doubles whose data only rank 0 writes (collectively).
/// It carries its checksum (attribute sum64, of rank 0's data).
void write_root_rows(hid_t loc, const std::string& name, const std::vector<double>& data, hsize_t cols, bool root,
                     hid_t lcpl, hid_t dcpl, hid_t dxpl, MPI_Comm comm, const std::string& file) {
  const std::string op = "dataset '" + name + "'";
  const hsize_t rows = data.size() / cols;
  const int rank = cols == 1 ? 1 : 2;
  const std::array<hsize_t, 2> dims{rows, cols};
  Handle fspace(check(H5Screate_simple(rank, dims.data(), nullptr), file, op), H5Sclose);
  Handle dset(
      check(H5Dcreate2(loc, name.c_str(), H5T_IEEE_F64LE, fspace, lcpl, dcpl, H5P_DEFAULT), file, "create " + op),
      H5Dclose);
  if (rows == 0) return;  // no storage to write to (same on every rank)
  const std::array<hsize_t, 2> mdims{rows, cols};
  Handle mspace(check(H5Screate_simple(rank, mdims.data(), nullptr), file, op), H5Sclose);
  if (!root) {
    check(H5Sselect_none(mspace), file, op);
    check(H5Sselect_none(fspace), file, op);
  }
  check(H5Dwrite(dset, H5T_NATIVE_DOUBLE, mspace, fspace, dxpl, data.data()), file, "write " + op);
  write_sum64(dset, root ? sum64(data.data(), data.size(), 0) : 0, comm, file);
}

/// True when every component of path exists (H5Lexists needs existing parents).
bool link_exists(hid_t file, const std::string& path, const std::string& fname) {
  std::size_t pos = path.front() == '/' ? 1 : 0;
  while (pos <= path.size()) {
    std::size_t next = path.find('/', pos);
    if (next == std::string::npos) next = path.size();
    if (next > pos) {
      const std::string prefix = path.substr(0, next);
      if (check(H5Lexists(file, prefix.c_str(), H5P_DEFAULT), fname, "H5Lexists '" + prefix + "'") <= 0) return false;
    }
    pos = next + 1;
  }
  return true;
}

}  // namespace granula::io::detail
