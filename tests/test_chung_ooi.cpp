// Chung & Ooi (2011), "Benchmark tests for verifying discrete element modelling codes at particle
// impact level", Granular Matter 13, 643-656: its eight tests, with Hertz from E and nu, Tsuji's
// dashpot set to the restitution e, and the tangential spring with Mindlin's stiffness
// 8 G* sqrt(R* delta) truncated at mu |F_e| (friction = "spring"), through the case reader:
//   1 elastic normal impact of two identical spheres (glass, limestone; 10 m/s each);
//   2 elastic normal impact of a sphere on a rigid plane (Al alloy, Mg alloy; 0.2 m/s);
//   3 normal impact with restitutions 0.2 .. 1 (alumina, cast iron; 3.9 m/s);
//   4 oblique impact on a plane at 3.9 m/s and incident angles 0.5 .. 85 deg (alumina, Al alloy);
//   5 oblique impact on a plane at v_n = 5 m/s and v_t = 0.1 .. 70 m/s (steel, polyethylene);
//   6 a spinning sphere on a plane at v_n = 0.2 m/s, w = 0.02 .. 21 rad/s (Al alloy, nylon);
//   7 two identical spinning spheres, 0.2 m/s each (Al alloy, copper);
//   8 a spinning sphere on a sphere five times larger at rest (Al alloy, nylon).
// The materials are the paper's as its peers' scripts (Yade's, PySPH's, MFIX's) list them. Expectations:
// Hertz's closed forms (tests 1-3), the restitution the dashpot is set to, and for the oblique
// tests the rigid-body Coulomb impulse where the contact slides throughout (exact: the
// tangential impulse is mu times the elastic normal impulse, and the dashpot's impulse over a
// contact is zero) and, at small normalised incident angles, the no-slip Hertz-Mindlin solution
// (the limit of Mindlin-Deresiewicz's theory, Maw, Barber & Fawcett 1976, as psi_1 -> 0),
// integrated here from its two ordinary differential equations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "granula/contact/law_registry.hpp"
#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"

using namespace granula;

