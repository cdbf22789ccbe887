#include "granula/sim/runner.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>
#if __has_include(<malloc.h>)
#include <malloc.h>  // (glibc: malloc_trim)
#endif

#include <array>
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
#include "run_loop.hpp"

namespace granula::sim {
namespace {

namespace fs = std::filesystem;
using detail::check_finite;
using detail::CounterLog;
using detail::DirLock;
using detail::fmt_time;
using detail::lock_restart_dir;
using detail::make_frame;
using detail::pick_out_dir;
using detail::RunLoop;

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
    int same = 1;  // 1: the same case; 0: another; -1: the file cannot be read (damaged)
    std::string why;
    if (rank == 0) {
      try {
        same = io::H5In(h5).case_text() == c.text;
      } catch (const std::exception& e) {  // (rank 0 alone: it must reach the broadcast)
        same = -1;
        why = e.what();
      }
    }
    MPI_Bcast(&same, 1, MPI_INT, 0, comm);
    if (same == -1)
      throw InputError("", 0, "--restart",
                       "'" + h5 + "', where the frames would continue, cannot be read (damaged or truncated: " + why +
                           "); move it away (a restart without it starts a new granula.h5), or try `granula "
                           "recover` on its directory if its run was killed during a flush");
    if (!same)
      throw InputError("", 0, "--restart",
                       "'" + h5 + "' is not the output of the run that wrote the checkpoint '" + o.restart +
                           "' (its /case differs); the frames would continue in another run's file: move it away "
                           "(a restart without it starts a new granula.h5)");
  }
  return append;
}

/// The run's header (rank 0): the scene, the output, the guard and checkpoints, and the feeders'
/// warnings.
template <int D>
void print_header(std::ostream& log, const io::CaseConfig& c, const Simulation<D>& sim, const RunSummary& sum,
                  std::size_t n_holes, const std::vector<Feeder<D>>& feeders, const detail::RunMeasures<D>& measures,
                  const BlowupGuard<D>& guard, long long n_run, long long frame_stride, double t_end,
                  long long step_limit) {
  log << "granula " << GRANULA_VERSION << ": " << c.file << " — " << D << "D, " << sum.particles << " grains, "
      << sim.walls().size() << " walls, " << n_holes << " holes, " << feeders.size() << " feeders, " << c.integrator
      << (sim.adaptive() ? " dt0=" : " dt=") << c.dt << " s, "
      << (!sim.adaptive()   ? std::to_string(n_run) + " steps to t=" + format_number(sim.time() + n_run * c.dt)
          : step_limit >= 0 ? "at most " + std::to_string(step_limit) + " steps to t=" + format_number(t_end)
                            : "steps to t=" + format_number(t_end))
      << " s, contact " << sim.kernel().describe() << (sim.surface() ? ", " + sim.surface()->describe() : "") << ", "
      << sim.domain().describe() << (sim.options().periodic.any() ? ", " + sim.options().periodic.describe() : "")
      << "\n"
      << "output: " << sum.out_dir << "/granula.h5 (+ granula.xdmf" << (n_holes ? ", counters.csv" : "")
      << (measures.describe().empty() ? "" : ", " + measures.describe()) << "), "
      << (c.output.every <= 0 ? std::string("the first and the last frame")
          : sim.adaptive()    ? "a frame every " + format_number(c.output.every) + " s"
                              : "a frame every " + std::to_string(frame_stride) + " steps")
      << "\n"
      << "blow-up guard: max speed " << guard.max_speed() << " m/s, max overlap " << guard.max_overlap()
      << " r; checkpoints "
      << (c.checkpoint.enabled() ? "every " : "on a stop signal only (SIGTERM, SIGINT, SIGHUP, SIGUSR1/2, SIGXCPU)")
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
  // (Feeder::after_step inserts a batch due within 1e-12 of its interval at a step's end.)
  const double t_run_end = sim.adaptive() ? t_end : sim.time() + static_cast<double>(n_run) * c.dt;
  for (std::size_t f = 0; f < c.feeders.size(); ++f)
    if (c.feeders[f].start > t_run_end + 1e-12 * c.feeders[f].interval)
      log << "warning: feeder[" << f << "] starts at t = " << format_number(c.feeders[f].start)
          << " s, after this run's end (t = " << format_number(t_run_end) << " s): it inserts nothing\n";
}

