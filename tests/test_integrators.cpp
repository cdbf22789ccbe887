// Integrators against exact solutions: free fall, free decay under viscosity, the observed
// order on a resting contact (a harmonic oscillator), RK2's amplification on an undamped
// contact, and the stability bounds of the linear analysis.
#include <gtest/gtest.h>

#include <complex>
#include <limits>
#include <random>

#include "granula/integrate/stability.hpp"
#include "helpers.hpp"

using namespace granula;
using integrate::Scheme;

namespace {
const Scheme kAll[] = {Scheme::RK2, Scheme::Verlet, Scheme::RK4};
}

TEST(Integrators, FreeFallIsExact) {
  for (Scheme sc : kAll) {
    const Real g = 9.81, dt = 1e-3;
    auto sim = test::make_sim<3>(test::material(1000, 1e4), dt, sc, "none", g);
    sim->add_particle(0, 0.01, Vec<3>(0, 10, 0), Vec<3>(1, 2, 0));
    sim->initialize();
    sim->run_steps(1000);
    const Real t = sim->time();
    const auto& s = sim->store();
    EXPECT_NEAR(s.x[0](1), 10 + 2 * t - 0.5 * g * t * t, 1e-11) << integrate::scheme_name(sc);
    EXPECT_NEAR(s.x[0](0), t, 1e-12);
    EXPECT_NEAR(s.v[0](1), 2 - g * t, 1e-11);
  }
}

namespace {
Real decay_error(Scheme sc, Real dt) {
  const Real eta = 5;
  auto sim = test::make_sim<2>(test::material(1000, 1e4, 0, eta), dt, sc);
  sim->add_particle(0, 0.01, Vec<2>(0, 0), Vec<2>(1, 0));
  sim->initialize();
  sim->run_steps(static_cast<long long>(std::llround(0.2 / dt)));
  return std::abs(sim->store().v[0](0) - std::exp(-eta * sim->time()));
}
}  // namespace

TEST(Integrators, FreeDecayUnderViscosity) {
  // exp(-eta t) to the integrator's order: halving dt divides the error by 2^p.
  const Real p_expected[] = {2, 2, 4};
  for (int k = 0; k < 3; ++k) {
    const Real e1 = decay_error(kAll[k], 1e-3), e2 = decay_error(kAll[k], 5e-4);
    EXPECT_LT(e1, 1e-4) << integrate::scheme_name(kAll[k]);
    EXPECT_NEAR(std::log2(e1 / e2), p_expected[k], 0.15) << integrate::scheme_name(kAll[k]);
  }
}

namespace {
/// A ball resting on a linear floor contact, displaced from equilibrium: a harmonic
/// oscillator around y_eq = r - m g / k; returns the position error after time T.
Real oscillator_error(Scheme sc, Real dt, Real T) {
  const Real r = 0.01, k = 1e4, rho = 1000, g = 9.81;
  const Real m = rho * grain_volume(3, r, 0), w = std::sqrt(k / m);
  auto sim = test::make_sim<3>(test::material(rho, k), dt, sc, "none", g);
  sim->add_wall(test::floor_plane<3>(0));
  const Real y_eq = r - m * g / k, a = 0.5 * m * g / k;  // amplitude: half the static overlap
  sim->add_particle(0, r, Vec<3>(0, y_eq + a, 0));
  sim->initialize();
  sim->run_steps(static_cast<long long>(std::llround(T / dt)));
  const Real exact = y_eq + a * std::cos(w * sim->time());
  return std::abs(sim->store().x[0](1) - exact);
}
}  // namespace

TEST(Integrators, ObservedOrderOnSmoothProblem) {
  const Real m = 1000 * grain_volume(3, 0.01, 0), w = std::sqrt(1e4 / m);
  const Real T = 10.25 * 2 * kPi / w;  // ten and a quarter periods (the phase error shows)
  const Real dt = 2 * kPi / w / 100;
  const Real ratio_expected[] = {4, 4, 16};
  for (int k = 0; k < 3; ++k) {
    const Real e1 = oscillator_error(kAll[k], dt, T), e2 = oscillator_error(kAll[k], dt / 2, T);
    EXPECT_NEAR(e1 / e2 / ratio_expected[k], 1, 0.1) << integrate::scheme_name(kAll[k]) << " e1 " << e1 << " e2 " << e2;
  }
}

TEST(Integrators, Rk2AmplitudeGrowthOnUndampedContact) {
  // Midpoint RK2 on x'' = -w^2 x is a scaled rotation in (w x, v): the quadratic form
  // Q = w^2 (y - y_eq)^2 + v^2 grows by exactly 1 + (w dt)^4 / 4 every step. This pins the
  // stage times and evaluation points (walls at t_n + dt/2, forces at the midpoint state).
  const Real r = 0.01, k = 1e4, rho = 1000, g = 9.81;
  const Real m = rho * grain_volume(3, r, 0), w = std::sqrt(k / m);
  for (Real wdt : {0.05, 0.2, 0.5}) {
    auto sim = test::make_sim<3>(test::material(rho, k), wdt / w, Scheme::RK2, "none", g);
    sim->add_wall(test::floor_plane<3>(0));
    const Real y_eq = r - m * g / k;
    sim->add_particle(0, r, Vec<3>(0, y_eq + 0.3 * m * g / k, 0));
    sim->initialize();
    auto Q = [&]() {
      const auto& s = sim->store();
      const Real dy = s.x[0](1) - y_eq;
      return w * w * dy * dy + s.v[0].squaredNorm();
    };
    const Real expected = 1 + std::pow(wdt, 4) / 4;
    for (int n = 0; n < 50; ++n) {
      const Real q0 = Q();
      sim->step();
      ASSERT_NEAR(Q() / q0 / expected, 1, 1e-6) << "w dt = " << wdt << " step " << n;
    }
  }
}

