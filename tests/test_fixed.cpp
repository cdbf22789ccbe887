// Fixed grains (sim/fixed.hpp): grains held in place or moved by a prescribed law.
//  - A ball thrown on a fixed ball bounces as on a plane wall at the fixed ball's top (the
//    same trajectory, to rounding), with the restitution of the closed form; the fixed ball's
//    position stays bit for bit and its velocity and spin exactly zero.
//  - A held grain under a pile, with gravity and viscosity, keeps its bits in every scheme.
//  - A grain moved by a harmonic law is exactly where the law puts it at every step, and a
//    rotating block turns rigidly about its axis; a free ball hit head-on by a fixed grain
//    moving at u leaves at (1 + e) u, as from a moving wall.
//  - Two fixed grains never form a contact, nor a fixed grain and a wall.
//  - The case keys: `fixed = true` and [particles.motion] (the walls' grammar) build the table;
//    a fixed block of clumps becomes its members as fixed balls, rigid under the law.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/fixed.hpp"
#include "helpers.hpp"

using namespace granula;

namespace {

template <int D>
Vec<D> along_y(Real y) {
  Vec<D> v = Vec<D>::Zero();
  v(1) = y;
  return v;
}

template <int D>
std::size_t index_of(const particles::Store<D>& s, Id id) {
  for (std::size_t i = 0; i < s.n_owned; ++i)
    if (s.id[i] == id) return i;
  return s.n_owned;
}

template <int D>
bool same_bits(const Vec<D>& a, const Vec<D>& b) {
  return std::memcmp(a.data(), b.data(), sizeof(Real) * D) == 0;
}

struct Drop {
  std::vector<Real> y, vy;  ///< the free ball's height above the obstacle's top, velocity, per step
  Real v_in = 0, v_out = 0;
  bool fixed_still = true;  ///< the fixed ball's x bit for bit, v and w exactly zero, every step
  Real fixed_force = 0;     ///< the largest |f| the fixed ball took (it felt the contact)
};

/// A ball of radius r thrown at 0.3 m/s onto an obstacle whose top is at y = 0: a fixed ball
/// of radius R centred at y = -R, or a plane wall at y = 0.
template <int D>
Drop drop(bool on_fixed_ball, integrate::Scheme scheme, Real zeta) {
  const Real r = 0.005, R = 0.012, k = 2e4, rho = 2500;
  const Real m = rho * grain_volume(D, r, 0);
  const Real dt = kPi * std::sqrt(m / k) / 60;
  auto sim = test::make_sim<D>(test::material(rho, k, 0.4, 0, zeta), dt, scheme, "capped", 0);
  Id fixed = -1;
  Vec<D> xf = along_y<D>(-R);
  if (on_fixed_ball) {
    const int grp = sim->add_fixed_group(geometry::Motion<D>());
    fixed = sim->add_fixed_particle(grp, 0, R, xf);
  } else {
    sim->add_wall(test::floor_plane<D>(0));
  }
  const Id ball = sim->add_particle(0, r, along_y<D>(r + 0.002), along_y<D>(-0.3));  // (no gravity: the closed form)
  sim->initialize();
  Drop out;
  Real prev_vy = 0;
  for (int n = 0; n < 4000; ++n) {
    sim->step();
    const auto& s = sim->store();
    const std::size_t b = index_of(s, ball);
    out.y.push_back(s.x[b](1) - r);
    out.vy.push_back(s.v[b](1));
    if (out.v_in == 0 && out.y.back() <= 0) out.v_in = prev_vy;  // the speed as it touches
    if (out.v_in != 0 && out.v_out == 0 && out.y.back() > 0) out.v_out = s.v[b](1);
    prev_vy = s.v[b](1);
    if (on_fixed_ball) {
      const std::size_t f = index_of(s, fixed);
      out.fixed_still = out.fixed_still && same_bits<D>(s.x[f], xf) && s.v[f] == Vec<D>::Zero() &&
                        s.w[f] == Ang<D>::Zero();
      out.fixed_force = std::max(out.fixed_force, s.f[f].norm());
    }
    if (out.v_out != 0) break;
  }
  return out;
}

template <int D>
void check_drop(integrate::Scheme scheme, Real zeta) {
  const Drop a = drop<D>(true, scheme, zeta), w = drop<D>(false, scheme, zeta);
  ASSERT_LT(a.v_in, 0) << "the ball never reached the obstacle";
  ASSERT_GT(a.v_out, 0) << "the ball never left the obstacle";
  ASSERT_EQ(a.y.size(), w.y.size()) << "the rebound came at another step than on the wall";
  Real dy = 0, dv = 0;
  for (std::size_t n = 0; n < a.y.size(); ++n) {
    dy = std::max(dy, std::abs(a.y[n] - w.y[n]));
    dv = std::max(dv, std::abs(a.vy[n] - w.vy[n]));
  }
  const Real e = a.v_out / -a.v_in, e_wall = w.v_out / -w.v_in;
  const Real e_theory = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  std::printf("[ measured ] %dD %s zeta %.1f: e %.6f (wall %.6f, closed form %.6f), max |dy| %.1e m, max |dv| %.1e m/s "
              "against the wall over %zu steps, fixed ball's peak force %.3e N\n",
              D, integrate::scheme_name(scheme), zeta, e, e_wall, e_theory, dy, dv, a.y.size(), a.fixed_force);
  EXPECT_TRUE(a.fixed_still) << "the fixed ball moved";
  EXPECT_GT(a.fixed_force, 0) << "the fixed ball took no force: no contact";
  // The fixed ball is an infinitely heavy obstacle: the wall's trajectory to rounding (the pair
  // geometry sums the radii, the wall subtracts its plane), and a free partner of any finite
  // mass would have taken momentum (e would be lower by far).
  EXPECT_LT(dy, 1e-12) << "not the wall's trajectory";
  EXPECT_LT(dv, 1e-9 * std::abs(a.v_in)) << "not the wall's trajectory";
  EXPECT_NEAR(e, e_theory, 2e-3) << "restitution";
}

TEST(FixedGrains, DropOnAFixedBallIsADropOnAWall3dRk2) { check_drop<3>(integrate::Scheme::RK2, 0.3); }
TEST(FixedGrains, DropOnAFixedBallIsADropOnAWall3dVerlet) { check_drop<3>(integrate::Scheme::Verlet, 0.3); }
TEST(FixedGrains, DropOnAFixedBallIsADropOnAWall2dRk4Elastic) { check_drop<2>(integrate::Scheme::RK4, 0.0); }

/// A held grain under a small pile (gravity, viscosity, dashpot, friction), every scheme.
template <int D>
void held_under_pile(integrate::Scheme scheme) {
  const Real r = 0.004, k = 1e4, rho = 1500;
  const Real m = rho * grain_volume(D, r, 0);
  const Real dt = kPi * std::sqrt(m / k) / 40;
  auto sim = test::make_sim<D>(test::material(rho, k, 0.5, 2.0, 0.2), dt, scheme, "capped", 9.81);
  Vec<D> xf = Vec<D>::Zero();
  xf(0) = 0.0123;
  xf(1) = -0.0;  // (a negative zero keeps its sign)
  if constexpr (D == 3) xf(2) = -0.0789;
  const int grp = sim->add_fixed_group(geometry::Motion<D>());
  const Id fixed = sim->add_fixed_particle(grp, 0, 2 * r, xf);
  for (int q = 0; q < 3; ++q) {  // a column right above it (x, z the same bits: it stays a column)
    Vec<D> x = xf;
    x(1) = 3.05 * r + 2.1 * r * q;
    sim->add_particle(0, r, x);
  }
  sim->initialize();
  bool still = true;
  long long steps = 0;
  while (sim->time() < 0.2) {
    sim->step();
    ++steps;
    const auto& s = sim->store();
    const std::size_t f = index_of(s, fixed);
    still = still && same_bits<D>(s.x[f], xf) && s.v[f] == Vec<D>::Zero() && s.w[f] == Ang<D>::Zero();
  }
  const auto& s = sim->store();
  Real ylow = 1;
  for (std::size_t i = 0; i < s.n_owned; ++i)
    if (s.id[i] != fixed) ylow = std::min(ylow, s.x[i](1));
  const Real ke = sim->kinetic_energy();
  std::printf("[ measured ] %dD %s: %lld steps, fixed grain's bits kept: %s, lowest free grain at y = %.5f m, "
              "kinetic energy %.3e J\n",
              D, integrate::scheme_name(scheme), steps, still ? "yes" : "no", ylow, ke);
  EXPECT_TRUE(still) << "the held grain moved";
  // The pile rests on the fixed grain (its top at 2 r): it did not fall through it.
  EXPECT_GT(ylow, 2 * r) << "the pile fell through the fixed grain";
  EXPECT_LT(ylow, 3.05 * r) << "the pile never reached the fixed grain";
  EXPECT_TRUE(std::isfinite(ke)) << "kinetic energy counts the infinitely heavy grain";
}

TEST(FixedGrains, HeldGrainKeepsItsBitsRk2) { held_under_pile<3>(integrate::Scheme::RK2); }
TEST(FixedGrains, HeldGrainKeepsItsBitsVerlet) { held_under_pile<3>(integrate::Scheme::Verlet); }
TEST(FixedGrains, HeldGrainKeepsItsBitsRk4) { held_under_pile<3>(integrate::Scheme::RK4); }
TEST(FixedGrains, HeldGrainKeepsItsBitsAdaptive) { held_under_pile<3>(integrate::Scheme::RK2Adaptive); }
TEST(FixedGrains, HeldGrainKeepsItsBits2dRk2) { held_under_pile<2>(integrate::Scheme::RK2); }

/// A harmonic block and a rotating block, with gravity and a free grain resting on each.
TEST(FixedGrains, HarmonicAndRotatingLawsAreFollowedExactly) {
  constexpr int D = 3;
  const Real r = 0.004, A = 0.002, f = 15, phase = 0.4, omega = 3;  // (its top's acceleration: 1.8 g)
  auto sim = test::make_sim<D>(test::material(1500, 1e4, 0.5, 0, 0.2), 2e-5, integrate::Scheme::Verlet, "capped",
                               9.81);
  const Vec<D> axis(0.6, 0.8, 0);  // unit
  const int gh = sim->add_fixed_group(geometry::Motion<D>::harmonic(axis, A, f, phase));
  const Vec<D> c(0.1, 0, 0), zaxis(0, 0, 1);
  geometry::Motion<D> turn;
  turn.rotate(c, zaxis, omega);
  const int gr = sim->add_fixed_group(turn);
  const Vec<D> xh(0, 0, 0), xr(0.13, 0, 0);
  const Id ih = sim->add_fixed_particle(gh, 0, r, xh);
  const Id ir = sim->add_fixed_particle(gr, 0, r, xr);
  sim->add_particle(0, r, Vec<D>(0, 2.05 * r, 0));
  sim->add_particle(0, r, Vec<D>(0.13, 2.05 * r, 0));
  sim->initialize();
  Real worst_h = 0, worst_hv = 0, worst_rad = 0, worst_ang = 0, worst_rv = 0;
  bool spin_exact = true;
  for (int n = 0; n < 2000; ++n) {
    sim->step();
    const Real t = sim->time();
    const auto& s = sim->store();
    const std::size_t h = index_of(s, ih), q = index_of(s, ir);
    // the law, written out: x_rest + axis A sin(2 pi f t + phase), its derivative
    const Real arg = 2 * kPi * f * t + phase;
    const Vec<D> want = xh + axis * (A * std::sin(arg)), want_v = axis * (A * 2 * kPi * f * std::cos(arg));
    worst_h = std::max(worst_h, (s.x[h] - want).norm());
    worst_hv = std::max(worst_hv, (s.v[h] - want_v).norm());
    spin_exact = spin_exact && s.w[h] == Ang<D>::Zero() && s.w[q] == Ang<D>(0, 0, omega);
    const Vec<D> rel = s.x[q] - c;
    worst_rad = std::max(worst_rad, std::abs(rel.norm() - 0.03));
    Real ang = std::atan2(rel(1), rel(0)) - omega * t;
    ang -= 2 * kPi * std::round(ang / (2 * kPi));
    worst_ang = std::max(worst_ang, std::abs(ang));
    worst_rv = std::max(worst_rv, (s.v[q] - Vec<D>(-omega * rel(1), omega * rel(0), 0)).norm());
    EXPECT_EQ(s.x[q](2), 0.0);
  }
  std::printf("[ measured ] harmonic: |x - law| <= %.1e m, |v - law| <= %.1e m/s; rotating: |r - 0.03| <= %.1e m, "
              "angle error <= %.1e rad, |v - omega x r| <= %.1e m/s over %.3f s\n",
              worst_h, worst_hv, worst_rad, worst_ang, worst_rv, sim->time());
  EXPECT_LT(worst_h, 1e-17);  // the same operations as the test's: 0 (the sum differs at most in the last bit)
  EXPECT_LT(worst_hv, 1e-15);
  EXPECT_TRUE(spin_exact) << "the angular velocity is not the law's";
  EXPECT_LT(worst_rad, 1e-15);
  EXPECT_LT(worst_ang, 1e-12);
  EXPECT_LT(worst_rv, 1e-14);
}

/// A fixed grain moving at u hits a free ball at rest head-on (no gravity, elastic): the ball
/// leaves at 2u, as from a moving wall; with a dashpot of ratio zeta at (1 + e) u.
template <int D>
void shove(Real zeta) {
  const Real r = 0.005, k = 1e4, rho = 2000, u = 0.4;
  const Real m = rho * grain_volume(D, r, 0);
  const Real dt = kPi * std::sqrt(m / k) / 80;
  auto sim = test::make_sim<D>(test::material(rho, k, 0.3, 0, zeta), dt, integrate::Scheme::RK2, "capped", 0);
  Vec<D> vel = Vec<D>::Zero();
  vel(0) = u;
  const int grp = sim->add_fixed_group(geometry::Motion<D>::linear(vel));
  Vec<D> x0 = Vec<D>::Zero(), xb = Vec<D>::Zero();
  xb(0) = 2 * r + 0.001;
  const Id mover = sim->add_fixed_particle(grp, 0, r, x0);
  const Id ball = sim->add_particle(0, r, xb);
  sim->initialize();
  Real vb = 0;
  bool on_law = true;
  while (sim->time() < 0.05) {
    sim->step();
    const auto& s = sim->store();
    const std::size_t a = index_of(s, mover), b = index_of(s, ball);
    on_law = on_law && s.v[a] == vel && std::abs(s.x[a](0) - u * sim->time()) < 1e-15;
    vb = s.v[b](0);
  }
  const Real e = std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta));
  std::printf("[ measured ] %dD shove, zeta %.1f: ball leaves at %.6f u (1 + e = %.6f)\n", D, zeta, vb / u, 1 + e);
  EXPECT_TRUE(on_law) << "the pushing grain left its law";
  EXPECT_NEAR(vb / u, 1 + e, 2e-3);
}

