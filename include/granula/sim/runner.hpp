// granula::sim — the commands behind the command line: run a case with output and progress,
// and check a case (resolved parameters, critical step, overlap estimate).
#pragma once
#include <mpi.h>

#include <iosfwd>
#include <string>
#include <vector>

#include "granula/io/case_file.hpp"

namespace granula::sim {

struct RunOptions {
  std::string out_dir = "granula-out";
  bool out_given = false;  ///< --out was given (else a busy default directory is not reused)
  bool overwrite = false;  ///< allow writing into an existing output directory
  double until = -1;       ///< s; <0: the case's duration
  long long steps = -1;    ///< <0: no limit
  bool progress = true;
  bool quiet = false;
  std::string restart;  ///< continue from this checkpoint (its directory receives the output)
};

struct RunSummary {
  long long steps = 0;
  double sim_time = 0;
  double wall_seconds = 0;
  long long particles = 0;
  double max_overlap_over_shell = 0;
  std::vector<long long> hole_counts;  ///< per hole of the tray floor
  long long inserted = 0;              ///< grains ever inserted (initial + feeders)
  std::string out_dir;
  bool interrupted = false;   ///< stopped by SIGTERM / SIGINT (after writing a checkpoint)
  std::string checkpoint;     ///< the last checkpoint written ("" if none)
  long long checkpoints = 0;  ///< checkpoints written
};

/// Runs the case; throws InputError / RunError. Collective over comm.
RunSummary run_case(const io::CaseConfig& c, const RunOptions& o, MPI_Comm comm, std::ostream& log);
/// The same, consuming c: the per-grain lists of its [[particles]] blocks (positions,
/// velocities, radii) are released once the grains are built, so a large listed bed is not
/// held twice through the run.
RunSummary run_case(io::CaseConfig&& c, const RunOptions& o, MPI_Comm comm, std::ostream& log);

/// Prints the resolved case and the stability verdict; returns true if the step is stable.
bool check_case(const io::CaseConfig& c, std::ostream& out);

/// `granula recover DIR`: rolls DIR/granula.h5 of a run killed during a flush back to its
/// last completed flush (io::recover_h5), under DIR's lock (InputError while a run writes
/// there; RunError when the roll-back fails). Prints what it did. Serial (rank 0).
void recover_dir(const std::string& dir, std::ostream& out);

}  // namespace granula::sim
