// The contact law on two particles and the wall shapes, against hand-computed values; the 3D
// pair form against the classic form of the law on random pairs.
#include <gtest/gtest.h>

#include <random>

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

// The conical law, added through the registry alone (contact/law_registry.hpp): its force, its
// stiffness as the derivative of the force and its energy as the integral, each against the
// closed form; the loop's bit-identity tests and the impact test cover it with the others.
TEST(ContactLaw, ConeForceStiffnessEnergy) {
  ContactLaw<ConeSpring, NoDashpot, NoFriction> law;
  const Real k = 2e8, delta = 1e-4;
  const auto r = law.evaluate<3>(params(k, 0), state<3>(delta));
  EXPECT_NEAR(r.force(0), -k * delta * delta, 1e-15);
  const Real h = 1e-8;
  EXPECT_NEAR(ConeSpring::stiffness(k, delta),
              (ConeSpring::force(k, delta + h) - ConeSpring::force(k, delta - h)) / (2 * h),
              1e-6 * ConeSpring::stiffness(k, delta));
  Real e = 0;  // the integral of the force by the midpoint rule, 1000 intervals
  for (int q = 0; q < 1000; ++q) e += ConeSpring::force(k, (q + 0.5) * delta / 1000) * delta / 1000;
  EXPECT_NEAR(ConeSpring::energy(k, delta), e, 1e-6 * e);
}

TEST(ContactLaw, DashpotOpposesApproach) {
  ContactLaw<LinearSpring, LinearDashpot, NoFriction> law;
  auto c = state<3>(1e-4);
  c.vi(0) = 0.1;                                                   // i moves towards j at 0.1 m/s
  const Real zeta = 0.3, cdamp = 2 * zeta * std::sqrt(1e4 * 0.5);  // m_eff = 0.5 kg
  c.c_damp = cdamp;
  const auto r = law.evaluate<3>(params(1e4, 0, zeta), c);
  EXPECT_NEAR(r.force(0), -1.0 - cdamp * 0.1, 1e-12);
}