TEST(FixedGrains, AMovingFixedGrainShovesABallLikeAMovingWall3d) { shove<3>(0.0); }
TEST(FixedGrains, AMovingFixedGrainShovesABallLikeAMovingWall2dDamped) { shove<2>(0.3); }

/// Two fixed grains overlapping each other and a wall form no contact (both infinitely
/// heavy); a free grain overlapping them does.
TEST(FixedGrains, FixedGrainsMeetNeitherEachOtherNorWalls) {
  constexpr int D = 3;
  auto sim = test::make_sim<D>(test::material(1500, 1e4, 0.5, 0, 0.2), 1e-5, integrate::Scheme::RK2, "capped", 9.81);
  sim->add_wall(test::floor_plane<D>(0));
  const int grp = sim->add_fixed_group(geometry::Motion<D>());
  sim->add_fixed_particle(grp, 0, 0.005, Vec<D>(0, 0.004, 0));      // overlaps the floor
  sim->add_fixed_particle(grp, 0, 0.005, Vec<D>(0.009, 0.004, 0));  // and its neighbour
  const Id free_id = sim->add_particle(0, 0.003, Vec<D>(0.0045, 0.0104, 0));  // overlaps both by 0.18 mm
  sim->initialize();
  std::vector<contact::ObservedContact<D>> obs;
  sim->observe_contacts(obs);
  int pairs = 0, walls = 0, with_free = 0;
  const auto& s = sim->store();
  for (const auto& o : obs) {
    if (o.b < 0) {
      ++walls;
    } else {
      ++pairs;
      with_free += s.id[o.a] == free_id || s.id[static_cast<std::size_t>(o.b)] == free_id;
    }
  }
  std::printf("[ measured ] contacts: %d pairs (%d with the free grain), %d wall\n", pairs, with_free, walls);
  EXPECT_EQ(walls, 0);
  EXPECT_EQ(pairs, 2);
  EXPECT_EQ(with_free, 2);
  sim->run_steps(100);
  for (std::size_t i = 0; i < sim->store().n_owned; ++i) {
    EXPECT_TRUE(sim->store().f[i].allFinite());
    EXPECT_TRUE(sim->store().x[i].allFinite());
  }
}