namespace {

struct Material {
  const char* name;
  Real E, nu, rho;
};
// The paper's materials (E in Pa, nu, density in kg/m^3).
const Material kGlass{"glass", 4.8e10, 0.20, 2800};
const Material kLimestone{"limestone", 2.0e10, 0.25, 2500};
const Material kAlAlloy2{"aluminium_alloy", 7.0e10, 0.30, 2699};  // (test 2's: nu 0.30)
const Material kMgAlloy{"magnesium_alloy", 4.0e10, 0.35, 1800};
const Material kAlumina{"aluminium_oxide", 3.8e11, 0.23, 4000};
const Material kCastIron{"cast_iron", 1.0e11, 0.25, 7000};
const Material kAlAlloy{"aluminium_alloy", 7.0e10, 0.33, 2700};  // (tests 4, 6-8: nu 0.33)
const Material kSteel{"steel", 2.08e11, 0.30, 7850};
const Material kPolyethylene{"polyethylene", 1.0e9, 0.40, 1400};
const Material kNylon{"nylon", 2.5e9, 0.40, 1000};
const Material kCopper{"copper", 1.2e11, 0.35, 8900};

struct Grain {
  Real r;
  Vec<3> x, v, w;
};

/// One impact: grains of one material, on a rigid plane y = 0 (normal +y) or not.
struct Scene {
  Material mat;
  Real e = 1, mu = 0;  ///< restitution (1: none), friction (0: friction = "none")
  bool wall = false;
  std::vector<Grain> grains;
  Real dt = 0;
  const char* integrator = "verlet";
};

std::string num(Real x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}
std::string gnum(Real x) {
  char b[40];
  std::snprintf(b, sizeof b, "%g", x);
  return b;
}
std::string vec(const Vec<3>& v) { return "[" + num(v(0)) + ", " + num(v(1)) + ", " + num(v(2)) + "]"; }

/// The case file of a scene (what cases/chung_ooi/*.toml hold).
std::string case_text(const Scene& s) {
  std::string t = "[simulation]\ndimension = 3\ndt = " + num(s.dt) + "\nduration = 1.0\nintegrator = \"" +
                  s.integrator + "\"\ngravity = [0.0, 0.0, 0.0]\n";
  t += std::string("[contact]\nnormal = \"hertz\"\nfriction = \"") + (s.mu > 0 ? "spring" : "none") + "\"\n";
  auto material = [&](const char* name, Real E, Real nu, Real rho) {
    t += std::string("[[material]]\nname = \"") + name + "\"\ndensity = " + num(rho) + "\nyoungs_modulus = " + num(E) +
         "\npoisson_ratio = " + num(nu) + "\nshell = 0.01\nfriction = " + num(s.mu) + "\n";
    if (s.e < 1) t += "restitution = " + num(s.e) + "\n";  // (a pair's damping ratio is its materials' mean)
  };
  material(s.mat.name, s.mat.E, s.mat.nu, s.mat.rho);
  if (s.wall) {
    material("rigid", 1e30, 0, 1000);
    t += "[[wall]]\ntype = \"plane\"\nmaterial = \"rigid\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n";
  }
  std::string pos, rad, vel, ang;
  for (const Grain& g : s.grains) {
    const char* sep = pos.empty() ? "" : ", ";
    pos += sep + vec(g.x);
    rad += sep + num(g.r);
    vel += sep + vec(g.v);
    ang += sep + vec(g.w);
  }
  t += std::string("[[particles]]\ngenerator = \"list\"\nmaterial = \"") + s.mat.name + "\"\npositions = [" + pos +
       "]\nradii = [" + rad + "]\nvelocities = [" + vel + "]\nangular_velocities = [" + ang + "]\n";
  return t;
}

/// What an impact gave: the grains after (by id), the contact's duration, deepest overlap and
/// largest force (|f| of grain 0 at the steps' ends: velocity Verlet's last evaluation is there).
struct Result {
  std::vector<Grain> after;
  std::vector<Real> mass, inertia;
  Real duration = 0, peak_overlap = 0, peak_force = 0;
  Vec<3> normal_at_peak = Vec<3>::Zero();  ///< a pair's line of centres (0 towards 1) at the deepest overlap
};

Result run(const Scene& sc) {
  const io::CaseConfig c = io::parse_case_string(case_text(sc), "chung_ooi");
  auto sim = sim::build_simulation<3>(c);
  sim->initialize();
  const auto& s = sim->store();
  auto at = [&](long id) {
    for (std::size_t i = 0; i < s.n_owned; ++i)
      if (s.id[i] == id) return i;
    ADD_FAILURE() << "no grain " << id;
    return std::size_t(0);
  };
  auto overlap = [&] {
    const std::size_t a = at(0);
    if (sc.wall) return sc.grains[0].r - s.x[a](1);
    return sc.grains[0].r + sc.grains[1].r - (s.x[at(1)] - s.x[a]).norm();
  };
  Result out;
  Real prev = overlap(), tprev = sim->time(), t_on = -1, t_off = -1;
  for (long k = 0; k < 200000 && t_off < 0; ++k) {
    sim->step();
    const Real o = overlap(), t = sim->time();
    if (t_on < 0 && prev <= 0 && o > 0) t_on = tprev + (t - tprev) * prev / (prev - o);
    if (t_on >= 0 && prev > 0 && o <= 0) t_off = tprev + (t - tprev) * prev / (prev - o);
    if (o > 0) out.peak_force = std::max(out.peak_force, Vec<3>(s.f[at(0)]).norm());
    if (o > out.peak_overlap && !sc.wall) out.normal_at_peak = (s.x[at(1)] - s.x[at(0)]).normalized();
    out.peak_overlap = std::max(out.peak_overlap, o);
    prev = o;
    tprev = t;
  }
  EXPECT_GT(t_off, 0) << "the contact did not end";
  sim->run_steps(2);
  out.duration = t_off - t_on;
  for (long id = 0; id < long(sc.grains.size()); ++id) {
    const std::size_t i = at(id);
    out.after.push_back({s.radius[i], s.x[i], s.v[i], s.w[i]});
    out.mass.push_back(1 / s.inv_mass[i]);
    out.inertia.push_back(1 / s.inv_inertia[i]);
  }
  return out;
}

Real ball_mass(const Material& m, Real r) { return m.rho * 4.0 / 3.0 * kPi * r * r * r; }

// ---- Hertz's closed forms (tests 1-3) ----

/// A Hertz impact at relative speed v: the deepest overlap (15 m* v^2 / (16 E* sqrt R*))^(2/5),
/// the largest force (4/3) E* sqrt(R*) delta_max^(3/2) and the duration
/// 2 (delta_max / v) int_0^1 (1 - x^(5/2))^(-1/2) dx = (delta_max / v) (4/5) B(2/5, 1/2).
struct Hertz {
  Real duration, overlap, force;
};
Hertz hertz(Real ms, Real Rs, Real Es, Real v) {
  Hertz h;
  h.overlap = std::pow(15 * ms * v * v / (16 * Es * std::sqrt(Rs)), 0.4);
  h.force = 4.0 / 3.0 * Es * std::sqrt(Rs) * std::pow(h.overlap, 1.5);
  h.duration = h.overlap / v * 0.8 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  return h;
}

/// A normal impact of one sphere on the plane (wall) or of two equal spheres head-on at the
/// relative speed v, at `steps` steps a contact; returns the measurement and Hertz's values.
Result normal_impact(const Material& m, Real r, Real v, Real e, bool wall, Real steps, Hertz& th) {
  const Real mass = ball_mass(m, r);
  const Real ms = wall ? mass : mass / 2, Rs = wall ? r : r / 2;
  const Real Es = wall ? m.E / (1 - m.nu * m.nu) : m.E / (2 * (1 - m.nu * m.nu));
  th = hertz(ms, Rs, Es, v);
  Scene sc{m, e, 0, wall, {}, th.duration / steps, "verlet"};
  const Real gap = 2.5 * v * sc.dt;  // (the contact begins within the third step)
  if (wall) {
    sc.grains.push_back({r, Vec<3>(0, r + gap, 0), Vec<3>(0, -v, 0), Vec<3>::Zero()});
  } else {
    sc.grains.push_back({r, Vec<3>(0, 0, 0), Vec<3>(0.5 * v, 0, 0), Vec<3>::Zero()});
    sc.grains.push_back({r, Vec<3>(2 * r + gap, 0, 0), Vec<3>(-0.5 * v, 0, 0), Vec<3>::Zero()});
  }
  return run(sc);
}

Real normal_restitution(const Result& res, bool wall, Real v) {
  if (wall) return res.after[0].v(1) / v;
  return (res.after[1].v(0) - res.after[0].v(0)) / v;
}

void check_elastic(const Material& m, Real r, Real v, bool wall, const char* test) {
  Hertz th;
  const Result res = normal_impact(m, r, v, 1, wall, 100, th);
  const Real e = normal_restitution(res, wall, v);
  std::printf(
      "[ measured ] %s, %s: duration %.4e s (%+.1e), deepest overlap %.4e m (%+.1e), largest force %.4e N (%+.1e), "
      "restitution %+.1e\n",
      test, m.name, res.duration, res.duration / th.duration - 1, res.peak_overlap, res.peak_overlap / th.overlap - 1,
      res.peak_force, res.peak_force / th.force - 1, e - 1);
  // At 100 steps a contact: the crossings are interpolated linearly, the peaks sampled at the
  // steps (a sampled peak is low by about (pi / 100)^2 / 8 = 1.2e-4, the force by 1.5 times that).
  EXPECT_NEAR(res.duration / th.duration, 1, 1e-3) << test << " " << m.name;
  EXPECT_NEAR(res.peak_overlap / th.overlap, 1, 1e-3) << test << " " << m.name;
  EXPECT_NEAR(res.peak_force / th.force, 1, 1e-3) << test << " " << m.name;
  EXPECT_NEAR(e, 1, 1e-4) << test << " " << m.name;
}

// ---- the oblique impacts' theory (tests 4-8) ----

/// The no-slip Hertz-Mindlin impact in units of m* = k = v_n = 1: the overlap d'' = -d^(3/2) -
/// 2 zeta sqrt(3/2) d^(1/4) d' (Tsuji's dashpot, the model's), the contact points' tangential
/// displacement x'' = -kappa (3/2) d^(1/2) x (k_t = ratio x dF/d delta, over m_t; kappa = ratio
/// m* / m_t), from d = x = 0, d' = x' = 1 to the return of d to 0, by RK4 at 40 000 steps a
/// contact. Returns x' there: the slip after over the slip before, u' / u_0. (Without a dashpot
/// the incremental law dF_t = -k_t dx gives the same number, to 1e-7; with one it does not.)
Real no_slip_rebound(Real kappa, Real zeta, Real* restitution = nullptr) {
  auto rhs = [&](const Real (&y)[4], Real (&f)[4]) {
    const Real d = y[0] > 0 ? y[0] : 0;
    f[0] = y[1];
    f[1] = -d * std::sqrt(d) - 2 * zeta * std::sqrt(1.5) * std::sqrt(std::sqrt(d)) * y[1];
    f[2] = y[3];
    f[3] = -kappa * 1.5 * std::sqrt(d) * y[2];
  };
  const Real h = 8e-5;
  Real y[4] = {0, 1, 0, 1};
  for (int n = 0; n < 10000000; ++n) {
    Real k1[4], k2[4], k3[4], k4[4], t[4], yn[4];
    rhs(y, k1);
    for (int c = 0; c < 4; ++c) t[c] = y[c] + 0.5 * h * k1[c];
    rhs(t, k2);
    for (int c = 0; c < 4; ++c) t[c] = y[c] + 0.5 * h * k2[c];
    rhs(t, k3);
    for (int c = 0; c < 4; ++c) t[c] = y[c] + h * k3[c];
    rhs(t, k4);
    for (int c = 0; c < 4; ++c) yn[c] = y[c] + h / 6 * (k1[c] + 2 * k2[c] + 2 * k3[c] + k4[c]);
    if (n > 10 && yn[0] <= 0) {
      const Real a = y[0] / (y[0] - yn[0]);
      if (restitution) *restitution = -(y[1] + a * (yn[1] - y[1]));
      return y[3] + a * (yn[3] - y[3]);
    }
    for (int c = 0; c < 4; ++c) y[c] = yn[c];
  }
  return 0;
}

/// Mindlin's k_t over Hertz's dF/d delta for one material against itself or a rigid plane:
/// 8 G* / (2 E*) = 2 (1 - nu) / (2 - nu).
Real mindlin_ratio(const Material& m) { return 2 * (1 - m.nu) / (2 - m.nu); }

/// An oblique impact of grain 0 on the plane or on grain 1, measured against the theory. The
/// contact's normal n points from grain 0 towards its partner: the plane's -y, or a pair's line of
/// centres at the deepest overlap (it turns during the contact by the centres' tangential
/// displacement over their distance, 2e-4 rad in test 7; taking it at the middle of the contact
/// leaves the second order). Grain 0's impulse P = m_0 (v_0' - v_0), its normal part
/// P_n = -P.n and tangential part P_t; the slip u is the tangential velocity of grain 0's contact
/// point relative to its partner's (before: along the line of centres at the start, +x; after:
/// at the end).
struct Oblique {
  Real psi1 = 0;          ///< the normalised incident angle 2 |u_0| / (mu (1 + e) v_n)
  Real e = 0;             ///< the normal restitution measured
  Real jt_over_mujn = 0;  ///< |P_t| / (mu P_n): 1 when the contact slides throughout
  Real slip_ratio = 0;    ///< u' . u_0 / |u_0|^2 (the normalised rebound angle psi_2 over psi_1)
  Real no_slip = 0;       ///< the same from the no-slip solution
  Real sliding = 0;       ///< the same from Coulomb's impulse: 1 - mu P_n / (m_t |u_0|)
  Real momentum = 0;      ///< |P + m_1 (v_1' - v_1)| / |P| (pairs), 0 for the plane
  Real moment = 0;        ///< the spins' change against the impulse's moment r n x P_t: |I dw - r n x P_t| / |r P_t|
  Real same_moment = 0;   ///< pairs: |I_0 dw_0 / r_0 - I_1 dw_1 / r_1| / |I_0 dw_0 / r_0|
  Real vt_restitution = 0, spin_after = 0, rebound_angle = 0;  ///< C&O's quantities (the plane)
};

Vec<3> contact_slip(const std::vector<Grain>& g, bool wall, const Vec<3>& n) {
  Vec<3> vc = g[0].v + g[0].w.cross(g[0].r * n);
  if (!wall) vc -= g[1].v + g[1].w.cross(-g[1].r * n);
  return vc - vc.dot(n) * n;
}

Oblique oblique(const Scene& sc) {
  const bool wall = sc.wall;
  const Result res = run(sc);
  const auto& b = sc.grains;
  const auto& a = res.after;
  const Vec<3> n0 = wall ? Vec<3>(0, -1, 0) : Vec<3>(1, 0, 0);
  const Vec<3> n = wall ? n0 : res.normal_at_peak;
  const Vec<3> n1 = wall ? n0 : Vec<3>((a[1].x - a[0].x).normalized());
  const Real m0 = res.mass[0], I0 = res.inertia[0];
  Real ms = m0, inv_mt = 1 / m0 + b[0].r * b[0].r / I0;
  if (!wall) {
    const Real m1 = res.mass[1], I1 = res.inertia[1];
    ms = m0 * m1 / (m0 + m1);
    inv_mt += 1 / m1 + b[1].r * b[1].r / I1;
  }
  const Real mt = 1 / inv_mt;
  const Vec<3> P = m0 * (a[0].v - b[0].v);
  const Real Pn = -P.dot(n);
  const Vec<3> Pt = P - P.dot(n) * n;
  const Vec<3> u0 = contact_slip(b, wall, n0), u1 = contact_slip(a, wall, n1);
  const Real vn = wall ? -b[0].v(1) : (b[0].v - b[1].v).dot(n0);
  Oblique o;
  o.e = wall ? a[0].v(1) / vn : (a[1].v - a[0].v).dot(n1) / vn;
  o.psi1 = 2 * u0.norm() / (sc.mu * (1 + o.e) * vn);
  o.jt_over_mujn = Pt.norm() / (sc.mu * Pn);
  o.slip_ratio = u1.dot(u0) / u0.squaredNorm();
  o.sliding = 1 - sc.mu * Pn / (mt * u0.norm());
  const Real zeta = contact::zeta_for_restitution(contact::normal_law("hertz"), sc.e);
  o.no_slip = no_slip_rebound(mindlin_ratio(sc.mat) * ms / mt, zeta);
  // The tangential impulse acts at the contact point: I dw = r n x P_t (grain 0; the partner
  // takes -P_t at -r_1 n, the same moment).
  const Vec<3> dL0 = I0 * (a[0].w - b[0].w);
  o.moment = (dL0 - b[0].r * n.cross(Pt)).norm() / (b[0].r * Pt.norm());
  if (!wall) {
    const Vec<3> P1 = res.mass[1] * (a[1].v - b[1].v), dL1 = res.inertia[1] * (a[1].w - b[1].w);
    o.momentum = (P + P1).norm() / P.norm();
    o.same_moment = (dL0 / b[0].r - dL1 / b[1].r).norm() / (dL0.norm() / b[0].r);
  } else {
    const Real vt = b[0].v(0);
    o.vt_restitution = vt != 0 ? a[0].v(0) / vt : 0;
    o.spin_after = a[0].w(2);
    o.rebound_angle = std::atan2(a[0].v(0) + a[0].w(2) * b[0].r, a[0].v(1)) * 180 / kPi;  // the contact point's
  }
  return o;
}

/// The steps of a contact at the normal speed v_n (Hertz's duration over `steps`).
Real step_for(const Material& m, Real r, Real vn, bool wall, Real r2 = 0, Real steps = 100) {
  const Real mass = ball_mass(m, r);
  Real ms = mass, Rs = r, Es = m.E / (1 - m.nu * m.nu);
  if (!wall) {
    const Real m2 = ball_mass(m, r2);
    ms = mass * m2 / (mass + m2);
    Rs = r * r2 / (r + r2);
    Es = m.E / (2 * (1 - m.nu * m.nu));
  }
  return hertz(ms, Rs, Es, vn).duration / steps;
}

/// A sphere on the plane at (v_t, -v_n), spinning at w about z (its contact point's slip is
/// v_t + w r), starting 2.5 steps from contact.
Scene on_plane(const Material& m, Real e, Real mu, Real r, Real vt, Real vn, Real w, const char* integ) {
  Scene sc{m, e, mu, true, {}, step_for(m, r, vn, true), integ};
  sc.grains.push_back({r, Vec<3>(0, r + 2.5 * vn * sc.dt, 0), Vec<3>(vt, -vn, 0), Vec<3>(0, 0, w)});
  return sc;
}

/// Grain 0 (radius r, at v_n along +x, spinning at w0 about z) on grain 1 (radius r1, at -v1,
/// spinning at w1).
Scene pair(const Material& m, Real e, Real mu, Real r, Real r1, Real v0, Real v1, Real w0, Real w1,
           const char* integ) {
  Scene sc{m, e, mu, false, {}, step_for(m, r, v0 + v1, false, r1), integ};
  sc.grains.push_back({r, Vec<3>(0, 0, 0), Vec<3>(v0, 0, 0), Vec<3>(0, 0, w0)});
  sc.grains.push_back({r1, Vec<3>(r + r1 + 2.5 * (v0 + v1) * sc.dt, 0, 0), Vec<3>(-v1, 0, 0), Vec<3>(0, 0, w1)});
  return sc;
}

/// Tolerances, the same for every oblique test:
/// * sliding throughout (psi_1 at least twice the rigid-body bound 2 m* / m_t, where the slip
///   keeps its sense with a margin): the slip after, u' / u_0 = 1 - mu P_n / (m_t |u_0|), and
///   |P_t| = mu P_n, within 5e-4 (plane) or 1e-3 (pairs: the line of centres turns). The
///   spring is capped at mu |F_e| at every stage, and F_e's impulse is P_n only where the
///   dashpot's is zero, as it is in continuous time: at 100 steps a contact the steps leave
///   1.4e-4 of it at e = 0.5 (3e-14 without a dashpot);
/// * psi_1 <= 0.1 (far inside the sticking regime): u' / u_0 against the no-slip solution's
///   within 2e-3 with RK2; at the end of every contact the overlap and with it mu |F_e| go to
///   zero faster than k_t |x|, so the spring slides over a last part of the contact whose
///   length grows with psi_1 (the theory's microslip, which the model has not, is of the same
///   kind). The same with Verlet (at most 7.6e-4 measured; 0.1 before 2026-12-24, when its
///   spring added h times the slip of the velocity predicted at the new time, first order in the
///   step: -8.8e-2 at 100 steps a contact, -2.3e-2 at 400 on steel; now it adds the half-step
///   slip, contact::ForceInput::v_half);
/// * always: Coulomb's bound |P_t| <= mu P_n (to 1e-6; pairs 1e-3), the spins' change is the
///   moment of the tangential impulse (plane: 1e-9, the normal fixed; pairs: 1e-2 about the
///   mid-contact normal, and the same moment on both grains to 1e-9), and for pairs the
///   momentum is conserved (1e-9).
struct Worst {
  Real sliding = 0, sticking = 0, bound = -1, moment = 0, momentum = 0;
  int n_sliding = 0, n_sticking = 0;
};

void check(const Oblique& o, Real rigid_bound, bool is_pair, bool verlet, Worst& w, const std::string& what) {
  const Real tol_slide = is_pair ? 1e-3 : 5e-4;
  EXPECT_LT(o.jt_over_mujn, 1 + (is_pair ? 1e-3 : 1e-6)) << what;
  EXPECT_LT(o.moment, is_pair ? 1e-2 : 1e-9) << what;
  EXPECT_LT(o.same_moment, 1e-9) << what;
  EXPECT_LT(o.momentum, 1e-9) << what;
  w.bound = std::max(w.bound, o.jt_over_mujn - 1);
  w.moment = std::max(w.moment, o.moment);
  w.momentum = std::max({w.momentum, o.momentum, o.same_moment});
  if (o.psi1 >= 2 * rigid_bound) {
    ++w.n_sliding;
    w.sliding = std::max({w.sliding, std::abs(o.slip_ratio - o.sliding), std::abs(o.jt_over_mujn - 1)});
    EXPECT_NEAR(o.slip_ratio, o.sliding, tol_slide) << what << " (sliding, psi_1 " << o.psi1 << ")";
    EXPECT_NEAR(o.jt_over_mujn, 1, tol_slide) << what << " (sliding, psi_1 " << o.psi1 << ")";
  }
  if (o.psi1 <= 0.1) {
    ++w.n_sticking;
    if (std::abs(o.slip_ratio - o.no_slip) > std::abs(w.sticking)) w.sticking = o.slip_ratio - o.no_slip;
    EXPECT_NEAR(o.slip_ratio, o.no_slip, 2e-3) << what << " (sticking, psi_1 " << o.psi1 << ")";
  }
  std::printf("  %-34s psi_1 %7.3f  e %.4f  u'/u %+.5f (sliding %+.5f, no-slip %+.5f)  |P_t|/(mu P_n) %.5f\n",
              what.c_str(), o.psi1, o.e, o.slip_ratio, o.sliding, o.no_slip, o.jt_over_mujn);
}

void report(const char* test, const char* mat, const Worst& w) {
  std::printf(
      "[ measured ] %s, %s: sliding (%d impacts) |u'/u - Coulomb's| and |P_t / (mu P_n) - 1| <= %.1e; sticking (%d) "
      "u'/u - no-slip %+.1e; Coulomb's bound exceeded by %+.1e; spin vs impulse moment %.1e; momentum %.1e\n",
      test, mat, w.n_sliding, w.sliding, w.n_sticking, w.sticking, w.bound, w.moment, w.momentum);
  EXPECT_GT(w.n_sliding, 0);
  EXPECT_GT(w.n_sticking, 0);
}

const char* const kIntegrators[] = {"rk2", "verlet"};
bool is_verlet(const char* integ) { return std::string(integ) == "verlet"; }

}  // namespace

