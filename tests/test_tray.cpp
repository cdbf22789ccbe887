// The paper's tray: grains leave through the holes of a floor and are counted once per hole;
// grains rest on the rim of holes narrower than they are at the geometric height; a grain on
// a horizontally shaken floor slides or moves with it on either side of the analytic sticking
// threshold; the inventory (inserted = in the domain + counted) holds at every step of the
// seed_tray case; the feeder never inserts overlapping grains and inserts at its rate; the
// same seed gives the same run bit for bit; and bad tray/hopper/fill input is an InputError
// naming the key and the line.
#include <gtest/gtest.h>

#include <cstdio>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <numeric>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/feeder.hpp"
#include "helpers.hpp"

using namespace granula;

namespace {

const std::string kSource = GRANULA_SOURCE_DIR;
constexpr Real kG = 9.81;

template <int D>
Vec<D> at(Real x, Real y, Real z = 0) {
  Vec<D> p = Vec<D>::Zero();
  p(0) = x;
  p(1) = y;
  if constexpr (D == 3) p(2) = z;
  return p;
}

/// A square floor (half side `half`) at y = 0 with the given holes, centred at the origin.
template <int D>
geometry::Wall<D> floor_with_holes(Real half, const std::vector<geometry::Hole<D>>& holes) {
  geometry::Wall<D> w;
  w.kind = geometry::Wall<D>::Kind::Floor;
  w.name = "floor";
  w.p = Vec<D>::Zero();
  w.u = at<D>(half, 0);
  if constexpr (D == 3) w.v = at<D>(0, 0, half);
  w.holes = holes;
  return w;
}

template <int D>
geometry::Hole<D> slot(Real x, Real half_u, Real half_v = 0) {
  geometry::Hole<D> h;
  h.shape = geometry::Hole<D>::Shape::Slot;
  h.center = at<D>(x, 0);
  h.half_u = half_u;
  h.half_v = half_v;
  return h;
}

template <int D>
geometry::Hole<D> circle(Real x, Real radius) {
  geometry::Hole<D> h;
  h.shape = geometry::Hole<D>::Shape::Circle;
  h.center = at<D>(x, 0);
  h.radius = radius;
  return h;
}

long long total(const std::vector<long long>& c) { return std::accumulate(c.begin(), c.end(), 0LL); }

// ---------------------------------------------------------------------------------------
// 1. A frictionless grain above a hole wider than it falls through and is counted once.

struct FallResult {
  std::vector<long long> counts;
  long long inserted = 0, in_domain = 0, removed = 0;
  long long max_total = 0;    ///< largest sum of the counters seen at any step
  bool identity_held = true;  ///< inserted == in domain + removed at every step
  Real y_final = 0;           ///< centre height at the end (kept grain)
  bool flagged = false;
};

/// Three holes along x at -0.05, 0, +0.05; the grain (r = 4 mm) starts 2 cm above the middle
/// one, 3 mm off its centre (it clears the rim: 3 + 4 < 10 mm). keep: keep counted grains, with
/// a catch plane 10 cm below the floor.
template <int D>
FallResult fall(const std::vector<geometry::Hole<D>>& holes, bool keep, Real t_end) {
  const Real r = 0.004, rho = 1200, k = 1e4;
  auto sim = test::make_sim<D>(test::material(rho, k, 0, 0, 0.3), 2e-5, integrate::Scheme::RK2, "none", kG);
  const int fl = sim->add_wall(floor_with_holes<D>(0.1, holes));
  if (keep) sim->add_wall(test::floor_plane<D>(-0.1));
  sim->add_particle(0, r, at<D>(0.003, 0.02, D == 3 ? -0.002 : 0));
  sim->initialize();
  sim::ExitRules<D> ex;
  ex.floor = fl;
  ex.keep_counted = keep;
  sim->set_exit_rules(ex);
  FallResult out;
  while (sim->time() < t_end) {
    sim->step();
    const auto c = sim->hole_counts();
    out.max_total = std::max(out.max_total, total(c));
    // Removed grains are exactly the counted ones; kept ones stay in the domain.
    const long long gone = keep ? 0 : total(c);
    if (sim->inserted() != sim->global_count() + gone || sim->removed() != gone) out.identity_held = false;
  }
  out.counts = sim->hole_counts();
  out.inserted = sim->inserted();
  out.in_domain = sim->global_count();
  out.removed = sim->removed();
  if (sim->store().n_owned) {
    out.y_final = sim->store().x[0](1);
    out.flagged = sim->store().flags[0] & particles::Store<D>::kCounted;
  }
  return out;
}

template <int D>
void expect_counted_once(const std::vector<geometry::Hole<D>>& holes) {
  // Removed after counting: 0.2 s of free fall takes the centre ~0.2 m down.
  const FallResult a = fall<D>(holes, false, 0.2);
  EXPECT_EQ(a.counts, (std::vector<long long>{0, 1, 0}));
  EXPECT_EQ(a.inserted, 1);
  EXPECT_EQ(a.in_domain, 0);
  EXPECT_EQ(a.removed, 1);
  EXPECT_EQ(a.inserted, a.in_domain + total(a.counts));
  EXPECT_TRUE(a.identity_held);
  EXPECT_EQ(a.max_total, 1);
  // Kept: it falls on to the catch plane 0.1 m below the floor, bounces and rests there, and
  // is still counted once.
  const FallResult b = fall<D>(holes, true, 0.6);
  EXPECT_EQ(b.counts, (std::vector<long long>{0, 1, 0}));
  EXPECT_EQ(b.inserted, 1);
  EXPECT_EQ(b.in_domain, 1);
  EXPECT_EQ(b.removed, 0);
  EXPECT_TRUE(b.identity_held);
  EXPECT_EQ(b.max_total, 1);
  EXPECT_TRUE(b.flagged);
  // Resting on the catch plane: centre at -0.1 + r less the static overlap m g / k (< 1 um).
  EXPECT_NEAR(b.y_final, -0.1 + 0.004, 2e-6);
}

TEST(TrayHoles, DiskFallsThroughGapCountedOnce2D) {
  expect_counted_once<2>({slot<2>(-0.05, 0.01), slot<2>(0, 0.01), slot<2>(0.05, 0.01)});
}

TEST(TrayHoles, BallFallsThroughCircularHoleCountedOnce3D) {
  expect_counted_once<3>({slot<3>(-0.05, 0.01, 0.02), circle<3>(0, 0.01), slot<3>(0.05, 0.01, 0.02)});
}

TEST(TrayHoles, BallFallsThroughSlotCountedOnce3D) {
  expect_counted_once<3>({circle<3>(-0.05, 0.01), slot<3>(0, 0.01, 0.02), circle<3>(0.05, 0.01)});
}

// ---------------------------------------------------------------------------------------
// 2. A grain above a hole narrower than its diameter rests on the rim at the geometric
// height: 2D gap of width w: sqrt(r^2 - (w/2)^2); 3D circular hole of radius a:
// sqrt(r^2 - a^2). The static correction: the floor wall gives one contact (its closest rim
// point), which carries m g along its vertical component h/r: delta = m g r / (k h), and
// the centre sinks by r delta / h = m g r^2 / (k h^2) (with two or a ring of contacts it would
// be at most that). The tolerance is 1.5 x this sink (about 4e-4 of h here).

struct RimRest {
  Real y = 0, h = 0, sink = 0, speed = 0, x_off = 0, vy = 0;
};

template <int D>
RimRest rest_on_rim(Real r, Real half_opening) {
  const Real rho = 1200, k = 1e4;
  // Dashpot (zeta 0.5) and artificial viscosity (eta = 5/s) so it settles within ~1 s.
  auto sim = test::make_sim<D>(test::material(rho, k, 0, 5, 0.5), 2e-5, integrate::Scheme::RK2, "none", kG);
  std::vector<geometry::Hole<D>> holes;
  if constexpr (D == 2)
    holes.push_back(slot<2>(0, half_opening));
  else
    holes.push_back(circle<3>(0, half_opening));
  const int fl = sim->add_wall(floor_with_holes<D>(0.05, holes));
  sim->add_particle(0, r, at<D>(0.0005, 0.006, D == 3 ? 0.0003 : 0));
  sim->initialize();
  sim::ExitRules<D> ex;
  ex.floor = fl;
  sim->set_exit_rules(ex);
  sim->run_steps(static_cast<long long>(std::llround(1.5 / sim->dt())));
  RimRest out;
  const auto& s = sim->store();
  EXPECT_EQ(s.n_owned, 1u) << "the grain fell through a hole narrower than it";
  EXPECT_EQ(sim->hole_counts(), (std::vector<long long>{0}));
  if (s.n_owned != 1) return out;
  const Real m = 1 / s.inv_mass[0];
  out.y = s.x[0](1);
  out.h = std::sqrt(r * r - half_opening * half_opening);
  out.sink = m * kG * r * r / (k * out.h * out.h);
  out.speed = s.v[0].norm();
  Vec<D> horiz = s.x[0];
  horiz(1) = 0;
  out.x_off = horiz.norm();
  out.vy = s.v[0](1);
  std::cout << "[ rim " << D << "D ] y = " << out.y << " m, h = " << out.h << " m, y - h = " << out.y - out.h
            << " m, one-contact sink m g r^2/(k h^2) = " << out.sink << " m, |v| = " << out.speed << " m/s (v_y "
            << out.vy << "), horizontal offset " << out.x_off << " m\n";
  return out;
}

TEST(TrayHoles, DiskRestsOnGapRimAtGeometricHeight2D) {
  const Real r = 0.004, half_w = 0.003;  // w = 6 mm < 2 r = 8 mm
  const RimRest a = rest_on_rim<2>(r, half_w);
  EXPECT_NEAR(a.h, 2.6457513e-3, 1e-9);  // sqrt(16 - 9) mm
  EXPECT_NEAR(a.y, a.h, 1.5 * a.sink) << "sink " << a.sink;
  EXPECT_LT(a.y, a.h);  // it sinks into the rim, never floats above it
  // Settled vertically. Horizontally the one-contact rim keeps a chatter about the centre
  // (the contact flips from one edge to the other: |v| ~ g dt, offset ~ g dt^2 ~ 1e-8 m).
  EXPECT_LT(std::abs(a.vy), 1e-5);
  EXPECT_LT(a.speed, 5e-3);
  EXPECT_LT(a.x_off, 1e-6);  // centred over the gap
}

TEST(TrayHoles, BallRestsOnCircularHoleRimAtGeometricHeight3D) {
  const Real r = 0.004, a_hole = 0.003;
  const RimRest a = rest_on_rim<3>(r, a_hole);
  EXPECT_NEAR(a.h, 2.6457513e-3, 1e-9);
  EXPECT_NEAR(a.y, a.h, 1.5 * a.sink) << "sink " << a.sink;
  EXPECT_LT(a.y, a.h);
  // As in 2D, the single rim contact leaves a tiny orbit about the axis (offset ~ 2e-7 m).
  EXPECT_LT(std::abs(a.vy), 1e-5);
  EXPECT_LT(a.speed, 5e-3);
  EXPECT_LT(a.x_off, 1e-6);
}

// ---------------------------------------------------------------------------------------
// 3. A grain on a floor shaken horizontally, x_f = A sin(w t), A = 1 cm, 9 Hz: the floor's
// acceleration reaches A w^2 = 3.26 g. A block (rotation locked) sticks iff mu > A w^2 / g.
// Well below (mu = 0.3) it slides all the time; its acceleration is the square wave
// mu g sign(v_f - v_g) ~ mu g sign(cos w t), so its own displacement is the parabolic wave of
// amplitude mu g pi^2 / (8 w^2) lagging the floor by 90 deg, and the relative displacement
// amplitude is close to A. Far above (mu = 10) it moves with the floor: the relative
// displacement is the regularised-friction creep, ~ v_eps / w (~ 1e-6 m).
// A free disk rolls instead: without slip its centre accelerates at a_f / 3 (I = m r^2 / 2),
// so it needs only mu > A w^2 / (3 g) = 1.09, and it then lags the floor by 2 A / 3.

struct Shaken {
  Real rel_amp = 0;    ///< half the peak-to-peak of x_grain - x_floor (detrended), last cycles
  Real grain_amp = 0;  ///< half the peak-to-peak of x_grain (detrended)
  Real spin = 0;       ///< largest |w| seen
  Real x_end = 0;
};

/// Half the peak-to-peak of y(t) after removing a drift a + b t, fitted by least squares
/// together with the fundamental (c sin w t + d cos w t) so that the drift fit is not biased
/// by the oscillation.
Real detrended_half_range(const std::vector<Real>& t, const std::vector<Real>& y, Real w) {
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d aty = Eigen::Vector4d::Zero();
  for (std::size_t i = 0; i < t.size(); ++i) {
    const Eigen::Vector4d row(1, t[i], std::sin(w * t[i]), std::cos(w * t[i]));
    ata += row * row.transpose();
    aty += row * y[i];
  }
  const Eigen::Vector4d c = ata.ldlt().solve(aty);
  Real lo = 1e300, hi = -1e300;
  for (std::size_t i = 0; i < t.size(); ++i) {
    const Real e = y[i] - c(0) - c(1) * t[i];
    lo = std::min(lo, e);
    hi = std::max(hi, e);
  }
  return 0.5 * (hi - lo);
}

Shaken shake(Real mu, bool lock_rotation, Real dt = 2e-5) {
  const Real r = 0.004, rho = 1200, k = 1e4, A = 0.01, f = 9;
  auto sim = test::make_sim<2>(test::material(rho, k, mu, 0, 0.3), dt, integrate::Scheme::RK2, "regularized", kG);
  geometry::Wall<2> fl = floor_with_holes<2>(1.0, {});
  fl.motion = geometry::Motion<2>::harmonic(Vec<2>(1, 0), A, f);
  sim->add_wall(fl);
  const Real m = rho * grain_volume(2, r, 0);
  // At rest on the floor (static overlap), moving with the floor's initial velocity A w: a
  // block with it, a rolling disk at A w / 3 with the spin that makes its contact point move
  // with the floor (slip = v_x + r w_z = A w), so neither starts with a drift.
  const Real vf0 = A * 2 * kPi * f;
  const Real vg0 = lock_rotation ? vf0 : vf0 / 3;
  Ang<2> w0;
  w0(0) = (vf0 - vg0) / r;
  sim->add_particle(0, r, Vec<2>(0, r - m * kG / k), Vec<2>(vg0, 0), w0);
  if (lock_rotation) sim->store().inv_inertia[0] = 0;
  sim->initialize();
  Shaken out;
  std::vector<Real> ts, rel, xg;
  const Real t_end = 3.0, t_meas = t_end - 4 / f;  // the last four periods
  while (sim->time() < t_end) {
    sim->step();
    const Real t = sim->time();
    out.spin = std::max(out.spin, std::abs(sim->store().w[0](0)));
    if (t < t_meas) continue;
    ts.push_back(t);
    xg.push_back(sim->store().x[0](0));
    rel.push_back(sim->store().x[0](0) - fl.motion.offset(t)(0));
  }
  out.rel_amp = detrended_half_range(ts, rel, 2 * kPi * f);
  out.grain_amp = detrended_half_range(ts, xg, 2 * kPi * f);
  out.x_end = sim->store().x[0](0);
  return out;
}

/// The Coulomb block on its own: x_g'' = mu g sign(v_f - v_g), v_f = A w cos(w t), from
/// x_g = 0, v_g = A w (as shake() starts), integrated with a step of 1e-6 s (symplectic
/// Euler; the block slides all the time, so the sign never sits at zero). Returns {relative
/// amplitude, grain amplitude} over the same last four periods, by the same estimator.
std::pair<Real, Real> coulomb_block(Real mu, Real A, Real w, Real t_end) {
  const Real h = 1e-6, t_meas = t_end - 4 * 2 * kPi / w;
  Real x = 0, v = A * w, t = 0;
  std::vector<Real> ts, rel, xg;
  const long long n = std::llround(t_end / h);
  for (long long i = 0; i < n; ++i) {
    const Real vf = A * w * std::cos(w * t);
    v += h * mu * kG * (vf > v ? 1 : (vf < v ? -1 : 0));
    x += h * v;
    t = (i + 1) * h;
    if (t < t_meas || i % 20) continue;
    ts.push_back(t);
    xg.push_back(x);
    rel.push_back(x - A * std::sin(w * t));
  }
  return {detrended_half_range(ts, rel, w), detrended_half_range(ts, xg, w)};
}

TEST(ShakenFloor, StickingThresholdIs3p26) {
  const Real A = 0.01, w = 2 * kPi * 9;
  EXPECT_NEAR(A * w * w / kG, 3.26, 5e-3);
}

TEST(ShakenFloor, BlockSlidesWellBelowThreshold) {
  const Real A = 0.01, w = 2 * kPi * 9, mu = 0.3;  // mu = 0.3 << A w^2 / g = 3.26
  const Shaken s = shake(mu, true);
  const auto [want_rel, want_grain] = coulomb_block(mu, A, w, 3.0);
  const Real square_wave = mu * kG * kPi * kPi / (8 * w * w);  // 1.135 mm, switching at cos w t = 0
  std::cout << "[ shaken mu = 0.3 block ] relative amplitude " << s.rel_amp << " m (Coulomb block " << want_rel
            << "), grain amplitude " << s.grain_amp << " m (Coulomb block " << want_grain
            << ", square wave mu g pi^2 / 8 w^2 = " << square_wave << ")\n";
  EXPECT_EQ(s.spin, 0);                 // rotation locked: a sliding block
  EXPECT_NEAR(s.rel_amp / A, 1, 0.03);  // slides: the relative amplitude is the floor's, to 3 %
  EXPECT_NEAR(s.rel_amp / want_rel, 1, 0.005);
  EXPECT_NEAR(s.grain_amp / want_grain, 1, 0.01);
  EXPECT_NEAR(s.grain_amp / square_wave, 1, 0.02);
}

TEST(ShakenFloor, BlockMovesWithFloorFarAboveThreshold) {
  // mu = 10 >> 3.26: it sticks. The regularised law is a viscous coupling c = mu m g / v_eps
  // below v_eps, so the floor's acceleration m A w^2 leaves a creep of relative amplitude
  // A w v_eps / (mu g) = 0.58 um, if the step resolves the coupling (c dt / m < 2: dt <
  // 2 v_eps / (mu g) = 2e-6 s). At the paper's dt = 2e-5 s it is not resolved: the friction
  // force chatters, and the relative motion is ~20 x the creep, still ~1e-3 A.
  const Real A = 0.01, w = 2 * kPi * 9, mu = 10, v_eps = 1e-4;
  const Real creep = A * w * v_eps / (mu * kG);
  const Shaken fine = shake(mu, true, 1e-6);
  const Shaken coarse = shake(mu, true, 2e-5);
  std::cout << "[ shaken mu = 10 block ] relative amplitude " << fine.rel_amp << " m at dt = 1e-6 s (creep " << creep
            << " m), " << coarse.rel_amp << " m at dt = 2e-5 s; grain amplitude " << coarse.grain_amp << " m\n";
  EXPECT_EQ(fine.spin, 0);
  EXPECT_NEAR(fine.rel_amp / creep, 1, 0.05);
  EXPECT_NEAR(fine.grain_amp / A, 1, 1e-4);
  EXPECT_LT(coarse.rel_amp, 2e-3 * A);  // still tiny next to the sliding case's ~A
  EXPECT_NEAR(coarse.grain_amp / A, 1, 1e-3);
}

TEST(ShakenFloor, FreeDiskRollsWithoutSlipAboveItsThreshold) {
  // mu = 10 > A w^2 / (3 g) = 1.09: rolling without slip, centre amplitude A / 3.
  const Real A = 0.01;
  const Shaken s = shake(10.0, false);
  std::cout << "[ shaken mu = 10 free disk ] relative amplitude " << s.rel_amp << " m (2A/3), grain amplitude "
            << s.grain_amp << " m (A/3)\n";
  EXPECT_GT(s.spin, 0);
  EXPECT_NEAR(s.rel_amp / (2 * A / 3), 1, 0.02) << "rel " << s.rel_amp;
  EXPECT_NEAR(s.grain_amp / (A / 3), 1, 0.02) << "grain " << s.grain_amp;
}

// ---------------------------------------------------------------------------------------
// 4-6. The seed_tray case (2 400 + 100 grains). Reduced runs: 0.3 s takes ~8 s here; the
// full 5 s would take ~2.5 min, over this suite's budget, so it is not run.

io::FeederCfg hopper_feeder(double rate, bool poly) {
  // Inside the seed_tray hopper (top rim x in [0.05, 0.20] at y = 0.78, outlet 0.109..0.141
  // at y = 0.60): the walls are at x ~ 0.063 and 0.187 at y = 0.74.
  io::FeederCfg f;
  f.region_min = {0.075, 0.73};
  f.region_max = {0.175, 0.78};
  f.rate = rate;
  f.interval = 0.01;
  f.material = "seed";
  if (poly) {
    f.size.distribution = "uniform";
    f.size.min = 0.003;
    f.size.max = 0.005;
  } else {
    f.size.radius = 0.004;
  }
  f.velocity = {0.0, -0.5};
  return f;
}

// The tray with its dashpot at 2e-5 s (the runs below keep the step the tests were sized for).
io::CaseConfig seed_tray(std::uint64_t seed = 1) {
  io::CaseConfig c = io::parse_case_file(kSource + "/cases/seed_tray_dashpot.toml");
  c.seed = seed;
  return c;
}

struct TrayRun {
  std::unique_ptr<sim::Simulation<2>> sim;
  std::vector<sim::Feeder<2>> feeders;
};

TrayRun build_tray(io::CaseConfig c) {
  TrayRun run;
  run.sim = sim::build_simulation<2>(c);
  run.sim->initialize();
  for (std::size_t f = 0; f < c.feeders.size(); ++f)
    run.feeders.emplace_back(c.feeders[f], c.material_index(c.feeders[f].material, c.feeders[f].origin, "material"),
                             c.seed, static_cast<int>(f));
  return run;
}

/// Runs the case to t_end, checking inserted = in the domain + counted (+ removed = counted)
/// after every step and every feeder batch. Returns the final counts.
std::vector<long long> inventory_run(Real t_end, bool with_feeder) {
  io::CaseConfig c = seed_tray();
  if (with_feeder) c.feeders.push_back(hopper_feeder(200, false));
  TrayRun run = build_tray(c);
  auto& sim = *run.sim;
  EXPECT_EQ(sim.inserted(), 2500);
  EXPECT_EQ(sim.global_count(), 2500);
  long long bad = 0, fed = 0;
  const long long n = static_cast<long long>(std::llround(t_end / sim.dt()));
  for (long long k = 0; k < n; ++k) {
    sim.step();
    for (auto& f : run.feeders) fed += f.after_step(sim);
    const auto counts = sim.hole_counts();
    const long long counted = total(counts);
    if (sim.inserted() != sim.global_count() + counted || sim.removed() != counted || sim.inserted() != 2500 + fed) {
      if (bad++ == 0)
        ADD_FAILURE() << "step " << sim.step_count() << ": inserted " << sim.inserted() << " != in domain "
                      << sim.global_count() << " + counted " << counted << " (removed " << sim.removed() << ", fed "
                      << fed << ")";
    }
  }
  EXPECT_EQ(bad, 0);
  if (with_feeder) {
    EXPECT_GT(fed, 0);
    EXPECT_EQ(run.feeders[0].deferred(), 0);
  }
  const auto counts = sim.hole_counts();
  std::cout << "[ inventory ] t = " << sim.time() << " s: counts";
  for (long long h : counts) std::cout << " " << h;
  std::cout << ", fed " << fed << ", in the domain " << sim.global_count() << ", inserted " << sim.inserted() << "\n";
  return counts;
}

TEST(SeedTray, InventoryHoldsEveryStepAndAllHolesDrain) {
  const auto counts = inventory_run(0.3, true);
  ASSERT_EQ(counts.size(), 3u);
  for (std::size_t h = 0; h < 3; ++h) EXPECT_GT(counts[h], 0) << "no grain left through hole_" << h + 1;
}

TEST(SeedTray, HopperFeederInsertsAtItsRateWithoutOverlaps) {
  io::CaseConfig c = seed_tray();
  const double rate = 300;
  c.feeders.push_back(hopper_feeder(rate, true));  // polydisperse: r in [3, 5] mm
  TrayRun run = build_tray(c);
  auto& sim = *run.sim;
  auto& feeder = run.feeders[0];
  const Real t_end = 0.305;
  long long returned = 0, batches = 0, checked = 0;
  Real worst = 1e300, worst_wall = 1e300;  // smallest gap (distance - r_i - r_j) at insertion
  while (sim.time() < t_end) {
    sim.step();
    const Id first_new = sim.inserted();
    const long long n = feeder.after_step(sim);
    if (n == 0) continue;
    returned += n;
    ++batches;
    EXPECT_EQ(sim.inserted(), first_new + n);
    const auto& s = sim.store();
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      if (s.id[i] < first_new) continue;
      ++checked;
      // New grains lie in the region ...
      for (int d = 0; d < 2; ++d) {
        EXPECT_GE(s.x[i](d) - s.radius[i], c.feeders[0].region_min[d] - 1e-12);
        EXPECT_LE(s.x[i](d) + s.radius[i], c.feeders[0].region_max[d] + 1e-12);
      }
      EXPECT_GE(s.radius[i], 0.003);
      EXPECT_LE(s.radius[i], 0.005);
      // ... and touch no other grain (old or new) and no wall.
      for (std::size_t j = 0; j < s.n_owned; ++j) {
        if (j == i) continue;
        worst = std::min(worst, (s.x[i] - s.x[j]).norm() - s.radius[i] - s.radius[j]);
      }
      for (const auto& w : sim.walls()) {
        const Real dist = w.kind == geometry::Wall<2>::Kind::Plane
                              ? w.plane_distance(s.x[i], sim.time())
                              : (w.closest_point(s.x[i], sim.time()) - s.x[i]).norm();
        worst_wall = std::min(worst_wall, dist - s.radius[i]);
      }
    }
  }
  std::cout << "[ feeder ] " << feeder.inserted() << " grains in " << batches << " batches, smallest gap to a grain "
            << worst << " m, to a wall " << worst_wall << " m, deferred " << feeder.deferred() << "\n";
  EXPECT_EQ(checked, returned);
  EXPECT_GE(worst, 0);
  EXPECT_GE(worst_wall, 0);
  EXPECT_EQ(feeder.deferred(), 0);
  EXPECT_EQ(returned, feeder.inserted());
  // Batches at t = 0, 0.01, ..., 0.30 (31 of them); by the batch at t the feeder has
  // inserted floor(rate t) + 1: 91 at t = 0.30 (the rate, plus the first grain at t = 0).
  EXPECT_EQ(batches, 31);
  EXPECT_EQ(feeder.inserted(), static_cast<long long>(std::floor(rate * 0.30 + 1e-9)) + 1);
  EXPECT_LE(std::abs(feeder.inserted() - rate * t_end), rate * c.feeders[0].interval + 1);
}

