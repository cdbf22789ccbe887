// Normal impacts against analytic values: contact duration pi sqrt(m*/k), peak overlap
// v sqrt(m*/k), restitution 1 (undamped) and exp(-zeta pi / sqrt(1 - zeta^2)) with a dashpot.
#include <gtest/gtest.h>

#include <cstdio>

#include "helpers.hpp"

using namespace granula;

namespace {

struct ImpactResult {
  Real duration = 0, peak = 0, restitution = 0, meff = 0;
};

/// Two equal grains (or one grain and a wall) approaching at relative speed v.
template <int D>
ImpactResult impact(bool wall, Real zeta, integrate::Scheme scheme = integrate::Scheme::RK2,
                    Real steps_per_contact = 50, Real phase = 0, bool resolve = true, bool match = false) {
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5;
  const Real m = rho * grain_volume(D, r, 0);
  const Real meff = wall ? m : m / 2;
  const Real tc = kPi * std::sqrt(meff / k) / std::sqrt(1 - zeta * zeta);
  const Real dt = tc / steps_per_contact;
  auto sim = test::make_sim<D>(test::material(rho, k, 0, 0, zeta), dt, scheme, "none", 0, 1e-4, resolve, match);
  const Real gap = 0.2 * r + phase * v * dt;  // phase in [0, 1): where in a step the contact starts
  Vec<D> x0 = Vec<D>::Zero(), ux = Vec<D>::Zero();
  ux(1) = 1;  // along y
  if (wall) {
    sim->add_wall(test::floor_plane<D>(0));
    sim->add_particle(0, r, x0 + ux * (r + gap), -v * ux);
  } else {
    sim->add_particle(0, r, x0, 0.5 * v * ux);
    sim->add_particle(0, r, x0 + ux * (2 * r + gap), -0.5 * v * ux);
  }
  sim->initialize();
  auto overlap = [&]() {
    const auto& s = sim->store();
    if (wall) return r - s.x[0](1);
    return 2 * r - (s.x[1] - s.x[0]).norm();
  };
  auto rel_speed = [&]() {
    const auto& s = sim->store();
    if (wall) return s.v[0](1);
    // the store may be reordered: use ids
    const int a = s.id[0] == 0 ? 0 : 1, b = 1 - a;
    return (s.v[b] - s.v[a]).dot((s.x[b] - s.x[a]).normalized());
  };
  ImpactResult res;
  res.meff = meff;
  Real t_on = -1, t_off = -1, prev = overlap(), tprev = 0;
  while (t_off < 0 && sim->time() < 100 * tc) {
    sim->step();
    const Real o = overlap(), t = sim->time();
    if (t_on < 0 && prev <= 0 && o > 0) t_on = test::crossing(tprev, prev, t, o);
    if (t_on >= 0 && prev > 0 && o <= 0) t_off = test::crossing(tprev, prev, t, o);
    res.peak = std::max(res.peak, o);
    prev = o;
    tprev = t;
  }
  sim->run_steps(5);
  res.duration = t_off - t_on;
  res.restitution = std::abs(rel_speed()) / v;
  return res;
}

template <int D>
void check_elastic(bool wall) {
  const auto r = impact<D>(wall, 0);
  const Real k = 1e5, v = 0.5;
  const Real tc = kPi * std::sqrt(r.meff / k), dmax = v * std::sqrt(r.meff / k);
  std::printf("[ measured ] %dD %s elastic: duration %+.2e, peak overlap %+.2e, restitution %+.2e (relative errors)\n",
              D, wall ? "wall" : "pair", r.duration / tc - 1, r.peak / dmax - 1, r.restitution - 1);
  EXPECT_NEAR(r.duration / tc, 1, 5e-3) << "contact duration";
  EXPECT_NEAR(r.peak / dmax, 1, 5e-3) << "peak overlap";
  EXPECT_NEAR(r.restitution, 1, 1e-3) << "restitution";
}

template <int D>
void check_damped(bool wall, Real zeta) {
  const auto r = impact<D>(wall, zeta);
  const Real e = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  std::printf("[ measured ] %dD %s zeta %.1f: restitution %.5f vs %.5f (%+.2e)\n", D, wall ? "wall" : "pair", zeta,
              r.restitution, e, r.restitution / e - 1);
  EXPECT_NEAR(r.restitution / e, 1, 1e-2) << "zeta " << zeta;
}

/// Restitution over `phases` onset phases (the contact starting at every fraction of a step):
/// the largest relative error against exp(-zeta pi / sqrt(1 - zeta^2)).
struct PhaseErrors {
  Real worst = 0;   ///< largest |error| (signed)
  Real spread = 0;  ///< max - min over the phases: the onset's share
};

template <int D>
PhaseErrors restitution_over_phases(bool wall, Real zeta, integrate::Scheme scheme, bool resolve, int phases = 16,
                                    Real spc = 50, bool match = false) {
  const Real e = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  PhaseErrors r;
  Real lo = 1e300, hi = -1e300;
  for (int p = 0; p < phases; ++p) {
    const Real err =
        impact<D>(wall, zeta, scheme, spc, static_cast<Real>(p) / phases, resolve, match).restitution / e - 1;
    if (std::abs(err) > std::abs(r.worst)) r.worst = err;
    lo = std::min(lo, err);
    hi = std::max(hi, err);
  }
  r.spread = hi - lo;
  return r;
}
template <int D>
Real worst_restitution(bool wall, Real zeta, integrate::Scheme scheme, bool resolve, int phases = 16, Real spc = 50) {
  return restitution_over_phases<D>(wall, zeta, scheme, resolve, phases, spc).worst;
}

}  // namespace

