// bench/work_precision: error against an analytic value (or a reference run) vs CPU time for
// rk2, verlet, rk4 at a sweep of steps and rk2_adaptive at a sweep of tolerances.
// Usage: work_precision [n2d=500] [t2d=0.2] [n3d=2000] [t3d=0.1] [beds=1] [seeds=0] [t_seed=0.005]
//                       [case=cases/seed_tray_dashpot.toml]
// Writes bench/results/work_precision.csv (run from the repository root). beds: 0 none, 1 the
// 2D tray bed, the 3D settling bed and seed_tray, 2 seed_tray only: cases/seed_tray_dashpot.toml as it
// is (2 500 disks: a lattice settling onto the shaken tray, impacts then rest, and the hopper
// discharging 100 more) over t_seed, against rk2_adaptive at tolerance 1e-5 (converged: 1e-4
// is 1.5e-9 r from it; fixed RK2 at 1e-7 s is a row of its own). case: another case file (2D or
// 3D) in its place (bench/cases/silo_discharge.toml: a silo draining through a floor hole), the scene
// named after its file.
// seeds > 0: only the long-horizon statistics of the 2D tray bed (bed_statistics below) over
// that many seeds, into bench/results/work_precision_stats.csv.
//
// Analytic references (linear spring k, dashpot ratio zeta, Coulomb mu on the elastic force,
// friction without a tangential spring; J = kappa m r^2, kappa = 2/5 ball, 1/2 disk):
//  normal impact, approach speed v, w = sqrt(k/m_eff), wd = w sqrt(1-zeta^2):
//    contact time pi/wd, restitution exp(-zeta pi/sqrt(1-zeta^2)),
//    peak overlap (v/wd) exp(-zeta w t*) sin(wd t*), t* = atan(sqrt(1-zeta^2)/zeta)/wd.
//  sliding to rolling (v0, no spin): final speed v0/(1+kappa) (5/7 ball, 2/3 disk) at
//    t = kappa v0/((1+kappa) mu g) (2 v0/(7 mu g), v0/(3 mu g)).
//  oblique impact on a wall, undamped (e = 1), normal speed vn, tangential vt, no spin:
//    normal impulse 2 m vn; friction impulse mu * (elastic impulse) = 2 mu m vn if the slip
//    never reaches zero. The slip u = vt + (spin term) falls by (1 + 1/kappa) per unit
//    tangential velocity lost, so
//    sliding regime  vt > 2 mu vn (1 + 1/kappa) (= 7 mu vn ball, 6 mu vn disk):
//      vt' = vt - 2 mu vn, r w' = 2 mu vn / kappa, vn' = vn;
//    sticking regime (slip reaches zero inside the contact, then stays zero: without a
//      tangential spring nothing drives it again): vt' = vt/(1+kappa) = 5/7 vt (ball),
//      r w' = vt', vn' = vn.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"
#include "stability_probe.hpp"

using namespace granula;
using integrate::Scheme;