/// The owned state sorted by id: ids, radii, positions, velocities, angular velocities.
struct State {
  std::vector<Id> id;
  std::vector<double> data;
};

State sorted_state(const sim::Simulation<2>& sim) {
  const auto& s = sim.store();
  std::vector<std::size_t> order(s.n_owned);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return s.id[a] < s.id[b]; });
  State out;
  for (std::size_t i : order) {
    out.id.push_back(s.id[i]);
    out.data.push_back(s.radius[i]);
    for (int d = 0; d < 2; ++d) out.data.push_back(s.x[i](d));
    for (int d = 0; d < 2; ++d) out.data.push_back(s.v[i](d));
    out.data.push_back(s.w[i](0));
  }
  return out;
}

bool same_bits(const State& a, const State& b) {
  return a.id == b.id && a.data.size() == b.data.size() &&
         std::memcmp(a.data.data(), b.data.data(), a.data.size() * sizeof(double)) == 0;
}

State run_seed(std::uint64_t seed, long long steps, Real skin = -1, Real* skin_out = nullptr,
               long long* rebuilds = nullptr) {
  io::CaseConfig c = seed_tray(seed);
  c.skin = skin;
  c.feeders.push_back(hopper_feeder(300, true));
  TrayRun run = build_tray(c);
  for (long long k = 0; k < steps; ++k) {
    run.sim->step();
    for (auto& f : run.feeders) f.after_step(*run.sim);
  }
  if (skin_out) *skin_out = run.sim->skin();
  if (rebuilds) *rebuilds = run.sim->rebuilds();
  return sorted_state(*run.sim);
}