TEST(Impact, DampedRestitutionOverAllOnsetPhases) {
  // Issue 7 item 5: with the onset and exit resolved inside the step, the restitution of a
  // dashpot pair at 50 steps per contact hardly depends on where in the step the contact
  // starts (spread over 16 phases below 5e-4; plain sampling: up to 7e-2). What remains is
  // the integrator's own second-order error on the damped oscillation, nearly the same for
  // every phase: RK2 -3.5e-4 (zeta 0.1) to -1.9e-3 (zeta 0.5), Verlet about 2.5x RK2's.
  for (const auto scheme : {integrate::Scheme::RK2, integrate::Scheme::Verlet})
    for (const bool wall : {false, true})
      for (const Real zeta : {0.1, 0.2, 0.3, 0.5}) {
        const auto res = restitution_over_phases<3>(wall, zeta, scheme, true);
        const auto smp = restitution_over_phases<3>(wall, zeta, scheme, false);
        std::printf(
            "[ measured ] %-6s %-9s zeta %.1f, 16 onset phases: restitution error resolved worst %+.2e spread "
            "%.1e | sampled worst %+.2e spread %.1e\n",
            integrate::scheme_name(scheme), wall ? "ball-wall" : "ball pair", zeta, res.worst, res.spread, smp.worst,
            smp.spread);
        const bool rk2 = scheme == integrate::Scheme::RK2;
        EXPECT_LT(res.spread, 5e-4) << "zeta " << zeta << (wall ? " wall" : " pair");
        EXPECT_LT(std::abs(res.worst), rk2 ? 2e-3 : 5e-3) << "zeta " << zeta;
      }
}

TEST(Impact, ResolvedOnsetRestoresSecondOrder) {
  // The worst restitution error over onset phases, at 25, 50 and 100 steps per contact: the
  // observed order of the resolved scheme (RK2, zeta 0.3, ball pair).
  Real prev = 0;
  for (const Real spc : {25.0, 50.0, 100.0}) {
    const Real err = std::abs(worst_restitution<3>(false, 0.3, integrate::Scheme::RK2, true, 16, spc));
    const Real smp = std::abs(worst_restitution<3>(false, 0.3, integrate::Scheme::RK2, false, 16, spc));
    std::printf("[ measured ] rk2 pair zeta 0.3, %3.0f steps/contact: worst error resolved %.3e, sampled %.3e%s\n", spc,
                err, smp, prev > 0 ? (" (resolved order " + std::to_string(std::log2(prev / err)) + ")").c_str() : "");
    if (prev > 0) {
      EXPECT_GT(std::log2(prev / err), 1.8) << spc << " steps per contact";
    }
    prev = err;
  }
}

