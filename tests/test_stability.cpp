// The largest stable step found by bisection on actual runs (bench/stability_probe.hpp) of a
// single loaded contact matches the linear theory (integrate::critical_step) within 5 %, and
// the mode Simulation::stiffest_mode reports for it (what `granula check` prints) is that
// contact's; a dense bed's network mode is stiffer than one contact's.
#include <gtest/gtest.h>

#include <complex>
#include <cstdio>

#include "../bench/stability_probe.hpp"

using namespace granula;
using integrate::Scheme;

namespace {
void check_pair(Real zeta, Scheme s) {
  const auto sc = bench::resting_contact(zeta);
  auto sim = sc.make(s, 1e-9);
  sim->initialize();
  const integrate::Mode m = sim->stiffest_mode();
  const Real r = 0.01, k = 1e4, mass = 1000 * grain_volume(3, r, 0);
  EXPECT_NEAR(m.omega / std::sqrt(k / mass), 1, 1e-3) << "one grain on a wall: m_eff = m";
  const Real theory = integrate::critical_step(s, m);
  ASSERT_GT(theory, 0);
  const Real found = bench::bisect_step(sc, s, theory, 0.01);
  std::printf("[ measured ] %s zeta %.1f: bisection %.4e s, theory %.4e s, ratio %.4f\n", integrate::scheme_name(s),
              zeta, found, theory, found / theory);
  EXPECT_NEAR(found / theory, 1, 0.05) << integrate::scheme_name(s) << " zeta " << zeta;
}
}  // namespace

TEST(StabilityRuns, UndampedPairVerlet) { check_pair(0, Scheme::Verlet); }
TEST(StabilityRuns, UndampedPairRk4) { check_pair(0, Scheme::RK4); }
TEST(StabilityRuns, DampedPairRk2) { check_pair(0.2, Scheme::RK2); }
TEST(StabilityRuns, DampedPairVerlet) { check_pair(0.2, Scheme::Verlet); }
TEST(StabilityRuns, DampedPairRk4) { check_pair(0.2, Scheme::RK4); }

TEST(StabilityRuns, DenseBedModeIsStifferThanOneContact) {
  const auto sc = bench::dense_bed(6, 0);
  auto sim = sc.make(Scheme::Verlet, 1e-9);
  sim->initialize();
  const Real m = 1000 * grain_volume(2, 0.005, 0), w_pair = std::sqrt(2 * 1e4 / m);
  const Real ratio = sim->stiffest_mode().omega / w_pair;
  // hexagonal packing: omega_max^2 = 6 k/m against the pair's 2 k/m (a finite patch: less)
  EXPECT_GT(ratio, 1.4);
  EXPECT_LT(ratio, std::sqrt(3.0) * 1.001);
}

// A damped dense bed, whose top network mode is damped more than one contact (the dashpots are
// stiffness-proportional: gd = 2 zeta omega_top^2 / omega_pair): from rest, Verlet's runs turn
// unstable at the theory's step for that mode (from the scene's violent start the growing mode
// saturated at a small amplitude and the runs passed beyond it: 1.37 x here, 1.28 x on the
// 10 x 10 bed; bench/README.md).
TEST(StabilityRuns, DampedDenseBedFromRestVerlet) {
  const auto sc = bench::dense_bed(6, 0.2);
  auto sim = sc.make(Scheme::Verlet, 1e-9);
  sim->initialize();
  const integrate::Mode m = sim->stiffest_mode();
  EXPECT_GT(m.gd, 1.3 * 2 * 0.2 * m.omega) << "the network mode's damping ratio exceeds the pairs'";
  const Real theory = integrate::critical_step(Scheme::Verlet, m);
  const Real found = bench::bisect_step(sc, Scheme::Verlet, theory, 0.01);
  std::printf("[ measured ] verlet damped dense bed 6x6 from rest: bisection %.4e s, theory %.4e s, ratio %.4f\n",
              found, theory, found / theory);
  EXPECT_NEAR(found / theory, 1, 0.05);
}

// integrate::impact_rebound_energy (what `granula check` prints for an impact) against the
// code's own run of the 10 m/s impact (bench/stability_probe.hpp: the contact starts at a step
// point, phase 0), and its order at small steps. Measured (Verlet, phase 0): 1.5535, 1.0783,
// 2.4336 at w dt = 1.2, 1.4, 1.6, the runs' final kinetic energy over the initial alike.
TEST(StabilityRuns, ImpactReboundEnergyMatchesTheRuns) {
  const auto sc = bench::hard_impact(0);
  const Real w = 2 * kPi / sc.period;
  for (const Real wdt : {1.2, 1.4, 1.6}) {
    auto sim = sc.make(Scheme::Verlet, wdt / w);
    sim->initialize();
    const long long n = static_cast<long long>(std::ceil(sc.periods * sc.period / (wdt / w)));
    sim->run_steps(n);
    const Real run = sim->kinetic_energy() / sc.energy,
               model = integrate::impact_rebound_energy(Scheme::Verlet, wdt, 1);
    std::printf("[ measured ] verlet impact at w dt %.1f: rebound energy run %.5f, model %.5f\n", wdt, run, model);
    EXPECT_NEAR(run / model, 1, 1e-6);
  }
  for (const Scheme s : {Scheme::RK2, Scheme::Verlet, Scheme::RK4}) {
    const Real e1 = integrate::impact_rebound_energy(s, 0.1) - 1, e2 = integrate::impact_rebound_energy(s, 0.05) - 1;
    std::printf("[ measured ] %s impact rebound energy - 1, worst of 16 phases: %.3e (w dt 0.1), %.3e (0.05)\n",
                integrate::scheme_name(s), e1, e2);
    EXPECT_LT(std::abs(e1), 5e-3);
    EXPECT_GT(std::abs(e1) / std::abs(e2), 3.0) << integrate::scheme_name(s) << ": second order (4) or better";
  }
}

