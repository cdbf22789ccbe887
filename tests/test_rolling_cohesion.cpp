// Rolling resistance and cohesion (contact/rolling_cohesion.hpp) against closed forms:
// * a ball (disk) on an incline with a constant rolling torque mu_r R* F_n is held for tan theta
//   below mu_r and rolls above it with the acceleration (5/7) g (sin theta - mu_r cos theta)
//   ((2/3) g ... for a disk);
// * the forces of one contact at a given overlap: the simplified JKR's k_c pi a^2 (a the lens'
//   radius) and JKR's 4 E* a^3 / (3 R*) - sqrt(8 pi w E* a^3), for a pair and a wall;
// * JKR's pull-off: a ball hangs under a ceiling by adhesion when its weight is 0.9 of
//   3 pi gamma R and falls when it is 1.1 of it; at rest, at JKR's equilibrium overlap;
// * JKR's hysteresis: an elastic impact loses the tensile branch's work, and a slow one is captured;
// * a ball settled on a floor with the simplified JKR at the overlap of k delta - k_c pi a^2 = m g;
// * what users measure (ForceKernel::observe, diagnostics::measure) carries these terms: a ball
//   hanging by JKR adhesion (in the neck, across a gap) under a ceiling or a fixed ball loads it
//   with its weight, and a ball held on an incline by rolling resistance has no net torque.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "granula/contact/rolling_cohesion.hpp"
#include "granula/diagnostics/measure.hpp"
#include "helpers.hpp"

using namespace granula;