TEST(SeedTray, TheSkinNeverChangesTheResult) {
  // The pair sums are order-free over the contacts whatever else the list holds, so
  // a fixed 0.5 mm or 4 mm skin and the automatic one (which grows here: the lists of the
  // shaken, draining tray last fewer than 100 evaluations) give the same bits; only the
  // number of rebuilds differs.
  Real s_auto = 0;
  long long b_small = 0, b_big = 0, b_auto = 0;
  const State small = run_seed(1, 1500, 0.0005, nullptr, &b_small);
  const State big = run_seed(1, 1500, 0.004, nullptr, &b_big);
  const State automatic = run_seed(1, 1500, -1, &s_auto, &b_auto);
  std::printf("[ measured ] rebuilds over 1 500 steps: skin 0.5 mm %lld, 4 mm %lld, automatic %lld (ends at %.3g mm)\n",
              b_small, b_big, b_auto, 1e3 * s_auto);
  EXPECT_TRUE(same_bits(small, big));
  EXPECT_TRUE(same_bits(small, automatic));
  EXPECT_GT(b_small, 2 * b_big);
  EXPECT_GT(s_auto, 0.3 * 0.004 * 1.2) << "the automatic skin grows on this scene";
  EXPECT_LE(s_auto, 0.004 * (1 + 1e-12)) << "at most the smallest radius";
}