TEST(ChungOoi, NoSlipSolutionMeetsItsLimits) {
  // The reference itself: without a dashpot it returns the speed it started with (e = 1); with
  // kappa = 1 the tangential motion is the normal one (x = d: x' = -1 at the end); with the
  // dashpot ratio solved for e it gives e (the library's own solution, by another integrator).
  Real e = 0;
  EXPECT_NEAR(no_slip_rebound(1, 0, &e), -1, 1e-6);  // (RK4 at 40 000 steps; sqrt(d) is not smooth at d = 0)
  EXPECT_NEAR(e, 1, 1e-6);
  for (const Real target : {0.5, 0.98}) {
    no_slip_rebound(3, contact::zeta_for_restitution(contact::normal_law("hertz"), target), &e);
    EXPECT_NEAR(e, target, 1e-6);
  }
  // Alumina, nu 0.23: kappa = 3.5 x 2 (1 - nu) / (2 - nu) = 3.045: the tangential spring's
  // oscillation is sqrt(kappa) times as fast as the normal one, and the contact point leaves
  // with the slip it came with (Maw et al.'s small-angle branch, psi_2 = -psi_1 in their sense).
  std::printf("[ measured ] no-slip rebound u' / u: kappa 3.045 (alumina) %.6f, 2.81 (Al alloy) %.6f\n",
              no_slip_rebound(3.5 * mindlin_ratio(kAlumina), 0), no_slip_rebound(3.5 * mindlin_ratio(kAlAlloy), 0));
}