namespace {

struct Run {
  Scheme scheme;
  Real param;            ///< dt (fixed) or tolerance (adaptive)
  Real dt0;              ///< adaptive: first step
  bool sampled = false;  ///< [contact] onset = "sample" (forces at the stage points only)
  bool matched = false;  ///< [contact] match_step = true (spring and dashpot matched to the step)
};

template <int D>
std::unique_ptr<sim::Simulation<D>> make(const particles::Material& m, const Run& r, Real g, const std::string& fr,
                                         Real v_eps) {
  sim::SimOptions<D> o;
  o.dt = integrate::integrator(r.scheme).adaptive() ? r.dt0 : r.param;
  o.scheme = r.scheme;
  o.gravity = Vec<D>::Zero();
  o.gravity(1) = -g;
  o.contact.friction = fr;
  o.contact.dashpot = m.damping_ratio > 0;
  o.contact.v_eps = v_eps;
  o.contact.resolve_onset = !r.sampled;
  o.contact.match_step = r.matched;
  o.error.atol = o.error.rtol = r.param;
  return std::make_unique<sim::Simulation<D>>(o, std::vector<particles::Material>{m});
}

struct Result {
  double cpu = 0;
  long long steps = 0, rejected = 0;
  Real error = 0;
  std::string detail;
};

Real rel(Real a, Real b) { return std::abs(a - b) / std::abs(b); }

// ---- normal impact of a ball on a wall, zeta = 0.2 ----
Result impact(const Run& run) {
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5, zeta = 0.2;
  const Real m = rho * grain_volume(3, r, 0), w = std::sqrt(k / m), wd = w * std::sqrt(1 - zeta * zeta);
  const Real tc = kPi / wd, e = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  const Real ts = std::atan(std::sqrt(1 - zeta * zeta) / zeta) / wd;
  const Real dmax = v / wd * std::exp(-zeta * w * ts) * std::sin(wd * ts);
  auto sim = make<3>(bench::material(rho, k, 0, 0, zeta), run, 0, "none", 1e-4);
  sim->add_wall(bench::plane<3>(1, 0, 1));
  sim->add_particle(0, r, Vec<3>(0, r + 0.1 * r, 0), Vec<3>(0, -v, 0));
  sim->initialize();
  const std::clock_t c0 = std::clock();
  Real t_on = -1, t_off = -1, prev = -0.1 * r, tprev = 0, peak = 0;
  while (t_off < 0 && sim->time() < 0.1) {
    sim->step();
    const Real o = r - sim->store().x[0](1), t = sim->time();
    if (t_on < 0 && prev <= 0 && o > 0) t_on = t - (t - tprev) * o / (o - prev);
    if (t_on >= 0 && prev > 0 && o <= 0) t_off = tprev + (t - tprev) * prev / (prev - o);
    peak = std::max(peak, o);
    prev = o;
    tprev = t;
  }
  // The rebound speed once no force acts any more: a force sampled just after the exit may
  // still stand for a window that reaches back into the contact (Verlet's box of one step,
  // its hat of two under step matching), so the velocity at the first sample out of contact
  // is not yet the final one (the free flight after it has no gravity).
  sim->run_steps(3);
  Result res;
  res.cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  res.steps = sim->step_count();
  res.rejected = sim->rejected_steps();
  const Real et = rel(t_off - t_on, tc), ee = rel(sim->store().v[0](1) / v, e), ep = rel(peak, dmax);
  res.error = std::max({et, ee, ep});
  char b[160];
  std::snprintf(b, sizeof b, "time %.3e restitution %.3e peak %.3e", et, ee, ep);
  res.detail = b;
  return res;
}

// ---- sliding to rolling ----
template <int D>
Result rolling(const Run& run) {
  const Real r = 0.01, k = 1e6, rho = 2500, mu = 0.5, g = 9.81, v0 = 1;
  const Real m = rho * grain_volume(D, r, 0), kap = inertia_factor(D);
  const Real t_exact = kap * v0 / ((1 + kap) * mu * g), vf = v0 / (1 + kap);
  auto sim = make<D>(bench::material(rho, k, mu), run, g, "regularized", 1e-3);
  sim->add_wall(bench::plane<D>(1, 0, 1));
  Vec<D> x = Vec<D>::Zero(), v = Vec<D>::Zero();
  x(1) = r - m * g / k;
  v(0) = v0;
  sim->add_particle(0, r, x, v);
  sim->initialize();
  const std::clock_t c0 = std::clock();
  Real t_roll = -1, sprev = v0, tprev = 0;
  const Real t_end = 2 * t_exact;
  while (sim->time() < t_end) {
    if (sim->adaptive()) sim->set_stop_time(t_end);
    sim->step();
    const auto& s = sim->store();
    const Real slip = s.v[0](0) + r * s.w[0](kAngDim<D> - 1), t = sim->time();
    if (t_roll < 0 && slip < 0.01 * v0) t_roll = tprev + (t - tprev) * (sprev - 0.01 * v0) / (sprev - slip);
    sprev = slip;
    tprev = t;
  }
  Result res;
  res.cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  res.steps = sim->step_count();
  res.rejected = sim->rejected_steps();
  const Real ev = rel(sim->store().v[0](0), vf), et = rel(t_roll, 0.99 * t_exact);
  res.error = std::max(ev, et);
  char b[160];
  std::snprintf(b, sizeof b, "speed %.3e time %.3e", ev, et);
  res.detail = b;
  return res;
}

// ---- oblique impact with friction on a wall (ball), undamped ----
Result oblique(const Run& run, Real vt) {
  const Real r = 0.01, k = 1e5, rho = 2500, mu = 0.5, vn = 0.5, kap = 0.4;
  const bool sliding = vt > 2 * mu * vn * (1 + 1 / kap);
  const Real vt_exact = sliding ? vt - 2 * mu * vn : vt / (1 + kap);
  const Real rw_exact = sliding ? 2 * mu * vn / kap : vt_exact;
  auto sim = make<3>(bench::material(rho, k, mu), run, 0, "regularized", 1e-3);
  sim->add_wall(bench::plane<3>(1, 0, 1));
  sim->add_particle(0, r, Vec<3>(0, r + 0.1 * r, 0), Vec<3>(vt, -vn, 0));
  sim->initialize();
  const std::clock_t c0 = std::clock();
  bool touched = false;
  while (sim->time() < 0.1) {
    sim->step();
    const Real o = r - sim->store().x[0](1);
    if (o > 0) touched = true;
    if (touched && o <= 0) break;
  }
  Result res;
  res.cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  res.steps = sim->step_count();
  res.rejected = sim->rejected_steps();
  const auto& s = sim->store();
  const Real e1 = rel(s.v[0](0), vt_exact), e2 = rel(r * std::abs(s.w[0](2)), rw_exact), e3 = rel(s.v[0](1), vn);
  res.error = std::max({e1, e2, e3});
  char b[160];
  std::snprintf(b, sizeof b, "vt %.3e rw %.3e vn %.3e", e1, e2, e3);
  res.detail = b;
  return res;
}

// ---- a ball dropped on a floor: bounces, then rests (stiffness demand varies in time) ----
struct Samples {
  std::vector<Real> y, v;
};
Result drop(const Run& run, Samples* out, const Samples* ref) {
  const Real r = 0.01, k = 1e5, rho = 2500, zeta = 0.3, g = 9.81, h = 0.05;
  auto sim = make<3>(bench::material(rho, k, 0, 0, zeta), run, g, "none", 1e-4);
  sim->add_wall(bench::plane<3>(1, 0, 1));
  sim->add_particle(0, r, Vec<3>(0, r + h, 0));
  sim->initialize();
  const std::clock_t c0 = std::clock();
  Samples smp;
  const Real every = 0.01;
  for (int j = 1; j <= 30; ++j) {
    const Real tj = j * every;
    if (sim->adaptive()) {
      sim->set_stop_time(tj);
      while (sim->time() < tj) sim->step();
    } else {
      while (sim->step_count() < std::llround(tj / sim->dt())) sim->step();
    }
    smp.y.push_back(sim->store().x[0](1));
    smp.v.push_back(sim->store().v[0](1));
  }
  Result res;
  res.cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  res.steps = sim->step_count();
  res.rejected = sim->rejected_steps();
  if (ref) {
    const Real vs = std::sqrt(2 * g * h);
    for (std::size_t j = 0; j < smp.y.size(); ++j)
      res.error = std::max({res.error, std::abs(smp.y[j] - ref->y[j]) / r, std::abs(smp.v[j] - ref->v[j]) / vs});
  }
  if (out) *out = smp;
  return res;
}

// ---- beds from case files ----
std::string tray_case(int n, Real duration, int seed = 1) {
  char b[2048];
  std::snprintf(b, sizeof b, R"([simulation]
dimension = 2
dt = 2.0e-5
duration = %g
seed = %d
[contact]
friction = "regularized"
friction_v_eps = 1.0e-4
[[material]]
name = "seed"
density = 1200.0
stiffness = 1.0e4
shell = 0.01
friction = 0.5
viscosity = 0.5
damping_ratio = 0.3
[tray]
origin = [0.0, 0.0]
length = 0.2
height = 0.4
material = "seed"
motion = { type = "harmonic", axis = [1.0, 0.0], amplitude = 0.01, frequency = 9.0 }
[[tray.hole]]
x = 0.1
width = 0.024
[[particles]]
generator = "lattice"
count = %d
radius = 0.004
jitter = 0.5
region = { min = [0.0005, 0.0005], max = [0.1995, 0.35] }
)",
                duration, seed, n);
  return b;
}

