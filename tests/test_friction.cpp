// Friction laws on head-on impacts: a contact with no slip has no friction force. Two balls
// (or a ball and a plane) meet along a normal that is axis-aligned or not, at 16 onset phases
// (the contact starting at every fraction of a step); every friction law must give the
// frictionless restitution (the dashpot's) and leave no tangential velocity or spin.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"
#include "helpers.hpp"

using namespace granula;

namespace {

struct HeadOn {
  Real restitution = 0;  ///< |normal relative speed after| / before
  Real tangential = 0;   ///< largest |tangential velocity| after, over the grains / v
  Real spin = 0;         ///< largest |w| r after / v
};

/// Steps until the grains' contact (the first pair, or grain 0 and the first wall) has started
/// and ended, then 5 more; fails the test if it never did.
template <int D>
void through_contact(sim::Simulation<D>& sim, bool wall, const Vec<D>& n, Real r) {
  const auto& s = sim.store();
  auto gap = [&] {
    if (wall) return (s.x[0] - Vec<D>::Constant(0.0123)).dot(n) - r;
    return (s.x[1] - s.x[0]).norm() - 2 * r;
  };
  bool touched = false;
  for (int k = 0; k < 100000; ++k) {
    sim.step();
    if (gap() < 0) touched = true;
    if (touched && gap() > 0) {
      sim.run_steps(5);
      return;
    }
  }
  ADD_FAILURE() << "the contact did not start and end";
}

template <int D>
Vec<D> direction(bool rotated) {
  Vec<D> n = Vec<D>::Zero();
  if (!rotated) {
    n(1) = 1;
  } else if constexpr (D == 2) {
    n << 0.6, 0.8;
  } else {
    n << 0.3, 0.8, std::sqrt(1 - 0.3 * 0.3 - 0.8 * 0.8);
  }
  return n;
}

template <int D>
HeadOn head_on(const std::string& friction, bool wall, bool rotated, Real phase, integrate::Scheme scheme) {
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5, zeta = 0.215;  // e = exp(-zeta pi / sqrt(1 - zeta^2)) = 0.5
  const Real m = rho * grain_volume(D, r, 0);
  const Real meff = wall ? m : m / 2;
  const Real tc = kPi * std::sqrt(meff / k) / std::sqrt(1 - zeta * zeta);
  const Real dt = tc / 50;
  auto sim = test::make_sim<D>(test::material(rho, k, 0.5, 0, zeta), dt, scheme, friction, 0, 1e-4);
  const Vec<D> n = direction<D>(rotated);
  const Real gap = 0.2 * r + phase * v * dt;
  // Off the origin, so that the positions' rounding is not trivially symmetric.
  Vec<D> base = Vec<D>::Constant(0.0123);
  if (wall) {
    geometry::Wall<D> w = test::floor_plane<D>(0);
    w.p = base;
    w.normal = n;
    sim->add_wall(w);
    sim->add_particle(0, r, base + n * (r + gap), -v * n);
  } else {
    sim->add_particle(0, r, base, 0.5 * v * n);
    sim->add_particle(0, r, base + n * (2 * r + gap), -0.5 * v * n);
  }
  sim->initialize();
  through_contact<D>(*sim, wall, n, r);
  const auto& s = sim->store();
  HeadOn out;
  Vec<D> rel = wall ? Vec<D>(s.v[0]) : Vec<D>(s.id[0] == 0 ? s.v[1] - s.v[0] : s.v[0] - s.v[1]);
  out.restitution = std::abs(rel.dot(n)) / v;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const Vec<D> vt = s.v[i] - s.v[i].dot(n) * n;
    out.tangential = std::max(out.tangential, vt.norm() / v);
    out.spin = std::max(out.spin, s.w[i].norm() * r / v);
  }
  return out;
}

