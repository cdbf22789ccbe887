// Internal to the io module: the HDF5 helpers of H5Writer (h5_writer.cpp, defined in
// h5_util.cpp).
#pragma once
#include <hdf5.h>
#include <mpi.h>

#include <cstdint>
#include <string>
#include <vector>

#include "granula/core/error.hpp"

namespace granula::io::detail {

// ---- errors ------------------------------------------------------------------------------

std::string h5_detail();

[[noreturn]] void fail(const std::string& file, const std::string& op);

/// Throws RunError naming file and op when an HDF5 call returned a negative value.
template <class T>
T check(T rc, const std::string& file, const std::string& op) {
  if (rc < 0) fail(file, op);
  return rc;
}

/// Owns one HDF5 identifier.
class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Handle() {
    if (id_ >= 0) closer_(id_);
  }
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle& operator=(Handle&&) = delete;
  operator hid_t() const { return id_; }

 private:
  hid_t id_;
  Closer closer_;
};

// ---- MPI helpers -------------------------------------------------------------------------

bool all_true(MPI_Comm comm, bool local);

std::string bcast_string(MPI_Comm comm, std::string s);

// ---- HDF5 helpers ------------------------------------------------------------------------

Handle collective_dxpl(const std::string& file, bool serial);

herr_t set_driver(hid_t fapl, MPI_Comm comm);

Handle no_fill_dcpl(const std::string& file);

void write_attr(hid_t loc, const char* name, hid_t file_type, hid_t mem_type, const void* value,
                const std::string& file);

void write_sum64(hid_t dset, std::uint64_t local, MPI_Comm comm, const std::string& file);

void write_string_attr(hid_t loc, const char* name, const std::string& value, const std::string& file);

void write_rows(hid_t loc, const std::string& name, hid_t file_type, hid_t mem_type, const void* data, hsize_t n_local,
                hsize_t offset, hsize_t total, hsize_t comps, hid_t dcpl, hid_t dxpl, MPI_Comm comm,
                const std::string& file);

void write_filled_rows(hid_t loc, const std::string& name, std::int64_t value, hsize_t n_local, hsize_t offset,
                       hsize_t total, hid_t dcpl, hid_t dxpl, MPI_Comm comm, const std::string& file);

void write_root_rows(hid_t loc, const std::string& name, const std::vector<double>& data, hsize_t cols, bool root,
                     hid_t lcpl, hid_t dcpl, hid_t dxpl, MPI_Comm comm, const std::string& file);

bool link_exists(hid_t file, const std::string& path, const std::string& fname);

}  // namespace granula::io::detail