TEST(ChungOoi, Test1TwoIdenticalSpheres) {
  for (const Material& m : {kGlass, kLimestone}) check_elastic(m, 0.01, 20, false, "C&O test 1");
}

TEST(ChungOoi, Test2SphereOnARigidPlane) {
  for (const Material& m : {kAlAlloy2, kMgAlloy}) check_elastic(m, 0.1, 0.2, true, "C&O test 2");
}

TEST(ChungOoi, Test3Restitution) {
  // The restitution the dashpot is set to (its ratio solved for e, c ~ delta^(1/4)) at 3.9 m/s.
  for (const Material& m : {kAlumina, kCastIron}) {
    Real worst = 0;
    for (const Real e : {0.2, 0.4, 0.6, 0.8, 1.0}) {
      Hertz th;
      const Result res = normal_impact(m, 0.0025, 3.9, e, true, 100, th);
      const Real got = normal_restitution(res, true, 3.9);
      worst = std::max(worst, std::abs(got - e));
      EXPECT_NEAR(got, e, 1e-3) << m.name << " e " << e;
    }
    std::printf("[ measured ] C&O test 3, %s, e = 0.2 .. 1.0: |e_measured - e| <= %.1e\n", m.name, worst);
  }
}

TEST(ChungOoi, Test4ObliqueAtConstantSpeed) {
  // 3.9 m/s at incident angles from the normal 0.5 .. 85 deg (the paper's 5 .. 85 and two
  // below: mu = 0.092 puts 5 deg at psi_1 = 0.96, already past the sticking regime), e 0.98.
  for (const char* integ : kIntegrators)
    for (const Material& m : {kAlumina, kAlAlloy}) {
      Worst w;
      for (const Real deg : {0.5, 0.9, 5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 85.0}) {
        const Real a = deg * kPi / 180;
        const Oblique o = oblique(on_plane(m, 0.98, 0.092, 0.0025, 3.9 * std::sin(a), 3.9 * std::cos(a), 0, integ));
        check(o, 2 * 3.5, false, is_verlet(integ), w, std::string(m.name) + " " + integ + " " + gnum(deg) + " deg");
      }
      report((std::string("C&O test 4, ") + integ).c_str(), m.name, w);
    }
}