std::string settle_case(int n, Real duration) {
  char b[2048];
  std::snprintf(b, sizeof b, R"([simulation]
dimension = 3
dt = 2.0e-5
duration = %g
[contact]
friction = "regularized"
[[material]]
name = "glass"
density = 2500.0
stiffness = 1.0e4
shell = 0.02
friction = 0.4
viscosity = 0.5
damping_ratio = 0.3
[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.4, 0.1]
open = ["+y"]
[[particles]]
generator = "lattice"
count = %d
radius = 0.004
jitter = 0.5
region = { min = [0.0005, 0.0005, 0.0005], max = [0.0995, 0.39, 0.0995] }
)",
                duration, n);
  return b;
}

struct BedState {
  std::map<Id, Vec<3>> x;
  Real ke = 0, r = 0.004;
  std::vector<long long> holes;
};

/// The bed of a case text, set up for one run (its integrator, step or tolerance).
template <int D>
std::unique_ptr<sim::Simulation<D>> bed_sim(const std::string& text, const Run& run) {
  io::CaseConfig c = io::parse_case_string(text, "bench");
  c.integrator = integrate::scheme_name(run.scheme);
  c.dt = integrate::integrator(run.scheme).adaptive() ? run.dt0 : run.param;
  c.tolerance = run.param;
  auto sim = sim::build_simulation<D>(c);
  sim->initialize();
  return sim;
}

