// Rigid clumps (clumps/clumps.hpp): mass properties, torque-free rotation, impacts and
// rolling of dipoles. Each test prints its measured figure.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "granula/clumps/clumps.hpp"
#include "helpers.hpp"

using namespace granula;

namespace {

constexpr Real kRho = 2500;

template <int D>
clumps::Template<D> dipole(Real r, Real L, Real rho = kRho, Real tol = 1e-4) {
  AlignedVector<Vec<D>> off(2, Vec<D>::Zero());
  off[0](0) = -L / 2;
  off[1](0) = L / 2;
  return clumps::make_template<D>("dipole", 0, off, {r, r}, rho, 0, tol);
}

}  // namespace

TEST(ClumpInertia, Dipole3D) {
  const Real r = 0.01;
  for (Real L : {2 * r, 3 * r}) {
    const auto t = dipole<3>(r, L);
    const Real mb = kRho * grain_volume(3, r, 0);
    const Real perp = 2 * (0.4 * mb * r * r + mb * L * L / 4), axial = 0.8 * mb * r * r;
    std::printf(
        "[ measured ] 3D dipole L = %g r: mass %+.1e, axial %+.1e, perpendicular %+.1e %+.1e (relative errors)\n",
        L / r, t.mass / (2 * mb) - 1, t.inertia(0) / axial - 1, t.inertia(1) / perp - 1, t.inertia(2) / perp - 1);
    EXPECT_NEAR(t.mass / (2 * mb), 1, 1e-14);
    EXPECT_NEAR(t.inertia(0) / axial, 1, 1e-12);
    EXPECT_NEAR(t.inertia(1) / perp, 1, 1e-12);
    EXPECT_NEAR(t.inertia(2) / perp, 1, 1e-12);
    EXPECT_NEAR(std::abs(t.axes(0, 0)), 1, 1e-12);  // the axis of the dipole is principal axis 0
    EXPECT_NEAR(t.offset[1](0) - t.offset[0](0), t.axes(0, 0) * L, 1e-15);
    EXPECT_EQ(t.grid, 0);
  }
}

TEST(ClumpInertia, Dipole2D) {
  const Real r = 0.01, L = 2.5 * r;
  const auto t = dipole<2>(r, L);
  const Real mb = kRho * grain_volume(2, r, 0);
  const Real I = 2 * (0.5 * mb * r * r + mb * L * L / 4);
  std::printf("[ measured ] 2D dipole: inertia %+.1e (relative error)\n", t.inertia(0) / I - 1);
  EXPECT_NEAR(t.inertia(0) / I, 1, 1e-12);
}

TEST(ClumpInertia, OverlappingLens3D) {
  // Two balls of radius r with centres d = r apart: the union is 2 V - the lens
  // pi (4r + d)(2r - d)^2 / 12. Its inertia against a much finer grid.
  const Real r = 0.01, d = r;
  const auto t = dipole<3>(r, d);
  const Real V = 2 * grain_volume(3, r, 0) - kPi * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12;
  const auto fine = clumps::integrate_union(3, {Eigen::Vector3d(-d / 2, 0, 0), Eigen::Vector3d(d / 2, 0, 0)}, {r, r},
                                            {1, 1}, kRho, 4 * t.grid);
  const Eigen::Vector3d c = fine.first / fine.mass;
  const Eigen::Matrix3d C = fine.second - fine.mass * c * c.transpose();
  const Real axial = C(1, 1) + C(2, 2), perp = C(0, 0) + C(2, 2);
  std::printf(
      "[ measured ] overlapping dipole (d = r): volume %+.1e vs the lens formula, inertia %+.1e %+.1e vs a %d^2 grid "
      "(converged at %d^2)\n",
      t.volume / V - 1, t.inertia(0) / axial - 1, t.inertia(2) / perp - 1, 4 * t.grid, t.grid);
  EXPECT_GT(t.grid, 0);
  EXPECT_NEAR(t.volume / V, 1, 2e-4);
  EXPECT_NEAR(t.inertia(0) / axial, 1, 2e-4);
  EXPECT_NEAR(t.inertia(2) / perp, 1, 2e-4);
}