TEST(Stability, LinearBoundsMatchTheory) {
  const Real w = 1000;
  // Undamped: Verlet 2/w, RK4 2 sqrt(2)/w, RK2 unstable at any step.
  EXPECT_NEAR(integrate::critical_step(Scheme::Verlet, {w, 0, 0}) * w / 2, 1, 1e-6);
  EXPECT_NEAR(integrate::critical_step(Scheme::RK4, {w, 0, 0}) * w / (2 * std::sqrt(2.0)), 1, 1e-6);
  EXPECT_EQ(integrate::critical_step(Scheme::RK2, {w, 0, 0}), 0);
  // RK2 amplification: sqrt(1 + (w dt)^4 / 4).
  for (Real y : {0.01, 0.1, 0.5, 1.0})
    EXPECT_NEAR(integrate::amplification(Scheme::RK2, {w, 0, 0}, y / w), std::sqrt(1 + std::pow(y, 4) / 4), 1e-12);
  // Damped mode: the amplification is |R(lambda h)|, R(z) = 1 + z + z^2/2 (RK2) and the
  // quartic Taylor polynomial (RK4), lambda = -g/2 + i sqrt(w^2 - g^2/4).
  for (Real g : {10.0, 200.0, 600.0})
    for (Real y : {0.1, 0.8, 1.5}) {
      const std::complex<Real> z = std::complex<Real>(-g / 2, std::sqrt(w * w - g * g / 4)) * (y / w);
      const Real r2 = std::abs(1.0 + z + z * z / 2.0);
      const Real r4 = std::abs(1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0);
      EXPECT_NEAR(integrate::amplification(Scheme::RK2, {w, g / 2, g / 2}, y / w), r2, 1e-12);
      EXPECT_NEAR(integrate::amplification(Scheme::RK4, {w, g, 0}, y / w), r4, 1e-12);
    }
  // A dashpot makes RK2 conditionally stable.
  EXPECT_GT(integrate::critical_step(Scheme::RK2, {w, 0, 2 * 0.1 * w}) * w, 0.5);
}

TEST(Stability, CriticalStepSeparatesBoundedFromGrowing) {
  // A ball resting on a floor contact, Verlet just below and just above 2/w: bounded vs
  // growing amplitude.
  const Real r = 0.01, k = 1e4, rho = 1000;
  const Real m = rho * grain_volume(3, r, 0), w = std::sqrt(k / m);
  for (Real f : {0.98, 1.02}) {
    auto sim = test::make_sim<3>(test::material(rho, k), f * 2 / w, Scheme::Verlet, "none", 9.81);
    sim->add_wall(test::floor_plane<3>(0));
    const Real y_eq = r - m * 9.81 / k, a = 0.05 * m * 9.81 / k;
    sim->add_particle(0, r, Vec<3>(0, y_eq + a, 0));
    sim->initialize();
    Real amp = 0;
    for (int n = 0; n < 400; ++n) {
      sim->step();
      amp = std::max(amp, std::abs(sim->store().x[0](1) - y_eq));
      if (amp > 100 * a) break;
    }
    if (f < 1) EXPECT_LT(amp, 20 * a) << "below the bound the amplitude stays bounded";
    else EXPECT_GT(amp, 20 * a) << "above the bound it grows";
  }
}

// Simulation::scan_state (the blow-up guard's pass, whose displacement the next step's
// rebuild test reuses) against the plain computation, on 2D and 3D grains with random
// velocities, and each non-finite component it must see: +-inf and NaN in x, v and w.
template <int D>
void check_scan() {
  auto sim = test::make_sim<D>(test::material(2500, 1e4, 0.5, 0, 0.3), 1e-6, Scheme::Verlet, "regularized");
  std::mt19937 rng(7);
  std::uniform_real_distribution<Real> u(-1, 1);
  for (int i = 0; i < 37; ++i) {  // not a multiple of a vector's lanes
    Vec<D> x, v;
    for (int c = 0; c < D; ++c) {
      x(c) = 0.1 * i + 0.01 * c;
      v(c) = u(rng);
    }
    sim->add_particle(0, 0.004, x, v);
  }
  sim->initialize();
  for (int k = 0; k < 3; ++k) sim->step();
  auto& s = sim->store();
  Real v2 = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) v2 = std::max(v2, s.v[i].squaredNorm());
  const auto scan = sim->scan_state();
  EXPECT_TRUE(scan.finite);
  EXPECT_EQ(scan.v2, v2);
  EXPECT_GT(v2, 0.5);
  const Real bad[3] = {std::numeric_limits<Real>::infinity(), -std::numeric_limits<Real>::infinity(),
                       std::numeric_limits<Real>::quiet_NaN()};
  for (const Real b : bad)
    for (int what = 0; what < 3; ++what) {
      const std::size_t i = s.n_owned - 2;
      Real* p = what == 0 ? &s.x[i](D - 1) : (what == 1 ? &s.v[i](0) : &s.w[i](0));
      const Real keep = *p;
      *p = b;
      EXPECT_FALSE(sim->scan_state().finite) << "value " << b << " in " << "xvw"[what];
      *p = keep;
    }
  EXPECT_TRUE(sim->scan_state().finite);
}

TEST(StateScan, MatchesThePlainPassAndSeesEveryNonFiniteComponent2D) { check_scan<2>(); }
TEST(StateScan, MatchesThePlainPassAndSeesEveryNonFiniteComponent3D) { check_scan<3>(); }