TEST(ChungOoi, Test5ObliqueAtConstantNormalSpeed) {
  // v_n = 5 m/s, v_t = 0.1 .. 70 m/s, R = 10 um, e = 1, mu = 0.3.
  for (const char* integ : kIntegrators)
    for (const Material& m : {kSteel, kPolyethylene}) {
      Worst w;
      for (const Real vt : {0.1, 0.3, 1.0, 3.0, 5.0, 10.0, 20.0, 30.0, 50.0, 70.0})
        check(oblique(on_plane(m, 1, 0.3, 1e-5, vt, 5, 0, integ)), 2 * 3.5, false, is_verlet(integ), w,
              std::string(m.name) + " " + integ + " v_t " + gnum(vt));
      report((std::string("C&O test 5, ") + integ).c_str(), m.name, w);
    }
}

TEST(ChungOoi, Test6SpinningSphereOnAPlane) {
  // v_n = 0.2 m/s, w = 0.02 .. 21 rad/s about the plane's tangent (the paper's 0.175 .. 21 and
  // two below: 0.175 rad/s is psi_1 = 0.29), R = 0.1 m, e = 0.5, mu = 0.4.
  for (const char* integ : kIntegrators)
    for (const Material& m : {kAlAlloy, kNylon}) {
      Worst w;
      for (const Real wz : {0.02, 0.05, 0.175, 0.5, 1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 21.0})
        check(oblique(on_plane(m, 0.5, 0.4, 0.1, 0, 0.2, wz, integ)), 2 * 3.5, false, is_verlet(integ), w,
              std::string(m.name) + " " + integ + " w " + gnum(wz));
      report((std::string("C&O test 6, ") + integ).c_str(), m.name, w);
    }
}

