// granula::sim — run control for the runner: stop signals (SIGTERM, SIGINT, SIGHUP, SIGUSR1/2,
// SIGXCPU end the run after the current step, with a checkpoint), the per-step blow-up guard (non-finite state,
// overlaps, speeds), and the glue between a Simulation and a checkpoint file.
// Depends on: io, sim.
#pragma once
#include <mpi.h>

#include <string>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/io/checkpoint.hpp"
#include "granula/sim/feeder.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

/// Installs handlers for SIGTERM, SIGINT, SIGHUP, SIGUSR1, SIGUSR2 and SIGXCPU that only set a
/// flag (a sig_atomic_t), except where the signal is ignored (nohup's SIGHUP stays ignored); the
/// previous handlers come back when the object goes. One at a time.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  static bool raised();  ///< a signal arrived on this rank
  static int which();    ///< the last signal number (0: none)
  static const char* name(int sig);  ///< "SIGTERM", ... ("a signal" for another)
};

/// The stiffest contact's frequency must be one a step can resolve (below 1e15 rad/s, finite):
/// else an InputError on the material key that puts it there (a stiffness, a Young's modulus
/// or a density far out of range), naming both figures. `granula run` and `granula check` both.
void require_resolvable_contacts(const io::CaseConfig& c, const integrate::Mode& mode);

/// Request bits agreed across ranks once per step (max reduction).
enum StepFlag : int { kStopRequested = 1, kBlowup = 2, kWallCheckpoint = 4 };

/// Blow-up detection: every step, this rank's grains are checked for a non-finite position or
/// velocity and a speed above max_speed, and the last force evaluation for an overlap above
/// max_overlap x the smaller radius; the verdict is agreed in one reduction with the other
/// request bits. max_speed (unless the case gives [simulation] max_speed) is 10 x the largest
/// of: the wall speeds, sqrt(2 g H) over the domain height H, the initial and feeder speeds,
/// and the speed that closes one shell thickness in 1/omega of the stiffest contact.
template <int D>
class BlowupGuard {
 public:
  BlowupGuard(const io::CaseConfig& c, const Simulation<D>& sim);  ///< collective
  /// Collective: local checks, then one reduction of the flags (Simulation::reduce_flags, which
  /// also carries the next step's list test); returns the agreed bits.
  int check(Simulation<D>& sim, int local_flags);
  /// Collective after kBlowup: the diagnosis (the lowest failing rank's grain: id, position,
  /// velocity, contacts; step, time; the stable step).
  std::string diagnose(const Simulation<D>& sim) const;
  Real max_speed() const { return vmax_; }
  /// A restart: the limit of the run that wrote the checkpoint (it follows from the state at
  /// the start, which a restart no longer has).
  void set_max_speed(Real v) {
    if (v > 0) vmax_ = v;
  }
  Real max_overlap() const { return max_overlap_; }

 private:
  Real vmax_ = 0, max_overlap_ = 0.5;
  Real critical_ = 0;  ///< critical step of the integrator for the stiffest mode (0: none)
  std::string scheme_;
  int why_ = 0;                   ///< 1 non-finite, 2 too fast, 3 overlap (this rank)
  long long bad_ = -1;            ///< owned index of the grain (why 1, 2)
  long long inject_nan_at_ = -1;  ///< test hook GRANULA_TEST_INJECT_NAN=STEP
};

/// The checkpoint state of a run.
template <int D>
io::CheckpointState checkpoint_state(const io::CaseConfig& c, const Simulation<D>& sim,
                                     const std::vector<Feeder<D>>& feeders);

/// Before sim.initialize(): replaces the grains by those of the checkpoint that this rank
/// owns after decompose() on the stored positions, and the run state. Collective.
template <int D>
void restore_simulation(Simulation<D>& sim, const io::CheckpointState& st, const std::string& path, MPI_Comm comm);

}  // namespace granula::sim