template <int D>
Result bed(const std::string& text, const Run& run, Real duration, BedState* out, const BedState* ref) {
  auto sim = bed_sim<D>(text, run);
  const std::clock_t c0 = std::clock();
  if (sim->adaptive()) {
    sim->set_stop_time(duration);
    while (sim->time() < duration) sim->step();
  } else {
    sim->run_steps(std::llround(duration / sim->dt()));
  }
  Result res;
  res.cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  res.steps = sim->step_count();
  res.rejected = sim->rejected_steps();
  BedState st;
  const auto& s = sim->store();
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    Vec<3> x = Vec<3>::Zero();
    for (int d = 0; d < D; ++d) x(d) = s.x[i](d);
    st.x[s.id[i]] = x;
  }
  st.ke = sim->kinetic_energy();
  st.holes = sim->hole_counts();
  if (ref) {
    double sum = 0;
    long long n = 0, missing = 0;
    for (const auto& [id, x] : st.x) {
      auto it = ref->x.find(id);
      if (it == ref->x.end()) {
        ++missing;
        continue;
      }
      sum += (x - it->second).squaredNorm();
      ++n;
    }
    const Real rms = std::sqrt(sum / std::max<long long>(n, 1)) / st.r;
    const Real ee = std::abs(st.ke - ref->ke) / std::max(ref->ke, Real(1e-30));
    long long dh = 0;
    for (std::size_t h = 0; h < st.holes.size() && h < ref->holes.size(); ++h)
      dh += std::llabs(st.holes[h] - ref->holes[h]);
    res.error = rms;
    char b[200];
    std::snprintf(b, sizeof b, "rms/r %.3e kinetic %.3e holes_diff %lld unmatched %lld", rms, ee, dh, missing);
    res.detail = b;
  }
  if (out) *out = st;
  return res;
}

// ---- long-horizon statistics of the shaken 2D bed ----
// Trajectories of a shaken bed diverge (chaos): after 0.2 s every integrator's positions are
// radii away from the reference's whatever the step, so the per-grain RMS error says nothing
// about accuracy there. What a user reads from such a run are statistics: here the bed's mean
// kinetic energy per grain and the mean height of its centre of mass over the second half of
// the horizon (sampled 100 times), and the grains through the hole at the end. Over an
// ensemble of seeds (the lattice jitter differs), an integrator's bias is the mean over seeds
// of (its value - the reference's for the same seed), with the standard error of that mean
// (the ensemble's noise floor): a bias within about two standard errors is not resolved
// (the integrator is statistically as good as the reference there).
struct BedStats {
  Real ke = 0, y = 0, holes = 0;
  double cpu = 0;
  long long steps = 0;
};

