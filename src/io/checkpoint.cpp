// granula::io — checkpoint files (see checkpoint.hpp for the protocol): the writer.
// checkpoint_read.cpp reads them; checkpoint_h5.hpp holds the helpers of both.
#include "granula/io/checkpoint.hpp"

#include "checkpoint_h5.hpp"

namespace granula::io {

using namespace checkpoint_h5;  // NOLINT(google-build-using-namespace): this module's private helpers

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

template void write_checkpoint<2>(MPI_Comm, const std::string&, CheckpointState, particles::Store<2>&,
                                  clumps::Bodies<2>*, const particles::ContactRecords*);
template void write_checkpoint<3>(MPI_Comm, const std::string&, CheckpointState, particles::Store<3>&,
                                  clumps::Bodies<3>*, const particles::ContactRecords*);

}  // namespace granula::io