TEST(SeedTray, SameSeedSameRunBitForBit) {
  // 1 500 steps (0.03 s): through four feeder batches and the first exits.
  const State a = run_seed(1, 1500), b = run_seed(1, 1500);
  EXPECT_GT(a.id.size(), 2500u);
  EXPECT_TRUE(same_bits(a, b));
}

TEST(SeedTray, DifferentSeedDifferentInitialState) {
  const State a = run_seed(1, 0), b = run_seed(2, 0), a2 = run_seed(1, 0);
  ASSERT_EQ(a.id.size(), b.id.size());
  EXPECT_TRUE(same_bits(a, a2));
  EXPECT_FALSE(same_bits(a, b));
  // The lattice jitter moves (nearly) every grain.
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.id.size(); ++i)
    if (a.data[6 * i + 1] != b.data[6 * i + 1] || a.data[6 * i + 2] != b.data[6 * i + 2]) ++differ;
  EXPECT_GT(differ, a.id.size() * 9 / 10);
}

// ---------------------------------------------------------------------------------------
// 7. Bad tray / hopper / fill input: an InputError naming the key and the line.

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// Replaces the n-th (0-based) occurrence of `from` after the first occurrence of `anchor`.
std::string replace_after(std::string text, const std::string& anchor, const std::string& from, const std::string& to,
                          int nth = 0) {
  std::size_t pos = text.find(anchor);
  EXPECT_NE(pos, std::string::npos) << anchor;
  for (int k = 0; k <= nth; ++k) {
    pos = text.find(from, k == 0 ? pos : pos + 1);
    EXPECT_NE(pos, std::string::npos) << from;
  }
  return text.replace(pos, from.size(), to);
}

