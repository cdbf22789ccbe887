// Sliding to rolling on a floor (v0 = 1 m/s, mu = 0.5, no viscosity): the final speed is
// 5/7 v0 for a ball and 2/3 v0 for a disk, reached at 2 v0 / (7 mu g) and v0 / (3 mu g).
#include <gtest/gtest.h>

#include <cstdio>

#include "helpers.hpp"

using namespace granula;

namespace {

struct Rolling {
  Real t_roll = -1;  ///< first time the contact point slip falls below 1 % of v0
  Real v_final = 0;
};

template <int D>
Rolling slide(const std::string& friction) {
  const Real r = 0.01, k = 1e6, rho = 2500, mu = 0.5, g = 9.81, v0 = 1, dt = 1e-5;
  const Real m = rho * grain_volume(D, r, 0);
  auto sim = test::make_sim<D>(test::material(rho, k, mu), dt, integrate::Scheme::RK2, friction, g, 1e-3);
  sim->add_wall(test::floor_plane<D>(0));
  Vec<D> x = Vec<D>::Zero(), v = Vec<D>::Zero();
  x(1) = r - m * g / k;  // at rest on the floor (static overlap)
  v(0) = v0;
  sim->add_particle(0, r, x, v);
  sim->initialize();
  Rolling out;
  const Real t_exact = (D == 3 ? 2.0 / 7 : 1.0 / 3) * v0 / (mu * g);
  while (sim->time() < 2.5 * t_exact) {
    sim->step();
    const auto& s = sim->store();
    // Slip of the contact point: v + w x (-r e_y), whose x component is v_x + r w_z in 2D and 3D.
    const Real slip = s.v[0](0) + r * s.w[0](kAngDim<D> - 1);
    if (out.t_roll < 0 && slip < 0.01 * v0) out.t_roll = sim->time();
  }
  out.v_final = sim->store().v[0](0);
  return out;
}

template <int D>
void check(const std::string& friction) {
  const Real v0 = 1, mu = 0.5, g = 9.81;
  const Real frac = D == 3 ? 5.0 / 7 : 2.0 / 3;
  const Real t_exact = (D == 3 ? 2.0 / 7 : 1.0 / 3) * v0 / (mu * g);
  // The slip falls linearly to zero at t_exact, so it passes 1 % of v0 at 0.99 t_exact.
  const Real t_1pct = t_exact * (1 - 0.01);
  const Rolling r = slide<D>(friction);
  std::printf("[ measured ] %s %s: final speed %+.2e, time to roll %+.2e (relative errors)\n", D == 3 ? "ball" : "disk",
              friction.c_str(), r.v_final / (frac * v0) - 1, r.t_roll / t_1pct - 1);
  EXPECT_NEAR(r.v_final / (frac * v0), 1, 5e-3) << friction;
  EXPECT_NEAR(r.t_roll / t_1pct, 1, 2e-2) << friction;
}

}  // namespace

TEST(Rolling, BallRegularized) { check<3>("regularized"); }
TEST(Rolling, BallExact) { check<3>("exact"); }
TEST(Rolling, DiskRegularized) { check<2>("regularized"); }
TEST(Rolling, DiskExact) { check<2>("exact"); }
