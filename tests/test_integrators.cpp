// Integrators against exact solutions: free fall, free decay under viscosity, the observed
// order on a resting contact (a harmonic oscillator), RK2's amplification on an undamped
// contact, and the stability bounds of the linear analysis.
#include <gtest/gtest.h>

#include <bit>
#include <complex>
#include <cstdint>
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
    if (f < 1)
      EXPECT_LT(amp, 20 * a) << "below the bound the amplitude stays bounded";
    else
      EXPECT_GT(amp, 20 * a) << "above the bound it grows";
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
      EXPECT_FALSE(sim->scan_state().finite) << "value " << b << " in "
                                             << "xvw"[what];
      *p = keep;
    }
  EXPECT_TRUE(sim->scan_state().finite);
}

TEST(StateScan, MatchesThePlainPassAndSeesEveryNonFiniteComponent2D) { check_scan<2>(); }
TEST(StateScan, MatchesThePlainPassAndSeesEveryNonFiniteComponent3D) { check_scan<3>(); }

// integrate::StepMaxima: RK2 and velocity Verlet without clumps form the state's maxima in
// their own passes (AVX-512), and the first scan_state after the step takes them instead of
// its pass: they must be the pass's bits (x, v, w, the speed and the displacement since the
// lists were built), in 2D and 3D, with and without viscosity, with grains in whole eights and
// after them (37, 203), and see a non-finite velocity (then x is not finite either) or spin the
// step carries, in an eight and after the last.
namespace {
template <int D>
std::unique_ptr<sim::Simulation<D>> scan_scene(Scheme sc, int n, bool contacts = true, Real eta = 0,
                                               simd::Isa isa = simd::detected()) {
  auto sim = test::make_sim<D>(test::material(2500, 1e4, 0.5, eta, 0.3), 1e-6, sc, "regularized", 9.81, 1e-4, true,
                               false, isa);
  std::mt19937 rng(11);
  std::uniform_real_distribution<Real> u(-1, 1);
  for (int i = 0; i < n; ++i) {
    // Pairs in contact (overlap 0.8 mm: the forces and torques are not zero) along a line;
    // without contacts 2 cm apart (a spin that is not finite then stays in w alone).
    Vec<D> x, v;
    x(0) = 0.02 * (i / 2) + (contacts ? 0.0072 : 0.01) * (i % 2);
    x(1) = 0.001 * (i % 3);
    if constexpr (D == 3) x(2) = 0.0005 * (i % 5);
    for (int c = 0; c < D; ++c) v(c) = u(rng);
    Ang<D> w;
    for (int c = 0; c < kAngDim<D>; ++c) w(c) = 10 * u(rng);
    sim->add_particle(0, 0.004, x, v, w);
  }
  sim->initialize();
  return sim;
}
bool fused_here() { return simd::detected() == simd::Isa::Avx512; }

template <int D>
void check_maxima() {
  for (Real eta : {0.0, 0.5})
    for (Scheme sc : {Scheme::Verlet, Scheme::RK2})
      for (int n : {37, 203}) {
        auto sim = scan_scene<D>(sc, n, true, eta);
        const std::string what =
            std::string(integrate::scheme_name(sc)) + " n " + std::to_string(n) + " eta " + std::to_string(eta);
        for (int k = 0; k < 20; ++k) {
          sim->step();
          const auto a = sim->scan_state();  // the step's maxima where it formed them
          const auto b = sim->scan_state();  // the pass (taken once: now its own)
          EXPECT_EQ(a.from_step, fused_here()) << what;
          EXPECT_FALSE(b.from_step);
          EXPECT_TRUE(a.finite && b.finite);
          EXPECT_EQ(std::bit_cast<std::uint64_t>(a.v2), std::bit_cast<std::uint64_t>(b.v2)) << what << " step " << k;
          EXPECT_EQ(std::bit_cast<std::uint64_t>(a.d2), std::bit_cast<std::uint64_t>(b.d2)) << what << " step " << k;
          if (k == 19) {
            EXPECT_GT(a.v2, 0.5);
            EXPECT_GT(a.d2, 0);
          }
        }
        // The mutable store drops them (whatever the caller changed).
        sim->step();
        sim->store();
        EXPECT_FALSE(sim->scan_state().from_step);
      }
}

template <int D>
void check_non_finite() {
  const Real bad[3] = {std::numeric_limits<Real>::infinity(), -std::numeric_limits<Real>::infinity(),
                       std::numeric_limits<Real>::quiet_NaN()};
  for (Scheme sc : {Scheme::Verlet, Scheme::RK2})
    for (const std::size_t i : {std::size_t{5}, std::size_t{35}})  // in the first eight; after the last (37)
      for (const Real v : bad)
        for (int what = 0; what < 2; ++what) {
          auto sim = scan_scene<D>(sc, 37, false);
          sim->step();
          auto& s = sim->store();
          *(what == 0 ? &s.v[i](0) : &s.w[i](0)) = v;
          sim->step();
          const auto a = sim->scan_state();
          EXPECT_TRUE(a.from_step);
          EXPECT_FALSE(a.finite) << integrate::scheme_name(sc) << " grain " << i << " value " << v << " in "
                                 << "vw"[what];
          EXPECT_FALSE(sim->scan_state().finite);  // (the pass agrees)
        }
}

// The AVX-512 passes against the scalar loops they replace (the ISA capped at AVX2): the same
// trajectory bit for bit, RK2 and Verlet, with and without viscosity, grains in contact with
// friction and rotation.
template <int D>
void check_trajectory() {
  for (Real eta : {0.0, 0.5})
    for (Scheme sc : {Scheme::Verlet, Scheme::RK2}) {
      auto a = scan_scene<D>(sc, 203, true, eta, simd::Isa::Avx512);
      a->run_steps(300);
      auto b = scan_scene<D>(sc, 203, true, eta, simd::Isa::Avx2);
      b->run_steps(300);
      const auto& sa = a->store();
      const auto& sb = b->store();
      ASSERT_EQ(sa.n_owned, sb.n_owned);
      for (std::size_t i = 0; i < sa.n_owned; ++i) {
        for (int c = 0; c < D; ++c) {
          EXPECT_EQ(std::bit_cast<std::uint64_t>(sa.x[i](c)), std::bit_cast<std::uint64_t>(sb.x[i](c))) << i;
          EXPECT_EQ(std::bit_cast<std::uint64_t>(sa.v[i](c)), std::bit_cast<std::uint64_t>(sb.v[i](c))) << i;
        }
        for (int c = 0; c < kAngDim<D>; ++c)
          EXPECT_EQ(std::bit_cast<std::uint64_t>(sa.w[i](c)), std::bit_cast<std::uint64_t>(sb.w[i](c))) << i;
      }
      EXPECT_GT(a->max_overlap_ratio(), 0.05);  // (in contact to the end)
    }
}
}  // namespace

TEST(StepMaxima, AreTheScanPassBitForBit2D) { check_maxima<2>(); }
TEST(StepMaxima, AreTheScanPassBitForBit3D) { check_maxima<3>(); }
TEST(StepMaxima, SeeEveryNonFiniteComponentTheStepCarries2D) {
  if (!fused_here()) GTEST_SKIP() << "the passes form no maxima without AVX-512";
  check_non_finite<2>();
}
TEST(StepMaxima, SeeEveryNonFiniteComponentTheStepCarries3D) {
  if (!fused_here()) GTEST_SKIP() << "the passes form no maxima without AVX-512";
  check_non_finite<3>();
}
TEST(StepMaxima, PassesGiveTheScalarLoopsTrajectory2D) {
  if (!simd::cpu_has_avx512()) GTEST_SKIP() << "no AVX-512 on this CPU";
  check_trajectory<2>();
}
TEST(StepMaxima, PassesGiveTheScalarLoopsTrajectory3D) {
  if (!simd::cpu_has_avx512()) GTEST_SKIP() << "no AVX-512 on this CPU";
  check_trajectory<3>();
}