TEST(ChungOoi, Test7TwoIdenticalSpinningSpheres) {
  // 0.2 m/s each, both spinning at w about z in the same sense (their contact points slip at
  // 2 w r; spins of opposite sense do not slip: Friction.OppositeSpinsAboutAnyAxisStayAsTheyAre),
  // R = 0.1 m, e = 0.5, mu = 0.4. Two free spheres: m* / m_t = 1 + 1 / K as on the plane.
  for (const char* integ : kIntegrators)
    for (const Material& m : {kAlAlloy, kCopper}) {
      Worst w;
      for (const Real wz : {0.01, 0.025, 0.1, 0.5, 1.0, 2.0, 4.0, 8.0, 12.0, 16.0})
        check(oblique(pair(m, 0.5, 0.4, 0.1, 0.1, 0.2, 0.2, wz, wz, integ)), 2 * 3.5, true, is_verlet(integ), w,
              std::string(m.name) + " " + integ + " w " + gnum(wz));
      report((std::string("C&O test 7, ") + integ).c_str(), m.name, w);
    }
}

TEST(ChungOoi, Test8SpinningSphereOnALargerOne) {
  // A sphere of R = 0.1 m at 0.2 m/s spinning at w on one of 0.5 m at rest, same material,
  // e = 0.5, mu = 0.4. m* / m_t from the two masses and inertias.
  for (const char* integ : kIntegrators)
    for (const Material& m : {kAlAlloy, kNylon}) {
      const Real m0 = ball_mass(m, 0.1), m1 = ball_mass(m, 0.5);
      const Real ms = m0 * m1 / (m0 + m1), mt = 1 / (1 / m0 + 1 / m1 + 2.5 / m0 + 2.5 / m1);
      Worst w;
      for (const Real wz : {0.02, 0.05, 0.2, 1.0, 2.0, 4.0, 8.0, 16.0, 21.0})
        check(oblique(pair(m, 0.5, 0.4, 0.1, 0.5, 0.2, 0, wz, 0, integ)), 2 * ms / mt, true, is_verlet(integ), w,
              std::string(m.name) + " " + integ + " w " + gnum(wz));
      report((std::string("C&O test 8, ") + integ).c_str(), m.name, w);
    }
}

TEST(ChungOoi, SpringStartsAtTheContactsOnset) {
  // A sticking impact (steel on the plane, psi_1 = 0.067, no dashpot: sampled onset; alumina,
  // e 0.98: the onset window) whose contact closes at 8 phases of a step: u' / u_0 against the
  // no-slip solution within 1e-3 at 100 steps a contact with RK2 (spring_onset_share). Before
  // 2026-12-24 the spring counted the whole step in which the contact closed, and RK2 was 1.7e-2
  // off at the phase 0.5, 3.5e-2 at 50 steps a contact.
  Real worst = 0;
  for (const bool damped : {false, true})
    for (int p = 0; p < 8; ++p) {
      Scene sc = damped ? on_plane(kAlumina, 0.98, 0.092, 0.0025, 3.9 * std::sin(0.5 * kPi / 180),
                                   3.9 * std::cos(0.5 * kPi / 180), 0, "rk2")
                        : on_plane(kSteel, 1, 0.3, 1e-5, 0.1, 5, 0, "rk2");
      const Real vn = -sc.grains[0].v(1);
      sc.grains[0].x(1) = sc.grains[0].r + (2 + p / 8.0) * vn * sc.dt;
      const Oblique o = oblique(sc);
      worst = std::max(worst, std::abs(o.slip_ratio - o.no_slip));
      EXPECT_NEAR(o.slip_ratio, o.no_slip, 1e-3) << (damped ? "alumina" : "steel") << " phase " << p / 8.0;
    }
  std::printf("[ measured ] sticking impacts, 8 onset phases, rk2, 100 steps a contact: |u'/u - no-slip| <= %.1e\n",
              worst);
}

TEST(ChungOoi, TheSpringConvergesAsTheStepSquared) {
  // The tangential spring against the step, with RK2 and velocity Verlet: C&O test 4 (alumina on
  // the plane) at 5, 10 and 20 deg, where the contact sticks, sticks and slides, and slides then
  // sticks again; and test 7 (two aluminium spheres spinning at 0.5 and 2 rad/s: a pair). The
  // slip after, u' / u_0, and the spin after (relative), at 50, 100 and 200 steps a contact,
  // against RK4 at 800. Both schemes are second order: from 50 to 200 steps the error falls by 8
  // or more (first order: 4; Verlet measured 10-55), or it is below 2e-4 (RK2: at most 1.5e-4 at
  // 200 steps, at the level of the onset's sampling, which shifts with the step); at 100 steps
  // within 5e-3 (spin: 2e-2; Verlet's 5 deg impact 6.2e-4 and 3.7e-3, its spin after being
  // small, 16 rad/s against 204 at 10 deg). Before 2026-12-24 both were first order
  // (each error halved from 50 to 100 to 200 steps): Verlet's spring added h times the slip of
  // the predicted velocity (u'/u_0 2.7e-2 off at 10 deg and 100 steps), and with either scheme
  // the truncation held the displacement of the step's end against the last stage's limit,
  // which matters where a sliding contact sticks again (5 deg, RK2: u'/u_0 2.4e-2 and the spin
  // 14 % off at 100 steps).
  struct Impact {
    const char* what;
    Scene (*make)(const char*);
  };
  const Impact impacts[] = {
      {"plane 5 deg",
       [](const char* i) {
         return on_plane(kAlumina, 0.98, 0.092, 0.0025, 3.9 * std::sin(5 * kPi / 180), 3.9 * std::cos(5 * kPi / 180), 0,
                         i);
       }},
      {"plane 10 deg",
       [](const char* i) {
         return on_plane(kAlumina, 0.98, 0.092, 0.0025, 3.9 * std::sin(10 * kPi / 180), 3.9 * std::cos(10 * kPi / 180),
                         0, i);
       }},
      {"plane 20 deg",
       [](const char* i) {
         return on_plane(kAlumina, 0.98, 0.092, 0.0025, 3.9 * std::sin(20 * kPi / 180), 3.9 * std::cos(20 * kPi / 180),
                         0, i);
       }},
      {"pair, spins 0.5 / 2 rad/s",
       [](const char* i) { return pair(kAlAlloy, 0.5, 0.4, 0.1, 0.1, 0.2, 0.2, 0.5, 2.0, i); }},
  };
  for (const Impact& im : impacts) {
    Scene ref_sc = im.make("rk4");
    ref_sc.dt *= 100.0 / 800;
    const Oblique ref = oblique(ref_sc);
    for (const char* integ : kIntegrators) {
      Real err[3][2];
      const Real steps[3] = {50, 100, 200};
      for (int k = 0; k < 3; ++k) {
        Scene sc = im.make(integ);
        sc.dt *= 100 / steps[k];
        const Oblique o = oblique(sc);
        err[k][0] = std::abs(o.slip_ratio - ref.slip_ratio);
        err[k][1] = sc.wall ? std::abs(o.spin_after - ref.spin_after) / std::abs(ref.spin_after) : Real(0);
      }
      std::printf(
          "[ measured ] %s, %s: |u'/u_0 - RK4's| %.2e %.2e %.2e, spin (relative) %.2e %.2e %.2e at 50, 100, 200 "
          "steps\n",
          im.what, integ, err[0][0], err[1][0], err[2][0], err[0][1], err[1][1], err[2][1]);
      for (int c = 0; c < 2; ++c) {
        EXPECT_TRUE(err[2][c] < 2e-4 || err[0][c] >= 8 * err[2][c])
            << im.what << " " << integ << (c ? " spin" : " slip") << ": " << err[0][c] << " then " << err[2][c];
        EXPECT_LT(err[1][c], c ? 2e-2 : 5e-3) << im.what << " " << integ << (c ? " spin" : " slip");
      }
    }
  }
}