TEST(Impact, StepMatchedRestitution) {
  // [contact] match_step: the spring and dashpot adjusted so that the integrator's step is
  // exact on an isolated linear contact (integrate::match_step). The bulk of the contact then
  // adds no error; with RK2 the steps in which it starts or ends take the dashpot's impulse
  // exactly from the overlaps at their two ends (ForceInput::x0), so what remains is third
  // order. Verlet's dashpot near the onset and exit is the Stormer (hat) mean at a rate
  // corrected for the onset's kink (ForceInput::hat); with the box window of the other schemes
  // instead it was off by O(zeta^2 (h w)^2) at every onset phase (the predicted velocity, a
  // BDF2 stencil over the kink): -1.3e-3 at zeta 0.5.
  // Measured at 50 steps per contact over 16 phases (worst of pair and wall): rk2 zeta 0
  // -3.8e-6, 0.1 +2.5e-5, 0.2 +5.3e-5, 0.3 +8.5e-5, 0.4 +1.25e-4, 0.5 +2.0e-4 (unmatched
  // -1.5e-4 .. -1.9e-3); verlet 0: 2e-9, 0.1 +1.3e-5, 0.2 +2.1e-5, 0.3 +2.1e-5, 0.4 -3.5e-5,
  // 0.5 -1.31e-4 (unmatched up to -4.9e-3; the box window: -3.4e-5, -1.5e-4, -3.7e-4,
  // -7.4e-4, -1.3e-3).
  for (const auto scheme : {integrate::Scheme::RK2, integrate::Scheme::Verlet})
    for (const bool wall : {false, true})
      for (const Real zeta : {0.0, 0.1, 0.2, 0.3, 0.4, 0.5}) {
        const auto res = restitution_over_phases<3>(wall, zeta, scheme, true, 16, 50, true);
        const auto un = restitution_over_phases<3>(wall, zeta, scheme, true, 16, 50, false);
        const bool rk2 = scheme == integrate::Scheme::RK2;
        std::printf(
            "[ measured ] %-6s %-9s zeta %.1f, 50 steps/contact, 16 phases: restitution error matched worst "
            "%+.2e spread %.1e | unmatched worst %+.2e\n",
            rk2 ? "rk2" : "verlet", wall ? "ball-wall" : "ball pair", zeta, res.worst, res.spread, un.worst);
        const Real tol = zeta == 0 ? (rk2 ? 1e-5 : 1e-7) : 3e-4;
        EXPECT_LT(std::abs(res.worst), tol) << "zeta " << zeta << (wall ? " wall" : " pair");
        EXPECT_LT(std::abs(res.worst), std::abs(un.worst)) << "zeta " << zeta;
      }
}

TEST(Impact, StepMatchedOrder) {
  // The matched scheme stays (at least) second order on the impact (the factors are
  // 1 + O(h^2)); with RK2's exact onset impulse it is third: 6.9e-4, 8.5e-5, 1.0e-5.
  Real prev = 0;
  for (const Real spc : {25.0, 50.0, 100.0}) {
    const Real err =
        std::abs(restitution_over_phases<3>(false, 0.3, integrate::Scheme::RK2, true, 16, spc, true).worst);
    std::printf("[ measured ] rk2 matched pair zeta 0.3, %3.0f steps/contact: worst error %.3e\n", spc, err);
    if (prev > 0) {
      EXPECT_GT(std::log2(prev / err), 1.8) << spc << " steps per contact";
    }
    prev = err;
  }
}

TEST(Impact, StepMatchedVerletOrder) {
  // Verlet under step matching with the hat-weighted onset (ForceInput::hat): third order on
  // the damped impact, ball-wall zeta 0.5 (the worst case of StepMatchedRestitution), worst
  // over 16 phases: 9.5e-4, 1.3e-4, 1.7e-5 at 25, 50, 100 steps per contact (the box window:
  // 5.2e-3, 1.3e-3, 3.3e-4, second order).
  Real prev = 0;
  for (const Real spc : {25.0, 50.0, 100.0}) {
    const Real err =
        std::abs(restitution_over_phases<3>(true, 0.5, integrate::Scheme::Verlet, true, 16, spc, true).worst);
    std::printf("[ measured ] verlet matched ball-wall zeta 0.5, %3.0f steps/contact: worst error %.3e\n", spc, err);
    if (prev > 0) {
      EXPECT_GT(std::log2(prev / err), 2.5) << spc << " steps per contact";
    }
    prev = err;
  }
}

