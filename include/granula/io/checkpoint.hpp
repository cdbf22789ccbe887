// granula::io — checkpoints: every migrating field of every grain (particles::Store's
// for_each_migrating_field, so a new field is checkpointed without touching this file), the
// run state (time, step, ids, counters, feeders, the measures between their rows: dataset
// /state/measures), the clump bodies when there are any (every
// field of clumps::Bodies::for_each_field, group /bodies), the case text and the rank count
// that wrote it, in one HDF5 file.
//
// Writing is collective (MPI-IO, each rank its own rows, in no particular order; one rank
// writes through HDF5's POSIX driver) into DIR/checkpoint.h5.tmp. Every dataset (the tables,
// /case) is chunked with HDF5's Fletcher32 checksum filter, which every read verifies (parallel
// HDF5 >= 1.10.2 writes filtered datasets, collectively). The file is flushed, marked complete
// (root attribute "complete"), closed and fsync'ed; then rank 0 (after a barrier) hard-links
// the current DIR/checkpoint.h5 to DIR/checkpoint.prev.h5 and renames the new file over
// DIR/checkpoint.h5. So at every instant checkpoint.h5 is a complete checkpoint (or absent
// before the first), and the one before it is kept as checkpoint.prev.h5.
//
// Reading is independent: every rank reads every grain (read_checkpoint_grains) and keeps
// the ones its domain owns. A damaged or incomplete file, or a dataset that fails its
// checksum, is an InputError that names the file, the dataset and the previous checkpoint.
// (The run state's attributes under /state carry no checksum.) Depends on: core, particles
// (and MPI, HDF5).
#pragma once
#include <mpi.h>

#include <array>
#include <string>
#include <vector>

#include "granula/clumps/clumps.hpp"
#include "granula/particles/contact_records.hpp"
#include "granula/particles/store.hpp"

namespace granula::io {

/// Everything but the grains.
struct CheckpointState {
  int dimension = 3;
  int ranks = 1;          ///< rank count of the run that wrote it (set by the writer)
  std::string version;    ///< granula version that wrote it (set by the writer)
  std::string case_file;  ///< the case's name (path or "<built-in ...>")
  std::string case_text;  ///< the TOML text as read
  double t = 0, dt = 0, last_dt = 0, max_overlap_shell = 0, skin = 0, r_max = 0;
  double guard_max_speed = 0;  ///< the blow-up guard's speed limit (0: not stored, older checkpoints)
  long long step = 0, rejected = 0, removed = 0, next_id = 0;
  long long grains = 0;                           ///< global grain count (set by the writer)
  std::vector<long long> hole_counts;             ///< global, per hole of the exit floor
  std::vector<std::array<long long, 4>> feeders;  ///< inserted, drawn, deferred, batch
  /// The run's measures between their rows (walls.csv's impulses, the energy balance's
  /// integrals: sim::detail::RunMeasures::checkpoint_state; dataset /state/measures, rank 0's;
  /// empty: none, an older checkpoint's)
  std::vector<long long> measures;
};

constexpr const char* kCheckpointName = "checkpoint.h5";
constexpr const char* kCheckpointPrevName = "checkpoint.prev.h5";

/// Collective on comm: writes DIR/checkpoint.h5 as described above (st.ranks, version,
/// grains are filled in). Throws RunError on every rank if any part fails (the previous
/// checkpoint is then untouched). Test hook: with GRANULA_TEST_KILL_IN_CHECKPOINT=N in the
/// environment, rank 0 raises SIGKILL in the middle of the N-th write of this process.
template <int D>
void write_checkpoint(MPI_Comm comm, const std::string& dir, CheckpointState st, particles::Store<D>& s,
                      clumps::Bodies<D>* bodies = nullptr, const particles::ContactRecords* contacts = nullptr);

/// Every contact record of the checkpoint (group /contacts, written where the run keeps a
/// contact history) into `all`, in file order. width: the case's values a contact (0: none;
/// a checkpoint without the group then gives no records).
void read_checkpoint_contacts(MPI_Comm comm, const std::string& path, int width, particles::ContactRecords& all);

/// Reads the state of a checkpoint (every rank, independently; collective only to agree on
/// the outcome). A missing, damaged or incomplete file throws InputError on every rank,
/// naming DIR/checkpoint.prev.h5 when that exists.
CheckpointState read_checkpoint_state(MPI_Comm comm, const std::string& path);

/// Every grain of the checkpoint into `all` (owned = all, no ghosts), in file order.
/// The field list must match this build's Store (count, types, components).
template <int D>
void read_checkpoint_grains(MPI_Comm comm, const std::string& path, particles::Store<D>& all);

/// Every clump body of the checkpoint (group /bodies: every field of clumps::Bodies), in file
/// order. A checkpoint without bodies is an InputError (the case has clumps, it has none).
template <int D>
void read_checkpoint_bodies(MPI_Comm comm, const std::string& path, clumps::Bodies<D>& all);

}  // namespace granula::io