TEST(ClumpInertia, OverlappingLens2D) {
  const Real r = 0.01, d = 1.2 * r;
  const auto t = dipole<2>(r, d);
  const Real lens = 2 * r * r * std::acos(d / (2 * r)) - 0.5 * d * std::sqrt(4 * r * r - d * d);
  const Real A = 2 * kPi * r * r - lens;
  const Real area = t.mass / (kRho * 2 * r);  // thickness 2r
  std::printf("[ measured ] overlapping 2D dipole (d = 1.2 r): area %+.1e vs the lens formula\n", area / A - 1);
  EXPECT_NEAR(area / A, 1, 1e-4);
}

namespace {

/// An asymmetric 4-ball clump (no two principal moments equal).
clumps::Template<3> asymmetric(Real r) {
  AlignedVector<Vec<3>> off = {Vec<3>(0, 0, 0), Vec<3>(2.2 * r, 0, 0), Vec<3>(0, 1.6 * r, 0.3 * r),
                               Vec<3>(-0.4 * r, 0.2 * r, 1.1 * r)};
  return clumps::make_template<3>("asym", 0, off, {r, 0.8 * r, 0.7 * r, 0.6 * r}, kRho, 0);
}

struct FreeSpin {
  Real dL = 0, dE = 0;
  long long steps = 0;
  double seconds = 0;
  Real min_wb1 = 0, max_wb1 = 0;  // body-frame component along the intermediate axis
};

FreeSpin free_spin(integrate::Scheme scheme, const Ang<3>& wb0, Real dt, long long steps) {
  const Real r = 0.01;
  auto sim = test::make_sim<3>(test::material(kRho, 1e5), dt, scheme);
  const int t = sim->add_clump_template(asymmetric(r));
  const auto q = clumps::identity_orientation<3>();
  sim->add_clump(t, Vec<3>::Zero(), q, Vec<3>::Zero(), wb0);  // identity: body = world
  sim->initialize();
  const auto& c = *sim->clumps();
  const Ang<3> L0 = c.angular_momentum(0);
  const Real E0 = sim->kinetic_energy();
  FreeSpin out;
  out.min_wb1 = out.max_wb1 = wb0(1);
  const auto t0 = std::chrono::steady_clock::now();
  for (long long k = 0; k < steps; ++k) {
    sim->step();
    const Ang<3> wb = clumps::rotation<3>(c.bodies.q[0]).transpose() * c.bodies.w[0];
    out.min_wb1 = std::min(out.min_wb1, wb(1));
    out.max_wb1 = std::max(out.max_wb1, wb(1));
    out.dE = std::max(out.dE, std::abs(sim->kinetic_energy() / E0 - 1));
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.dL = (c.angular_momentum(0) - L0).norm() / L0.norm();
  out.steps = steps;
  return out;
}

}  // namespace

TEST(ClumpDynamics, TorqueFreeAngularMomentum) {
  const Ang<3> wb0(3, 5, 7);
  const FreeSpin v = free_spin(integrate::Scheme::Verlet, wb0, 1e-4, 100000);
  std::printf(
      "[ measured ] torque-free asymmetric clump, Verlet, %lld steps (%.2f s): |dL|/|L| = %.1e, max |dE/E| = %.1e\n",
      v.steps, v.seconds, v.dL, v.dE);
  EXPECT_LT(v.dL, 1e-10);
  EXPECT_LT(v.dE, 1e-3);
  const FreeSpin k = free_spin(integrate::Scheme::RK4, wb0, 1e-4, 20000);
  std::printf("[ measured ] same, RK4, %lld steps: |dL|/|L| = %.1e, max |dE/E| = %.1e\n", k.steps, k.dL, k.dE);
  EXPECT_LT(k.dL, 1e-8);
  const FreeSpin m = free_spin(integrate::Scheme::RK2, wb0, 1e-4, 20000);
  std::printf("[ measured ] same, RK2 midpoint, %lld steps: |dL|/|L| = %.1e, max |dE/E| = %.1e\n", m.steps, m.dL, m.dE);
  EXPECT_LT(m.dL, 1e-3);
}

TEST(ClumpDynamics, TennisRacketFlip) {
  // Spin about the intermediate axis with a small perturbation: w_b1 reverses its sign;
  // about the largest axis it stays put.
  const FreeSpin mid = free_spin(integrate::Scheme::Verlet, Ang<3>(1e-3, 20, 1e-3), 1e-4, 30000);
  const FreeSpin big = free_spin(integrate::Scheme::Verlet, Ang<3>(1e-3, 1e-3, 20), 1e-4, 30000);
  std::printf(
      "[ measured ] tennis racket: about the intermediate axis w_b1 in [%.2f, %.2f] rad/s (start 20); "
      "about the largest axis |w_b1| <= %.1e\n",
      mid.min_wb1, mid.max_wb1, std::max(-big.min_wb1, big.max_wb1));
  EXPECT_LT(mid.min_wb1, -19);
  EXPECT_LT(std::max(-big.min_wb1, big.max_wb1), 0.1);
}

namespace {

struct Drop {
  Real max_w = 0, first_w = 0, tilt0 = 0, tilt_after = 0;
};

/// A 3D dipole (axis tilted by `tilt` about z, the +x ball lower) dropped on a floor.
Drop drop(Real tilt) {
  const Real r = 0.01, L = 2 * r, g = 9.81;
  auto sim = test::make_sim<3>(test::material(kRho, 1e5, 0.5, 0, 0.3), 1e-5, integrate::Scheme::RK2, "regularized", g);
  sim->add_wall(test::floor_plane<3>(0));
  const int t = sim->add_clump_template(dipole<3>(r, L));
  clumps::Ori<3> q;
  q << std::cos(-tilt / 2), 0, 0, std::sin(-tilt / 2);  // about z by -tilt: the +x end goes down
  sim->add_clump(t, Vec<3>(0, 3 * r, 0), q);
  sim->initialize();
  const auto& c = *sim->clumps();
  Drop out;
  auto tilt_of = [&] {
    const Vec<3> a = clumps::rotation<3>(c.bodies.q[0]) * Vec<3>::UnitX();
    return std::atan2(-a(1), a(0));  // > 0: the +x end is lower
  };
  out.tilt0 = tilt_of();
  bool touched = false;
  for (int k = 0; k < 15000; ++k) {  // 0.15 s: falls ~0.017 m, lands, bounces
    sim->step();
    const Real wz = c.bodies.w[0](2);
    out.max_w = std::max(out.max_w, c.bodies.w[0].norm());
    if (!touched && wz != 0) {
      touched = true;
      out.first_w = wz;
    }
  }
  out.tilt_after = tilt_of();
  return out;
}

}  // namespace

TEST(ClumpDynamics, FlatDropNoSpin) {
  const Drop d = drop(0);
  std::printf("[ measured ] flat dipole dropped on a floor: max |w| = %.1e rad/s\n", d.max_w);
  EXPECT_LT(d.max_w, 1e-9);
}

TEST(ClumpDynamics, TiltedDropRotatesTheRightWay) {
  const Drop d = drop(0.3);
  std::printf(
      "[ measured ] tilted dipole (0.3 rad, +x end low): first w_z = %+.3e rad/s (> 0 lifts the low end), tilt %.3f -> "
      "%.3f rad\n",
      d.first_w, d.tilt0, d.tilt_after);
  EXPECT_GT(d.first_w, 0);
  EXPECT_LT(d.tilt_after, d.tilt0);
}

TEST(ClumpDynamics, DipoleRollsDownIncline) {
  // A dipole lying across an incline (axis horizontal, perpendicular to the slope) rolls
  // about its axis: a = g sin(theta) / (1 + I_axial / (M r^2)) = 5/7 g sin(theta).
  const Real r = 0.01, L = 2.5 * r, g = 9.81, theta = 0.35, k = 1e6;
  sim::SimOptions<3> o;
  o.dt = 1e-5;
  o.scheme = integrate::Scheme::RK2;
  o.gravity = Vec<3>(g * std::sin(theta), -g * std::cos(theta), 0);  // floor y = 0 is the incline
  o.contact.friction = "regularized";
  o.contact.v_eps = 1e-5;
  sim::Simulation<3> sim(o, {test::material(kRho, k, 0.6)});
  sim.add_wall(test::floor_plane<3>(0));
  AlignedVector<Vec<3>> off = {Vec<3>(0, 0, -L / 2), Vec<3>(0, 0, L / 2)};
  const int t = sim.add_clump_template(clumps::make_template<3>("d", 0, off, {r, r}, kRho, 0));
  const Real M = sim.clumps()->templates[0].mass;
  const Real y0 = r - 0.5 * M * g * std::cos(theta) / k;
  // The body frame has the dipole axis as axis 0 (the smallest moment): turn it onto z.
  const clumps::Mat<3> A = sim.clumps()->templates[0].axes;  // input-frame columns of the principal axes
  sim.add_clump(t, Vec<3>(0, y0, 0), clumps::orientation_of<3>(A));
  sim.initialize();
  const auto& c = *sim.clumps();
  sim.run_steps(5000);
  const Real t1 = sim.time(), v1 = c.bodies.v[0](0);
  sim.run_steps(20000);
  const Real t2 = sim.time(), v2 = c.bodies.v[0](0);
  const Real a = (v2 - v1) / (t2 - t1), exact = 5.0 / 7 * g * std::sin(theta);
  const Real slip = c.bodies.v[0](0) + r * c.bodies.w[0](2);
  std::printf(
      "[ measured ] dipole rolling down a %.2f rad incline: a / (5/7 g sin) - 1 = %+.2e (slip %.1e m/s at %.2f m/s)\n",
      theta, a / exact - 1, slip, v2);
  EXPECT_NEAR(a / exact, 1, 0.01);
}

TEST(ClumpDynamics, Dipole2DOnFloorRests) {
  // A 2D dipole settles on a floor without spinning up; its energy decays (dashpot).
  auto sim =
      test::make_sim<2>(test::material(kRho, 1e5, 0.5, 0, 0.5), 1e-5, integrate::Scheme::Verlet, "regularized", 9.81);
  sim->add_wall(test::floor_plane<2>(0));
  const int t = sim->add_clump_template(dipole<2>(0.01, 0.025));
  clumps::Ori<2> q;
  q << 0.2;
  sim->add_clump(t, Vec<2>(0, 0.03), q);
  sim->initialize();
  sim->run_steps(30000);
  const auto& c = *sim->clumps();
  const Real angle = c.bodies.q[0](0);
  std::printf("[ measured ] 2D dipole dropped tilted: angle %.2e rad, |v| %.1e m/s after 0.3 s\n", angle,
              c.bodies.v[0].norm());
  EXPECT_LT(std::abs(std::remainder(angle, kPi)), 1e-3);
  EXPECT_LT(c.bodies.v[0].norm(), 1e-2);
}

// The store keeps clump ids only in a scene with clumps (particles::Store::with_clumps: 8 bytes
// a ball): a scene of single balls has none; the first template gives every ball, those
// already there included, the id -1, and the clump's members their body.
TEST(ClumpStore, ClumpIdsOnlyWithClumps) {
  const Real r = 0.01;
  auto sim = test::make_sim<3>(test::material(kRho, 1e5, 0.5, 0, 0.3), 1e-5, integrate::Scheme::RK2, "regularized");
  sim->add_particle(0, r, Vec<3>(0, 0, 0));
  sim->add_particle(0, r, Vec<3>(0.1, 0, 0));
  EXPECT_FALSE(sim->store().with_clumps);
  EXPECT_TRUE(sim->store().clump.empty());
  const int t = sim->add_clump_template(dipole<3>(r, 2 * r));
  EXPECT_TRUE(sim->store().with_clumps);
  ASSERT_EQ(sim->store().clump.size(), 2u);
  EXPECT_EQ(sim->store().clump[0], -1);
  EXPECT_EQ(sim->store().clump[1], -1);
  const Id body = sim->add_clump(t, Vec<3>(0, 0.1, 0), clumps::Ori<3>(1, 0, 0, 0));
  sim->initialize();
  const auto& s = sim->store();
  ASSERT_EQ(s.clump.size(), s.size());
  int members = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) members += s.clump[i] == body;
  EXPECT_EQ(members, 2);
  EXPECT_TRUE(s.image.empty()) << "no periodic axes: no image counters";
}