TEST(ChungOoi, ARockingBallKeepsItsAmplitudeWithVerlet) {
  // A ball (r 1 cm, linear k 1e5 N/m, mu 0.5) resting on a plane under gravity, set rocking on
  // its tangential spring at 1e-4 m/s (the spring's force 1e-3 N, far below mu m g = 0.05 N: it
  // sticks), at 50 steps a contact (omega h = 0.063), 10^5 steps without any damping. The
  // oscillation is undamped: velocity Verlet, whose spring integrates the half-step velocities as
  // its positions do, keeps its amplitude (largest |v_x| over the last 2 000 steps against the
  // first) within 1e-3. Before 2026-12-24 its spring added the slip of the predicted velocity and
  // damped the rocking, first order in h; a trapezoid of predicted slips (second order) made it
  // grow as (omega h)^4 / 8 a step, 16 % in 2.5e5 steps.
  const std::string text = R"([simulation]
dimension = 3
dt = 2.04e-5
duration = 10.0
integrator = "verlet"
gravity = [0.0, -9.81, 0.0]
[contact]
normal = "linear"
friction = "spring"
[[material]]
name = "glass"
density = 2500.0
stiffness = 1.0e5
friction = 0.5
[[wall]]
type = "plane"
material = "glass"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
[[particles]]
generator = "list"
material = "glass"
positions = [[0.0, 0.009999, 0.0]]
radius = 0.01
velocities = [[1.0e-4, 0.0, 0.0]]
)";
  auto sim = sim::build_simulation<3>(io::parse_case_string(text, "rocking"));
  sim->initialize();
  Real first = 0, last = 0;
  const long n = 100000, window = 2000;
  for (long k = 0; k < n; ++k) {
    sim->step();
    const Real vx = std::abs(sim->store().v[0](0));
    if (k < window) first = std::max(first, vx);
    if (k >= n - window) last = std::max(last, vx);
  }
  std::printf("[ measured ] a rocking ball, Verlet, 1e5 steps: amplitude %.6e then %.6e (ratio %.6f)\n", first, last,
              last / first);
  EXPECT_GT(first, 0.9e-4);
  EXPECT_NEAR(last / first, 1, 1e-3);
}

TEST(ChungOoi, TheTangentialDashpotDampsTheRockingAtItsRate) {
  // The rocking ball of ARockingBallKeepsItsAmplitudeWithVerlet with a normal dashpot of
  // damping ratio zeta = 0.01 (c_n = 2 zeta sqrt(k m), against the plane m_eff = m) and
  // tangential_damping = true: c_t = c_n. The contact point's slip u obeys m_t u' = -k_t xi - c_t u
  // (1 / m_t = 1 / m + r^2 / J = 3.5 / m; k_t = 2/7 k, so omega_0 = sqrt(k / m)): it decays as
  // exp(-gamma t), gamma = c_t / (2 m_t) = 3.5 zeta omega_0 (108 1/s). Measured: the largest
  // |u| e^(gamma t) over the first period and over the 21st agree within 3 % (the slip fell
  // by e^-4.4 between), with RK2 and Verlet. Without the key the same run keeps its slip
  // (within 1e-3 with Verlet).
  auto text = [](const char* integ, bool td) {
    return std::string("[simulation]\ndimension = 3\ndt = 2.04e-5\nduration = 10.0\nintegrator = \"") + integ +
           "\"\ngravity = [0.0, -9.81, 0.0]\n[contact]\nnormal = \"linear\"\nfriction = \"spring\"\n" +
           (td ? "tangential_damping = true\n" : "") +
           "[[material]]\nname = \"glass\"\ndensity = 2500.0\nstiffness = 1.0e5\nfriction = 0.5\n"
           "damping_ratio = 0.01\n[[wall]]\ntype = \"plane\"\nmaterial = \"glass\"\npoint = [0.0, 0.0, 0.0]\n"
           "normal = [0.0, 1.0, 0.0]\n[[particles]]\ngenerator = \"list\"\nmaterial = \"glass\"\n"
           "positions = [[0.0, 0.009999, 0.0]]\nradius = 0.01\nvelocities = [[1.0e-4, 0.0, 0.0]]\n";
  };
  const Real r = 0.01, m = 2500.0 * 4.0 / 3.0 * kPi * r * r * r, k = 1e5;
  const Real w0 = std::sqrt(k / m), gamma = 3.5 * 0.01 * w0, T = 2 * kPi / w0;
  for (const char* integ : kIntegrators)
    for (const bool td : {true, false}) {
      auto sim = sim::build_simulation<3>(io::parse_case_string(text(integ, td), "tangential_dashpot"));
      sim->initialize();
      Real first = 0, later = 0;
      while (sim->time() < 21 * T) {
        sim->step();
        const auto& s = sim->store();
        const Real t = sim->time();
        const Real u = std::abs(s.v[0](0) + r * s.w[0](2)) * (td ? std::exp(gamma * t) : Real(1));
        if (t < T) first = std::max(first, u);
        if (t >= 20 * T) later = std::max(later, u);
      }
      std::printf(
          "[ measured ] rocking ball, %s, tangential_damping %s: max |u| e^(gamma t) %.4e over the first "
          "period, %.4e over the 21st (ratio %.4f)\n",
          integ, td ? "on" : "off", first, later, later / first);
      if (td) {
        EXPECT_NEAR(later / first, 1, 3e-2) << integ;
      } else if (is_verlet(integ)) {
        EXPECT_NEAR(later / first, 1, 1e-3) << integ;
      }
    }
}

