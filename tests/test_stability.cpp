// The largest stable step found by bisection on actual runs (bench/stability_probe.hpp) of a
// single loaded contact matches the linear theory (integrate::critical_step) within 5 %, and
// the mode Simulation::stiffest_mode reports for it (what `granula check` prints) is that
// contact's; a dense bed's network mode is stiffer than one contact's.
#include <gtest/gtest.h>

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
  std::printf("[ measured ] %s zeta %.1f: bisection %.4e s, theory %.4e s, ratio %.4f\n", integrate::scheme_name(s), zeta,
              found, theory, found / theory);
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
