// The run's time loop (sim::run_case, runner.cpp): each step, then what follows it on its
// triggers: the feeders, the measures, the blow-up guard and the stop signals (one reduction),
// the frames, the checkpoints and the progress line. Private to the sim module.
#pragma once
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/checkpoint.hpp"
#include "granula/io/h5_writer.hpp"
#include "granula/sim/feeder.hpp"
#include "granula/sim/run_control.hpp"
#include "granula/sim/runner.hpp"
#include "granula/sim/simulation.hpp"
#include "measure_run.hpp"

namespace granula::sim::detail {

template <int D>
inline io::Frame make_frame(const Simulation<D>& sim) {
  const auto& s = sim.store();
  io::Frame f;
  f.time = sim.time();
  f.step = sim.step_count();
  f.n_local = s.n_owned;
  f.int_fields.push_back({"id", s.id.data()});
  // (for `granula render --color-by rank`)
  f.int_fields.push_back({"rank", nullptr, 1, true, static_cast<std::int64_t>(sim.domain().rank())});
  f.fields.push_back({"radius", 1, s.radius.data()});
  const auto& box = sim.options().periodic;
  if (box.any()) {
    // Periodic axes: the positions wrapped into the box with their image counters, whatever
    // the grains' state since the last rebuild (which wraps them), so that a frame is the same
    // on any rank count and after a restart.
    std::vector<double> pos(s.n_owned * D);
    std::vector<std::int64_t> im(s.n_owned * D);
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      Vec<D> x = s.x[i];
      Eigen::Matrix<std::int32_t, D, 1> k = s.image[i];
      box.wrap_point(x, k);
      for (int a = 0; a < D; ++a) {
        pos[i * D + a] = x(a);
        im[i * D + a] = k(a);
      }
    }
    f.real_storage.push_back(std::move(pos));
    f.fields.push_back({"position", D, f.real_storage.back().data()});
    f.int_storage.push_back(std::move(im));
    f.int_fields.push_back({"image", f.int_storage.back().data(), D});  // (unwrapped: position + image L)
  } else {
    f.fields.push_back({"position", D, reinterpret_cast<const double*>(s.x.data())});
  }
  f.fields.push_back({"velocity", D, reinterpret_cast<const double*>(s.v.data())});
  f.fields.push_back({"angular_velocity", kAngDim<D>, reinterpret_cast<const double*>(s.w.data())});
  if (!sim.fixed().empty()) {  // 1: a fixed grain (held or moved by a law), 0: a free one
    std::vector<std::int64_t> fx(s.n_owned);
    for (std::size_t i = 0; i < s.n_owned; ++i) fx[i] = (s.flags[i] & particles::Store<D>::kFixed) ? 1 : 0;
    f.int_storage.push_back(std::move(fx));
    f.int_fields.push_back({"fixed", f.int_storage.back().data()});
  }
  if (const auto* c = sim.clumps()) {  // rigid clumps: the body of each ball, and the bodies
    f.int_fields.push_back({"clump", s.clump.data()});
    const auto& b = c->bodies;
    io::FrameGroup g{"bodies", b.size(), {{"id", b.id.data()}}, {}};
    g.fields.push_back({"position", D, reinterpret_cast<const double*>(b.x.data())});
    g.fields.push_back({"orientation", D == 2 ? 1 : 4, reinterpret_cast<const double*>(b.q.data())});
    g.fields.push_back({"velocity", D, reinterpret_cast<const double*>(b.v.data())});
    g.fields.push_back({"angular_velocity", kAngDim<D>, reinterpret_cast<const double*>(b.w.data())});
    f.groups.push_back(std::move(g));
  }
  std::vector<double> wall_offsets;
  for (const auto& w : sim.walls()) {
    const Vec<D> off = w.motion.offset(sim.time());
    for (int d = 0; d < D; ++d) wall_offsets.push_back(off(d));
  }
  f.globals.emplace_back("wall_offset", wall_offsets);
  return f;
}

inline std::string fmt_time(double s) {
  std::ostringstream o;
  if (s >= 3600)
    o << static_cast<int>(s / 3600) << "h" << std::setw(2) << std::setfill('0')
      << static_cast<int>(std::fmod(s, 3600) / 60) << "m";
  else if (s >= 60)
    o << static_cast<int>(s / 60) << "m" << std::setw(2) << std::setfill('0') << static_cast<int>(std::fmod(s, 60))
      << "s";
  else
    o << std::fixed << std::setprecision(1) << s << "s";
  return o.str();
}

