// What a run measures beyond the grains' state (private to the sim module; runner.cpp drives
// it): the frames' extra per-grain fields and contacts ([output] fields, contacts), the load
// on each wall (DIR/walls.csv: the mean force and torque between rows, from the impulses the
// steps apply; each frame's wall_force / wall_torque: the forces at the frame), the time series
// (DIR/series.csv: energies, contacts, coordination, the bulk stress of a region) and, with
// [output] energy = true, the energy balance: the work of the walls and the energy dissipated,
// integrated over every step (the trapezoidal rule on the powers at each step's end), so that
// kinetic + elastic + potential + dissipated - wall work stays the initial energy. Every figure
// is the same bits on any rank count (diagnostics::measure).
#pragma once
#include <fstream>
#include <string>
#include <vector>

#include "granula/diagnostics/measure.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/h5_writer.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim::detail {

template <int D>
class RunMeasures {
 public:
  /// restart_step >= 0: a restart from that step (the CSV rows after it are dropped).
  RunMeasures(const io::CaseConfig& c, Simulation<D>& sim, const std::string& dir, bool rank0, long long restart_step);

  /// After every step (the energy balance's integrals; nothing without [output] energy).
  void after_step(Simulation<D>& sim) {
    if (energy_) integrate_powers(sim);
  }
  /// A series row due at this step (fixed steps: every series_every; adaptive: at frames)?
  bool series_due(const Simulation<D>& sim) const {
    return series_stride_ > 0 && sim.step_count() % series_stride_ == 0;
  }
  /// At a frame (f: its datasets gain the requested fields, contacts and wall loads; their
  /// storage lives until the next call) and/or a series row. Collective.
  void sample(Simulation<D>& sim, io::Frame* f, bool series_row);

  long long series_stride() const { return series_stride_; }
  std::string describe() const;

 private:
  struct Totals {  // the run's, every rank the same
    Real ke_trans = 0, ke_rot = 0, potential = 0, viscous = 0;  ///< viscous: the power it dissipates
    long long grains = 0;
  };
  Totals totals(const Simulation<D>& sim) const;
  void integrate_powers(Simulation<D>& sim);
  void write_wall_loads(Simulation<D>& sim);
  void open_csv(std::ofstream& out, const std::string& path, const std::string& header, long long restart_step);

  const io::CaseConfig& c_;
  bool rank0_;
  bool grain_fields_ = false;
  std::vector<std::string> fields_;
  long long contacts_every_ = 0;  ///< write the contacts every K-th frame (0: never)
  long long frames_ = 0;
  long long series_stride_ = 0;
  bool walls_csv_ = false;
  Real row_t_ = 0;  ///< the time of the last walls.csv row (the loads are the mean since)
  bool energy_ = false;
  diagnostics::MeasureRequest<D> req_;
  // The energy balance: the initial energy, the integrals, the last step's powers.
  bool started_ = false;
  Real e0_ = 0, dissipated_ = 0, wall_work_ = 0, p_diss_ = 0, p_wall_ = 0;
  std::vector<contact::ObservedContact<D>> obs_;
  diagnostics::Measures<D> last_;  ///< the frame's (its arrays back the frame's datasets)
  std::vector<std::int64_t> count_;
  std::ofstream series_, walls_;
};

}  // namespace granula::sim::detail