/// 1-based line of the n-th (0-based) line of `text` that starts with `prefix`.
int line_of(const std::string& text, const std::string& prefix, int nth = 0) {
  std::istringstream in(text);
  std::string l;
  int line = 0, seen = 0;
  while (std::getline(in, l)) {
    ++line;
    if (l.rfind(prefix, 0) == 0 && seen++ == nth) return line;
  }
  ADD_FAILURE() << "no line starts with " << prefix;
  return -1;
}

void expect_input_error(const std::string& text, int dim, const std::string& key, int line, const std::string& what) {
  try {
    const io::CaseConfig c = io::parse_case_string(text, "bad.toml");
    if (dim == 2)
      sim::build_simulation<2>(c);
    else
      sim::build_simulation<3>(c);
    ADD_FAILURE() << "no InputError for " << key;
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.toml:" + std::to_string(line)), std::string::npos) << e.what();
  }
}

TEST(TrayInput, OverlappingHoles2D) {
  // Hole 2 moved from x = 0.25 to 0.135: [0.123, 0.147] overlaps hole 1 [0.113, 0.137].
  const std::string t =
      replace_after(read_text(kSource + "/cases/seed_tray.toml"), "x = 0.25", "x = 0.25", "x = 0.135");
  expect_input_error(t, 2, "tray.hole[1].x", line_of(t, "[[tray.hole]]", 1), "overlaps");
}