template <int D>
inline void check_finite(const Simulation<D>& sim) {
  const auto& s = sim.store();
  long long bad = -1;
  for (std::size_t i = 0; i < s.n_owned; ++i)
    if (!s.x[i].allFinite() || !s.v[i].allFinite()) {
      bad = s.id[i];
      break;
    }
  const long long any = sim.domain().sum_all(bad >= 0 ? 1 : 0);
  if (any) {
    std::ostringstream o;
    o << "the integration blew up at step " << sim.step_count() << " (t = " << sim.time() << " s)";
    if (bad >= 0) o << ": grain " << bad << " has a non-finite position or velocity";
    o << "; run 'granula check' on the case for a stable step";
    throw RunError(o.str());
  }
}

/// Hole counters over time: DIR/counters.csv (rank 0) and the HDF5 file at the end.
class CounterLog {
 public:
  CounterLog(const std::string& dir, std::size_t holes, bool root) : holes_(holes), root_(root) {
    if (!root_ || holes_ == 0) return;
    csv_.open(dir + "/counters.csv");
    if (!csv_) throw RunError("cannot write " + dir + "/counters.csv");
    csv_ << "time";
    for (std::size_t h = 0; h < holes_; ++h) csv_ << ",hole_" << h + 1;
    csv_ << "\n";
  }
  void add(double t, const std::vector<long long>& counts) {
    if (holes_ == 0) return;
    times_.push_back(t);
    for (long long c : counts) table_.push_back(static_cast<double>(c));
    if (!root_) return;
    csv_ << std::setprecision(9) << t;
    for (long long c : counts) csv_ << "," << c;
    csv_ << "\n" << std::flush;
  }
  void write(io::H5Writer& w) const {
    if (holes_ == 0) return;
    w.write_global("/counters/time", times_, 1);
    w.write_global("/counters/counts", table_, static_cast<int>(holes_));
  }

 private:
  std::size_t holes_;
  bool root_;
  std::ofstream csv_;
  std::vector<double> times_, table_;
};

/// The time loop of one run over the parts run_case set up (all held by reference), from the
/// current step until the end time, --steps or a stop signal. Its triggers, after each step:
/// the feeders and the measures; the guard's one reduction a step, which also carries the stop
/// signal and rank 0's wall-clock checkpoint; a frame every frame_stride steps (rk2_adaptive: at
/// j * every exactly, no step crossing it) and the last; a checkpoint every checkpoint.every s
/// of simulated time, wall_every s of wall-clock time, at the end where either is set, and after
/// a stop signal; the progress line.
template <int D>
class RunLoop {
 public:
  RunLoop(const io::CaseConfig& c, const RunOptions& o, MPI_Comm comm, std::ostream& log, Simulation<D>& sim,
          io::H5Writer& writer, CounterLog& counters, RunMeasures<D>& measures, std::vector<Feeder<D>>& feeders,
          BlowupGuard<D>& guard, RunSummary& sum, double t_end, long long n_run, long long frame_stride)
      : c_(c),
        o_(o),
        comm_(comm),
        log_(log),
        sim_(sim),
        writer_(writer),
        counters_(counters),
        measures_(measures),
        feeders_(feeders),
        guard_(guard),
        sum_(sum),
        t_end_(t_end),
        n_run_(n_run),
        frame_stride_(frame_stride),
        every_(c.output.every),
        n_holes_(sim.exit_rules().floor >= 0 ? sim.walls()[sim.exit_rules().floor].holes.size() : 0),
        adaptive_(sim.adaptive()),
        ck_every_(c.checkpoint.every),
        ck_stride_(ck_every_ > 0 ? std::max(1LL, static_cast<long long>(std::llround(ck_every_ / c.dt))) : 0),
        ck_next_t_(ck_every_ > 0 ? (std::floor(sim.time() / ck_every_) + 1) * ck_every_ : 0),
        ck_wall_(std::chrono::steady_clock::now()),
        tty_(isatty(STDERR_FILENO)) {
    MPI_Comm_rank(comm, &rank_);
    show_ = o.progress && c.output.progress && rank_ == 0 && !o.quiet;
    const bool restart = !o.restart.empty();
    // (a case that declares the soft-contact regime accepts overlaps beyond the shell; a
    // restart: the run before the checkpoint warned)
    warned_ = !c.departures.soft_contacts.empty() || (restart && sim.max_overlap_over_shell() > 1);
    while (restart && every_ > 0 && static_cast<double>(next_frame_) * every_ <= sim.time()) ++next_frame_;
  }