template <int D>
void check_head_on(integrate::Scheme scheme) {
  for (const bool wall : {false, true})
    for (const bool rotated : {false, true}) {
      Real worst = 0, worst_t = 0, worst_w = 0, capped_t = 0;
      for (int p = 0; p < 16; ++p) {
        const Real phase = p / 16.0;
        const HeadOn ref = head_on<D>("none", wall, rotated, phase, scheme);
        for (const char* fr : {"exact", "regularized", "capped"}) {
          const HeadOn h = head_on<D>(fr, wall, rotated, phase, scheme);
          worst = std::max(worst, std::abs(h.restitution - ref.restitution));
          worst_t = std::max(worst_t, h.tangential);
          worst_w = std::max(worst_w, h.spin);
          if (std::string(fr) == "capped") capped_t = std::max({capped_t, h.tangential, h.spin});
          EXPECT_NEAR(h.restitution, ref.restitution, 1e-4) << D << "D " << fr << (wall ? " wall" : " pair")
                                                            << (rotated ? " rotated" : " axis") << " phase " << phase;
        }
      }
      std::printf(
          "[ measured ] %dD %s %s %s, 16 onset phases: |e - e_frictionless| <= %.1e; "
          "tangential velocity and spin after: %.1e, %.1e (capped: %.1e)\n",
          D, integrate::scheme_name(scheme), wall ? "ball-wall" : "ball pair", rotated ? "rotated" : "axis-aligned",
          worst, worst_t, worst_w, capped_t);
      // The capped law is stable where the slip is of rounding size (the regularised and the
      // exact law chatter there: up to 1e-2 of v, issue 27 item 2).
      EXPECT_LT(capped_t, 1e-9);
    }
}

/// An oblique impact of a ball (disk) on a plane at `angle` from the normal, no spin before:
/// the tangential velocity and the spin after, against the rigid-body Coulomb theory (an
/// impulse J_t <= mu J_n, with the normal restitution e the run itself gives).
struct Oblique {
  Real vt = 0, vt_theory = 0;      ///< tangential velocity after / before
  Real spin = 0, spin_theory = 0;  ///< |w| r after / tangential velocity before
  Real slip = 0;                   ///< |v_t + w x r| after / normal speed (sticking: 0)
  bool sticks = false;
  Real margin = 0;             ///< u0 over the largest slip that sticks ((1 + 1 / kappa) mu (1 + e) v_n)
  Real vt_theory_sliding = 0;  ///< the tangential velocity after if it slid throughout
  Real spin_signed = 0;        ///< -w_z r / v_t before (> 0: the sense friction gives)
};

template <int D>
Oblique oblique(const std::string& friction, Real angle_deg, integrate::Scheme scheme, Real phase = 0) {
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5, zeta = 0.215, mu = 0.5;
  const Real m = rho * grain_volume(D, r, 0);
  const Real tc = kPi * std::sqrt(m / k) / std::sqrt(1 - zeta * zeta);
  auto sim = test::make_sim<D>(test::material(rho, k, mu, 0, zeta), tc / 50, scheme, friction, 0, 1e-4);
  const Real a = angle_deg * kPi / 180, vn = v * std::cos(a), vt = v * std::sin(a);
  sim->add_wall(test::floor_plane<D>(0));
  Vec<D> x = Vec<D>::Zero(), u = Vec<D>::Zero();
  x(1) = r + 0.2 * r + phase * vn * tc / 50;
  u(0) = vt;
  u(1) = -vn;
  sim->add_particle(0, r, x, u);
  sim->initialize();
  const auto& s = sim->store();
  const Real kappa = 1 / (m * r * r * s.inv_inertia[0]);         // J / (m r^2)
  while (s.x[0](1) < r + 0.1 * r || s.v[0](1) < 0) sim->step();  // through the contact
  sim->run_steps(5);
  const Real e = s.v[0](1) / vn;
  const Real w = D == 2 ? s.w[0](0) : s.w[0](kAngDim<D> - 1);  // about z
  Oblique o;
  o.vt = s.v[0](0) / vt;
  o.spin = std::abs(w) * r / vt;
  o.spin_signed = -w * r / vt;
  o.slip = std::abs(s.v[0](0) + w * r) / vn;  // contact point at -r y: v + w z x (-r y) = v + w r x
  o.margin = vt / ((1 + 1 / kappa) * mu * (1 + e) * vn);
  o.sticks = o.margin <= 1;
  o.vt_theory = o.sticks ? 1 / (1 + kappa) : 1 - mu * (1 + e) * vn / vt;
  o.vt_theory_sliding = 1 - mu * (1 + e) * vn / vt;
  o.spin_theory = o.sticks ? 1 / (1 + kappa) : mu * (1 + e) * vn / (kappa * vt);
  return o;
}