TEST(TrayInput, OverlappingHoles3D) {
  const std::string t =
      replace_after(read_text(kSource + "/cases/seed_tray_3d.toml"), "x = 0.375", "x = 0.375", "x = 0.26");
  expect_input_error(t, 3, "tray.hole[2].x", line_of(t, "[[tray.hole]]", 2), "overlaps");
}

TEST(TrayInput, HoleOutsideFloor) {
  // Hole 3 at x = 0.49, width 0.024: reaches 0.502 > the tray's length 0.5.
  const std::string t =
      replace_after(read_text(kSource + "/cases/seed_tray.toml"), "x = 0.375", "x = 0.375", "x = 0.49");
  expect_input_error(t, 2, "tray.hole[2].x", line_of(t, "x = 0.49"), "outside the tray floor");
}

TEST(TrayInput, HopperOutletNarrowerThanSmallestGrain) {
  const std::string base = read_text(kSource + "/cases/seed_tray.toml");
  // Grains of 8 mm, outlet 7 mm.
  const std::string t = replace_after(base, "[[hopper.outlet]]", "width = 0.032", "width = 0.007");
  expect_input_error(t, 2, "hopper[0].outlet[0].width", line_of(t, "[[hopper.outlet]]"),
                     "narrower than the smallest grain");
  // Polydisperse (smallest 6 mm): 5.5 mm is refused, 6.5 mm builds.
  const std::string poly = read_text(kSource + "/cases/seed_tray_polydisperse.toml");
  const std::string p1 = replace_after(poly, "[[hopper.outlet]]", "width = 0.032", "width = 0.0055");
  expect_input_error(p1, 2, "hopper[0].outlet[0].width", line_of(p1, "[[hopper.outlet]]"),
                     "narrower than the smallest grain");
  const std::string p2 = replace_after(poly, "[[hopper.outlet]]", "width = 0.032", "width = 0.0065");
  EXPECT_NO_THROW(sim::build_simulation<2>(io::parse_case_string(p2, "ok.toml")));
  // 3D pyramid: outlet_half 0.003 (6 mm) for 8 mm grains.
  const std::string p3 = replace_after(read_text(kSource + "/cases/seed_tray_3d.toml"), "[[hopper]]",
                                       "outlet_half = [0.016, 0.016]", "outlet_half = [0.016, 0.003]");
  expect_input_error(p3, 3, "hopper[0].outlet_half", line_of(p3, "[[hopper]]"), "narrower than the smallest grain");
}