TEST(Impact, BallPairElastic) { check_elastic<3>(false); }
TEST(Impact, DiskPairElastic) { check_elastic<2>(false); }
TEST(Impact, BallWallElastic) { check_elastic<3>(true); }
TEST(Impact, DiskWallElastic) { check_elastic<2>(true); }
TEST(Impact, BallPairDamped) {
  check_damped<3>(false, 0.1);
  check_damped<3>(false, 0.3);
}
TEST(Impact, DiskPairDamped) {
  check_damped<2>(false, 0.1);
  check_damped<2>(false, 0.3);
}
TEST(Impact, BallWallDamped) {
  check_damped<3>(true, 0.1);
  check_damped<3>(true, 0.3);
}
TEST(Impact, DiskWallDamped) {
  check_damped<2>(true, 0.1);
  check_damped<2>(true, 0.3);
}
TEST(Impact, VerletElastic) {
  const auto r = impact<3>(false, 0, integrate::Scheme::Verlet);
  EXPECT_NEAR(r.restitution, 1, 1e-3);
}

TEST(Impact, StepMatchedFollowsSetDt) {
  // The contacts are matched to the step: a new step (Simulation::set_dt) re-matches them, so a
  // run set up at one step and switched to another is the run set up at the second.
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5, zeta = 0.4;
  const Real m = rho * grain_volume(3, r, 0);
  const Real tc = kPi * std::sqrt(m / 2 / k) / std::sqrt(1 - zeta * zeta);
  auto run = [&](Real dt_setup, Real dt_run) {
    auto sim = test::make_sim<3>(test::material(rho, k, 0, 0, zeta), dt_setup, integrate::Scheme::RK2, "none", 0, 1e-4,
                                 true, true);
    Vec<3> ux = Vec<3>::Zero();
    ux(1) = 1;
    sim->add_particle(0, r, Vec<3>::Zero(), 0.5 * v * ux);
    sim->add_particle(0, r, ux * (2.2 * r), -0.5 * v * ux);
    sim->initialize();
    sim->set_dt(dt_run);
    sim->run_steps(static_cast<long long>((0.2 * r / v + 3 * tc) / dt_run));  // closing the gap, then the contact
    const auto& s = sim->store();
    return std::abs(s.v[0](1) - s.v[1](1));
  };
  const Real direct = run(tc / 50, tc / 50), switched = run(tc / 13, tc / 50);
  const Real e = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  EXPECT_EQ(switched, direct);
  EXPECT_NEAR(direct / v / e, 1, 3e-4);
}

// The conical normal law (contact/laws.hpp ConeSpring, F = k delta^2), added through the law
// registry alone: an undamped head-on impact of two balls returns at the speed it came in, and
// its deepest overlap is the energy's, (3 m* u^2 / (2 k))^(1/3).
TEST(Impact, ConeLawElasticImpact) {
  const Real r = 0.01, k = 2e8, rho = 2500, u = 0.5;
  const Real m = rho * grain_volume(3, r, 0), meff = m / 2;
  const Real peak = std::cbrt(3 * meff * u * u / (2 * k));
  const Real tc = 2 * 1.40218 * peak / u;  // 2 (delta_max / u) int_0^1 (1 - x^3)^(-1/2) dx
  sim::SimOptions<3> o;
  o.dt = tc / 100;
  o.contact.normal = "cone";
  o.contact.friction = "none";
  auto sim = std::make_unique<sim::Simulation<3>>(o, std::vector<particles::Material>{test::material(rho, k)});
  Vec<3> ux(1, 0, 0);
  sim->add_particle(0, r, Vec<3>::Zero(), 0.5 * u * ux);
  sim->add_particle(0, r, ux * (2.02 * r), -0.5 * u * ux);
  sim->initialize();
  Real deepest = 0;
  while (sim->time() < 0.02 * r / u + 3 * tc) {
    sim->step();
    const auto& s = sim->store();
    deepest = std::max(deepest, 2 * r - (s.x[1] - s.x[0]).norm());
  }
  const auto& s = sim->store();
  const int a = s.id[0] == 0 ? 0 : 1, b = 1 - a;
  const Real after = (s.v[b] - s.v[a]).dot(ux);
  EXPECT_NEAR(after / u, 1.0, 1e-3) << "restitution";
  EXPECT_NEAR(deepest / peak, 1.0, 2e-3) << "deepest overlap " << deepest << " against " << peak;
}