/// `fixed = true` on a lattice block, [particles.motion] with a rotation on a list block.
TEST(FixedGrains, CaseKeysBuildTheTable) {
  const auto c = io::parse_case_string(R"(
[simulation]
dimension = 3
dt = 1e-5
duration = 0.01

[[material]]
density = 1000.0
stiffness = 1e4

[[particles]]
generator = "lattice"
fixed = true
count = 8
radius = 0.004
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.02, 0.1] }

[[particles]]
radius = 0.003
positions = [[0.02, 0.05, 0.02], [0.06, 0.05, 0.02]]
[particles.motion]
type = "harmonic"
axis = [0.0, 2.0, 0.0]
amplitude = 0.001
frequency = 10.0
phase = 0.5
[particles.motion.rotation]
center = [0.04, 0.05, 0.02]
axis = [0.0, 1.0, 0.0]
omega = 4.0

[[particles]]
radius = 0.003
positions = [[0.05, 0.08, 0.05]]
velocity = [0.0, -1.0, 0.0]
)",
                                       "<fixed>");
  ASSERT_EQ(c.blocks.size(), 3u);
  EXPECT_TRUE(c.blocks[0].fixed);
  EXPECT_EQ(c.blocks[0].motion.type, "static");
  EXPECT_TRUE(c.blocks[1].fixed);
  EXPECT_EQ(c.blocks[1].motion.type, "harmonic");
  EXPECT_EQ(c.blocks[1].motion.rotation, "constant");
  EXPECT_EQ(c.blocks[1].motion.omega, 4.0);
  EXPECT_FALSE(c.blocks[2].fixed);
  auto sim = sim::build_simulation<3>(c);
  EXPECT_EQ(sim->fixed().size(), 10u);
  ASSERT_EQ(sim->fixed().groups().size(), 2u);
  sim->initialize();
  const auto& s = sim->store();
  int fixed = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const bool f = s.flags[i] & particles::Store<3>::kFixed;
    fixed += f;
    EXPECT_EQ(f, s.id[i] < 10) << "grain " << s.id[i];
    EXPECT_EQ(s.inv_mass[i] == 0, f);
    EXPECT_EQ(s.inv_inertia[i] == 0, f);
    if (s.id[i] == 8) {  // at t = 0 the law's offset, 0.001 sin(0.5) along y, and no turn yet
      EXPECT_DOUBLE_EQ(s.x[i](1), 0.05 + 0.001 * std::sin(0.5));
      EXPECT_DOUBLE_EQ(s.v[i](1), 0.001 * 2 * kPi * 10 * std::cos(0.5));
      // omega x (x - c): (0, 4, 0) x (-0.02, ., 0) = (0, 0, 0.08)
      EXPECT_NEAR(s.v[i](2), 0.08, 1e-15);
      EXPECT_EQ(s.w[i], Vec<3>(0, 4, 0));
    }
  }
  EXPECT_EQ(fixed, 10);
}

