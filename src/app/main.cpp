// granula — the command line. Exit codes: 0 success, 2 invalid input (case file, arguments),
// 1 failure during a run (or, for `check`, an unstable step).
#include <mpi.h>

#include <hdf5.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <new>
#include <string>
#include <tuple>

#include "granula/core/error.hpp"
#include "granula/core/simd.hpp"
#include "granula/integrate/integrators.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/checkpoint.hpp"
#if GRANULA_HAVE_RENDER
#include "granula/render/render.hpp"
#endif
#include "granula/sim/runner.hpp"

namespace {

int rank0() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}

granula::io::CaseConfig load(const std::string& path) {
  if (path.empty()) return granula::io::parse_case_string(granula::io::default_case_text(), "<built-in seed_tray>");
  return granula::io::parse_case_file(path);
}

/// The case stored in a checkpoint (parsed again: the same walls, materials and rules).
granula::io::CaseConfig load_checkpoint_case(const std::string& path) {
  const auto st = granula::io::read_checkpoint_state(MPI_COMM_WORLD, path);
  return granula::io::parse_case_string(st.case_text, st.case_file,
                                        /*grains=*/false);  // the grains are the checkpoint's
}

/// A number >= 0 (positive: > 0), said plainly where the argument is not one or out of range
/// (CLI11's own range check prints the largest double in full).
CLI::Validator number_at_least_zero(bool positive) {
  return CLI::Validator(
      [positive](std::string& s) -> std::string {
        double v = 0;
        std::size_t used = 0;
        try {
          v = std::stod(s, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != s.size() || !std::isfinite(v)) return "'" + s + "' is not a finite number";
        if (positive ? !(v > 0) : !(v >= 0)) return "'" + s + "' must be " + (positive ? "> 0" : ">= 0");
        return "";
      },
      positive ? "NUMBER > 0" : "NUMBER >= 0");
}

/// A step count: a whole number from 0 to kMaxSteps (CLI11 alone would wrap or clip a count
/// beyond 64 bits without a word).
CLI::Validator step_count() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        const std::string limit = granula::format_number(granula::io::kMaxSteps);
        if (s.size() > 1 && s[0] == '-' && s.find_first_not_of("0123456789", 1) == std::string::npos)
          return "'" + s + "' must be >= 0";
        if (s.empty() || s.find_first_not_of("0123456789") != std::string::npos)
          return "'" + s + "' is not a whole number of steps >= 0";
        if (s.size() > 13 || std::stod(s) > granula::io::kMaxSteps)
          return "'" + s + "' is more steps than a run may take (at most " + limit + ")";
        return "";
      },
      "STEPS >= 0");
}

