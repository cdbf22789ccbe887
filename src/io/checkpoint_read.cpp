// granula::io — checkpoint files (see checkpoint.hpp for the protocol): the readers (every
// rank reads the whole file, independently; collective only to agree on the outcome).
#include "checkpoint_h5.hpp"
#include "granula/io/checkpoint.hpp"

namespace granula::io {

using namespace checkpoint_h5;  // NOLINT(google-build-using-namespace): this module's private helpers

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

template void read_checkpoint_bodies<2>(MPI_Comm, const std::string&, clumps::Bodies<2>&);
template void read_checkpoint_bodies<3>(MPI_Comm, const std::string&, clumps::Bodies<3>&);
template void read_checkpoint_grains<2>(MPI_Comm, const std::string&, particles::Store<2>&);
template void read_checkpoint_grains<3>(MPI_Comm, const std::string&, particles::Store<3>&);

}  // namespace granula::io