/// A fixed block of dipoles turning about z: 3 clumps = 6 fixed balls, no body; each pair of
/// members keeps its distance (the template's 0.006 m) while the law turns them.
TEST(FixedGrains, AFixedClumpBlockIsItsMembersFixedRigidly) {
  const auto c = io::parse_case_string(R"(
[simulation]
dimension = 3
dt = 1e-5
duration = 0.01

[[material]]
density = 1000.0
stiffness = 1e4

[[clump]]
name = "dip"
dipole = { radii = [0.004, 0.003], distance = 0.006 }

[[particles]]
generator = "lattice"
clump = "dip"
count = 3
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.02, 0.1] }
[particles.motion.rotation]
center = [0.05, 0.0, 0.05]
axis = [0.0, 1.0, 0.0]
omega = 20.0

[[particles]]
radius = 0.003
positions = [[0.05, 0.05, 0.05]]
)",
                                       "<fixed clumps>");
  auto sim = sim::build_simulation<3>(c);
  sim->initialize();
  EXPECT_EQ(sim->fixed().size(), 6u);
  ASSERT_NE(sim->clumps(), nullptr);
  EXPECT_EQ(sim->clumps()->bodies.size(), 0u) << "a fixed clump needs no body";
  auto members = [&] {
    std::vector<Vec<3>, Eigen::aligned_allocator<Vec<3>>> x(6);
    const auto& s = sim->store();
    for (std::size_t i = 0; i < s.n_owned; ++i)
      if (s.id[i] < 6) {
        x[static_cast<std::size_t>(s.id[i])] = s.x[i];
        EXPECT_EQ(s.clump[i], -1);
        EXPECT_TRUE(s.flags[i] & particles::Store<3>::kFixed);
      }
    return x;
  };
  const auto x0 = members();
  sim->run_steps(500);  // 0.1 rad
  const auto x1 = members();
  Real worst = 0, turned = 0;
  for (std::size_t b = 0; b < 3; ++b) {
    worst = std::max(worst, std::abs((x1[2 * b + 1] - x1[2 * b]).norm() - 0.006));
    turned = std::max(turned, (x1[2 * b] - x0[2 * b]).norm());
  }
  std::printf("[ measured ] fixed dipoles: member distance within %.1e m of 0.006 m after 0.1 rad; moved up to %.2e m\n",
              worst, turned);
  EXPECT_LT(worst, 1e-15);
  EXPECT_GT(turned, 1e-4) << "the law did not turn them";
}

}  // namespace

