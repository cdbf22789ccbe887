#include "granula/sim/runner.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>
#if __has_include(<malloc.h>)
#include <malloc.h>  // (glibc: malloc_trim)
#endif

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

#include "granula/core/error.hpp"
#include "granula/integrate/stability.hpp"
#include "granula/io/h5_reader.hpp"
#include "granula/io/h5_writer.hpp"
#include "granula/parallel/metis_domain.hpp"
#include "granula/parallel/slab_domain.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/feeder.hpp"
#include "granula/sim/generators.hpp"
#include "granula/sim/run_control.hpp"
#include "measure_run.hpp"
#include "out_dir.hpp"

namespace granula::sim {
namespace {

namespace fs = std::filesystem;
using detail::DirLock;
using detail::lock_restart_dir;
using detail::pick_out_dir;

/// The case file's absolute path for the output's root attribute "case_file" ("" for a case
/// not read from a file, e.g. the built-in default).
std::string case_file_of(const io::CaseConfig& c) {
  std::error_code ec;
  if (c.file.empty() || !fs::is_regular_file(c.file, ec)) return {};
  const fs::path p = fs::absolute(c.file, ec);
  return ec ? std::string() : p.lexically_normal().string();
}

/// The set-up's freed temporaries (the grain specs, the stiffest-mode estimate's vectors) go
/// back to the system. glibc keeps blocks freed inside its heap resident until they are reused,
/// and the arrays that come next (the list, the estimate's vectors, Verlet's half-step
/// velocities) are not always placed in them: 1 000 000 balls, Verlet, 250.9 bytes a ball at
/// peak without (bench/notes/bed3d.md). (Not a lower mmap threshold instead: page-aligned arrays
/// made the stepping 4 % slower.)
void release_freed_memory() {
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
}

template <int D>
io::Frame make_frame(const Simulation<D>& sim) {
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

std::string fmt_time(double s) {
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
void check_finite(const Simulation<D>& sim) {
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

/// The case's grain specs, once its grains are in the store (run_case's consumed copy).
void drop_grain_specs(io::CaseConfig& c) {
  for (auto& b : c.blocks) {
    std::vector<io::Vector>().swap(b.positions);
    std::vector<io::Vector>().swap(b.velocities);
    std::vector<io::Vector>().swap(b.angular_velocities);
    io::Vector().swap(b.radii);
    std::vector<double>().swap(b.file_x);
    std::vector<double>().swap(b.file_v);
    std::vector<double>().swap(b.file_w);
  }
}

/// The output directory, locked (lock; rank 0 holds it until the run returns); a restart's:
/// before its granula.h5 is read, which another run may be writing. Returns whether the
/// frames go on in the restart's granula.h5 (append).
bool open_out_dir(const io::CaseConfig& c, const RunOptions& o, int rank, MPI_Comm comm, std::ostream& log,
                  RunSummary& sum, DirLock& lock) {
  const bool restart = !o.restart.empty();
  if (restart) {
    sum.out_dir = fs::path(o.restart).parent_path().empty() ? "." : fs::path(o.restart).parent_path().string();
    lock_restart_dir(sum.out_dir, rank, comm, lock);
  } else {
    sum.out_dir = pick_out_dir(o, rank, comm, lock);
  }
  // A run killed during a flush left granula.h5 half rewritten, and its undo journals: the
  // file is rolled back to its last completed flush before anything reads it.
  if (restart) {
    std::string rolled, err;
    if (rank == 0) {
      try {
        rolled = io::recover_h5(sum.out_dir);
      } catch (const std::exception& e) {
        err = std::string("--restart: ") + e.what();
      }
    }
    int bad = err.empty() ? 0 : 1;
    MPI_Bcast(&bad, 1, MPI_INT, 0, comm);
    if (bad) throw RunError(rank == 0 ? err : "--restart: the roll-back of granula.h5 failed on rank 0");
    if (rank == 0 && !o.quiet && !rolled.empty()) log << "restart: " << rolled << "\n";
  }
  // A restart continues in the checkpoint's directory: granula.h5 keeps its frames up to the
  // checkpoint's step (later ones are deleted) and new frames follow.
  const bool append = restart && std::filesystem::exists(fs::path(o.restart).parent_path() / "granula.h5");
  if (append) {
    // The frames go on in that granula.h5 only if it is this run's: the same case as the
    // checkpoint's (else two runs would be spliced into one file).
    const std::string h5 = (fs::path(o.restart).parent_path() / "granula.h5").string();
    int same = 1;
    if (rank == 0) {
      try {
        same = io::H5In(h5).case_text() == c.text;
      } catch (...) {  // (rank 0 alone: it must reach the broadcast)
        same = 0;
      }
    }
    MPI_Bcast(&same, 1, MPI_INT, 0, comm);
    if (!same)
      throw InputError("", 0, "--restart",
                       "'" + h5 + "' is not the output of the run that wrote the checkpoint '" + o.restart +
                           "' (its /case differs or cannot be read); the frames would continue in another run's "
                           "file: move it away (a restart without it starts a new granula.h5)");
  }
  return append;
}

/// The run's header (rank 0): the scene, the output, the guard and checkpoints, and the feeders'
/// warnings.
template <int D>
void print_header(std::ostream& log, const io::CaseConfig& c, const Simulation<D>& sim, const RunSummary& sum,
                  std::size_t n_holes, const std::vector<Feeder<D>>& feeders, const detail::RunMeasures<D>& measures,
                  const BlowupGuard<D>& guard, long long n_run, long long frame_stride) {
  log << "granula " << GRANULA_VERSION << ": " << c.file << " — " << D << "D, " << sum.particles << " grains, "
      << sim.walls().size() << " walls, " << n_holes << " holes, " << feeders.size() << " feeders, " << c.integrator
      << " dt=" << c.dt << " s, " << n_run << " steps to t=" << sim.time() + n_run * c.dt << " s, contact "
      << sim.kernel().describe() << (sim.surface() ? ", " + sim.surface()->describe() : "") << ", "
      << sim.domain().describe() << (sim.options().periodic.any() ? ", " + sim.options().periodic.describe() : "")
      << "\n"
      << "output: " << sum.out_dir << "/granula.h5 (+ granula.xdmf" << (n_holes ? ", counters.csv" : "")
      << (measures.describe().empty() ? "" : ", " + measures.describe()) << "), a frame every " << frame_stride
      << " steps\n"
      << "blow-up guard: max speed " << guard.max_speed() << " m/s, max overlap " << guard.max_overlap()
      << " r; checkpoints " << (c.checkpoint.enabled() ? "every " : "on SIGTERM/SIGINT only")
      << (c.checkpoint.every > 0 ? format_number(c.checkpoint.every) + " s" : "")
      << (c.checkpoint.wall_every > 0 ? " " + format_number(c.checkpoint.wall_every) + " s wall-clock" : "") << " to "
      << sum.out_dir << "/checkpoint.h5\n";
  for (std::size_t f = 0; f < feeders.size(); ++f)
    if (feeders[f].per_batch() > feeders[f].capacity())
      log << "warning: feeder[" << f << "] is due " << feeders[f].per_batch() << " grains a batch (rate "
          << format_number(c.feeders[f].rate) << "/s x interval " << format_number(c.feeders[f].interval)
          << " s), its region holds at most " << feeders[f].capacity() << ": each batch inserts at most "
          << feeders[f].capacity() << ", a shortfall of " << feeders[f].per_batch() - feeders[f].capacity()
          << " a batch (the rest is inserted as the region empties)\n";
}

/// Several ranks (collective): the loop's halo share, balance and ghost counters since stats0.
template <int D>
std::string domain_report(const Simulation<D>& sim, const parallel::MpiDomain<D>& mpi_dom,
                          const parallel::DomainStats& stats0, const RunSummary& sum, int size) {
  const parallel::DomainStats& st = mpi_dom.stats();
  const double halo = st.update_seconds + st.build_seconds - stats0.update_seconds - stats0.build_seconds;
  const double per_update = static_cast<double>(st.updates - stats0.updates) / std::max<long long>(sum.steps, 1);
  const std::vector<double> all = sim.domain().gather_all(
      {halo, static_cast<double>(st.ghosts), static_cast<double>(st.update_bytes), st.last_imbalance});
  double hmax = 0, gsum = 0, gmax = 0, bytes = 0;
  for (std::size_t r = 0; r < all.size(); r += 4) {
    hmax = std::max(hmax, all[r]);
    gsum += all[r + 1];
    gmax = std::max(gmax, all[r + 1]);
    bytes += all[r + 2];
  }
  std::ostringstream line;
  line << std::setprecision(4) << "domain: " << sim.domain().describe() << "; "
       << sum.wall_seconds / std::max<long long>(sum.steps, 1) << " s/step, halo exchange "
       << 100 * hmax / std::max(sum.wall_seconds, 1e-9) << "% (max over ranks), imbalance " << st.last_imbalance
       << " (max " << st.max_imbalance << "), " << st.balances << " rebalances, ghosts/rank " << gsum / size << " (max "
       << gmax << "), halo " << bytes * per_update << " bytes/step\n";
  return line.str();
}

/// The run's summary (rank 0): the steps and speed, the domain's report, the counts, the
/// case's departures from the paper's model and the largest overlap.
template <int D>
void print_summary(std::ostream& log, const io::CaseConfig& c, const Simulation<D>& sim, const RunSummary& sum,
                   std::size_t n_holes, bool soft, const std::string& domain_line) {
  log << "done: " << sum.steps << " steps in " << fmt_time(sum.wall_seconds) << " (" << std::setprecision(4)
      << sum.steps / std::max(sum.wall_seconds, 1e-9) << " steps/s, "
      << sum.steps * static_cast<double>(sum.particles) / std::max(sum.wall_seconds, 1e-9) << " grain-steps/s), "
      << sim.rebuilds() << " neighbour-list builds, skin " << sim.skin() << " m"
      << (sim.auto_skin() ? " (automatic)" : "") << "\n";
  log << domain_line;
  if (n_holes) {
    long long total = 0;
    log << "counted through the holes:";
    for (std::size_t h = 0; h < n_holes; ++h) {
      log << " hole_" << h + 1 << "=" << sum.hole_counts[h];
      total += sum.hole_counts[h];
    }
    log << " (total " << total << "; inserted " << sum.inserted << ", in the domain " << sum.particles << ")\n";
  }
  if (!c.departures.dashpot.empty() || soft) {
    log << "departures from the paper's model (the case's [departures]):";
    if (!c.departures.dashpot.empty()) {
      Real zmax = 0;
      for (const auto& m : c.materials) zmax = std::max<Real>(zmax, m.damping_ratio);
      log << " a normal dashpot (damping_ratio up to " << zmax << "; evidence: " << c.departures.dashpot << ")"
          << (soft ? ";" : "");
    }
    if (soft) log << " soft contacts, overlaps beyond the shell (evidence: " << c.departures.soft_contacts << ")";
    log << "\n";
  }
  log << "largest overlap: " << sum.max_overlap_over_shell << " x the shell thickness";
  if (sum.max_overlap_over_shell > 1)
    log << (soft ? " (the soft-contact regime, the case's choice: see the departures above)"
                 : "  WARNING: grains overlapped more than their shell (the rigid cores met)");
  log << "\n";
}

template <int D>
RunSummary run_dim(const io::CaseConfig& c, const RunOptions& o, MPI_Comm comm, std::ostream& log,
                   io::CaseConfig* consumed = nullptr) {
  int rank = 0, size = 1;
  MPI_Comm_rank(comm, &rank);
  MPI_Comm_size(comm, &size);
  std::unique_ptr<parallel::Domain<D>> domain;  // serial on one rank, slabs or METIS on several
  if (size > 1 && c.decomposition == "metis")
    domain = std::make_unique<parallel::MetisDomain<D>>(comm);
  else if (size > 1)
    domain = std::make_unique<parallel::SlabDomain<D>>(comm);
  auto sim = build_simulation<D>(c, std::move(domain));
  if (consumed) drop_grain_specs(*consumed);  // the same object as c: its grains are in the store now
  // --restart: the grains and the run state of the checkpoint (its case built the walls).
  const bool restart = !o.restart.empty();
  io::CheckpointState ck;
  if (restart) {
    ck = io::read_checkpoint_state(comm, o.restart);
    restore_simulation<D>(*sim, ck, o.restart, comm);
  }
  expect_fed_grains(*sim, c);
  release_freed_memory();  // (the grain specs)
  sim->initialize();
  std::vector<Feeder<D>> feeders;
  for (std::size_t f = 0; f < c.feeders.size(); ++f) {
    feeders.emplace_back(c.feeders[f], c.material_index(c.feeders[f].material, c.feeders[f].origin, "material"), c.seed,
                         static_cast<int>(f), c.clump_index(c.feeders[f].clump));
    feeders.back().set_inside(inside_walls<D>(c.feeders[f].inside, c.feeders[f].inside_origin, sim->walls()));
  }
  if (restart) {
    if (ck.feeders.size() != feeders.size()) throw InputError("checkpoint '" + o.restart + "': feeder count differs");
    for (std::size_t f = 0; f < feeders.size(); ++f) feeders[f].set_state(ck.feeders[f]);
  }
  BlowupGuard<D> guard(c, *sim);  // (the stiffest-mode estimate: the set-up's last temporaries)
  if (restart) guard.set_max_speed(ck.guard_max_speed);
  release_freed_memory();
  StopSignals signals;

  RunSummary sum;
  const double t_end = o.until >= 0 ? o.until : c.duration;
  // (the case's duration / dt is bounded where the case is read)
  if (o.until >= 0 && !sim->adaptive() && !(t_end / c.dt <= io::kMaxSteps))
    throw InputError("", 0, "--until",
                     "gives " + format_number(t_end / c.dt) + " steps of dt; at most " + format_number(io::kMaxSteps));
  // (rk2_adaptive: dt is only the first step, and the count only a figure for the header)
  const long long n_total =
      static_cast<long long>(std::llround(std::min(t_end / c.dt, io::kMaxSteps))) - sim->step_count();
  // A restart that has nothing left to run stops here, before its directory's files are touched.
  if (restart && o.steps == 0)
    throw InputError("", 0, "--steps",
                     "0 on a restart: nothing to run (the checkpoint and granula.h5 are left as they are)");
  if (restart && (sim->adaptive() ? !(sim->time() < t_end) : n_total <= 0))
    throw InputError("", 0, o.until >= 0 ? "--until" : "duration",
                     "the checkpoint '" + o.restart + "' is at t = " + format_number(sim->time()) +
                         " s, already at or past the end t = " + format_number(t_end) +
                         " s: nothing to run (give a later --until)");
  DirLock lock;  // (rank 0; held until the run returns)
  const bool append = open_out_dir(c, o, rank, comm, log, sum, lock);
  std::unique_ptr<io::H5Writer> writer_own =
      append ? std::make_unique<io::H5Writer>(comm, sum.out_dir, D, sim->step_count())
             : std::make_unique<io::H5Writer>(comm, sum.out_dir, D, c.text, case_file_of(c));
  io::H5Writer& writer = *writer_own;
  writer.flush_every_frame(c.output.flush == "frame");
  if (!append) writer.set_case_attribute("resolved_output", io::resolved_output_toml(c));
  const std::size_t n_holes = sim->exit_rules().floor >= 0 ? sim->walls()[sim->exit_rules().floor].holes.size() : 0;
  CounterLog counters(sum.out_dir, n_holes, rank == 0);
  for (int i = 0; append && n_holes && i < writer.frames(); ++i) {  // the kept frames' counters
    const auto h = writer.frame_global(i, "hole_counts");
    counters.add(writer.frame_time(i), std::vector<long long>(h.begin(), h.end()));
  }
  // What the run measures beyond the state: frame fields, contacts, walls.csv, series.csv.
  detail::RunMeasures<D> measures(c, *sim, sum.out_dir, rank == 0, append ? sim->step_count() : -1, comm);
  if (append) {  // (meshes.xdmf lists the kept frames' meshes again)
    std::vector<double> kept;
    for (int i = 0; i < writer.frames(); ++i) kept.push_back(writer.frame_time(i));
    measures.keep_frames(kept);
  }
  const long long n_run = std::max(0LL, o.steps >= 0 ? std::min(o.steps, n_total) : n_total);
  const double every = c.output.every;
  const long long frame_stride = every > 0 ? std::max(1LL, static_cast<long long>(std::llround(every / c.dt))) : 0;
  sum.particles = sim->global_count();
  if (rank == 0 && !o.quiet) print_header(log, c, *sim, sum, n_holes, feeders, measures, guard, n_run, frame_stride);
  auto series_due = [&](bool at_frame) {
    return measures.series_stride() > 0 ? measures.series_due(*sim) : measures.series_stride() < 0 && at_frame;
  };
  auto frame = [&](bool on_grid) {
    check_finite(*sim);
    io::Frame f = make_frame(*sim);
    f.off_grid = !on_grid;
    measures.sample(*sim, &f, series_due(true), writer.frames());
    const auto counts = sim->hole_counts();
    counters.add(sim->time(), counts);
    if (n_holes) f.globals.emplace_back("hole_counts", std::vector<double>(counts.begin(), counts.end()));
    writer.write_frame(f);
  };
  measures.after_step(*sim);  // (the energy balance's start)
  if (!append) frame(true);
  const long long step0 = sim->step_count();
  // Checkpoints: every c.checkpoint.every s of simulated time (fixed steps: a step stride),
  // every wall_every s of wall-clock time (rank 0's clock, agreed in the step's reduction),
  // at the end when either is set, and after a stop signal.
  const double ck_every = c.checkpoint.every;
  const long long ck_stride = ck_every > 0 ? std::max(1LL, static_cast<long long>(std::llround(ck_every / c.dt))) : 0;
  double ck_next_t = ck_every > 0 ? (std::floor(sim->time() / ck_every) + 1) * ck_every : 0;
  auto ck_wall = std::chrono::steady_clock::now();
  long long ck_last_step = -1;
  auto checkpoint = [&]() {
    ck_last_step = sim->step_count();
    // First granula.h5 and granula.xdmf: every frame up to here is on disk before the
    // checkpoint that a restart would continue from.
    writer.flush();
    io::CheckpointState st = checkpoint_state<D>(c, *sim, feeders);
    st.guard_max_speed = guard.max_speed();
    const particles::ContactRecords contacts = sim->contact_records();  // (empty without a history)
    if (const auto& box = sim->options().periodic; box.any()) {
      // Periodic axes: the grains wrapped into the box (as the frames), so that the checkpoint
      // is the same on any rank count and after a restart; a restart's rebuild wraps them too.
      particles::Store<D> canon = sim->store();
      canon.truncate_to_owned();
      for (std::size_t i = 0; i < canon.n_owned; ++i) box.wrap_point(canon.x[i], canon.image[i]);
      io::write_checkpoint<D>(comm, sum.out_dir, st, canon, sim->clump_bodies(), sim->history() ? &contacts : nullptr);
    } else {
      io::write_checkpoint<D>(comm, sum.out_dir, st, sim->store(), sim->clump_bodies(),
                              sim->history() ? &contacts : nullptr);
    }
    sum.checkpoint = (fs::path(sum.out_dir) / io::kCheckpointName).string();
    ++sum.checkpoints;
    ck_wall = std::chrono::steady_clock::now();
  };
  // A blow-up (collective): the diagnosis, a last frame for inspection, exit code 1.
  auto blow_up = [&](const std::string& extra) {
    std::string msg = guard.diagnose(*sim) + extra;
    try {
      io::Frame f = make_frame(*sim);
      writer.write_frame(f);
      writer.flush();
      msg += "; the last frame (" + std::to_string(writer.frames() - 1) + ") is in " + writer.path();
    } catch (const std::exception& e) {
      msg += std::string("; the last frame could not be written: ") + e.what();
    }
    throw RunError(msg);
  };
  const bool tty = isatty(STDERR_FILENO);
  const bool show = o.progress && c.output.progress && rank == 0 && !o.quiet;
  const auto* mpi_dom = dynamic_cast<const parallel::MpiDomain<D>*>(&sim->domain());
  const parallel::DomainStats stats0 = mpi_dom ? mpi_dom->stats() : parallel::DomainStats{};
  const auto t0 = std::chrono::steady_clock::now();
  auto last_shown = t0;
  // (a case that declares the soft-contact regime accepts overlaps beyond the shell; a restart:
  // the run before the checkpoint warned)
  const bool soft = !c.departures.soft_contacts.empty();
  bool warned = soft || (restart && sim->max_overlap_over_shell() > 1);
  // rk2_adaptive: steps of varying size until t_end (or --steps), each frame at j * every
  // exactly: no step crosses the next frame time (Simulation::set_stop_time).
  const bool adaptive = sim->adaptive();
  long long next_frame = 1;
  while (restart && every > 0 && static_cast<double>(next_frame) * every <= sim->time()) ++next_frame;
  auto frame_time = [&](long long j) { return every > 0 ? std::min(t_end, static_cast<double>(j) * every) : t_end; };
  auto more = [&](long long k) {
    if (!adaptive) return k < n_run;
    return sim->time() < t_end && (o.steps < 0 || k < o.steps);
  };
  for (long long k = 0; more(k); ++k) {
    if (adaptive) sim->set_stop_time(frame_time(next_frame));
    try {
      sim->step();
    } catch (const RunError& e) {
      // Thrown on every rank (the exit rules agree first): a grain through the floor or out
      // of the box is most often a blow-up; say so when the guard sees one.
      if (guard.check(*sim, comm, 0) & kBlowup) blow_up(std::string(" (then: ") + e.what() + ")");
      throw;
    }
    for (auto& f : feeders) f.after_step(*sim);
    measures.after_step(*sim);
    int request = StopSignals::raised() ? kStopRequested : 0;
    if (rank == 0 && c.checkpoint.wall_every > 0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - ck_wall).count() >= c.checkpoint.wall_every)
      request |= kWallCheckpoint;
    request = guard.check(*sim, comm, request);  // one reduction per step
    if (request & kBlowup) blow_up("");
    if (request & kStopRequested) {
      checkpoint();
      sum.interrupted = true;
      if (rank == 0 && !o.quiet)
        log << (tty ? "\n" : "") << "stopped by a signal at step " << sim->step_count() << " (t = " << sim->time()
            << " s); continue with: granula run --restart " << sum.checkpoint << "\n";
      break;
    }
    const bool ck_due = (request & kWallCheckpoint) ||
                        (ck_stride > 0 && !adaptive && sim->step_count() % ck_stride == 0) ||
                        (ck_every > 0 && adaptive && sim->time() >= ck_next_t);
    bool at_frame = frame_stride > 0 && sim->step_count() % frame_stride == 0, last = k + 1 == n_run;
    if (adaptive) {
      at_frame = sim->time() >= frame_time(next_frame);
      if (at_frame) ++next_frame;
      last = !more(k + 1);
    }
    if (!(at_frame || last) && series_due(false)) measures.sample(*sim, nullptr, true);
    if (at_frame || last) {
      frame(at_frame);
      const Real ov = sim->max_overlap_over_shell();
      if (!warned && ov > 1 && rank == 0 && !o.quiet) {
        std::cerr << (tty ? "\n" : "") << "granula: warning: at t = " << sim->time() << " s grains overlap by " << ov
                  << " shell thicknesses: the rigid cores meet (raise the stiffness or lower the load)\n";
        warned = true;
      }
    }
    if (ck_due) {
      checkpoint();
      if (ck_every > 0) ck_next_t = (std::floor(sim->time() / ck_every) + 1) * ck_every;
    }
    if (show) {
      const auto now = std::chrono::steady_clock::now();
      const double since = std::chrono::duration<double>(now - last_shown).count();
      if (since > (tty ? 0.5 : 10.0) || k + 1 == n_run) {
        last_shown = now;
        const double el = std::chrono::duration<double>(now - t0).count();
        const double rate = (k + 1) / std::max(el, 1e-9);
        std::cerr << (tty ? "\r" : "") << "t = " << std::fixed << std::setprecision(4) << sim->time() << " s  step "
                  << (k + 1) << "/" << n_run << "  " << std::setprecision(0) << rate << " steps/s  ETA "
                  << fmt_time((n_run - k - 1) / rate) << "   " << (tty ? "" : "\n") << std::flush;
        std::cerr.unsetf(std::ios::fixed);
      }
    }
  }
  if (show && tty) std::cerr << "\n";
  sum.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  sum.steps = sim->step_count() - step0;
  sum.sim_time = sim->time();
  sum.max_overlap_over_shell = sim->max_overlap_over_shell();
  sum.particles = sim->global_count();
  sum.hole_counts = sim->hole_counts();
  sum.inserted = sim->inserted();
  if (!sum.interrupted && c.checkpoint.enabled() && ck_last_step != sim->step_count()) checkpoint();
  counters.write(writer);
  writer.close();
  const std::string domain_line = mpi_dom ? domain_report(*sim, *mpi_dom, stats0, sum, size) : std::string();
  if (rank == 0 && !o.quiet) print_summary(log, c, *sim, sum, n_holes, soft, domain_line);
  return sum;
}

}  // namespace

RunSummary run_case(const io::CaseConfig& c, const RunOptions& o, MPI_Comm comm, std::ostream& log) {
  return c.dimension == 2 ? run_dim<2>(c, o, comm, log) : run_dim<3>(c, o, comm, log);
}

RunSummary run_case(io::CaseConfig&& c, const RunOptions& o, MPI_Comm comm, std::ostream& log) {
  return c.dimension == 2 ? run_dim<2>(c, o, comm, log, &c) : run_dim<3>(c, o, comm, log, &c);
}

}  // namespace granula::sim
