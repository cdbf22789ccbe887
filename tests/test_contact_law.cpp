// The contact law on two particles and the wall shapes, against hand-computed values.
#include <gtest/gtest.h>

#include "granula/contact/laws.hpp"
#include "granula/geometry/wall.hpp"

using namespace granula;
using namespace granula::contact;

namespace {
particles::PairParams params(Real k, Real mu, Real zeta = 0) {
  particles::PairParams p;
  p.k = k;
  p.mu = mu;
  p.zeta = zeta;
  p.two_zeta = 2 * zeta;
  return p;
}
template <int D>
ContactState<D> state(Real delta) {
  ContactState<D> c;
  c.n = Vec<D>::Zero();
  c.n(0) = 1;
  c.delta = delta;
  c.delta_d = delta;
  c.ri = 0.01;
  c.rj = 0.02;
  c.vi = c.vj = Vec<D>::Zero();
  c.wi = c.wj = Ang<D>::Zero();
  c.c_damp = 0;
  return c;
}
}  // namespace

TEST(ContactLaw, LinearElasticForceAlongTheLineOfCentres) {
  ContactLaw<LinearSpring, NoDashpot, NoFriction> law;
  const auto r = law.evaluate<3>(params(1e4, 0), state<3>(1e-4));
  EXPECT_DOUBLE_EQ(r.force(0), -1.0);  // -k delta n: pushes i away from j
  EXPECT_DOUBLE_EQ(r.force(1), 0);
  EXPECT_DOUBLE_EQ(r.elastic, 1.0);
  EXPECT_EQ(r.torque.norm(), 0);
}

TEST(ContactLaw, HertzForce) {
  ContactLaw<HertzSpring, NoDashpot, NoFriction> law;
  const auto r = law.evaluate<3>(params(1e6, 0), state<3>(1e-4));
  EXPECT_NEAR(r.force(0), -1e6 * 1e-4 * 1e-2, 1e-12);
}

TEST(ContactLaw, DashpotOpposesApproach) {
  ContactLaw<LinearSpring, LinearDashpot, NoFriction> law;
  auto c = state<3>(1e-4);
  c.vi(0) = 0.1;  // i moves towards j at 0.1 m/s
  const Real zeta = 0.3, cdamp = 2 * zeta * std::sqrt(1e4 * 0.5);  // m_eff = 0.5 kg
  c.c_damp = cdamp;
  const auto r = law.evaluate<3>(params(1e4, 0, zeta), c);
  EXPECT_NEAR(r.force(0), -1.0 - cdamp * 0.1, 1e-12);
}

TEST(ContactLaw, FrictionOpposesSlipOfTheContactPoints3D) {
  ContactLaw<LinearSpring, NoDashpot, ExactFriction> law;
  auto c = state<3>(1e-4);
  c.vi(1) = 0.2;        // i slides along +y
  c.wj(2) = 10;         // j spins about z: its contact point (-rj n) moves with w x (-rj n)
  // v_A = (0, 0.2, 0); v_B = (0,0,10) x (-0.02, 0, 0) = (0, -0.2, 0): slip (0, 0.4, 0).
  const auto r = law.evaluate<3>(params(1e4, 0.5), c);
  EXPECT_NEAR(r.force(0), -1.0, 1e-12);
  EXPECT_NEAR(r.force(1), -0.5 * 1.0, 1e-12);  // mu |F_e| against the slip
  EXPECT_NEAR(r.force(2), 0, 1e-15);
  // Torque on i: (ri n) x F_f = (0.01, 0, 0) x (0, -0.5, 0) = (0, 0, -0.005).
  EXPECT_NEAR(r.torque(2), -0.005, 1e-15);
}

TEST(ContactLaw, FrictionIn2DUsesTheScalarSpin) {
  ContactLaw<LinearSpring, NoDashpot, ExactFriction> law;
  auto c = state<2>(1e-4);
  c.wi(0) = 5;  // v_A = w x (ri n) = 5 * 0.01 * t, t = (-n_y, n_x) = (0, 1)
  const auto r = law.evaluate<2>(params(1e4, 0.4), c);
  EXPECT_NEAR(r.force(1), -0.4, 1e-12);
  EXPECT_NEAR(r.torque(0), 0.01 * -0.4, 1e-15);
}