BedStats bed_statistics(const std::string& text, const Run& run, Real duration) {
  auto sim = bed_sim<2>(text, run);
  const std::clock_t c0 = std::clock();
  const long long n = std::llround(duration / sim->dt()), every = std::max<long long>(1, n / 200);
  BedStats st;
  int samples = 0;
  for (long long k = 1; k <= n; ++k) {
    sim->step();
    if (k > n / 2 && k % every == 0) {
      const auto& s = sim->store();
      Real m = 0, my = 0;
      for (std::size_t i = 0; i < s.n_owned; ++i) {
        const Real mi = 1 / s.inv_mass[i];
        m += mi;
        my += mi * s.x[i](1);
      }
      st.ke += sim->kinetic_energy() / std::max<std::size_t>(s.n_owned, 1);
      st.y += my / std::max(m, Real(1e-300));
      ++samples;
    }
  }
  st.cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
  st.steps = sim->step_count();
  st.ke /= std::max(samples, 1);
  st.y /= std::max(samples, 1);
  for (long long h : sim->hole_counts()) st.holes += static_cast<Real>(h);
  return st;
}

void statistics(int n2d, Real t2d, int seeds) {
  std::FILE* out = std::fopen("bench/results/work_precision_stats.csv", "w");
  if (!out) {
    std::perror("bench/results/work_precision_stats.csv");
    return;
  }
  std::fprintf(out, "integrator,dt,seeds,cpu_s,ke_ref,ke_bias,ke_se,y_ref,y_bias,y_se,holes_ref,holes_bias,holes_se\n");
  const std::vector<Real> dts = {4e-5, 2e-5, 1e-5, 5e-6};
  const Run ref_run{Scheme::RK4, dts.back() / 4, 0};
  std::vector<BedStats> ref;
  double ref_cpu = 0;
  for (int s = 1; s <= seeds; ++s) {
    ref.push_back(bed_statistics(tray_case(n2d, t2d, s), ref_run, t2d));
    ref_cpu += ref.back().cpu;
  }
  auto mean_se = [](const std::vector<Real>& v, Real& mean, Real& se) {
    mean = 0;
    for (Real x : v) mean += x;
    mean /= static_cast<Real>(v.size());
    Real var = 0;
    for (Real x : v) var += (x - mean) * (x - mean);
    se = v.size() > 1 ? std::sqrt(var / static_cast<Real>(v.size() - 1) / static_cast<Real>(v.size())) : 0;
  };
  Real ke_ref = 0, y_ref = 0, h_ref = 0;
  std::vector<Real> a, b, h;
  for (const auto& r : ref) {
    a.push_back(r.ke);
    b.push_back(r.y);
    h.push_back(r.holes);
  }
  Real ke_se_ref, y_se_ref, h_se_ref;
  mean_se(a, ke_ref, ke_se_ref);
  mean_se(b, y_ref, y_se_ref);
  mean_se(h, h_ref, h_se_ref);
  std::printf(
      "bed2d_tray statistics: %d disks, %.3g s, %d seeds; reference rk4 dt %.3e (%.1f s cpu): "
      "KE/grain %.4e J (seed spread se %.1e), centre height %.5f m (se %.1e), holes %.2f (se %.2f)\n",
      n2d, t2d, seeds, ref_run.param, ref_cpu, ke_ref, ke_se_ref, y_ref, y_se_ref, h_ref, h_se_ref);
  for (Scheme sc : {Scheme::RK2, Scheme::Verlet, Scheme::RK4})
    for (Real dt : dts) {
      std::vector<Real> dk, dy, dh;
      double cpu = 0;
      for (int s = 1; s <= seeds; ++s) {
        const BedStats st = bed_statistics(tray_case(n2d, t2d, s), Run{sc, dt, 0}, t2d);
        const BedStats& r = ref[static_cast<std::size_t>(s - 1)];
        dk.push_back(st.ke - r.ke);
        dy.push_back(st.y - r.y);
        dh.push_back(st.holes - r.holes);
        cpu += st.cpu;
      }
      Real kb, ks, yb, ys, hb, hs;
      mean_se(dk, kb, ks);
      mean_se(dy, yb, ys);
      mean_se(dh, hb, hs);
      std::printf(
          "  %-7s dt %.1e  cpu %7.2f s  KE bias %+.2e (se %.1e, %+.1f%%)  height bias %+.2e m (se %.1e)  holes %+.2f "
          "(se %.2f)\n",
          integrate::scheme_name(sc), dt, cpu, kb, ks, 100 * kb / ke_ref, yb, ys, hb, hs);
      std::fflush(stdout);
      std::fprintf(out, "%s,%.3e,%d,%.3f,%.6e,%.6e,%.6e,%.6e,%.6e,%.6e,%.4f,%.4f,%.4f\n", integrate::scheme_name(sc),
                   dt, seeds, cpu, ke_ref, kb, ks, y_ref, yb, ys, h_ref, hb, hs);
      std::fflush(out);
    }
  std::fclose(out);
}