  /// A frame of the state now (on_grid: at a multiple of the frame interval), its measures and
  /// hole counts.
  void frame(bool on_grid) {
    check_finite(sim_);
    io::Frame f = make_frame(sim_);
    f.off_grid = !on_grid;
    measures_.sample(sim_, &f, series_due(true), writer_.frames());
    const auto counts = sim_.hole_counts();
    counters_.add(sim_.time(), counts);
    if (n_holes_) f.globals.emplace_back("hole_counts", std::vector<double>(counts.begin(), counts.end()));
    writer_.write_frame(f);
  }

  /// The steps, then the summary's figures, the last checkpoint, the counters and the file closed.
  void run() {
    const long long step0 = sim_.step_count();
    t0_ = last_shown_ = ck_wall_ = std::chrono::steady_clock::now();
    for (long long k = 0; more(k); ++k)
      if (!advance(k)) break;
    if (show_ && tty_) std::cerr << "\n";
    sum_.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    sum_.steps = sim_.step_count() - step0;
    sum_.sim_time = sim_.time();
    sum_.max_overlap_over_shell = sim_.max_overlap_over_shell();
    sum_.particles = sim_.global_count();
    sum_.hole_counts = sim_.hole_counts();
    sum_.inserted = sim_.inserted();
    if (!sum_.interrupted && c_.checkpoint.enabled() && ck_last_step_ != sim_.step_count()) checkpoint();
    counters_.write(writer_);
    writer_.close();
  }

 private:
  bool series_due(bool at_frame) {
    return measures_.series_stride() > 0 ? measures_.series_due(sim_) : measures_.series_stride() < 0 && at_frame;
  }
  double frame_time(long long j) const {
    return every_ > 0 ? std::min(t_end_, static_cast<double>(j) * every_) : t_end_;
  }
  bool more(long long k) const {
    if (!adaptive_) return k < n_run_;
    return sim_.time() < t_end_ && (o_.steps < 0 || k < o_.steps);
  }