TEST(TrayInput, FeederRegionTooSmallForItsGrains) {
  // A feeder region 5 mm wide for grains of 8 mm.
  const std::string t = read_text(kSource + "/cases/seed_tray.toml") +
                        "\n[[feeder]]\nmaterial = \"seed\"\nradius = 0.004\nrate = 100.0\n"
                        "region = { min = [0.10, 0.70], max = [0.105, 0.75] }\n";
  expect_input_error(t, 2, "feeder[0].region.max", line_of(t, "region = { min = [0.10, 0.70]"),
                     "narrower than the largest grain");
}

TEST(TrayInput, ParticleRegionTooSmallForItsGrains) {
  const std::string base = read_text(kSource + "/cases/seed_tray.toml");
  // The bed's 2 400 lattice sites squeezed into 5 cm of height.
  const std::string t = replace_after(base, "count = 2400", "max = [0.4995, 0.36]", "max = [0.4995, 0.05]");
  expect_input_error(t, 2, "particles[0].count", line_of(t, "[[particles]]", 0), "lattice sites");
  // The hopper's random block in a region 5 mm wide.
  const std::string r = replace_after(base, "count = 100", "region = { min = [0.05, 0.60], max = [0.20, 0.78] }",
                                      "region = { min = [0.10, 0.60], max = [0.105, 0.78] }");
  expect_input_error(r, 2, "particles[1].region", line_of(r, "[[particles]]", 1), "smaller than a grain");
}

}  // namespace