std::FILE* csv = nullptr;
void report(const char* scene, const Run& r, const Result& res) {
  const std::string name =
      std::string(integrate::scheme_name(r.scheme)) + (r.sampled ? "_sampled" : "") + (r.matched ? "_matched" : "");
  std::printf("%-16s %-14s %10.3e  steps %8lld rej %6lld  cpu %8.3f s  error %10.3e  %s\n", scene, name.c_str(),
              r.param, res.steps, res.rejected, res.cpu, res.error, res.detail.c_str());
  std::fflush(stdout);
  std::fprintf(csv, "%s,%s,%.6e,%lld,%lld,%.6e,%.6e,\"%s\"\n", scene, name.c_str(), r.param, res.steps, res.rejected,
               res.cpu, res.error, res.detail.c_str());
  std::fflush(csv);
}

/// sampled: also RK2 and Verlet with onset = "sample" (scenes with a dashpot, where the
/// onset inside the step matters) and with match_step = true.
template <class F>
void sweep(const char* scene, Real tc, F&& f, const std::vector<int>& per_contact, const std::vector<Real>& tols,
           bool sampled = false) {
  for (Scheme s : {Scheme::RK2, Scheme::Verlet, Scheme::RK4})
    for (int n : per_contact) {
      const Run r{s, tc / n, 0};
      report(scene, r, f(r));
    }
  for (const bool matched : {false, true})
    for (Scheme s : {Scheme::RK2, Scheme::Verlet})
      for (int n : per_contact) {
        if (!sampled) break;
        Run r{s, tc / n, 0};
        r.sampled = !matched;
        r.matched = matched;
        report(scene, r, f(r));
      }
  for (Real tol : tols) {
    const Run r{Scheme::RK2Adaptive, tol, tc / 20};
    report(scene, r, f(r));
  }
}