/// A run started without a launcher (no mpirun, mpiexec or srun: an MPI "singleton") talks
/// to no other process, yet Open MPI's MPI_Init starts a helper daemon (orted) for it and loads
/// every network transport, among them PSM2, whose library calibrates a timer with 0.2 s of
/// sleeps: an empty MPI_Init/MPI_Finalize program takes 0.50 s, 0.05 s with the settings below
/// (Open MPI 4.1.4, 2 vCPUs; bench/notes/output.md). Such a run gets Open MPI's settings for one isolated process (no
/// daemon, the ob1 layer only), and no temporary job directory: every isolated singleton's is the same
/// /tmp/ompi.HOST.UID/jf.0, and one run's clean-up removed it while another created it
/// ("A call to mkdir was unable to create the desired directory ... jf.0", MPI_Init aborts):
/// 5 and 3 of 40 `granula --version` started together failed so, none of 3 x 40 without it. A
/// setting already in the environment is kept, and a launched run (its rank in the
/// environment) is left alone. Other MPI libraries ignore these names.
void singleton_mpi_settings() {
  for (const char* launched : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE", "PMI_FD"})
    if (std::getenv(launched)) return;
  ::setenv("OMPI_MCA_ess_singleton_isolated", "1", 0);
  ::setenv("OMPI_MCA_pml", "ob1", 0);
  ::setenv("OMPI_MCA_orte_create_session_dirs", "0", 0);
}

/// The command line: the subcommands, their options and what each runs.
struct Commands {
  CLI::App* run = nullptr;
  CLI::Option* out_opt = nullptr;
  std::string run_case;
  granula::sim::RunOptions ro;
  bool no_progress = false;
  CLI::App* check = nullptr;
  std::string check_path;
  double check_dt = 0;
  CLI::App* recover = nullptr;
  std::string recover_path;
#if GRANULA_HAVE_RENDER
  CLI::App* render = nullptr;
  std::string render_dir, render_size;
  granula::render::Options rdo;
  CLI::App* plot = nullptr;
  std::string plot_dir;
#endif

  void add_run(CLI::App& app) {
    run = app.add_subcommand("run", "run a case (without CASE: the built-in default)");
    run->add_option("case", run_case, "case file (TOML)");
    out_opt =
        run->add_option("--out", ro.out_dir,
                        "output directory (default granula-out/; if it holds files, granula-out-2/, ...)")
            ->check([](const std::string& d) { return d.empty() ? std::string("must not be empty") : std::string(); });
    run->add_option("--until", ro.until, "simulated time to stop at, s (default: the case's duration)")
        ->check(number_at_least_zero(false));
    run->add_option("--steps", ro.steps, "stop after N steps")->check(step_count());
    run->add_flag("--overwrite", ro.overwrite,
                  "write into an existing output directory (an earlier run's granula.h5, granula.xdmf, counters, "
                  "checkpoints, movie and frames there are removed first; other files are left); refused, with "
                  "exit code 2, while another run writes there");
    run->add_option("--restart", ro.restart,
                    "continue from a checkpoint (DIR/checkpoint.h5; its case and directory are used, frames after it "
                    "are replaced); with --until T: run to T")
        ->excludes(out_opt);
    run->add_flag("--quiet", ro.quiet, "print nothing but errors");
    run->add_flag("--no-progress", no_progress, "no progress line");
  }

  void add_check_and_recover(CLI::App& app) {
    check = app.add_subcommand(
        "check", "validate a case, print the resolved parameters and whether its step is stable (exit 0 if stable)");
    check->add_option("case", check_path, "case file (TOML)")->required();
    check->add_option("--dt", check_dt, "judge this time step instead of the case's (s)")
        ->check(number_at_least_zero(true));
    recover = app.add_subcommand(
        "recover",
        "roll DIR/granula.h5 of a run killed during a flush back to its last completed flush (with its undo journals "
        "DIR/granula.h5.undo.N; a restart does this itself); refused while a run writes there");
    recover->add_option("dir", recover_path, "output directory of a run (holding granula.h5)")->required();
  }

#if GRANULA_HAVE_RENDER
  void add_render(CLI::App& app) {
    render = app.add_subcommand(
        "render",
        "draw the frames of an output directory to DIR/frames/frame_NNNNNN.png (--movie: also DIR/granula.mp4 through "
        "ffmpeg; without ffmpeg on PATH the frames are still written and the exit code is 0)");
    render->add_option("dir", render_dir, "output directory of a run (holding granula.h5)")->required();
    render->add_option("--every", rdo.every, "draw every K-th frame (default 1)")->check(number_at_least_zero(true));
    render->add_option("--color-by", rdo.color_by, "colour field: speed (default), radius, clump, rank");
    render->add_option("--size", render_size, "image size WIDTHxHEIGHT in pixels (default: fitted to the scene)");
    render->add_option("--view", rdo.view, "3D: side (x-y, default) or top (x-z)");
    render->add_flag("--movie", rdo.movie, "also make DIR/granula.mp4 with ffmpeg (libx264)");
    render->add_flag("--contacts", rdo.contacts,
                     "draw each frame's contacts (a run with [output] contacts = true) over the grains");
    plot = app.add_subcommand(
        "plot", "plot the hole counters (and the outflow rate) to DIR/counters.png; without holes, the kinetic energy");
    plot->add_option("dir", plot_dir, "output directory of a run (holding granula.h5)")->required();
  }
#endif

  /// The parsed command, run; its exit code (errors: 2 for input, 1 for a failed run).
  int dispatch() {
    int code = 0;
    try {
      if (*run) {
        ro.out_given = out_opt->count() > 0;
        ro.progress = !no_progress;
        if (!ro.restart.empty() && !run_case.empty())
          throw granula::InputError("", 0, "--restart", "takes the case from the checkpoint: give no case file");
        auto cfg = ro.restart.empty() ? load(run_case) : load_checkpoint_case(ro.restart);
        granula::sim::run_case(std::move(cfg), ro, MPI_COMM_WORLD, std::cout);
      } else if (*check) {
        auto cfg = load(check_path);
        if (check_dt > 0) {  // (the same bounds as the case's dt)
          const bool adaptive =
              granula::integrate::integrator(granula::integrate::parse_scheme(cfg.integrator)).adaptive();
          if (!adaptive && check_dt > cfg.duration)
            throw granula::InputError("", 0, "--dt",
                                      "is " + granula::format_number(check_dt) + " s, longer than the duration (" +
                                          granula::format_number(cfg.duration) + " s): the run would take no step");
          cfg.dt = check_dt;
        }
        const bool stable = granula::sim::check_case(cfg, std::cout);
        code = stable ? 0 : 1;
      } else if (*recover && rank0() == 0) {
        granula::sim::recover_dir(recover_path, std::cout);
      }
#if GRANULA_HAVE_RENDER
      else if (*render && rank0() == 0) {  // serial: the other ranks have nothing to do
        if (!render_size.empty()) std::tie(rdo.width, rdo.height) = granula::render::parse_size(render_size);
        granula::render::render_dir(render_dir, rdo, std::cout);
      } else if (*plot && rank0() == 0) {
        granula::render::plot_dir(plot_dir, std::cout);
      }
#endif
    } catch (const granula::InputError& e) {
      if (rank0() == 0) std::cerr << "granula: error: " << e.what() << "\n";
      code = 2;
    } catch (const granula::RunError& e) {
      if (rank0() == 0) std::cerr << "granula: run failed: " << e.what() << "\n";
      code = 1;
    } catch (const std::bad_alloc&) {
      std::cerr << "granula: failed: out of memory (std::bad_alloc): the case needs more memory than this machine "
                   "gives its ranks\n";
      code = 1;
    } catch (const std::exception& e) {
      std::cerr << "granula: failed: " << e.what() << "\n";
      code = 1;
    }
    return code;
  }
};

}  // namespace