TEST(ContactLaw, RegularizedFrictionIsLinearBelowVeps) {
  ContactLaw<LinearSpring, NoDashpot, RegularizedFriction> law;
  law.set_v_eps(1e-2);
  auto c = state<3>(1e-4);
  c.vi(1) = 1e-3;  // a tenth of v_eps
  const auto r = law.evaluate<3>(params(1e4, 0.5), c);
  EXPECT_NEAR(r.force(1), -0.5 * 1.0 * 0.1, 1e-12);
  c.vi(1) = 0;
  ContactLaw<LinearSpring, NoDashpot, ExactFriction> exact;
  EXPECT_EQ(exact.evaluate<3>(params(1e4, 0.5), c).force(1), 0) << "no slip, no friction";
}

TEST(Walls, ClosestPoints) {
  using W2 = geometry::Wall<2>;
  W2 seg;
  seg.kind = W2::Kind::Segment;
  seg.p = Vec<2>(0, 0);
  seg.q = Vec<2>(1, 0);
  EXPECT_TRUE(seg.closest_point(Vec<2>(0.5, 0.3), 0).isApprox(Vec<2>(0.5, 0)));
  EXPECT_TRUE(seg.closest_point(Vec<2>(1.5, 0.3), 0).isApprox(Vec<2>(1, 0)));  // rounded end
  // A harmonic motion moves the wall: offset A sin(2 pi f t) along x.
  seg.motion = geometry::Motion<2>::harmonic(Vec<2>(1, 0), 0.01, 9);
  const Real t = 1.0 / 36;  // a quarter period: offset = A
  EXPECT_NEAR(seg.closest_point(Vec<2>(0.5, 0.3), t)(0), 0.5, 1e-15);
  EXPECT_NEAR(seg.motion.offset(t)(0), 0.01, 1e-15);
  EXPECT_NEAR(seg.motion.vel(0)(0), 0.01 * 2 * kPi * 9, 1e-12);

  using W3 = geometry::Wall<3>;
  W3 rect;
  rect.kind = W3::Kind::Rectangle;
  rect.p = Vec<3>(0, 0, 0);
  rect.u = Vec<3>(1, 0, 0);
  rect.v = Vec<3>(0, 0, 2);
  EXPECT_TRUE(rect.closest_point(Vec<3>(0.5, 1, 1), 0).isApprox(Vec<3>(0.5, 0, 1)));
  EXPECT_TRUE(rect.closest_point(Vec<3>(3, 1, -5), 0).isApprox(Vec<3>(1, 0, -2)));  // corner
}

TEST(Walls, FloorWithHoles) {
  using W2 = geometry::Wall<2>;
  W2 f;
  f.kind = W2::Kind::Floor;
  f.p = Vec<2>(0, 0);
  f.u = Vec<2>(1, 0);  // floor from x = -1 to 1
  geometry::Hole<2> h;
  h.center = Vec<2>(0.2, 0);
  h.half_u = 0.05;
  f.holes.push_back(h);
  EXPECT_TRUE(f.closest_point(Vec<2>(-0.5, 0.1), 0).isApprox(Vec<2>(-0.5, 0)));
  // Above the hole, the nearest solid point is the rim on the grain's side.
  EXPECT_TRUE(f.closest_point(Vec<2>(0.22, 0.1), 0).isApprox(Vec<2>(0.25, 0)));
  EXPECT_TRUE(f.closest_point(Vec<2>(0.17, 0.1), 0).isApprox(Vec<2>(0.15, 0)));

  using W3 = geometry::Wall<3>;
  W3 g;
  g.kind = W3::Kind::Floor;
  g.p = Vec<3>(0, 0, 0);
  g.u = Vec<3>(1, 0, 0);
  g.v = Vec<3>(0, 0, 1);
  geometry::Hole<3> c;
  c.shape = geometry::Hole<3>::Shape::Circle;
  c.center = Vec<3>(0, 0, 0);
  c.radius = 0.1;
  g.holes.push_back(c);
  EXPECT_TRUE(g.closest_point(Vec<3>(0.05, 0.2, 0), 0).isApprox(Vec<3>(0.1, 0, 0)));
  EXPECT_TRUE(g.closest_point(Vec<3>(0.5, 0.2, 0.5), 0).isApprox(Vec<3>(0.5, 0, 0.5)));
}
