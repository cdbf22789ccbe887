// The adaptive RK2 (integrator rk2_adaptive): it meets its tolerance on the analytic impact
// and sliding-to-rolling problems, lands exactly on requested times, rejects and redoes steps
// that fail the tolerance, and the case file reads its keys.
#include <gtest/gtest.h>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"
#include "helpers.hpp"

using namespace granula;
using integrate::Scheme;

namespace {

std::unique_ptr<sim::Simulation<3>> adaptive_sim(const particles::Material& m, Real dt0, Real tol, Real g = 0,
                                                 const std::string& friction = "none", Real v_eps = 1e-4) {
  auto sim = test::make_sim<3>(m, dt0, Scheme::RK2Adaptive, friction, g, v_eps);
  auto& o = const_cast<sim::SimOptions<3>&>(sim->options());
  o.error.atol = o.error.rtol = tol;
  return sim;
}

struct Impact {
  Real duration, restitution, peak;
  long long steps, rejected;
};

Impact impact(Real tol, Real zeta) {
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5;
  const Real m = rho * grain_volume(3, r, 0), tc = kPi * std::sqrt(m / k);
  auto sim = adaptive_sim(test::material(rho, k, 0, 0, zeta), tc / 10, tol);
  sim->add_wall(test::floor_plane<3>(0));
  sim->add_particle(0, r, Vec<3>(0, 1.2 * r, 0), Vec<3>(0, -v, 0));
  sim->initialize();
  Real t_on = -1, t_off = -1, prev = -0.2 * r, tprev = 0, peak = 0;
  while (t_off < 0 && sim->time() < 1) {
    sim->step();
    const Real o = r - sim->store().x[0](1), t = sim->time();
    if (t_on < 0 && prev <= 0 && o > 0) t_on = test::crossing(tprev, prev, t, o);
    if (t_on >= 0 && prev > 0 && o <= 0) t_off = test::crossing(tprev, prev, t, o);
    peak = std::max(peak, o);
    prev = o;
    tprev = t;
  }
  return {t_off - t_on, sim->store().v[0](1) / v, peak, sim->step_count(), sim->rejected_steps()};
}

}  // namespace

TEST(Adaptive, ImpactMeetsTolerance) {
  const Real r = 0.01, k = 1e5, m = 2500 * grain_volume(3, r, 0), v = 0.5;
  const Real tc = kPi * std::sqrt(m / k), dmax = v * std::sqrt(m / k);
  Real prev_err = 1;
  for (Real tol : {1e-4, 1e-6, 1e-8}) {
    const Impact a = impact(tol, 0);
    const Real err =
        std::max({std::abs(a.duration / tc - 1), std::abs(a.restitution - 1), std::abs(a.peak / dmax - 1)});
    // The local error per step is below tol (m, m/s); the relative error of the contact's
    // observables stays within 100 tol / v and falls with the tolerance.
    EXPECT_LT(err, 100 * tol / v + 1e-9) << "tol " << tol;
    EXPECT_LT(err, prev_err) << "tol " << tol;
    EXPECT_GT(a.rejected, 0) << "the contact onset rejects steps";
    prev_err = err;
  }
  const Real zeta = 0.3, e = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  EXPECT_NEAR(impact(1e-6, zeta).restitution / e, 1, 1e-3);
}

TEST(Adaptive, SlidingToRollingMeetsTolerance) {
  const Real r = 0.01, k = 1e6, rho = 2500, mu = 0.5, g = 9.81, v0 = 1;
  const Real m = rho * grain_volume(3, r, 0), t_exact = 2.0 / 7 * v0 / (mu * g);
  for (Real tol : {1e-5, 1e-7}) {
    auto sim = adaptive_sim(test::material(rho, k, mu), 1e-5, tol, g, "regularized", 1e-3);
    sim->add_wall(test::floor_plane<3>(0));
    sim->add_particle(0, r, Vec<3>(0, r - m * g / k, 0), Vec<3>(v0, 0, 0));
    sim->initialize();
    Real t_roll = -1, sprev = v0, tprev = 0;
    sim->set_stop_time(2 * t_exact);
    while (sim->time() < 2 * t_exact) {
      sim->step();
      const auto& s = sim->store();
      const Real slip = s.v[0](0) + r * s.w[0](2);
      if (t_roll < 0 && slip < 0.01 * v0) t_roll = tprev + (sim->time() - tprev) * (sprev - 0.01 * v0) / (sprev - slip);
      sprev = slip;
      tprev = sim->time();
    }
    EXPECT_EQ(sim->time(), 2 * t_exact) << "lands on the stop time";
    EXPECT_NEAR(sim->store().v[0](0) / (5.0 / 7 * v0), 1, 1000 * tol) << "tol " << tol;
    EXPECT_NEAR(t_roll / (0.99 * t_exact), 1, 1000 * tol + 1e-3) << "tol " << tol;
  }
}

TEST(Adaptive, FramesLandOnExactTimes) {
  auto sim = adaptive_sim(test::material(2500, 1e5, 0, 0, 0.3), 3.7e-5, 1e-6, 9.81);
  sim->add_wall(test::floor_plane<3>(0));
  sim->add_particle(0, 0.01, Vec<3>(0, 0.03, 0));
  sim->initialize();
  const double every = 0.0013;
  for (int j = 1; j <= 60; ++j) {
    const double tf = j * every;
    sim->set_stop_time(tf);
    while (sim->time() < tf) {
      sim->step();
      ASSERT_LE(sim->time(), tf) << "a step crossed the frame time";
    }
    ASSERT_EQ(sim->time(), tf) << "frame " << j;
  }
  EXPECT_GT(sim->step_count(), 60);
}

TEST(Adaptive, CaseFileKeys) {
  const std::string base = "[simulation]\ndimension = 2\ndt = 1e-5\nduration = 0.1\n";
  const std::string rest =
      "[[material]]\ndensity = 1000.0\nstiffness = 1e4\n[[particles]]\npositions = [[0.0, 0.1]]\nradius = 0.01\n";
  const auto c =
      io::parse_case_string(base + "integrator = \"rk2_adaptive\"\ntolerance = 1e-6\ndt_max = 1e-4\n" + rest, "t");
  EXPECT_EQ(c.integrator, "rk2_adaptive");
  EXPECT_EQ(c.tolerance, 1e-6);
  EXPECT_EQ(c.dt_max, 1e-4);
  EXPECT_EQ(integrate::parse_scheme(c.integrator), Scheme::RK2Adaptive);
  EXPECT_THROW(io::parse_case_string(base + "tolerance = 1e-6\n" + rest, "t"), InputError);
}