namespace {

/// Crossings of the ray from x along +x with the wall (a segment in 2D, a triangle in 3D;
/// other kinds: none).
template <int D>
int ray_crossings(const geometry::Wall<D>& w, const Vec<D>& x) {
  using W = geometry::Wall<D>;
  if constexpr (D == 2) {
    if (w.kind != W::Kind::Segment) return 0;
    const Vec<D> a = w.p, b = w.q;
    if ((a(1) > x(1)) == (b(1) > x(1))) return 0;
    const Real xc = a(0) + (x(1) - a(1)) * (b(0) - a(0)) / (b(1) - a(1));
    return xc > x(0) ? 1 : 0;
  } else {
    if (w.kind != W::Kind::Triangle) return 0;
    // Moller-Trumbore with the direction (1, 0, 0).
    const Vec<D> e1 = w.q - w.p, e2 = w.r - w.p, dir(1, 0, 0);
    const Vec<D> pv = dir.cross(e2);
    const Real det = e1.dot(pv);
    if (std::abs(det) < 1e-300) return 0;
    const Vec<D> tv = x - w.p;
    const Real u = tv.dot(pv) / det;
    if (u < 0 || u > 1) return 0;
    const Vec<D> qv = tv.cross(e1);
    const Real v = dir.dot(qv) / det;
    if (v < 0 || u + v > 1) return 0;
    return e2.dot(qv) / det > 0 ? 1 : 0;
  }
}

template <int D>
void check_hopper_load(const std::string& file) {
  const io::CaseConfig c = io::parse_case_file(kSource + "/cases/" + file);
  auto sim = sim::build_simulation<D>(c);
  const auto& s = sim->store();
  ASSERT_FALSE(c.hoppers.empty()) << file;
  std::size_t in_box = 0, inside = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const Vec<D> x = s.x[i];
    if (!(x(1) > c.hoppers[0].outlet_y && x(1) < c.hoppers[0].top_y)) continue;
    ++in_box;
    int n = 0;
    for (const auto& w : sim->walls())
      if (w.name.rfind("hopper[0]", 0) == 0) n += ray_crossings<D>(w, x);
    inside += n % 2 == 1;
  }
  // The hopper's load: the random block whose region starts at the outlet's height or above.
  long long load = 0;
  for (const auto& b : c.blocks)
    if (b.generator == "random" && b.region_min[1] >= c.hoppers[0].outlet_y) load += b.count;
  std::printf("[ measured ] %s: %zu grains between the hopper's outlet and top, %zu inside its walls (load %lld)\n",
              file.c_str(), in_box, inside, load);
  EXPECT_GT(load, 0);
  EXPECT_EQ(inside, in_box) << file << ": grains beside the hopper";
}

}  // namespace

TEST(SeedTray, TheHopperHoldsItsLoadAtTheStart) {
  // Issue 29 item 4: the hopper's grains start inside it (before 2026-12-24 they were drawn in
  // its bounding box, and 30 of the seed tray's 100 started beside its sloping walls).
  check_hopper_load<2>("seed_tray.toml");
  check_hopper_load<2>("seed_tray_stiff.toml");
  check_hopper_load<2>("seed_tray_dashpot.toml");
  check_hopper_load<2>("seed_tray_5holes.toml");
  check_hopper_load<2>("seed_tray_polydisperse.toml");
  check_hopper_load<3>("seed_tray_3d.toml");
  // the paper-claim media (bench/paper_claims.py)
  check_hopper_load<2>("seed_tray_ratio3.toml");
  check_hopper_load<3>("seed_tray_3d_polydisperse.toml");
  check_hopper_load<3>("seed_tray_3d_ratio3.toml");
}

// A [[wall]] floor with `count = true` counts and removes the grains that fall through its
// holes, as the tray's floor does: three disks stacked over the hole are counted, the two over
// the solid floor stay. Without the key the hole is an opening only (the three fall on).
TEST(FloorWall, CountTrueCountsTheGrainsThroughItsHoles) {
  auto run = [](bool count) {
    const std::string text = std::string(R"(
[simulation]
dimension = 2
dt = 2e-5
duration = 1.0

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
damping_ratio = 0.3

[[wall]]
type = "floor"
name = "sieve"
center = [0.1, 0.0]
u = [0.1, 0.0]
)") + (count ? "count = true\n" : "") + R"(
[[wall.hole]]
center = [0.05, 0.0]
width = 0.02

[[particles]]
radius = 0.003
positions = [[0.05, 0.01], [0.05, 0.02], [0.05, 0.03], [0.14, 0.01], [0.16, 0.01]]
)";
    const auto cfg = granula::io::parse_case_string(text, "<sieve>");
    auto sim = granula::sim::build_simulation<2>(cfg);
    sim->initialize();
    sim->run_steps(10000);  // 0.2 s: the stack falls 3 cm in 0.08 s
    return std::make_tuple(sim->store().n_owned, sim->hole_counts(), sim->removed());
  };
  const auto [n, holes, removed] = run(true);
  EXPECT_EQ(n, 2u);
  ASSERT_EQ(holes.size(), 1u);
  EXPECT_EQ(holes[0], 3);
  EXPECT_EQ(removed, 3);
  const auto [n0, holes0, removed0] = run(false);
  EXPECT_EQ(n0, 5u);
  EXPECT_TRUE(holes0.empty() || holes0[0] == 0);
  EXPECT_EQ(removed0, 0);
  std::printf("[ measured ] count = true: %zu grains left, %lld through the hole, %lld removed; without: %zu left\n", n,
              holes[0], removed, n0);
}