  /// Step k and its triggers; false: stopped by a signal (checkpointed).
  bool advance(long long k) {
    if (adaptive_) sim_.set_stop_time(frame_time(next_frame_));
    try {
      sim_.step();
    } catch (const RunError& e) {
      // Thrown on every rank (the exit rules agree first): a grain through the floor or out
      // of the box is most often a blow-up; say so when the guard sees one.
      if (guard_.check(sim_, 0) & kBlowup) blow_up(std::string(" (then: ") + e.what() + ")");
      throw;
    }
    for (auto& f : feeders_) f.after_step(sim_);
    measures_.after_step(sim_);
    int request = StopSignals::raised() ? kStopRequested : 0;
    if (rank_ == 0 && c_.checkpoint.wall_every > 0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - ck_wall_).count() >= c_.checkpoint.wall_every)
      request |= kWallCheckpoint;
    request = guard_.check(sim_, request);  // one reduction per step (and the list test)
    if (request & kBlowup) blow_up("");
    if (request & kStopRequested) {
      checkpoint();
      sum_.interrupted = true;
      if (rank_ == 0 && !o_.quiet)
        log_ << (tty_ ? "\n" : "") << "stopped by "
             << (StopSignals::which() ? StopSignals::name(StopSignals::which()) : "a signal on another rank")
             << " at step " << sim_.step_count() << " (t = " << sim_.time()
             << " s); continue with: granula run --restart " << sum_.checkpoint << "\n";
      return false;
    }
    const bool ck_due = (request & kWallCheckpoint) ||
                        (ck_stride_ > 0 && !adaptive_ && sim_.step_count() % ck_stride_ == 0) ||
                        (ck_every_ > 0 && adaptive_ && sim_.time() >= ck_next_t_);
    bool at_frame = frame_stride_ > 0 && on_step_grid(sim_.step_count(), every_, c_.dt), last = k + 1 == n_run_;
    if (adaptive_) {
      at_frame = sim_.time() >= frame_time(next_frame_);
      if (at_frame) ++next_frame_;
      last = !more(k + 1);
    }
    if (!(at_frame || last) && series_due(false)) measures_.sample(sim_, nullptr, true);
    if (at_frame || last) {
      frame(at_frame);
      const Real ov = sim_.max_overlap_over_shell();
      if (!warned_ && ov > 1 && rank_ == 0 && !o_.quiet) {
        std::cerr << (tty_ ? "\n" : "") << "granula: warning: at t = " << sim_.time() << " s grains overlap by " << ov
                  << " shell thicknesses: the rigid cores meet (raise the stiffness or lower the load)\n";
        warned_ = true;
      }
    }
    if (ck_due) {
      checkpoint();
      if (ck_every_ > 0) ck_next_t_ = (std::floor(sim_.time() / ck_every_) + 1) * ck_every_;
    }
    if (show_) progress(k);
    return true;
  }

  void progress(long long k) {
    const auto now = std::chrono::steady_clock::now();
    const double since = std::chrono::duration<double>(now - last_shown_).count();
    if (!(since > (tty_ ? 0.5 : 10.0) || k + 1 == n_run_)) return;
    last_shown_ = now;
    const double el = std::chrono::duration<double>(now - t0_).count();
    const double rate = (k + 1) / std::max(el, 1e-9);
    std::cerr << (tty_ ? "\r" : "") << "t = " << std::fixed << std::setprecision(4) << sim_.time() << " s  step "
              << (k + 1) << "/" << n_run_ << "  " << std::setprecision(0) << rate << " steps/s  ETA "
              << fmt_time((n_run_ - k - 1) / rate) << "   " << (tty_ ? "" : "\n") << std::flush;
    std::cerr.unsetf(std::ios::fixed);
  }

  void checkpoint() {
    ck_last_step_ = sim_.step_count();
    // First granula.h5 and granula.xdmf: every frame up to here is on disk before the
    // checkpoint that a restart would continue from.
    writer_.flush();
    io::CheckpointState st = checkpoint_state<D>(c_, sim_, feeders_);
    st.guard_max_speed = guard_.max_speed();
    st.measures = measures_.checkpoint_state(sim_);                     // (collective)
    const particles::ContactRecords contacts = sim_.contact_records();  // (empty without a history)
    if (const auto& box = sim_.options().periodic; box.any()) {
      // Periodic axes: the grains wrapped into the box (as the frames), so that the checkpoint
      // is the same on any rank count and after a restart; a restart's rebuild wraps them too.
      particles::Store<D> canon = sim_.store();
      canon.truncate_to_owned();
      for (std::size_t i = 0; i < canon.n_owned; ++i) box.wrap_point(canon.x[i], canon.image[i]);
      io::write_checkpoint<D>(comm_, sum_.out_dir, st, canon, sim_.clump_bodies(),
                              sim_.history() ? &contacts : nullptr);
    } else {
      io::write_checkpoint<D>(comm_, sum_.out_dir, st, sim_.store(), sim_.clump_bodies(),
                              sim_.history() ? &contacts : nullptr);
    }
    sum_.checkpoint = (std::filesystem::path(sum_.out_dir) / io::kCheckpointName).string();
    ++sum_.checkpoints;
    ck_wall_ = std::chrono::steady_clock::now();
  }

  /// A blow-up (collective): the diagnosis, a last frame for inspection, exit code 1.
  [[noreturn]] void blow_up(const std::string& extra) {
    std::string msg = guard_.diagnose(sim_) + extra;
    try {
      io::Frame f = make_frame(sim_);
      writer_.write_frame(f);
      writer_.flush();
      msg += "; the last frame (" + std::to_string(writer_.frames() - 1) + ") is in " + writer_.path();
    } catch (const std::exception& e) {
      msg += std::string("; the last frame could not be written: ") + e.what();
    }
    throw RunError(msg);
  }

  const io::CaseConfig& c_;
  const RunOptions& o_;
  MPI_Comm comm_;
  std::ostream& log_;
  Simulation<D>& sim_;
  io::H5Writer& writer_;
  CounterLog& counters_;
  RunMeasures<D>& measures_;
  std::vector<Feeder<D>>& feeders_;
  BlowupGuard<D>& guard_;
  RunSummary& sum_;
  const double t_end_;
  const long long n_run_, frame_stride_;
  const double every_;
  const std::size_t n_holes_;
  const bool adaptive_;
  const double ck_every_;
  const long long ck_stride_;
  double ck_next_t_;
  std::chrono::steady_clock::time_point ck_wall_, t0_, last_shown_;
  long long ck_last_step_ = -1;
  long long next_frame_ = 1;
  int rank_ = 0;
  const bool tty_;
  bool show_ = false, warned_ = false;
};

}  // namespace granula::sim::detail