template <int D>
void check_oblique(const char* friction, integrate::Scheme scheme, Real tol_vt, Real tol_spin, Real tol_slip) {
  Real worst_vt = 0, worst_spin = 0, worst_slip = 0, near_slip = 0;
  for (int deg = 5; deg <= 85; deg += 5)
    for (int p = 0; p < 4; ++p) {
      const Oblique o = oblique<D>(friction, deg, scheme, p / 4.0);
      const Real dvt = o.vt - o.vt_theory, dsp = o.spin / o.spin_theory - 1;
      if (std::abs(dvt) > std::abs(worst_vt)) worst_vt = dvt;
      if (std::abs(dsp) > std::abs(worst_spin)) worst_spin = dsp;
      // The residual slip of the impacts that stick well inside the sticking regime; near the
      // boundary (the slip stops late in the contact, where the cap mu |F_e| is small) the
      // step's share is larger: below 1e-3 there (2D Verlet, 65 deg, u0 at 0.95 of the bound:
      // 8.4e-4; RK2 6.1e-5).
      if (o.sticks && o.margin <= 0.9) worst_slip = std::max(worst_slip, o.slip);
      if (o.sticks) near_slip = std::max(near_slip, o.slip);
      EXPECT_NEAR(o.vt, o.vt_theory, tol_vt) << D << "D " << friction << " " << deg << " deg, phase " << p;
      EXPECT_NEAR(o.spin / o.spin_theory, 1, tol_spin) << D << "D " << friction << " " << deg << " deg, phase " << p;
      if (o.sticks) {
        EXPECT_LT(o.slip, o.margin <= 0.9 ? tol_slip : 1e-3)
            << D << "D " << friction << " " << deg << " deg, phase " << p;
      }
    }
  std::printf(
      "[ measured ] %dD %-6s %-11s oblique impacts 5-85 deg x 4 phases, 50 steps a contact: tangential "
      "restitution %+.2e, spin %+.2e, residual slip (sticking, u0 <= 0.9 of the bound) %.1e (all sticking: %.1e)\n",
      D, integrate::scheme_name(scheme), friction, worst_vt, worst_spin, worst_slip, near_slip);
}

/// Two equal balls meeting head-on, spinning oppositely about a common axis a (w and -w): the
/// contact points move alike, so nothing may change: the spins and the tangential velocities
/// after, against those before. Returns the largest change over the grains / (|w| r).
Real opposite_spins(const std::string& friction, const Vec<3>& a, integrate::Scheme scheme) {
  const Real r = 0.01, k = 1e5, rho = 2500, v = 0.5, zeta = 0.215, w0 = 40;
  const Real m = rho * grain_volume(3, r, 0);
  const Real tc = kPi * std::sqrt(m / 2 / k) / std::sqrt(1 - zeta * zeta);
  auto sim = test::make_sim<3>(test::material(rho, k, 0.5, 0, zeta), tc / 50, scheme, friction, 0, 1e-4);
  const Vec<3> n = direction<3>(true), base = Vec<3>::Constant(0.0123);
  const Ang<3> w = a.normalized() * w0;
  sim->add_particle(0, r, base, 0.5 * v * n, w);
  sim->add_particle(0, r, base + n * (2.2 * r), -0.5 * v * n, -w);
  sim->initialize();
  through_contact<3>(*sim, false, n, r);
  const auto& s = sim->store();
  Real worst = 0;
  for (std::size_t i = 0; i < 2; ++i) {
    const Ang<3> w_before = s.id[i] == 0 ? w : Ang<3>(-w);
    worst = std::max(worst, (s.w[i] - w_before).norm() / w0);
    worst = std::max(worst, (s.v[i] - s.v[i].dot(n) * n).norm() / (w0 * r));
  }
  return worst;
}

}  // namespace

TEST(Friction, OppositeSpinsAboutAnyAxisStayAsTheyAre) {
  // Issue 27 item 2: no relative slip, so no change, on any axis (the regularised law at
  // 50 steps a contact picked up 1.9e-4 m/s of tangential velocity and lost 2 % of the spin).
  for (const auto scheme : {integrate::Scheme::RK2, integrate::Scheme::Verlet})
    for (const Vec<3>& a : {Vec<3>(0, 0, 1), Vec<3>(0.3, -0.5, 0.8), Vec<3>(1, 1, 1)}) {
      const Real capped = opposite_spins("capped", a, scheme);
      std::printf(
          "[ measured ] opposite spins about (%.1f, %.1f, %.1f), %s: capped %.1e, regularized %.1e, exact %.1e "
          "(largest change / (|w| r))\n",
          a(0), a(1), a(2), integrate::scheme_name(scheme), capped, opposite_spins("regularized", a, scheme),
          opposite_spins("exact", a, scheme));
      EXPECT_LT(capped, 1e-12) << "axis " << a.transpose();
    }
}

TEST(Friction, CappedLawSticksAtOrdinarySteps) {
  // Issue 27 item 2: at 50 steps a contact the capped law meets the rigid-body theory at every
  // angle, sliding and sticking: tangential restitution within 2e-3, spin within 0.5 %, the
  // residual slip of a sticking impact below 2e-4 of the normal speed.
  for (const auto scheme : {integrate::Scheme::RK2, integrate::Scheme::Verlet}) {
    check_oblique<3>("capped", scheme, 2e-3, 5e-3, 2e-4);
    check_oblique<2>("capped", scheme, 2e-3, 5e-3, 2e-4);
  }
}