namespace {

template <int D>
std::unique_ptr<sim::Simulation<D>> make(const particles::Material& m, Real dt, const Vec<D>& g,
                                         const std::string& friction = "capped", const std::string& normal = "linear",
                                         integrate::Scheme scheme = integrate::Scheme::RK2,
                                         const std::string& rolling = "constant") {
  sim::SimOptions<D> o;
  o.dt = dt;
  o.scheme = scheme;
  o.contact.rolling = rolling;
  o.gravity = g;
  o.contact.friction = friction;
  o.contact.normal = normal;
  return std::make_unique<sim::Simulation<D>>(o, std::vector<particles::Material>{m});
}

template <int D>
geometry::Wall<D> plane(Real y, Real ny) {
  geometry::Wall<D> w = test::floor_plane<D>(y);
  w.normal(1) = ny;
  return w;
}

/// The velocity along the incline after t_end, and at t_end / 2, of a grain starting at rest.
/// rolling: "constant" or "epsd" (with eta_r = 0.3).
template <int D>
std::pair<Real, Real> incline(Real tan_theta, Real mu_r, const std::string& friction,
                              const std::string& rolling = "constant") {
  const Real r = 0.01, k = 1e6, rho = 2500, g = 9.81, dt = 1e-5, t_end = 0.2;
  particles::Material m = test::material(rho, k, 0.5);
  m.rolling_friction = mu_r;
  if (rolling == "epsd") m.rolling_damping = 0.3;
  const Real th = std::atan(tan_theta);
  Vec<D> gv = Vec<D>::Zero();
  gv(0) = g * std::sin(th);
  gv(1) = -g * std::cos(th);
  auto sim = make<D>(m, dt, gv, friction, "linear", integrate::Scheme::RK2, rolling);
  sim->add_wall(test::floor_plane<D>(0));
  const Real mass = rho * grain_volume(D, r, 0);
  Vec<D> x = Vec<D>::Zero();
  x(1) = r - mass * g * std::cos(th) / k;  // the static overlap
  sim->add_particle(0, r, x);
  sim->initialize();
  Real v_half = 0;
  while (sim->time() < t_end - 0.5 * dt) {
    sim->step();
    if (std::abs(sim->time() - 0.5 * t_end) < 0.5 * dt) v_half = sim->store().v[0](0);
  }
  return {v_half, sim->store().v[0](0)};
}

template <int D>
void check_incline(const std::string& friction, const std::string& rolling = "constant") {
  const Real g = 9.81, mu_r = 0.1, t_end = 0.2;
  const Real c = D == 3 ? 5.0 / 7 : 2.0 / 3;
  // Held: tan theta = 0.8 mu_r. Free rolling would reach c g sin(theta) t_end. The EPSD spring
  // holds the grain still once its dashpot has damped the start (to rounding: 1e-9).
  {
    const Real th = std::atan(0.8 * mu_r);
    const auto [vh, v] = incline<D>(0.8 * mu_r, mu_r, friction, rolling);
    const Real scale = c * g * std::sin(th) * t_end;
    std::printf("[ measured ] %dD %s %s held at tan = 0.8 mu_r: v(T) = %.3e m/s (%.2e of free rolling)\n", D,
                friction.c_str(), rolling.c_str(), v, v / scale);
    // (The capped friction creeps where it sticks: its rate-1/h law below its speed; the
    // tangential spring holds, and with it EPSD holds to rounding.)
    EXPECT_LT(std::abs(v), (rolling == "epsd" && friction == "spring" ? 1e-9 : 1e-3) * scale);
    (void)vh;
  }
  // Rolls: tan theta = 1.5 mu_r, with the acceleration c g (sin - mu_r cos).
  {
    const Real th = std::atan(1.5 * mu_r);
    const auto [vh, v] = incline<D>(1.5 * mu_r, mu_r, friction, rolling);
    const Real a = (v - vh) / (0.5 * t_end);
    const Real a_exact = c * g * (std::sin(th) - mu_r * std::cos(th));
    std::printf("[ measured ] %dD %s %s rolling at tan = 1.5 mu_r: a = %.6f m/s^2, closed form %.6f (%+.2e)\n", D,
                friction.c_str(), rolling.c_str(), a, a_exact, a / a_exact - 1);
    // (EPSD with the tangential spring: the undamped tangential oscillation unloads the rolling
    // spring in part of each cycle, where its dashpot acts: measured -2.5 %, reported.)
    EXPECT_NEAR(a / a_exact, 1, rolling == "epsd" && friction == "spring" ? 3e-2 : 2e-3);
  }
}

TEST(RollingResistance, BallOnInclineHeldBelowMuRRollsAbove) { check_incline<3>("capped"); }
TEST(RollingResistance, DiskOnInclineHeldBelowMuRRollsAbove) { check_incline<2>("capped"); }
TEST(RollingResistance, BallOnInclineTangentialSpring) { check_incline<3>("spring"); }
TEST(RollingResistance, EpsdBallOnInclineHeldBelowMuRRollsAbove) { check_incline<3>("capped", "epsd"); }
TEST(RollingResistance, EpsdDiskOnInclineHeldBelowMuRRollsAbove) { check_incline<2>("capped", "epsd"); }
TEST(RollingResistance, EpsdBallOnInclineTangentialSpring) { check_incline<3>("spring", "epsd"); }

/// EPSD's spring below its limit: a grain resting on a floor, given a small spin, rocks without
/// slipping about its contact point, (J + m r^2) theta'' = -k_r theta - C_r theta', k_r = 2.25 k
/// mu_r^2 r^2, C_r = eta_r 2 sqrt((J + m r^2) k_r): the angular frequency sqrt(k_r / (J + m r^2))
/// (damped: times sqrt(1 - eta_r^2)), the ratio of successive peaks of w exp(-2 pi eta_r /
/// sqrt(1 - eta_r^2)). Returns (measured period / closed form, measured peak ratio / closed form).
template <int D>
std::pair<Real, Real> rock(Real eta, const std::string& friction, Real dt = 2e-6) {
  const Real r = 0.01, k = 1e6, rho = 2500, g = 9.81, mu_r = 0.1;
  particles::Material m = test::material(rho, k, 0.8);
  m.rolling_friction = mu_r;
  m.rolling_damping = eta;
  Vec<D> gv = Vec<D>::Zero();
  gv(1) = -g;
  auto sim = make<D>(m, dt, gv, friction, "linear", integrate::Scheme::RK2, "epsd");
  sim->add_wall(test::floor_plane<D>(0));
  const Real mass = rho * grain_volume(D, r, 0);
  const Real J = inertia_factor(D) * mass * r * r, I = J + mass * r * r;
  const Real kr = 2.25 * k * mu_r * mu_r * r * r;
  const Real omega = std::sqrt(kr / I) * std::sqrt(1 - eta * eta);
  // A spin of 2 % of what would reach the spring's limit mu_r r m g.
  const Real w0 = 0.02 * (mu_r * r * mass * g / kr) * std::sqrt(kr / I);
  Vec<D> x = Vec<D>::Zero();
  x(1) = r - mass * g / k;
  Ang<D> w = Ang<D>::Zero();
  w(kAngDim<D> - 1) = w0;
  Vec<D> v = Vec<D>::Zero();
  v(0) = -r * w0;  // (rolling without slip: v_x = -r w_z)
  sim->add_particle(0, r, x, v, w);
  sim->initialize();
  // Zero crossings of w (downward and upward) and the peaks of |w| between them.
  std::vector<Real> cross, peaks;
  Real prev = w0, t_prev = 0, peak = 0;
  const Real t_end = 4 * 2 * kPi / omega;
  while (sim->time() < t_end) {
    sim->step();
    const Real wz = sim->store().w[0](kAngDim<D> - 1);
    if ((wz < 0) != (prev < 0)) {
      cross.push_back(test::crossing(t_prev, prev, sim->time(), wz));
      if (peak > 0) peaks.push_back(peak);
      peak = 0;
    }
    peak = std::max(peak, std::abs(wz));
    prev = wz;
    t_prev = sim->time();
  }
  const Real period = 2 * (cross.back() - cross.front()) / static_cast<Real>(cross.size() - 1);
  // A full period apart, both stationary extrema (the start, w = w0, is not one with damping).
  const Real ratio = peaks.size() >= 4 ? peaks[3] / peaks[1] : 0;
  return {period / (2 * kPi / omega), ratio / std::exp(-2 * kPi * eta / std::sqrt(1 - eta * eta))};
}

TEST(RollingResistance, EpsdRockingFrequencyAndDampingMatchTheClosedForm) {
  // The capped friction: sticking, the contact point is held (the no-slip the closed form assumes).
  // Below its speed it is a viscous law of rate 1 / h on the slip, so it damps the rocking a
  // little of its own (a loss per period that halves with the step): EPSD's dashpot is measured
  // against the undamped run's decay.
  const auto [p3, r3] = rock<3>(0.1, "capped");
  const auto [q3, s3] = rock<3>(0.3, "capped");
  const auto [p0, r0] = rock<3>(0, "capped");
  const auto [p0h, r0h] = rock<3>(0, "capped", 1e-6);
  const auto [p2, r2] = rock<2>(0.1, "capped");
  const auto [p20, r20] = rock<2>(0, "capped");
  std::printf("[ measured ] EPSD rocking, capped friction: period / closed form 3D %.5f (eta 0.1), %.5f (eta 0.3), "
              "%.5f (undamped), 2D %.5f, %.5f; peak ratio / closed form over the undamped run's 3D %.4f (eta 0.1), "
              "%.4f (eta 0.3), 2D %.4f; the undamped run's own %.4f a period (dt / 2: %.4f), 2D %.4f\n",
              p3, q3, p0, p2, p20, r3 / r0, s3 / r0, r2 / r20, r0, r0h, r20);
  for (Real p : {p3, q3, p0, p2, p20}) EXPECT_NEAR(p, 1, 5e-3);
  EXPECT_NEAR(r3 / r0, 1, 5e-3);
  EXPECT_NEAR(s3 / r0, 1, 5e-3);
  EXPECT_NEAR(r2 / r20, 1, 5e-3);
  EXPECT_GT(r0, 0.97);
  EXPECT_GT(r0h, r0);
  EXPECT_NEAR(1 - r0h, 0.5 * (1 - r0), 0.1 * (1 - r0));  // (first order in the step)
  // The tangential spring's compliance (k_t = 2/7 k in series with the rolling contact) lowers the
  // frequency: not the closed form's rigid no-slip, reported only.
  const auto [ps, rs] = rock<3>(0.1, "spring");
  std::printf("[ measured ] EPSD rocking, tangential spring: period / rigid closed form %.5f, peak ratio %.4f\n", ps,
              rs);
  EXPECT_GT(ps, 1);
}

/// The contact forces of two grains (or a grain on a floor plane) at rest at overlap delta,
/// as the first evaluation gives them (initialize: velocity Verlet starts from the forces): the
/// force on grain 0 along +y.
template <int D>
Real contact_force(const particles::Material& m, Real ri, Real rj, Real delta, const std::string& normal,
                   bool wall) {
  auto sim = make<D>(m, 1e-6, Vec<D>::Zero(), "capped", normal, integrate::Scheme::Verlet);
  Vec<D> x = Vec<D>::Zero();
  if (wall) {
    sim->add_wall(plane<D>(0, -1));  // a ceiling at y = 0 (grains below it)
    x(1) = -(ri - delta);
    sim->add_particle(0, ri, x);
  } else {
    x(1) = -(ri + rj - delta);
    sim->add_particle(0, ri, x);
    sim->add_particle(0, rj, Vec<D>::Zero());
  }
  sim->initialize();
  return sim->store().f[0](1);
}

TEST(Cohesion, SimplifiedJkrForceIsKcTimesTheLensArea) {
  const Real k = 1e5, kc = 2e5, ri = 0.004, rj = 0.007, delta = 1e-4;
  particles::Material m = test::material(1000, k);
  m.cohesion_energy_density = kc;
  // The lens' circle from the three sides (ri, rj, d): a^2 = -(d-ri-rj)(d+ri-rj)(d-ri+rj)(d+ri+rj)/(4 d^2).
  const Real d = ri + rj - delta;
  const Real a2 = -(d - ri - rj) * (d + ri - rj) * (d - ri + rj) * (d + ri + rj) / (4 * d * d);
  const Real f_pair = contact_force<3>(m, ri, rj, delta, "linear", false);
  EXPECT_NEAR(f_pair, -k * delta + kc * kPi * a2, 1e-12 * k * delta);
  const Real f_wall = contact_force<3>(m, ri, 0, delta, "linear", true);
  EXPECT_NEAR(f_wall, -k * delta + kc * kPi * delta * (2 * ri - delta), 1e-12 * k * delta);
  // 2D: k_c 2 a t, t the smaller disk's diameter (no disk_thickness given).
  const Real f2 = contact_force<2>(m, ri, rj, delta, "linear", false);
  EXPECT_NEAR(f2, -k * delta + kc * 2 * std::sqrt(a2) * 2 * ri, 1e-12 * k * delta);
}

/// JKR's closed forms, parametric in the contact radius a: delta(a) and F(a).
struct Jkr {
  Real es, R, w;
  Real delta(Real a) const { return a * a / R - std::sqrt(2 * kPi * w * a / es); }
  Real force(Real a) const { return 4 * es * a * a * a / (3 * R) - std::sqrt(8 * kPi * w * es * a * a * a); }
  Real a_pulloff() const { return std::cbrt(9 * kPi * w * R * R / (8 * es)); }
  /// The stable branch's a (above the pull-off point) where F(a) = f, by bisection.
  Real a_at_force(Real f) const {
    Real lo = a_pulloff(), hi = 10 * lo;
    for (int i = 0; i < 200; ++i) {
      const Real mid = 0.5 * (lo + hi);
      (force(mid) < f ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  }
};

TEST(Cohesion, JkrForceAgainstTheParametricClosedForm) {
  const Real E = 1e7, nu = 0.3, gamma = 0.05, r = 0.005;
  const Real es = E / (2 * (1 - nu * nu));  // two equal materials
  const Jkr j{es, r, 2 * gamma};
  // Unit level: jkr_force at delta(a) for a on both sides of the pull-off point and of delta = 0,
  // on the stable branch (above the neck's a, 9^(-1/3) = 0.48 of the pull-off point's).
  for (Real f : {0.5, 1.0, 1.7, 4.0, 30.0}) {
    const Real a = f * j.a_pulloff();
    Real a_out = 0;
    const Real fj = contact::jkr_force(es, r, j.w, j.delta(a), &a_out);
    EXPECT_NEAR(fj, j.force(a), 1e-9 * std::abs(j.force(a)) + 1e-12 * 1.5 * kPi * j.w * r) << f;
  }
  EXPECT_NEAR(contact::jkr_force(es, r, j.w, j.delta(j.a_pulloff())), -1.5 * kPi * j.w * r, 1e-10 * kPi * j.w * r);
  EXPECT_EQ(contact::jkr_force(es, r, j.w, 1.001 * contact::jkr_neck(es, r, j.w)), 0);
  // In a run: a ball under a ceiling at overlap delta(a) (R* = r, E* of ball and wall).
  particles::Material m;
  m.density = 1000;
  m.youngs_modulus = E;
  m.poisson_ratio = nu;
  m.stiffness = 0;
  m.surface_energy = gamma;
  // (A contact that has not formed, the first evaluation's, acts only while touching: at
  // delta(a) < 0, a at or below the pull-off point's, no force; JKR's hysteresis.)
  for (Real f : {0.8, 1.0, 2.5}) {
    const Real a = f * j.a_pulloff();
    const Real fw = contact_force<3>(m, r, 0, j.delta(a), "hertz", true);
    const Real want = j.delta(a) > 0 ? -j.force(a) : 0;
    EXPECT_NEAR(fw, want, 1e-9 * 1.5 * kPi * j.w * r) << f;  // (+y: towards the ceiling)
  }
  // A pair of equal balls: R* = r / 2.
  const Jkr jp{es, 0.5 * r, 2 * gamma};
  for (Real f : {0.8, 2.5}) {
    const Real a = f * jp.a_pulloff();
    const Real fp = contact_force<3>(m, r, r, jp.delta(a), "hertz", false);
    const Real want = jp.delta(a) > 0 ? -jp.force(a) : 0;
    EXPECT_NEAR(fp, want, 1e-9 * 1.5 * kPi * jp.w * jp.R) << f;
  }
}

/// A ball hanging under a ceiling by JKR adhesion, its weight `load` x the pull-off force
/// 3 pi gamma r, released touching; eta: the body viscosity.
/// Returns the ball's height after t_end (its centre; 0 is the ceiling) and its equilibrium's.
std::pair<Real, Real> hang(Real load, Real eta) {
  const Real E = 1e7, nu = 0.3, gamma = 0.05, r = 0.005, g = 9.81, t_end = 0.1;
  const Real es = E / (2 * (1 - nu * nu));
  const Jkr j{es, r, 2 * gamma};
  const Real f_c = 1.5 * kPi * j.w * r;
  const Real mass = load * f_c / g;
  particles::Material m;
  m.density = mass / grain_volume(3, r, 0);
  m.youngs_modulus = E;
  m.poisson_ratio = nu;
  m.stiffness = 0;
  m.surface_energy = gamma;
  m.viscosity = eta;
  m.friction = 0.5;
  Vec<3> gv(0, -g, 0);
  auto sim = make<3>(m, 1e-6, gv, "capped", "hertz");
  sim->add_wall(plane<3>(0, -1));
  // The equilibrium under the load (none above the pull-off force); the ball starts touching
  // (10 nm), so that the contact forms, and settles there (or falls).
  const Real a0 = load < 1 ? j.a_at_force(-load * f_c) : j.a_pulloff();
  const Real y_eq = -(r - j.delta(a0));
  sim->add_particle(0, r, Vec<3>(0, -(r - 1e-8), 0));
  sim->initialize();
  sim->run_steps(static_cast<long long>(t_end / 1e-6));
  return {sim->store().x[0](1), y_eq};
}

TEST(Cohesion, JkrBallHangsBelowThePullOffForceAndFallsAbove) {
  const Real r = 0.005;
  const auto [y_hold, y_eq] = hang(0.9, 200);  // (the viscosity settles it within ~10 ms)
  std::printf("[ measured ] JKR hanging at 0.9 of the pull-off force: centre %.9e m, equilibrium %.9e m\n", y_hold,
              y_eq);
  EXPECT_NEAR(y_hold, y_eq, 1e-6 * r);
  EXPECT_LT(y_eq, -r);  // (the equilibrium lies beyond touching: the neck holds it)
  const auto [y_fall, y_start] = hang(1.1, 0);
  std::printf("[ measured ] JKR hanging at 1.1 of the pull-off force: centre %.4e m after 0.1 s\n", y_fall);
  (void)y_start;
  EXPECT_LT(y_fall, -2 * r);
}

/// JKR's hysteresis: an elastic impact (no dashpot) loses the work of the tensile branch from
/// touching (delta = 0) to the neck, W = int_{a_neck}^{a_0} -F(a) delta'(a) da (the branch above
/// delta = 0 is walked both ways), so the rebound speed is sqrt(v^2 - 2 W / m*) and an impact
/// slower than sqrt(2 W / m*) is captured. wall: a ball on a plane (m* = m, R* = r), else two
/// equal balls meeting head-on (m* = m / 2, R* = r / 2). Returns (rebound speed / closed form,
/// or the final overlap / |neck| when captured).
Real jkr_impact(Real v_over_vc, bool wall) {
  const Real E = 1e7, nu = 0.3, gamma = 0.05, r = 0.005, rho = 2500, dt = 5e-7;
  const Real es = E / (2 * (1 - nu * nu));
  const Real R = wall ? r : 0.5 * r;
  const Jkr j{es, R, 2 * gamma};
  const Real mass = rho * grain_volume(3, r, 0), ms = wall ? mass : 0.5 * mass;
  // W by Simpson's rule in a, from the neck's a (9^(-1/3) a_pulloff) to delta = 0's.
  const Real a_n = j.a_pulloff() / std::cbrt(9.0), a_0 = std::cbrt(2 * kPi * j.w * R * R / es);
  const int N = 20000;
  auto integrand = [&](Real a) {
    const Real h = 1e-7 * a;
    return -j.force(a) * (j.delta(a + h) - j.delta(a - h)) / (2 * h);
  };
  Real W = integrand(a_n) + integrand(a_0);
  for (int k = 1; k < N; ++k) W += (k % 2 ? 4 : 2) * integrand(a_n + (a_0 - a_n) * k / N);
  W *= (a_0 - a_n) / (3 * N);
  const Real vc = std::sqrt(2 * W / ms), v = v_over_vc * vc;
  particles::Material m;
  m.density = rho;
  m.youngs_modulus = E;
  m.poisson_ratio = nu;
  m.stiffness = 0;
  m.surface_energy = gamma;
  m.friction = 0.5;
  auto sim = make<3>(m, dt, Vec<3>::Zero(), "capped", "hertz");
  const Real gap = 1e-6;  // (apart at the start: the contact forms as they touch)
  if (wall) {
    sim->add_wall(test::floor_plane<3>(0));
    sim->add_particle(0, r, Vec<3>(0, r + gap, 0), Vec<3>(0, -v, 0));
  } else {
    sim->add_particle(0, r, Vec<3>(0, 0, 0), Vec<3>(0, 0.5 * v, 0));
    sim->add_particle(0, r, Vec<3>(0, 2 * r + gap, 0), Vec<3>(0, -0.5 * v, 0));
  }
  sim->initialize();
  const Real t_end = 20 * gap / v + 0.05;  // (an impact lasts some 10 ms)
  sim->run_steps(static_cast<long long>(t_end / dt));
  const auto& s = sim->store();
  const Real sep = wall ? s.x[0](1) - r : (s.x[1](1) - s.x[0](1)) - 2 * r;  // (-delta)
  const Real v_out = wall ? s.v[0](1) : s.v[1](1) - s.v[0](1);
  if (v_over_vc < 1) return -sep / -contact::jkr_neck(es, R, j.w);
  return v_out / std::sqrt(v * v - vc * vc);
}

TEST(Cohesion, JkrImpactLosesTheTensileBranchsWorkAndCapturesSlowGrains) {
  for (bool wall : {true, false}) {
    const Real fast = jkr_impact(1.5, wall), faster = jkr_impact(4, wall), slow = jkr_impact(0.7, wall);
    std::printf("[ measured ] JKR impact, %s: rebound / closed form at 1.5 v_c %.5f, at 4 v_c %.5f; at 0.7 v_c "
                "captured, final overlap / |neck| %.3f\n",
                wall ? "ball on a wall" : "two balls", fast, faster, slow);
    EXPECT_NEAR(fast, 1, 2e-3) << wall;
    EXPECT_NEAR(faster, 1, 2e-3) << wall;
    EXPECT_GT(slow, -1) << wall;  // (still within the neck: attached)
  }
}

TEST(Cohesion, SimplifiedJkrBallSettlesAtTheBalanceOfSpringCohesionAndWeight) {
  const Real r = 0.01, k = 1e5, kc = 1e6, rho = 2500, g = 9.81;
  particles::Material m = test::material(rho, k, 0.5, 200);
  m.cohesion_energy_density = kc;
  auto sim = make<3>(m, 1e-5, Vec<3>(0, -g, 0));
  sim->add_wall(test::floor_plane<3>(0));
  const Real mass = rho * grain_volume(3, r, 0);
  sim->add_particle(0, r, Vec<3>(0, r - mass * g / k, 0));
  sim->initialize();
  sim->run_steps(30000);
  // k delta - k_c pi delta (2 r - delta) = m g.
  const Real A = kc * kPi, B = k - 2 * kPi * r * kc, C = -mass * g;
  const Real delta = (-B + std::sqrt(B * B - 4 * A * C)) / (2 * A);
  const Real got = r - sim->store().x[0](1);
  std::printf("[ measured ] simplified JKR settled overlap %.9e m, closed form %.9e m\n", got, delta);
  EXPECT_NEAR(got / delta, 1, 1e-9);
}

/// The frame's measures of sim's state: the grains' force and torque fields, the walls' loads.
template <int D>
diagnostics::Measures<D> measured(sim::Simulation<D>& sim) {
  std::vector<contact::ObservedContact<D>> obs;
  sim.observe_contacts(obs);
  diagnostics::MeasureRequest<D> req;
  req.grain_fields = true;
  req.contacts = true;
  return diagnostics::measure<D>(obs, sim.store(), sim.walls(), sim.materials(), 0, sim.time(), sim.domain(), req);
}

TEST(Cohesion, WhatUsersMeasureCarriesTheAdhesionAcrossTheNeck) {
  // hang()'s ball at 0.9 of the pull-off force, settled: its centre beyond touching (a gap).
  const Real E = 1e7, nu = 0.3, gamma = 0.05, r = 0.005, g = 9.81;
  particles::Material m;
  m.youngs_modulus = E;
  m.poisson_ratio = nu;
  m.stiffness = 0;
  m.surface_energy = gamma;
  m.viscosity = 200;
  m.friction = 0.5;
  for (bool wall : {true, false}) {
    const Real R = wall ? r : 0.5 * r;  // (R*: 0.9 of its pull-off force 3 pi gamma R*)
    const Real mass = 0.9 * 3 * kPi * gamma * R / g;
    m.density = mass / grain_volume(3, r, 0);
    auto sim = make<3>(m, 1e-6, Vec<3>(0, -g, 0), "capped", "hertz");
    std::size_t ball = 0;
    if (wall) {
      sim->add_wall(plane<3>(0, -1));
      sim->add_particle(0, r, Vec<3>(0, -(r - 1e-8), 0));
    } else {  // under a fixed ball of the same size
      const int grp = sim->add_fixed_group(geometry::Motion<3>{});
      sim->add_fixed_particle(grp, 0, r, Vec<3>(0, r, 0));
      sim->add_particle(0, r, Vec<3>(0, -(r - 1e-8), 0));
    }
    sim->initialize();
    sim->run_steps(100000);
    const auto& s = sim->store();
    for (std::size_t q = 0; q < s.n_owned; ++q)
      if (s.inv_mass[q] > 0) ball = q;
    const Real gap = -r - s.x[ball](1);  // (the ceiling, or the fixed ball's bottom, at 0)
    const auto ms = measured(*sim);
    const Real held = ms.force[ball](1), load = wall ? ms.wall_force[0](1) : 0;
    std::printf(
        "[ measured ] JKR, %s: gap %.3e m, the ball's contact force %.9e N, the weight %.9e N, the "
        "wall's load %.9e N\n",
        wall ? "under a ceiling" : "under a fixed ball", gap, held, mass * g, load);
    EXPECT_GT(gap, 0) << wall;  // (across a gap: a contact the observation once missed)
    EXPECT_NEAR(held / (mass * g), 1, 1e-6) << wall;
    if (wall) {
      EXPECT_NEAR(load / (mass * g), -1, 1e-6);
    }
    ASSERT_EQ(ms.rows.size(), 1u) << wall;
    EXPECT_LT(ms.rows.overlap[0], 0) << wall;
  }
}

TEST(RollingResistance, WhatUsersMeasureCarriesTheRollingCouple) {
  // A ball held on an incline (tan theta = 0.05 < mu_r = 0.1) by EPSD's rolling spring: the
  // friction's torque r F_t is balanced by the couple, so its torque field is zero and its
  // force field holds the weight; the wall takes the opposite torque.
  const Real r = 0.01, k = 1e6, rho = 2500, g = 9.81, mu_r = 0.1, th = std::atan(0.05);
  particles::Material m = test::material(rho, k, 0.5);
  m.rolling_friction = mu_r;
  m.rolling_damping = 0.3;
  const Vec<3> gv(g * std::sin(th), -g * std::cos(th), 0);
  auto sim = make<3>(m, 1e-5, gv, "capped", "linear", integrate::Scheme::RK2, "epsd");
  sim->add_wall(test::floor_plane<3>(0));
  const Real mass = rho * grain_volume(3, r, 0);
  sim->add_particle(0, r, Vec<3>(0, r - mass * g * std::cos(th) / k, 0));
  sim->initialize();
  sim->run_steps(40000);
  const auto ms = measured(*sim);
  const Real friction_torque = r * mass * g * std::sin(th);
  std::printf(
      "[ measured ] EPSD-held ball: torque field %.3e N m (the friction's alone %.6e), force %.9e %.9e N "
      "(weight's components %.9e %.9e), the wall's torque %.3e N m\n",
      ms.torque[0](2), friction_torque, ms.force[0](0), ms.force[0](1), -mass * gv(0), -mass * gv(1),
      ms.wall_torque[0](2));
  EXPECT_LT(std::abs(ms.torque[0](2)), 1e-6 * friction_torque);
  EXPECT_NEAR(ms.force[0](0) / (-mass * gv(0)), 1, 1e-6);
  EXPECT_NEAR(ms.force[0](1) / (-mass * gv(1)), 1, 1e-6);
}

}  // namespace