TEST(ChungOoi, TheTangentialDashpotNeverPushesAlongTheSlip) {
  // A ball (r 5 mm, 2500 kg/m^3, E 1e9 Pa, nu 0.3, restitution 0.5, mu 0.3) strikes a plane of
  // its own material at 1 m/s, 80 and 60 degrees from the normal, under Hertz-Mindlin with the
  // tangential dashpot, each Coulomb limit. The contact slides from its onset (tan 80 = 5.7 >
  // 3.5 mu): friction opposes the slip throughout, so the tangential velocity never rises above
  // its value at the impact and the spin never turns against the roll it is driven towards
  // (the ball moves along +x on a floor of normal +z: w_y >= 0). Where the dashpot alone
  // exceeded the cap, the truncation once stretched the spring backwards by c_t |u| / k_t while
  // k_t ~ sqrt(delta) was small; as k_t grew the spring drove the ball: vx 0.98481 -> 0.98822,
  // w_y -1.7 rad/s at 80 degrees (LIGGGHTS 3.8: vx only falls).
  for (const char* integ : kIntegrators)
    for (const char* limit : {"total", "elastic"})
      for (const Real deg : {80.0, 60.0}) {
        const Real a = deg * kPi / 180, vx0 = std::sin(a), vz0 = -std::cos(a);
        const std::string text = std::string("[simulation]\ndimension = 3\ndt = 2.0e-7\nduration = 4.0e-4\n") +
                                 "integrator = \"" + integ + "\"\ngravity = [0.0, 0.0, 0.0]\n" +
                                 "[contact]\nnormal = \"hertz\"\nfriction = \"spring\"\ntangential_damping = true\n" +
                                 "friction_limit = \"" + limit + "\"\n" +
                                 "[[material]]\ndensity = 2500.0\nyoungs_modulus = 1.0e9\npoisson_ratio = 0.3\n" +
                                 "restitution = 0.5\nfriction = 0.3\nshell = 0.05\n" +
                                 "[[wall]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n" +
                                 "[[particles]]\ngenerator = \"list\"\npositions = [[0.0, 0.0, 0.005002]]\n" +
                                 "radius = 0.005\nvelocities = [[" + num(vx0) + ", 0.0, " + num(vz0) + "]]\n";
        auto sim = sim::build_simulation<3>(io::parse_case_string(text, "oblique_td"));
        sim->initialize();
        Real vx_max = vx0, wy_min = 0, vx_end = vx0, wy_end = 0;
        const auto& s = sim->store();
        while (sim->time() < 4.0e-4) {
          sim->step();
          vx_max = std::max(vx_max, s.v[0](0));
          wy_min = std::min(wy_min, s.w[0](1));
          vx_end = s.v[0](0);
          wy_end = s.w[0](1);
        }
        std::printf(
            "[ measured ] %s, limit %s, %g degrees: vx %.6f -> %.6f (largest %.6f), w_y %.3f rad/s "
            "(least %.3e)\n",
            integ, limit, deg, vx0, vx_end, vx_max, wy_end, wy_min);
        EXPECT_LE(vx_max, vx0 * (1 + 1e-12)) << integ << " " << limit << " " << deg;
        EXPECT_GE(wy_min, -1e-9) << integ << " " << limit << " " << deg;
        EXPECT_LT(vx_end, vx0 - 1e-3) << integ << " " << limit << " " << deg;  // (friction acted)
      }
}

TEST(ChungOoi, TheCasesRunThroughTheirImpact) {
  // cases/chung_ooi/: each parses, builds and runs to its end, where its grains have met and
  // parted again without gaining kinetic energy (translation and rotation; the plane is fixed,
  // so only the pairs' momentum is conserved).
  const char* names[] = {"test1_two_spheres",   "test2_sphere_plane", "test3_restitution", "test4_oblique_angle",
                         "test5_oblique_tangential", "test6_spin_plane", "test7_two_spinning",
                         "test8_different_sizes"};
  for (const char* name : names) {
    const io::CaseConfig c =
        io::parse_case_file(std::string(GRANULA_SOURCE_DIR) + "/cases/chung_ooi/" + name + ".toml");
    auto sim = sim::build_simulation<3>(c);
    sim->initialize();
    const auto& s = sim->store();
    auto energy = [&] {
      Real ke = 0;
      for (std::size_t i = 0; i < s.n_owned; ++i)
        ke += 0.5 * s.v[i].squaredNorm() / s.inv_mass[i] + 0.5 * s.w[i].squaredNorm() / s.inv_inertia[i];
      return ke;
    };
    auto gap = [&] {
      if (s.n_owned == 1) return s.x[0](1) - s.radius[0];
      return (s.x[1] - s.x[0]).norm() - s.radius[0] - s.radius[1];
    };
    const Real e0 = energy(), g0 = gap();
    Real least = g0;
    const long steps = std::lround(c.duration / c.dt);
    for (long k = 0; k < steps; ++k) {
      sim->step();
      least = std::min(least, gap());
    }
    EXPECT_GT(g0, 0) << name;
    EXPECT_LT(least, 0) << name << ": no contact";
    EXPECT_GT(gap(), 0) << name << ": still in contact at the end";
    EXPECT_LE(energy(), e0 * (1 + 1e-5)) << name;  // (Verlet's own error at 100 steps a contact: 1e-6)
    std::printf("[ measured ] %s: kinetic energy after / before %.8f\n", name, energy() / e0);
  }
}