/// Several ranks (collective): the loop's halo share, balance and ghost counters since stats0.
template <int D>
std::string domain_report(const Simulation<D>& sim, const parallel::MpiDomain<D>& mpi_dom,
                          const parallel::DomainStats& stats0, const RunSummary& sum, int size) {
  const parallel::DomainStats& st = mpi_dom.stats();
  const double halo = st.update_seconds + st.build_seconds - stats0.update_seconds - stats0.build_seconds;
  const double per_update = static_cast<double>(st.updates - stats0.updates) / std::max<long long>(sum.steps, 1);
  const parallel::CommCounts cc = st.comm - stats0.comm;
  const std::vector<double> all = sim.domain().gather_all(
      {halo, static_cast<double>(st.ghosts), static_cast<double>(st.update_bytes), st.last_imbalance,
       static_cast<double>(cc.reductions), static_cast<double>(cc.exchanges), static_cast<double>(cc.exchange_bytes),
       static_cast<double>(cc.messages), static_cast<double>(cc.message_bytes)});
  constexpr std::size_t kw = 9;
  double hmax = 0, gsum = 0, gmax = 0, bytes = 0;
  std::array<double, 5> cmax{};  // reductions, sparse exchanges, their bytes, messages, their bytes
  for (std::size_t r = 0; r < all.size(); r += kw) {
    hmax = std::max(hmax, all[r]);
    gsum += all[r + 1];
    gmax = std::max(gmax, all[r + 1]);
    bytes += all[r + 2];
    for (std::size_t k = 0; k < cmax.size(); ++k) cmax[k] = std::max(cmax[k], all[r + 4 + k]);
  }
  const double per_step = 1.0 / static_cast<double>(std::max<long long>(sum.steps, 1));
  std::ostringstream line;
  line << std::setprecision(4) << "domain: " << sim.domain().describe() << "; "
       << sum.wall_seconds / std::max<long long>(sum.steps, 1) << " s/step, halo exchange "
       << 100 * hmax / std::max(sum.wall_seconds, 1e-9) << "% (max over ranks), imbalance " << st.last_imbalance
       << " (max " << st.max_imbalance << "), " << st.balances << " rebalances, ghosts/rank " << gsum / size << " (max "
       << gmax << "), halo " << bytes * per_update << " bytes/step\n"
       << "comm per step (max over ranks): " << cmax[0] * per_step << " reductions, " << cmax[1] * per_step
       << " sparse exchanges (" << cmax[2] * per_step << " bytes sent), " << cmax[3] * per_step << " messages ("
       << cmax[4] * per_step << " bytes sent)\n";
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
      for (const auto& p : c.pairs) zmax = std::max<Real>(zmax, p.damping_ratio);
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
  // (a frame at the checkpoint's step that granula.h5 kept was on the frame grid: its rows stay)
  const bool frame_at_restart = append && writer.frames() > 0 && writer.frame_time(writer.frames() - 1) == sim->time();
  detail::RunMeasures<D> measures(c, *sim, sum.out_dir, rank == 0, append ? sim->step_count() : -1, frame_at_restart,
                                  comm);
  if (append) {  // (meshes.xdmf lists the kept frames' meshes again)
    std::vector<double> kept;
    for (int i = 0; i < writer.frames(); ++i) kept.push_back(writer.frame_time(i));
    measures.keep_frames(kept);
  }
  const long long n_run = std::max(0LL, o.steps >= 0 ? std::min(o.steps, n_total) : n_total);
  const double every = c.output.every;
  const long long frame_stride = every > 0 ? std::max(1LL, static_cast<long long>(std::llround(every / c.dt))) : 0;
  sum.particles = sim->global_count();
  if (rank == 0 && !o.quiet) {
    print_header(log, c, *sim, sum, n_holes, feeders, measures, guard, n_run, frame_stride, t_end, o.steps);
    if (restart)  // (the case's path is the first run's: an edit of that file since changes nothing)
      log << "restart: from '" << o.restart << "' at t = " << sim->time() << " s, step " << sim->step_count()
          << ", with the case as the checkpoint holds it (" << c.file << " as it was then)\n";
  }
  // A checkpoint later than the file's frames (copied from another run's directory, or the
  // frames rolled back): the frames between are not there, and nothing else would say so.
  if (rank == 0 && append && every > 0 && writer.frames() > 0) {
    const double last = writer.frame_time(writer.frames() - 1);
    if (sim->time() - last > 1.5 * every)
      std::cerr << "granula: warning: " << (fs::path(o.restart).parent_path() / "granula.h5").string()
                << "'s last frame is at t = " << last << " s, " << format_number(sim->time() - last)
                << " s before the checkpoint: the frames between are missing (this run's follow from t = "
                << sim->time() << " s)\n";
  }
  // The energy balance's start, or the checkpoint's measures (its state's terms are in them).
  if (!(restart && measures.restore(ck.measures, *sim))) measures.after_step(*sim);
  const bool soft = !c.departures.soft_contacts.empty();
  RunLoop<D> loop(c, o, comm, log, *sim, writer, counters, measures, feeders, guard, sum, t_end, n_run, frame_stride);
  if (!append) loop.frame(true);
  const auto* mpi_dom = dynamic_cast<const parallel::MpiDomain<D>*>(&sim->domain());
  const parallel::DomainStats stats0 = mpi_dom ? mpi_dom->stats() : parallel::DomainStats{};
  loop.run();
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