namespace {

/// The overlap of a ball of radius r settled on a fixed ball of radius R_fixed below it (Hertz
/// from E and nu, a dashpot, gravity), and Hertz's static overlap (m g / (kr sqrt(R*)))^(2/3).
std::pair<Real, Real> settled_on_fixed(Real R_fixed) {
  const Real r = 0.005, rho = 2500, g = 9.81;
  particles::Material mat = test::material(rho, 1, 0.4, 0, 0.5);
  mat.youngs_modulus = 1e7;
  mat.poisson_ratio = 0.3;
  sim::SimOptions<3> o;
  o.dt = 1e-5;
  o.scheme = integrate::Scheme::RK2;
  o.gravity = Vec<3>(0, -g, 0);
  o.contact.normal = "hertz";
  o.contact.friction = "capped";
  o.contact.dashpot = true;
  auto sim = std::make_unique<sim::Simulation<3>>(o, std::vector<particles::Material>{mat});
  const int grp = sim->add_fixed_group(geometry::Motion<3>());
  sim->add_fixed_particle(grp, 0, R_fixed, Vec<3>::Zero());
  const Id ball = sim->add_particle(0, r, Vec<3>(0, R_fixed + r, 0));  // touching, at rest
  sim->initialize();
  for (int n = 0; n < 20000; ++n) sim->step();  // 0.2 s: some 37 periods of the contact
  const auto& s = sim->store();
  const std::size_t b = index_of(s, ball);
  const Real delta = R_fixed + r - s.x[b].norm();
  const Real m = rho * grain_volume(3, r, 0), Rs = r * R_fixed / (r + R_fixed);
  const Real kr = particles::PairTable(std::vector<particles::Material>{mat})(0, 0).kr;
  return {delta, std::pow(m * g / (kr * std::sqrt(Rs)), 2.0 / 3.0)};
}

}  // namespace

// A fixed grain (inverse mass 0) in a Hertz bed of one material and one radius: the pairs share
// one stiffness (PairConstants::k_one) while the fixed grain's pair has its own dashpot
// coefficient. The settled overlap is Hertz's static one, as where the fixed ball is 1e-9 larger
// and each pair keeps its own stiffness.
TEST(FixedGrains, ABallSettlesOnAFixedBallOfItsSizeAtHertzsOverlap) {
  const Real r = 0.005;
  for (Real R : {r, r * (1 + 1e-9)}) {
    const auto [delta, expected] = settled_on_fixed(R);
    std::printf("[ measured ] R_fixed / r - 1 = %.0e: overlap %.9e m, Hertz %.9e m (relative %.1e)\n", R / r - 1, delta,
                expected, delta / expected - 1);
    EXPECT_NEAR(delta / expected, 1, 1e-6);
  }
}
