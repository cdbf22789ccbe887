// What a run measures beyond the grains' state (private to the sim module; runner.cpp drives
// it): the frames' extra per-grain fields and contacts ([output] fields, contacts), the load
// on each wall (DIR/walls.csv: the mean force and torque between rows, from the impulses the
// steps apply; each frame's wall_force / wall_torque: the forces at the frame), the time series
// (DIR/series.csv: energies, contacts, coordination, the bulk stress of a region) and, with
// [output] energy = true, the energy balance: the work of the walls and the energy dissipated,
// integrated over every step (the trapezoidal rule on the powers at each step's end), so that
// kinetic + elastic + potential + dissipated - wall work stays the initial energy. Every figure
// is the same bits on any rank count (diagnostics::Measurer).
#pragma once
#include <mpi.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "granula/diagnostics/measure.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/h5_writer.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim::detail {

/// A fixed-step run's grid of period `every` (its frames, its series rows): the steps nearest
/// the multiples k every, k >= 0 (llround(k every / dt); every step where every <= dt). Its
/// times stay within half a step of k every whatever every / dt; a stride of
/// llround(every / dt) steps, the same steps where every / dt is whole, drifted by the
/// remainder each period (every = 0.02 s at dt = 1.5e-5 s: 0.019995 s a frame).
inline bool on_step_grid(long long step, double every, double dt) {
  if (!(every > 0) || step < 0) return false;
  if (step == 0 || every <= dt) return true;
  const long long k = std::llround(static_cast<double>(step) * dt / every);
  return std::llround(static_cast<double>(k) * every / dt) == step;
}

template <int D>
class RunMeasures {
 public:
  /// restart_step >= 0: a restart from that step (the CSV rows after it are dropped, and the
  /// rows of a frame at it unless frame_at_restart: granula.h5 kept that frame, it was on the
  /// frame grid; an off-grid frame, the end of the run before, is dropped with its rows).
  RunMeasures(const io::CaseConfig& c, Simulation<D>& sim, const std::string& dir, bool rank0, long long restart_step,
              bool frame_at_restart, MPI_Comm comm);

  /// After every step (the energy balance's integrals; nothing without [output] energy).
  void after_step(Simulation<D>& sim) {
    if (energy_) integrate_powers(sim);
  }
  /// A series row due at this step (fixed steps: every series_every; adaptive: at frames)?
  bool series_due(const Simulation<D>& sim) const {
    return series_stride_ > 0 && on_step_grid(sim.step_count(), series_every_, sim.dt());
  }
  /// At a frame (f: its datasets gain the requested fields, contacts and wall loads; their
  /// storage lives until the next call) and/or a series row. Collective.
  void sample(Simulation<D>& sim, io::Frame* f, bool series_row, int frame_index = -1);

  long long series_stride() const { return series_stride_; }
  /// What a checkpoint carries of the measures (collective: every rank's sums reduced, so the
  /// same on every rank): walls.csv's impulses since its last row and that row's time, the
  /// energy balance's integrals, its first state's terms and its initial energy.
  std::vector<long long> checkpoint_state(Simulation<D>& sim) const;
  /// A restart's: the measures continue from a checkpoint_state (rank 0 takes the sums, the
  /// others none), so the rows after the restart are the uninterrupted run's on any rank
  /// count. false: the checkpoint has none (or of other outputs): they start afresh, the
  /// energy balance from this state (take its first terms: after_step).
  bool restore(const std::vector<long long>& st, Simulation<D>& sim);
  std::string describe() const;
  /// A restart that keeps frames 0 .. times.size() - 1 of granula.h5: DIR/meshes.xdmf lists
  /// their meshes again (rank 0). Call before the first sample.
  void keep_frames(const std::vector<double>& times);

 private:
  struct Totals {  // the run's, every rank the same
    Real ke_trans = 0, ke_rot = 0, potential = 0, viscous = 0;  ///< viscous: the power it dissipates
    Real mass = 0;
    long long grains = 0;
  };
  Totals totals(const Simulation<D>& sim) const;
  void integrate_powers(Simulation<D>& sim);
  /// A walls.csv row (collective); off_grid (a frame off the frame grid: the run's end): the
  /// mean since the last row, which it does not end (the sums go on, for the next row of a
  /// restart from here).
  void write_wall_loads(Simulation<D>& sim, bool off_grid);
  /// DIR/contacts.xdmf: the frame's contact grid appended (rank 0; none for an empty table).
  void write_contacts_xdmf(int frame, double t, long long rows);
  /// DIR/NAME.xdmf, a temporal collection: grids appended in place of its closing tags, whose
  /// offset is tail (-1: not written yet; rank 0). fresh (or not yet written): the file
  /// written anew, through NAME.xdmf.tmp, with only those grids. O(1) in the grids before.
  void append_xdmf(const std::string& name, const std::string& grids, bool fresh, long long& tail);
  std::string mesh_grids(int frame, double t) const;
  /// Collective: write() on rank 0, its exception rethrown as a RunError on every rank.
  void agreed(const std::function<void()>& write);
  /// keep_at: the rows at restart_step are kept (else only the earlier ones).
  void open_csv(std::ofstream& out, const std::string& path, const std::string& header, long long restart_step,
                bool keep_at);

  const io::CaseConfig& c_;
  bool rank0_;
  std::string dir_;
  MPI_Comm comm_;
  std::vector<std::int64_t> connectivity_;
  long long contacts_tail_ = -1;  ///< where contacts.xdmf's closing tags start (-1: not written)
  struct MeshOut {                // a mesh wall's datasets in a frame (rank 0's rows)
    std::size_t wall = 0;
    std::string name;                     ///< the wall's (XML-escaped; its grid in meshes.xdmf)
    std::vector<std::int64_t> triangles;  ///< 3 vertex indices a triangle (fixed)
    std::vector<double> vertices;         ///< 3 a vertex, where the wall is at the frame
    std::vector<double> pressure;         ///< a triangle
  };
  std::vector<MeshOut> meshes_;  ///< [output] meshes: one a mesh wall (3D)
  long long meshes_tail_ = -1;   ///< where meshes.xdmf's closing tags start (-1: not written)
  bool grain_fields_ = false;
  std::vector<std::string> fields_;
  long long contacts_every_ = 0;  ///< write the contacts every K-th frame (0: never)
  long long frames_ = 0;
  long long series_stride_ = 0;  ///< about every / dt (on_step_grid decides); -1: at the frames; 0: none
  double series_every_ = 0;
  bool walls_csv_ = false;
  Real row_t_ = 0;  ///< the time of the last walls.csv row (the loads are the mean since)
  bool energy_ = false;
  diagnostics::MeasureRequest<D> req_;
  // The energy balance: the initial energy, the integrals, the last step's powers.
  bool started_ = false, have_e0_ = false;
  Real e0_ = 0;  ///< the energy at the first series row
  ExactSum d_sum_, d_first_, d_last_, w_sum_, w_first_, w_last_;
  std::pair<Real, Real> integrals(const Simulation<D>& sim) const;  ///< dissipated, wall work (collective)
  diagnostics::Measures<D> last_;  ///< the frame's (its arrays back the frame's datasets)
  std::vector<std::int64_t> count_;
  std::ofstream series_, walls_;
};

}  // namespace granula::sim::detail