// The elastic energy the dense-bed criterion uses: its value on a known configuration, and
// kinetic + elastic energy conserved by an undamped, frictionless collision (small steps).
TEST(ElasticEnergy, TwoOverlappingBallsAndAWall) {
  const Real r = 0.01, k = 1e4, d1 = 1e-4, d2 = 3e-5;
  auto sim = bench::make_sim<3>(bench::material(1000, k), 1e-6, Scheme::Verlet);
  sim->add_wall(bench::plane<3>(1, 0, 1));
  sim->add_particle(0, r, Vec<3>(0, r - d2, 0));
  sim->add_particle(0, r, Vec<3>(2 * r - d1, r - d2, 0));
  sim->initialize();
  EXPECT_NEAR(sim->elastic_energy(), 0.5 * k * (d1 * d1 + 2 * d2 * d2), 1e-12 * 0.5 * k * d1 * d1);
}

TEST(ElasticEnergy, KineticPlusElasticConservedInAnUndampedCollision) {
  const Real r = 0.01, k = 1e4, v = 0.5, m = 1000 * grain_volume(3, r, 0);
  const Real tc = kPi / std::sqrt(k / (m / 2));
  auto sim = bench::make_sim<3>(bench::material(1000, k), tc / 400, Scheme::Verlet);
  sim->add_particle(0, r, Vec<3>(0, 0, 0), Vec<3>(v, 0, 0));
  sim->add_particle(0, r, Vec<3>(2 * r + 1e-6, 0, 0), Vec<3>(-v, 0, 0));
  sim->initialize();
  const Real e0 = sim->kinetic_energy() + sim->elastic_energy();
  Real dev = 0, pe_max = 0;
  for (int s = 0; s < 500; ++s) {
    sim->step();
    const Real pe = sim->elastic_energy();
    pe_max = std::max(pe_max, pe);
    dev = std::max(dev, std::abs(sim->kinetic_energy() + pe - e0) / e0);
  }
  EXPECT_GT(pe_max, 0.9 * e0) << "at the turning point nearly all of the energy is elastic";
  EXPECT_LT(dev, 1e-4) << "Verlet at 400 steps per contact: energy error O((w dt)^2)";
}

TEST(StepMatch, Rk2AgainstClosedForm) {
  // RK2's one-step factor is R(z) = 1 + z + z^2 / 2, so the matched mode z' solves
  // R(z') = exp(z): z' = -1 + sqrt(2 exp(z) - 1), k' / k = |z'|^2 / s^2 and
  // c' / sqrt(k m) = -2 Re z' / s (omega = 1, s = dt omega). match_step finds it by Newton on
  // the map's characteristic polynomial; the two must agree.
  for (const Real zeta : {0.0, 0.1, 0.3, 0.5, 0.9})
    for (const Real s : {0.01, 0.0726, 0.3, 0.6}) {
      const std::complex<Real> z = s * std::complex<Real>(-zeta, std::sqrt(1 - zeta * zeta));
      const std::complex<Real> zp = -1.0 + std::sqrt(2.0 * std::exp(z) - 1.0);
      Real kf = 1, g = 2 * zeta;
      ASSERT_TRUE(integrate::match_step(integrate::Scheme::RK2, s, zeta, kf, g)) << zeta << " " << s;
      EXPECT_NEAR(kf, std::norm(zp) / (s * s), 1e-9) << "zeta " << zeta << " s " << s;
      EXPECT_NEAR(g, -2 * zp.real() / s, 1e-9) << "zeta " << zeta << " s " << s;
    }
}

TEST(StepMatch, MatchedVerletMapHasTheExactEigenvalues) {
  // Verlet's map carries the force (a 3 x 3 map): the matched parameters give it the exact
  // pair exp(s lambda+-) among its eigenvalues, the third one (the stored force's) small.
  for (const Real zeta : {0.0, 0.2, 0.5})
    for (const Real s : {0.05, 0.2}) {
      Real kf = 1, g = 2 * zeta;
      ASSERT_TRUE(integrate::match_step(integrate::Scheme::Verlet, s, zeta, kf, g));
      integrate::Mode m;
      m.omega = std::sqrt(kf);
      m.gd = g;
      // The spectral radius of the matched map is the exact decay per step.
      EXPECT_NEAR(integrate::amplification(integrate::Scheme::Verlet, m, s), std::exp(-zeta * s), 1e-12)
          << "zeta " << zeta << " s " << s;
    }
}