int main(int argc, char** argv) {
  singleton_mpi_settings();
  MPI_Init(&argc, &argv);
  int code = 0;
  {
    CLI::App app{"granula: discrete-element simulation of granular media (disks and balls with a thin elastic shell)"};
    app.set_version_flag("--version", std::string("granula ") + GRANULA_VERSION +
                                          " (vector kernels: " + granula::simd::name(granula::simd::detected()) + ")");
    app.require_subcommand(1);
    Commands cmd;
    cmd.add_run(app);
    cmd.add_check_and_recover(app);
#if GRANULA_HAVE_RENDER
    cmd.add_render(app);
#endif

    // An unknown command word: name it (CLI11 would only say that a subcommand is required).
    const bool known =
        argc > 1 && !app.get_subcommands([&](const CLI::App* a) { return a->check_name(argv[1]); }).empty();
    if (argc > 1 && argv[1][0] != '-' && !known) {
      if (rank0() == 0) {
        std::string names;
        for (const CLI::App* a : app.get_subcommands([](const CLI::App*) { return true; }))
          names += (names.empty() ? "" : ", ") + a->get_name();
        std::cerr << "granula: unknown command '" << argv[1] << "' (the commands: " << names << "; see --help)\n";
      }
      MPI_Finalize();
      return 2;
    }
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      if (rank0() == 0)
        code = app.exit(e);
      else
        code = e.get_exit_code();
      if (code != 0) code = 2;
      MPI_Finalize();
      return code;
    }
    code = cmd.dispatch();
  }
  // A file whose close failed (a full disk) is still open inside HDF5, whose clean-up at
  // MPI_Finalize would then crash: leave without it (every rank got the same error).
  if (code != 0 && H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_FILE) > 0) {
    std::cout.flush();
    std::cerr.flush();
    _exit(code);
  }
  MPI_Finalize();
  return code;
}
