// bench/stability: the largest stable step of each integrator by bisection on actual runs
// (bench/stability_probe.hpp) against the linear theory integrate::critical_step on the
// scene's own stiffest mode (Simulation::stiffest_mode, what `granula check` prints).
// Usage: stability [long_steps] [only]   (default 100000 steps for the long damped-bed run;
// only: run the scenes whose name contains this, no long run, no CSV)
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>

#include <CLI/CLI.hpp>
#include "stability_probe.hpp"

using namespace granula;
using integrate::Scheme;

namespace {

const char* g_only = nullptr;

template <int D>
void row(const bench::Scene<D>& sc) {
  if (g_only && sc.name.find(g_only) == std::string::npos) return;
  auto sim = sc.make(Scheme::RK2, 1e-9);
  sim->initialize();
  const integrate::Mode m = sim->stiffest_mode();
  for (Scheme s : {Scheme::RK2, Scheme::Verlet, Scheme::RK4}) {
    const Real theory = integrate::critical_step(s, m);
    const Real guess = theory > 0 ? theory : 0.3 / m.omega;
    const std::clock_t c0 = std::clock();
    const Real found = bench::bisect_step(sc, s, guess);
    const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
    std::printf("%-30s %-7s omega %10.4g gd %9.4g  theory %11.4e  bisection %11.4e  ratio %7.4f  (%.1f s)\n",
                sc.name.c_str(), integrate::scheme_name(s), m.omega, m.gd, theory, found,
                theory > 0 ? found / theory : 0.0, cpu);
    std::FILE* f = g_only ? nullptr : std::fopen("bench/results/stability.csv", "a");  // only: no CSV
    if (f) {
      std::fprintf(f, "%s,%s,%.6g,%.6g,%.6e,%.6e\n", sc.name.c_str(), integrate::scheme_name(s), m.omega, m.gd, theory,
                   found);
      std::fclose(f);
    }
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "every scene's largest stable step by bisection against the linear theory, into "
      "bench/results/stability.csv (run from the repository root)"};
  long long long_steps = 100000;
  std::string only;
  app.add_option("long_steps", long_steps, "steps of the long damped-bed run")->check(CLI::PositiveNumber);
  app.add_option("only", only, "only the scenes whose name contains this (no CSV, no long run)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {  // (--help: 0; a bad argument: 2, as granula)
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (!only.empty()) g_only = only.c_str();
  if (!g_only) {
    std::FILE* f = std::fopen("bench/results/stability.csv", "w");
    if (!f) {
      std::perror("bench/results/stability.csv (run from the repository root)");
      return 1;
    }
    std::fprintf(f, "scene,integrator,omega,gd,theory_dt,bisection_dt\n");
    std::fclose(f);
  }
  row(bench::resting_contact(0));
  row(bench::resting_contact(0.2));
  row(bench::dense_bed(10, 0));
  row(bench::dense_bed(10, 0.2));
  row(bench::polydisperse_bed(8, 0));
  row(bench::hard_impact(0));
  if (g_only) return 0;
  // Long run: the damped dense bed at 0.95 x its bisection step for long_steps steps.
  for (Scheme s : {Scheme::RK2, Scheme::Verlet, Scheme::RK4}) {
    auto sc = bench::dense_bed(10, 0.2);
    auto sim = sc.make(s, 1e-9);
    sim->initialize();
    const Real theory = integrate::critical_step(s, sim->stiffest_mode());
    const Real found = bench::bisect_step(sc, s, theory);
    sc.periods = 1e30;
    sc.max_steps = long_steps;
    long long n = 0;
    const bool ok = bench::stable_run(sc, s, 0.95 * found, &n);
    std::printf("long run %-7s damped bed, %lld steps at 0.95 x bisection (%.4e s): %s; at 1.0 x theory (%.4e s): %s\n",
                integrate::scheme_name(s), n, 0.95 * found, ok ? "bounded" : "BLEW UP", theory,
                bench::stable_run(sc, s, theory, &n) ? "bounded" : "BLEW UP");
    std::fflush(stdout);
  }
  return 0;
}