TEST(ContactLaw, FrictionOpposesSlipOfTheContactPoints3D) {
  ContactLaw<LinearSpring, NoDashpot, ExactFriction> law;
  auto c = state<3>(1e-4);
  c.vi(1) = 0.2;  // i slides along +y
  c.wj(2) = 10;   // j spins about z: its contact point (-rj n) moves with w x (-rj n)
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

namespace {
/// A random 3D pair in contact seen from i: d = x_j - x_i (|d| < 2 mm), radii 0.6 mm and
/// 0.5..0.7 mm, velocities and spins of speed scale 10^(e0 .. e0 + span) m/s. False: no contact.
bool random_pair(std::mt19937_64& rng, Real e0, Real span, ContactState<3>& c, Vec<3>& d) {
  std::uniform_real_distribution<Real> u(-1, 1);
  c = state<3>(0);
  d = 1e-3 * Vec<3>(u(rng), u(rng), u(rng));
  c.ri = 0.6e-3;
  c.rj = 0.5e-3 + 0.2e-3 * std::abs(u(rng));
  c.delta = c.delta_d = (c.ri + c.rj) - std::sqrt(d.squaredNorm());
  const Real vs = std::pow(10.0, e0 + span * std::abs(u(rng)));
  c.vi = vs * Vec<3>(u(rng), u(rng), u(rng));
  c.vj = vs * Vec<3>(u(rng), u(rng), u(rng));
  c.wi = (vs / c.ri) * Vec<3>(u(rng), u(rng), u(rng));
  c.wj = (vs / c.ri) * Vec<3>(u(rng), u(rng), u(rng));
  c.c_damp = 0.3;
  return c.delta > 0;
}
/// The state with its normal from d / |d| (the classic form, as for a wall).
ContactState<3> classic_state(const ContactState<3>& c, const Vec<3>& d) {
  ContactState<3> s = c;
  s.n = d / std::sqrt(d.squaredNorm());
  return s;
}
/// The state framed by pair_frame from d (the pair form, as the contact loop evaluates it).
template <class F>
ContactState<3> framed_state(const ContactState<3>& c, const Vec<3>& d, Real v_eps) {
  ContactState<3> s = c;
  const Vec<3> dv = c.vi - c.vj, sp = c.ri * c.wi + c.rj * c.wj;
  const Real a[3] = {d(0), d(1), d(2)}, b[3] = {dv(0), dv(1), dv(2)}, q[3] = {sp(0), sp(1), sp(2)};
  Real inv, w[3];
  pair_frame<F>(a, d.squaredNorm(), std::sqrt(d.squaredNorm()), b, q, v_eps, inv, w, s.fs);
  s.n = d * inv;
  s.w = Vec<3>(w[0], w[1], w[2]);
  s.framed = true;
  return s;
}
}  // namespace

// The 3D pair form (pair_frame: n and the slip from d with one division) against the law's
// classic form on a unit normal (v_t = v_r - (v_r . n) n, 1 / max(|v_t|, v_eps)): the same
// force and moment to rounding, over random pairs, slips above and below v_eps; exactly
// antisymmetric seen from j; the exact law likewise, and its zero slip gives no friction.
TEST(ContactLaw, PairFormIsTheClassicLawToRounding) {
  std::mt19937_64 rng(5);
  ContactLaw<LinearSpring, LinearDashpot, RegularizedFriction> law;
  law.set_v_eps(1e-3);
  const auto p = params(1e4, 0.5, 0.3);
  Real worst = 0;
  for (int k = 0; k < 2000; ++k) {
    ContactState<3> c;
    Vec<3> d;
    if (!random_pair(rng, -4, 4, c, d)) continue;  // slips 1e-4 .. 1 m/s
    const auto rc = law.evaluate<3>(p, classic_state(c, d));
    const auto rf = law.evaluate<3>(p, framed_state<RegularizedFriction>(c, d, law.v_eps));
    worst = std::max(worst, (rf.force - rc.force).norm() / rc.force.norm());
    worst = std::max(worst, (rf.moment - rc.moment).norm() / std::max(rc.moment.norm(), 1e-12 * rc.force.norm()));
    // From j's side: d, the velocities and spins swap; the force is exactly -F, the moment the same.
    ContactState<3> cj = c;
    std::swap(cj.vi, cj.vj);
    std::swap(cj.wi, cj.wj);
    std::swap(cj.ri, cj.rj);
    const auto rj = law.evaluate<3>(p, framed_state<RegularizedFriction>(cj, Vec<3>(-d), law.v_eps));
    EXPECT_EQ(rj.force, Vec<3>(-rf.force)) << k;
    EXPECT_EQ(rj.moment, rf.moment) << k;
  }
  EXPECT_LT(worst, 1e-12);
  EXPECT_GT(worst, 0) << "the two forms round differently somewhere (else this test checks nothing new)";
  // The exact law (no v_eps: 1 / |v_t|) on slips of 1e-8 .. 1 m/s.
  ContactLaw<LinearSpring, LinearDashpot, ExactFriction> ex;
  Real worst_x = 0;
  for (int k = 0; k < 2000; ++k) {
    ContactState<3> c;
    Vec<3> d;
    if (!random_pair(rng, -8, 8, c, d)) continue;
    const auto rc = ex.evaluate<3>(p, classic_state(c, d));
    const auto rf = ex.evaluate<3>(p, framed_state<ExactFriction>(c, d, 0));
    ASSERT_TRUE(rf.force.allFinite() && rf.moment.allFinite()) << k;
    worst_x = std::max(worst_x, (rf.force - rc.force).norm() / rc.force.norm());
  }
  EXPECT_LT(worst_x, 1e-12);
  // The exact law at zero slip: no friction force, the normal unchanged.
  ContactState<3> z = state<3>(1e-4);
  z.n.setZero();
  const auto rz = ContactLaw<LinearSpring, NoDashpot, ExactFriction>{}.evaluate<3>(
      params(1e4, 0.5), framed_state<ExactFriction>(z, Vec<3>(1e-3, 0, 0), 0));
  EXPECT_EQ(rz.force(1), 0);
  EXPECT_EQ(rz.force(2), 0);
  EXPECT_DOUBLE_EQ(rz.force(0), -1.0);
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