/// A bed scene: its reference run, then rk2, verlet and rk4 at each step, the extra runs, and
/// rk2_adaptive at each tolerance (first step 2e-5 s), each against the reference.
template <class Go>
void sweep_bed(const char* name, Go&& go, const Run& ref_run, const std::vector<Real>& dts,
               const std::vector<Real>& tols, const std::vector<Run>& extra = {}) {
  BedState ref;
  const Result rres = go(ref_run, &ref, nullptr);
  std::printf("%s reference: %s %.3e, %lld steps (%lld rejected), %.1f s cpu\n", name,
              integrate::scheme_name(ref_run.scheme), ref_run.param, rres.steps, rres.rejected, rres.cpu);
  for (Scheme s : {Scheme::RK2, Scheme::Verlet, Scheme::RK4})
    for (Real dt : dts) {
      const Run r{s, dt, 0};
      report(name, r, go(r, nullptr, &ref));
    }
  for (const Run& r : extra) report(name, r, go(r, nullptr, &ref));
  for (Real tol : tols) {
    const Run r{Scheme::RK2Adaptive, tol, 2e-5};
    report(name, r, go(r, nullptr, &ref));
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "error against an analytic value or a reference run vs CPU time, into bench/results/work_precision.csv "
      "(seeds > 0: the 2D bed's statistics only, into bench/results/work_precision_stats.csv); run from the "
      "repository root"};
  int n2d = 500, n3d = 2000, bed_mode = 1, seeds = 0;
  Real t2d = 0.2, t3d = 0.1, t_seed = 0.005;
  std::string case_path = "cases/seed_tray_dashpot.toml";
  app.add_option("n2d", n2d, "disks of the 2D bed")->check(CLI::PositiveNumber);
  app.add_option("t2d", t2d, "its simulated time (s)")->check(CLI::PositiveNumber);
  app.add_option("n3d", n3d, "balls of the 3D bed")->check(CLI::PositiveNumber);
  app.add_option("t3d", t3d, "its simulated time (s)")->check(CLI::PositiveNumber);
  app.add_option("beds", bed_mode, "0 none, 1 the beds and the case, 2 the case only")->check(CLI::Range(0, 2));
  app.add_option("seeds", seeds, "> 0: only the 2D bed's statistics over that many seeds")
      ->check(CLI::NonNegativeNumber);
  app.add_option("t_seed", t_seed, "the case's simulated time (s)")->check(CLI::PositiveNumber);
  app.add_option("case", case_path, "the case file");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {  // (--help: 0; a bad argument: 2, as granula)
    return app.exit(e) == 0 ? 0 : 2;
  }
  const bool beds = bed_mode != 0;
  if (seeds > 0) {
    statistics(n2d, t2d, seeds);
    return 0;
  }
  csv = std::fopen("bench/results/work_precision.csv", "w");
  if (!csv) {
    std::perror("bench/results/work_precision.csv");
    return 1;
  }
  std::fprintf(csv, "scene,integrator,param,steps,rejected,cpu_s,error,detail\n");
  const std::vector<int> npc = {10, 20, 40, 80, 160, 320};
  const std::vector<Real> tols = {1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8};
  {
    const Real m = 2500 * grain_volume(3, 0.01, 0), tc = kPi * std::sqrt(m / 1e5);
    sweep("impact", tc, impact, npc, tols, true);
    sweep(
        "oblique_sliding", tc, [](const Run& r) { return oblique(r, 3.0); }, npc, tols);
    sweep(
        "oblique_sticking", tc, [](const Run& r) { return oblique(r, 0.5); }, npc, tols);
    const Samples ref = [&] {
      Samples s;
      drop(Run{Scheme::RK4, tc / 2000, 0}, &s, nullptr);
      return s;
    }();
    sweep(
        "drop_rest", tc, [&](const Run& r) { return drop(r, nullptr, &ref); }, npc, tols);
  }
  {
    // sliding to rolling: the step is bounded by the friction regularisation, not the contact
    const Real tr = 1e-3;
    sweep("rolling_ball", tr, rolling<3>, {4, 8, 16, 32, 64, 128}, tols);
    sweep("rolling_disk", tr, rolling<2>, {4, 8, 16, 32, 64, 128}, tols);
  }
  if (beds && bed_mode != 2) {
    const std::vector<Real> dts = {4e-5, 2e-5, 1e-5, 5e-6};
    const std::vector<Real> btols = {1e-4, 1e-5, 1e-6, 1e-7};
    for (int dim : {2, 3}) {
      const std::string text = dim == 2 ? tray_case(n2d, t2d) : settle_case(n3d, t3d);
      const Real T = dim == 2 ? t2d : t3d;
      const char* name = dim == 2 ? "bed2d_tray" : "bed3d_settle";
      auto go = [&](const Run& r, BedState* o, const BedState* ref) {
        return dim == 2 ? bed<2>(text, r, T, o, ref) : bed<3>(text, r, T, o, ref);
      };
      sweep_bed(name, go, Run{Scheme::RK4, dts.back() / 16, 0}, dts, btols);
    }
  }
  if (beds) {
    // seed_tray over a short horizon (trajectories diverge after ~20 ms: chaos), where the
    // stiffness demand varies in time: the lattice's impacts, then rest (the hopper's grains only
    // fall 0.1-2 mm in 5-20 ms: their discharge is not in these horizons).
    std::ifstream f(case_path);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string text = ss.str();
    if (text.empty()) {
      std::fprintf(stderr, "%s not found or empty (run from the repository root)\n", case_path.c_str());
      return 1;
    }
    const int dim = io::parse_case_string(text, case_path).dimension;  // a 2D or a 3D case
    auto go = [&](const Run& r, BedState* o, const BedState* ref) {
      return dim == 3 ? bed<3>(text, r, t_seed, o, ref) : bed<2>(text, r, t_seed, o, ref);
    };
    // seed_tray_5ms: the case and the horizon in the name, so that runs over several merge
    std::string stem = case_path.substr(case_path.find_last_of('/') + 1);
    stem = stem.substr(0, stem.find('.'));
    char scene[128];
    std::snprintf(scene, sizeof scene, "%s_%gms", stem.c_str(), t_seed * 1e3);
    sweep_bed(scene, go, Run{Scheme::RK2Adaptive, 1e-5, 2e-5}, {2e-5, 1e-5, 5e-6, 2.5e-6, 1.25e-6, 6.25e-7},
              {1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4}, {Run{Scheme::RK2, 1e-7, 0}});
  }
  std::fclose(csv);
  return 0;
}