TEST(Friction, HeadOnImpactsHaveNoFriction3D) {
  check_head_on<3>(integrate::Scheme::RK2);
  check_head_on<3>(integrate::Scheme::Verlet);
}
TEST(Friction, HeadOnImpactsHaveNoFriction2D) {
  check_head_on<2>(integrate::Scheme::RK2);
  check_head_on<2>(integrate::Scheme::Verlet);
}

namespace {

/// A ball (disk) resting on a plane inclined by theta under gravity, released: its centre's
/// acceleration along the slope over `duration`, from the displacement s = a t^2 / 2.
template <int D>
Real incline_acceleration(const std::string& friction, Real theta_deg, Real mu, integrate::Scheme scheme) {
  const Real r = 0.01, k = 1e5, rho = 2500, g = 9.81, zeta = 0.3;
  const Real m = rho * grain_volume(D, r, 0);
  const Real tc = kPi * std::sqrt(m / k);
  auto sim = test::make_sim<D>(test::material(rho, k, mu, 0, zeta), tc / 50, scheme, friction, g, 1e-4);
  const Real th = theta_deg * kPi / 180;
  Vec<D> n = Vec<D>::Zero(), t = Vec<D>::Zero();
  n(0) = -std::sin(th);
  n(1) = std::cos(th);
  t(0) = std::cos(th);  // down the slope: -t... the slope descends towards -x
  t(1) = std::sin(th);
  geometry::Wall<D> w = test::floor_plane<D>(0);
  w.normal = n;
  sim->add_wall(w);
  const Real delta = m * g * std::cos(th) / k;  // the static overlap
  sim->add_particle(0, r, n * (r - delta));
  sim->initialize();
  const auto& s = sim->store();
  const Real T = 0.05;
  const Vec<D> x0 = s.x[0];
  while (sim->time() < T) sim->step();
  const Real along = -(s.x[0] - x0).dot(t);  // down the slope
  return 2 * along / (sim->time() * sim->time());
}

template <int D>
void check_incline(const char* friction, integrate::Scheme scheme) {
  const Real mu = 0.2, g = 9.81, kappa = D == 3 ? 0.4 : 0.5;  // J / (m r^2)
  for (const Real deg : {10.0, 25.0, 40.0, 60.0}) {
    const Real th = deg * kPi / 180;
    // Rolling below tan theta = (1 + 1/kappa) mu (3.5 mu for a ball, 3 mu for a disk).
    const bool rolls = std::tan(th) < (1 + 1 / kappa) * mu;
    const Real expect = rolls ? g * std::sin(th) / (1 + kappa) : g * (std::sin(th) - mu * std::cos(th));
    const Real a = incline_acceleration<D>(friction, deg, mu, scheme);
    std::printf("[ measured ] %dD %-6s %-7s incline %2.0f deg (%s): acceleration %.5f vs %.5f (%+.2e)\n", D,
                integrate::scheme_name(scheme), friction, deg, rolls ? "rolls" : "slides", a, expect, a / expect - 1);
    EXPECT_NEAR(a / expect, 1, 1e-2) << D << "D " << friction << " " << deg << " deg";
  }
}

}  // namespace

TEST(Friction, InclineRollsBelowTheBoundAndSlidesAbove) {
  // Issue 27 item 7: a ball rolls down an incline (a = g sin / (1 + kappa)) below tan theta =
  // 3.5 mu (a disk: 3 mu) and slides above (a = g (sin - mu cos)), with the capped law and the
  // tangential spring.
  for (const char* fr : {"capped", "spring"})
    for (const auto scheme : {integrate::Scheme::RK2, integrate::Scheme::Verlet}) {
      check_incline<3>(fr, scheme);
      check_incline<2>(fr, scheme);
    }
}

TEST(Friction, SpringObliqueImpactsObeyCoulombAndAngularMomentum) {
  // The tangential spring on oblique ball-wall and disk-wall impacts, 5-85 deg: the tangential
  // impulse acts at the contact point, so the spin gained is the tangential momentum lost over
  // kappa (angular momentum about the contact point), and it is at most mu times the normal
  // impulse (|dv_t| <= mu (1 + e) v_n, Coulomb).
  for (const auto scheme : {integrate::Scheme::RK2, integrate::Scheme::Verlet}) {
    Real worst_l = 0, worst_c = -1;
    for (int deg = 5; deg <= 85; deg += 10) {
      const Oblique o3 = oblique<3>("spring", deg, scheme), o2 = oblique<2>("spring", deg, scheme);
      for (int d = 0; d < 2; ++d) {
        const Oblique& o = d == 0 ? o3 : o2;
        const Real kappa = d == 0 ? 0.4 : 0.5;  // a ball, a disk
        worst_l = std::max(worst_l, std::abs(o.spin_signed - (1 - o.vt) / kappa));
        // (1 - vt) / (mu (1 + e) v_n / vt) <= 1: the Coulomb bound, from the theory's sliding value.
        const Real bound = 1 - o.vt_theory_sliding;
        worst_c = std::max(worst_c, (1 - o.vt) / bound - 1);
      }
    }
    std::printf(
        "[ measured ] spring, %s: |spin - lost tangential momentum / kappa| <= %.1e; impulse / Coulomb's "
        "bound - 1 <= %+.1e\n",
        integrate::scheme_name(scheme), worst_l, worst_c);
    EXPECT_LT(worst_l, 1e-9);
    EXPECT_LT(worst_c, 1e-3);
  }
}

namespace {

/// Two balls (r 5 mm, 2500 kg/m^3, k 1e5 N/m, zeta, mu 0.3, the tangential spring) meeting at
/// 1 m/s with an offset of 2 r sin(30 deg), velocity Verlet at 2e-6 s; ball 1's velocity and
/// spin after the contact. limit: [contact] friction_limit.
struct PairAfter {
  Vec<3> v, w;
};
PairAfter oblique_pair(const std::string& limit, Real zeta) {
  const Real r = 0.005, b = 2 * r * std::sin(30 * kPi / 180);
  char text[2048];
  std::snprintf(text, sizeof text, R"([simulation]
dimension = 3
dt = 2e-6
duration = 0.03
integrator = "verlet"
gravity = [0.0, 0.0, 0.0]
domain_min = [-0.05, -0.05, -0.05]
domain_max = [0.08, 0.05, 0.05]
[contact]
normal = "linear"
friction = "spring"
friction_limit = "%s"
[[material]]
density = 2500.0
stiffness = 1e5
shell = 0.05
friction = 0.3
damping_ratio = %.17g
[[particles]]
generator = "list"
positions = [[0.0, 0.0, 0.0], [0.03, %.17g, 0.0]]
radius = %.17g
velocities = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
)",
                limit.c_str(), zeta, b, r);
  auto sim = sim::build_simulation<3>(io::parse_case_string(text, "<oblique>"));
  sim->initialize();
  sim->run_steps(15000);
  const auto& s = sim->store();
  const std::size_t k = s.id[0] == 0 ? 0 : 1;
  return {s.v[k], s.w[k]};
}

}  // namespace

// The Coulomb limit of the whole normal force (friction_limit = "total") against LAMMPS 2021's
// gran/hooke/history on the same pair (Kt = 2/7 Kn, gamma_n = 2 zeta sqrt(k / m_eff), gamma_t =
// 0, xmu 0.3, fix nve/sphere), converged in its step: ball 1 leaves at (0.436272, -0.209076) m/s
// spinning at 51.411 rad/s at 2.5e-7 s (51.726, 51.502, 51.377 at 2e-6, 1e-6, 5e-7 s). The
// elastic limit (the default) differs there (71.5 rad/s), and is the same without a dashpot.
TEST(Friction, TheTotalNormalForceLimitIsLammpsHookeHistory) {
  const PairAfter tot = oblique_pair("total", 0.3), el = oblique_pair("elastic", 0.3);
  std::printf("[ measured ] zeta 0.3: total v (%.6f, %.6f) w_z %.3f; elastic v (%.6f, %.6f) w_z %.3f; LAMMPS "
              "(0.436272, -0.209076) 51.411\n",
              tot.v(0), tot.v(1), tot.w(2), el.v(0), el.v(1), el.w(2));
  // (granula at 2e-6 s against LAMMPS converged: within LAMMPS' own error at that step, 0.31)
  EXPECT_NEAR(tot.v(0), 0.436272, 3e-4);
  EXPECT_NEAR(tot.v(1), -0.209076, 3e-4);
  EXPECT_NEAR(tot.w(2), 51.411, 0.15);
  EXPECT_GT(el.w(2), 70);  // (the elastic limit: the contact sticks to its end)
  const PairAfter t0 = oblique_pair("total", 0), e0 = oblique_pair("elastic", 0);
  for (int c = 0; c < 3; ++c) {  // without a dashpot the two limits are one: the same bits
    EXPECT_EQ(t0.v(c), e0.v(c)) << c;
    EXPECT_EQ(t0.w(c), e0.w(c)) << c;
  }
}
