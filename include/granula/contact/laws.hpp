// granula::contact — the contact law as small value types: a normal law, an optional normal
// dashpot and a friction law, combined in ContactLaw<...>::evaluate, which knows nothing of
// neighbour lists, MPI or I/O (it is tested on two particles). Depends on: core, particles.
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>

#include "granula/core/types.hpp"
#include "granula/particles/material.hpp"

namespace granula::contact {

// ---- normal laws: elastic force magnitude and its stiffness dF/d(delta) ----
struct LinearSpring {
  static constexpr const char* name = "linear";
  static constexpr bool constant_stiffness = true;
  static Real force(Real k, Real delta) { return k * delta; }
  static Real stiffness(Real k, Real /*delta*/) { return k; }
  static Real energy(Real k, Real delta) { return 0.5 * k * delta * delta; }  ///< stored: the integral of force
  /// Dashpot coefficient from the pair constant 2 zeta sqrt(k m_eff).
  static Real damping(Real c, Real /*delta*/) { return c; }
};
struct HertzSpring {
  static constexpr const char* name = "hertz";
  static constexpr bool constant_stiffness = false;
  static Real force(Real k, Real delta) { return k * delta * std::sqrt(delta); }
  static Real stiffness(Real k, Real delta) { return 1.5 * k * std::sqrt(delta); }
  static Real energy(Real k, Real delta) { return 0.4 * k * delta * delta * std::sqrt(delta); }
  /// 2 zeta sqrt(1.5 k sqrt(delta) m_eff) = (2 zeta sqrt(1.5 k m_eff)) delta^(1/4).
  static Real damping(Real c, Real delta) { return c * std::sqrt(std::sqrt(delta)); }
};

/// A conical contact (Sneddon): F = k delta^2 (k in N/m^2; for a cone of half-angle alpha on a
/// flat, k = (2 / pi) E* tan(alpha)), a stiffness growing linearly with the overlap.
struct ConeSpring {
  static constexpr const char* name = "cone";
  static constexpr bool constant_stiffness = false;
  static Real force(Real k, Real delta) { return k * delta * delta; }
  static Real stiffness(Real k, Real delta) { return 2 * k * delta; }
  static Real energy(Real k, Real delta) { return k * delta * delta * delta / 3; }
  /// 2 zeta sqrt(2 k delta m_eff) = (2 zeta sqrt(2 k m_eff)) delta^(1/2).
  static Real damping(Real c, Real delta) { return c * std::sqrt(delta); }
};

// ---- normal dashpot ----
struct NoDashpot {
  static constexpr bool enabled = false;
};
/// F_d = -c * (approach speed), c = 2 zeta sqrt(k_eff m_eff): for the linear spring this gives
/// the restitution exp(-zeta pi / sqrt(1 - zeta^2)). Not clipped: the contact ends when the
/// overlap returns to zero.
struct LinearDashpot {
  static constexpr bool enabled = true;
};

// ---- friction: Coulomb, mu |F_e|, against the tangential velocity of the contact points ----
// A friction law: name, enabled; scale(|v_t|, v_eps, floor), the factor on v_t; pair_frame's
// divisor and slips; rounding_floor (a slip at rounding level is none: floor, slip_floor) and
// project (the force is projected on the tangent plane once more).
/// The flags' defaults, which a law overrides where it differs.
struct FrictionDefaults {
  static constexpr bool rounding_floor = false;
  static constexpr bool project = false;
  static constexpr bool capped = false;
  static constexpr bool spring = false;
};
struct NoFriction : FrictionDefaults {
  static constexpr bool enabled = false;
  static constexpr const char* name = "none";
};
/// The paper's law: direction -v_t/|v_t| exactly, zero when v_t = 0. Its force is mu |F_e|
/// whatever the slip's size, so a slip of rounding size would act in full: the normal's own
/// rounding leaves v_t = v_r - (v_r . n) n a residue along n, and a head-on impact with no slip
/// rebounded with a restitution of 0.46-0.54 instead of 0.50, by the phase of its onset. So a
/// slip below kFloor of the contact's velocity scale (slip_floor: the sum of the components'
/// magnitudes, which is the same from either side) is none, and in 3D the force is projected
/// on the tangent plane once more (law_point): its normal part is then a rounding of its own.
/// kFloor: the positions' rounding puts into the normal a direction error of about eps |x| / R
/// (|x| the distance from the origin, R the centres' distance); 1e-12 allows |x| / R up to
/// about 1e3 with a margin (a real slip that small would be stopped within the step anyway).
struct ExactFriction : FrictionDefaults {
  static constexpr bool enabled = true;
  static constexpr const char* name = "exact";
  static constexpr bool rounding_floor = true;
  static constexpr bool project = true;
  static constexpr Real kFloor = 1e-12;
  static Real scale(Real vt, Real /*v_eps*/, Real floor) {
    const Real inv = 1 / vt;  // computed either way, then selected: no branch (pair_block.hpp)
    return vt > floor ? inv : 0;
  }
  /// pair_frame: the divisor of w = r2 v_t (any positive number where there is no slip) and
  /// whether the slip force acts (floor: on |w|).
  static Real divisor(Real w, Real /*v_eps*/, Real r2, Real floor) { return w > floor ? w : r2; }
  static bool slips(Real w, Real floor) { return w > floor; }
};
/// Regularised: -v_t / max(|v_t|, v_eps), linear below v_eps (no sign flip at rest; a slip of
/// rounding size gives a force of rounding size).
struct RegularizedFriction : FrictionDefaults {
  static constexpr bool enabled = true;
  static constexpr const char* name = "regularized";
  static Real scale(Real vt, Real v_eps, Real /*floor*/) { return 1 / std::max(vt, v_eps); }
  static Real divisor(Real w, Real v_eps, Real r2, Real /*floor*/) {
    return std::max(w, v_eps * r2);
  }  ///< (pair_frame)
  static bool slips(Real /*w*/, Real /*floor*/) { return true; }
};

/// Coulomb friction capped by the impulse that stops the slip within the step:
/// F_t = -min(mu |F_e|, m_t |u| / h) u / |u|, m_t the contact's tangential effective mass
/// (1 / m_t = 1 / m_i + 1 / m_j + r_i^2 / J_i + r_j^2 / J_j; a wall: 1 / m_i + r_i^2 / J_i) and h
/// the integrator's step. It is the regularised law with a speed of its own for each contact,
/// v_c = mu |F_e| h / m_t (law_point: the lane's stick = h / m_t): sliding, it is the exact
/// law; below v_c the slip relaxes at the rate 1 / h, which explicit steps follow without
/// overshooting (the regularised law's rate, mu |F_e| / (m_t v_eps), is hundreds of times 1 / h
/// at ordinary steps, and it chatters as the sign law does). As h -> 0 it tends to the exact
/// law. Without a step (stick = 0: a force evaluation outside a step) it is the sign law.
/// A clump member's m_t is its own ball's (not its body's).
struct CappedFriction : FrictionDefaults {
  static constexpr bool enabled = true;
  static constexpr const char* name = "capped";
  static constexpr bool capped = true;
  /// v_c is the lane's own (law_point); the smallest normal number keeps 0 / 0 away.
  static Real scale(Real vt, Real v_c, Real /*floor*/) {
    return 1 / std::max(std::max(vt, v_c), std::numeric_limits<Real>::min());
  }
};

/// A tangential spring with history (Cundall & Strack 1979): the contact's tangential
/// displacement xi, kept in the contact history (ContactHistory, kind "spring"), rotated into
/// the current tangent plane (its normal part dropped), F_t = -k_t xi truncated at the Coulomb
/// limit mu |F_e|. k_t = ratio x the normal law's stiffness dF/d delta (linear: ratio k; Hertz:
/// ratio 1.5 k sqrt(delta); with the ratio 2 (1 - nu) / (2 - nu) of equal materials, or
/// 4 G* / E* of a pair, that is Mindlin's 8 G* sqrt(R* delta): Hertz-Mindlin). Within a step the
/// force at a stage tau after the step's start takes xi = xi_0 + tau u (u the stage's slip); the
/// step's end proposes xi_0 + sum of the stages' weight x u, projected on the last stage's
/// tangent plane and truncated to |k_t xi| <= mu |F_e| (PairLoop / WallLoop::record_spring).
struct SpringFriction : FrictionDefaults {
  static constexpr bool enabled = true;
  static constexpr const char* name = "spring";
  static constexpr bool spring = true;
};

/// SpringFriction at the step's end: the proposed displacement x (2D: x[0], along t) without its
/// part along n (3D), truncated to |k_t x| <= lim (lim = mu |F_e|; k_t = the ratio x the normal
/// law's dF / d delta at the overlap, 0 out of contact: as law_point forms it). Seen from the other
/// grain, x and n are negated: the same bits, negated.
/// Without a branch (the scale is computed, then selected): the lanes' loops vectorise.
template <int D>
[[gnu::always_inline]] inline void truncate_spring(Real (&x)[3], const Real (&n)[D], Real kt, Real lim) {
  if constexpr (D == 3) {
    const Real xn = (x[0] * n[0] + x[1] * n[1]) + x[2] * n[2];
    for (int c = 0; c < 3; ++c) x[c] = x[c] - xn * n[c];
  }
  Real x2 = x[0] * x[0];
  if constexpr (D == 3) x2 = (x2 + x[1] * x[1]) + x[2] * x[2];
  const Real mag = kt * std::sqrt(x2);
  const Real s_any = lim / mag;
  const bool cut = mag > lim;
  for (int c = 0; c < (D == 3 ? 3 : 1); ++c) x[c] = cut ? x[c] * s_any : x[c];
}

/// SpringFriction at the step's last stage: the proposal x (the committed xi_0 plus the stages'
/// weights times their slips: the displacement at the step's end) truncated at the time of the
/// last stage's force, r before the end (r = the step less the stage's offset: RK2's midpoint and
/// velocity Verlet h / 2, RK4 0). That force held y = x - r u against the limit mu |F_e| of the
/// stage's overlap, so y is truncated (truncate_spring) and r u, projected on the tangent plane,
/// is added back. (Truncating x itself held the displacement of the step's end against the
/// limit of the stage: while a sliding contact unloads, that left the spring r |dF_e / dt| mu /
/// k_t too long when it stuck again, a first-order error in the tangential impulse.) r = 0: the
/// same bits as truncate_spring.
/// With the tangential dashpot (ct = c_t > 0) the force capped is F = k_t y + c_t u: where it
/// exceeds the limit, F is scaled to it and the spring with it, y lim / |F|: the spring keeps its
/// own direction, never stretched backwards to offset the dashpot. (LAMMPS' rule, y = (F lim / |F| - c_t u) / k_t, stretches the
/// spring backwards wherever the dashpot alone exceeds the cap: at an oblique impact's onset
/// under Hertz-Mindlin, where k_t ~ sqrt(delta) starts at zero, by c_t |u| / k_t. As k_t grew
/// with the overlap that spring then pushed the grain along its slip: a ball striking a plane
/// at 80 degrees gained 0.35 % of its tangential speed and spun backwards. LIGGGHTS caps the
/// spring alone and adds the dashpot only while the contact sticks.)
template <int D>
[[gnu::always_inline]] inline void truncate_spring_at_stage(Real (&x)[3], const Real (&u)[3], Real r,
                                                            const Real (&n)[D], Real kt, Real lim, Real ct = 0) {
  constexpr int K = D == 3 ? 3 : 1;
  Real y[3] = {0, 0, 0}, d[3] = {0, 0, 0};
  for (int c = 0; c < K; ++c) {
    d[c] = r * u[c];
    y[c] = x[c] - d[c];
  }
  if constexpr (D == 3) {
    const Real dn = (d[0] * n[0] + d[1] * n[1]) + d[2] * n[2];
    for (int c = 0; c < 3; ++c) d[c] = d[c] - dn * n[c];
  }
  Real z[3] = {y[0], y[1], y[2]};
  truncate_spring<D>(y, n, kt, lim);
  // The dashpot's rule (computed, then selected: no branch).
  if constexpr (D == 3) {
    const Real zn = (z[0] * n[0] + z[1] * n[1]) + z[2] * n[2];
    for (int c = 0; c < 3; ++c) z[c] = z[c] - zn * n[c];
  }
  Real F[3] = {0, 0, 0};
  for (int c = 0; c < K; ++c) F[c] = kt * z[c] + ct * u[c];
  Real F2 = F[0] * F[0];
  if constexpr (D == 3) F2 = (F2 + F[1] * F[1]) + F[2] * F[2];
  const Real mag = std::sqrt(F2);
  const bool cut = (kt > 0) & (mag > lim);
  const Real s_any = lim / mag;
  for (int c = 0; c < K; ++c) {
    const Real zc = cut ? z[c] * s_any : z[c];
    x[c] = (ct > 0 ? zc : y[c]) + d[c];
  }
}

/// SpringFriction at a stage tau after the start of a step h long (the integrator's window; 0:
/// none) of a contact whose displacement is still zero (fresh: none counted yet): the share of
/// the stage's weight over which it was closed. Its overlap, linear over the step at the
/// approach rate, crossed zero at s0 = tau - delta / rate; it adds its slip from s0 on,
/// (h - s0) / h of the weight, at least 0 (a window's contact that closes after the step) and at
/// most 2 - tau / h (one that closed after the previous step's stage, which did not count it:
/// RK2's midpoint samples a contact without a dashpot where delta > 0). Any other (counted
/// before, opening, no window): 1 exactly, so the proposal keeps its bits. (Counting whole steps
/// put up to 2 h |u| into a new contact's displacement, or left h |u| / 2 out: the spring was
/// first order in h, a sticking impact's rebound slip 1.7 % off at 100 steps a contact with RK2.
/// A contact whose slip was exactly zero until now counts its first slip as fresh: up to h / 2
/// too much, once.) In the step it closed in (fresh, share != 1) its displacement is not
/// truncated: RK2's midpoint holds it, the displacement at the step's end, against mu |F_e| at
/// an overlap of a part of the step's (at an onset at the midpoint: none, and a sticking impact
/// lost its first half step's displacement); the next step's force is capped by law_point all
/// the same. Without a branch (the record loops vectorise).
[[gnu::always_inline]] inline Real spring_onset_share(Real delta, Real rate, Real tau, Real h, bool fresh) {
  const bool onset = fresh & (rate > 0) & (h > 0);
  const Real r = onset ? rate : Real(1);
  const Real hs = onset ? h : Real(1);
  const Real share = ((hs - tau) + delta / r) / hs;
  const Real clamped = std::min(std::max(share, Real(0)), 2 - tau / hs);
  return onset ? clamped : Real(1);
}

/// The tangential dashpot's coefficient c_t of a SpringFriction contact ([contact]
/// tangential_damping, td = 1; else td = 0): the normal dashpot's coefficient at the overlap
/// delta (0 out of contact).
template <class Normal>
[[gnu::always_inline]] inline Real tangential_damping(Real td, Real cd, Real delta) {
  const Real c_any = td * Normal::damping(cd, delta);
  return delta > 0 ? c_any : Real(0);
}

/// ExactFriction's floor on a slip formed from the velocity terms a (N of them): kFloor times
/// their magnitudes' sum (0 for a law without one: not computed).
template <class Friction, int N>
[[gnu::always_inline]] inline Real slip_floor(const Real (&a)[N]) {
  if constexpr (Friction::rounding_floor) {
    Real s = std::abs(a[0]);
    for (int c = 1; c < N; ++c) s = s + std::abs(a[c]);
    return Friction::kFloor * s;
  } else {
    return 0;
  }
}

/// The 3D pair law's normal and slip from the centre-to-centre vector d (x_j - x_i, r2 = |d|^2)
/// with one division instead of two. With R = |d| and n = d / R, the slip of the contact points is
/// v_t = W / r2, W = r2 dv + R (sp x d) - (dv . d) d (dv = v_i - v_j, sp = r_i w_i + r_j w_j; sp x
/// d is normal to d, so v_r . n = dv . n), and the friction's factor 1 / max(|v_t|, v_eps) on v_t
/// is 1 / max(|W|, v_eps r2) on W. Both reciprocals, 1 / R for n and 1 / M (M = max(|W|, v_eps r2):
/// Friction::divisor) for the friction, come from the one division 1 / (R M): inv = M / (R M), fs =
/// R / (R M). (Zen 1 divides a vector of four doubles in two halves, and the law's square roots and
/// divisions were a third of the block's time.) Seen from j, d, dv and W change sign and r2, R, M
/// do not: n and the friction force are exactly negated. The exact law (ExactFriction) divides by
/// |W| where it is > 0 and has no slip force where it is at most its floor (Friction::slips,
/// slip_floor). The same scalar code serves the pair block (one lane) and ContactLaw::evaluate
/// (ContactState::framed), so that the two agree bit for bit.
template <class Friction>
[[gnu::always_inline]] inline void pair_frame(const Real (&d)[3], Real r2, Real R, const Real (&dv)[3],
                                              const Real (&sp)[3], Real v_eps, Real& inv, Real (&w)[3], Real& fs) {
  const Real c0 = sp[1] * d[2] - sp[2] * d[1];
  const Real c1 = sp[2] * d[0] - sp[0] * d[2];
  const Real c2 = sp[0] * d[1] - sp[1] * d[0];
  const Real dvd = (dv[0] * d[0] + dv[1] * d[1]) + dv[2] * d[2];
  w[0] = (r2 * dv[0] + R * c0) - dvd * d[0];
  w[1] = (r2 * dv[1] + R * c1) - dvd * d[1];
  w[2] = (r2 * dv[2] + R * c2) - dvd * d[2];
  const Real wn = std::sqrt((w[0] * w[0] + w[1] * w[1]) + w[2] * w[2]);
  // (ExactFriction: the floor on |W| = r2 |v_t|, from the terms dv and sp.)
  const Real terms[6] = {dv[0], dv[1], dv[2], sp[0], sp[1], sp[2]};
  const Real floor = r2 * slip_floor<Friction>(terms);
  const Real m = Friction::divisor(wn, v_eps, r2, floor);
  const Real ib = 1 / (R * m);
  inv = m * ib;
  const Real f = R * ib;
  fs = Friction::slips(wn, floor) ? f : Real(0);
}

/// Geometry and kinematics of one contact, from i's point of view.
template <int D>
struct ContactState {
  Vec<D> n;         ///< unit normal from i towards j (or towards the wall)
  Real delta;       ///< overlap > 0
  Real ri;          ///< lever arm on i (its radius)
  Real rj;          ///< lever arm on j (its radius; 0 for a wall)
  Vec<D> vi, vj;    ///< centre velocities (vj: the wall's velocity)
  Ang<D> wi, wj;    ///< angular velocities (wj = 0 for a wall)
  Real c_damp = 0;  ///< dashpot: 2 zeta sqrt(k' m_eff), resolved per pair at list builds
  /// Dashpot over part of the window (onset / exit inside the step, active_part): its force
  /// is phi * c(delta_d) * approach. phi = 1, delta_d = delta: sampled.
  Real phi = 1;
  Real delta_d = 0;
  Real stick = 0;  ///< CappedFriction: h / m_t (the step over the tangential effective mass)
  /// SpringFriction: the committed displacement (2D: along t, xi[0]), the stage's time since
  /// the step's start and k_t / (dF / d delta).
  Real xi[3] = {0, 0, 0};
  Real tau = 0, ktr = 0;
  /// SpringFriction, half: its slip is formed from these velocities instead of vi, vj, wi, wj
  /// (velocity Verlet's half-step ones, ForceInput::v_half; hvj the wall's at that time).
  bool half = false;
  Vec<D> hvi = Vec<D>::Zero(), hvj = Vec<D>::Zero();
  Ang<D> hwi = Ang<D>::Zero(), hwj = Ang<D>::Zero();
  /// 3D with friction, a pair (pair_frame): n is d * inv, and the slip is given as w (r2 v_t)
  /// with its factor fs (the regularised law: 1 / max(|w|, v_eps r2); the exact one: 1 / |w|,
  /// 0 at no slip) instead of being formed from n.
  bool framed = false;
  Vec<D> w;
  Real fs = 0;
};

/// Contact onset and exit inside a window [-hw, hw] around the sample time: with the overlap
/// linear in time, delta(s) = delta + rate s, the part in contact is [a, b]. Returns false
/// if there is none; else phi = (b - a) / 2hw, the fraction of the window in contact, and
/// delta_c = delta((a + b) / 2), the overlap at its centre. The dashpot force, which jumps
/// where the overlap crosses zero, then averages to phi * c * rate over the window (exactly,
/// for the linear law); a window entirely in contact (delta >= |rate| hw, which the callers
/// test first: this is for the other windows) gives phi = 1 and delta_c = delta exactly
/// (plain sampling). The spring force is continuous there (its sampling error is already
/// second order) and stays sampled.
/// Closed form, U = |rate|, X = delta + U hw (the overlap at the window's later end on an
/// approach, its earlier end on a separation): the part in contact is X / U long, so
/// phi = X / (2 hw U) and delta_c = X / 2; none where X <= 0 (one division, no branch on the
/// sign of the rate; the pair block evaluates the same operations).
[[gnu::always_inline]] inline bool active_part(Real delta, Real rate, Real hw, Real& phi, Real& delta_c) {
  const Real u = std::abs(rate);
  const Real x = delta + u * hw;
  if (!(x > 0)) return false;
  phi = x / (u * (2 * hw));
  delta_c = 0.5 * x;
  return true;
}

/// Did the linear overlap delta + rate s cross zero less than `window` ago (0 < delta / rate <
/// window: the onset, delta and rate > 0, or the exit, both < 0)? Without a branch (the pair
/// block evaluates it on every lane). ForceInput::hat: window = 2 dt.
[[gnu::always_inline]] inline bool crossed_within(Real delta, Real rate, Real window) {
  return (delta * rate > 0) & (std::abs(delta) < window * std::abs(rate));
}

template <int D>
struct ContactResult {
  Vec<D> force;   ///< on i (on j: exactly -force)
  Ang<D> torque;  ///< on i: r_i * moment
  /// The torque per unit lever arm, n x F_t (2D: the tangential force): the same bits from
  /// either side, so a pair stores it once and each grain multiplies by its own radius (the
  /// torque on j is r_j * moment, bit for bit what evaluating the pair from j's side gives).
  Ang<D> moment;
  Real elastic;  ///< |F_e|
};

/// The slip of a contact as the law takes it. 2D: one number, s = v_r . t (slip_2d). 3D: a
/// vector u and its factor, the friction force being u (-mu |F_e| factor): u = v_t with
/// Friction::scale(|v_t|) (slip_from_normal: walls, and pairs without pair_frame), or u = W =
/// r2 v_t with pair_frame's fs.
template <int D>
struct Slip;
template <>
struct Slip<2> {
  Real s = 0;
  Real floor = 0;  ///< ExactFriction: a slip |s| at most this is none (slip_floor)
  // SpringFriction: the committed displacement along t, the stage's time since the step's
  // start, and k_t / (dF / d delta).
  Real xi[1] = {0};
  Real tau = 0, ktr = 0;
  Real td = 0;  ///< SpringFriction: 1 with the tangential dashpot (ContactLaw::t_damp), else 0
};
template <>
struct Slip<3> {
  Real u[3] = {0, 0, 0};
  Real factor = 0;
  Real norm = 0;           ///< |u| (slip_from_normal: CappedFriction's factor is formed in law_point)
  Real xi[3] = {0, 0, 0};  ///< SpringFriction: the committed displacement (Slip<2>)
  Real tau = 0, ktr = 0;
  Real td = 0;  ///< (Slip<2>)
};

/// 2D: the slip of the contact points along t = (-n_y, n_x), from the velocity difference rel
/// (v_i - v_j) and the spin term r_i w_i + r_j w_j. Seen from j (n, t and rel negated) the same
/// bits.
template <class Friction>
[[gnu::always_inline]] inline Slip<2> slip_2d(const Real (&rel)[2], const Real (&n)[2], Real spin) {
  Slip<2> out;
  out.s = (rel[0] * -n[1] + rel[1] * n[0]) + spin;
  const Real terms[3] = {rel[0], rel[1], spin};
  out.floor = slip_floor<Friction>(terms);
  return out;
}

/// 3D: the slip v_t of the contact points from the velocity difference rel (v_i - v_j), the
/// spins sp = r_i w_i + r_j w_j and the unit normal n: v_r = rel + sp x n, v_t = v_r -
/// (v_r . n) n; u = v_t with its factor Friction::scale(|v_t|).
template <class Friction>
[[gnu::always_inline]] inline Slip<3> slip_from_normal(const Real (&rel)[3], const Real (&sp)[3], const Real (&n)[3],
                                                       Real v_eps) {
  Slip<3> out;
  Real(&vt)[3] = out.u;
  const Real cr[3] = {sp[1] * n[2] - sp[2] * n[1], sp[2] * n[0] - sp[0] * n[2], sp[0] * n[1] - sp[1] * n[0]};
  Real vr[3];
  for (int c = 0; c < 3; ++c) vr[c] = rel[c] + cr[c];
  const Real vrn = (vr[0] * n[0] + vr[1] * n[1]) + vr[2] * n[2];
  for (int c = 0; c < 3; ++c) vt[c] = vr[c] - vrn * n[c];
  const Real vtn = std::sqrt((vt[0] * vt[0] + vt[1] * vt[1]) + vt[2] * vt[2]);
  const Real terms[6] = {rel[0], rel[1], rel[2], sp[0], sp[1], sp[2]};
  out.norm = vtn;
  if constexpr (!Friction::capped && !Friction::spring)
    out.factor = Friction::scale(vtn, v_eps, slip_floor<Friction>(terms));
  return out;
}

/// The contact law, written once: every path evaluates it here on plain scalars — the scalar path
/// (ContactLaw::evaluate), the pair block's lanes (pair_block_math) and the wall lanes
/// (WallLoop::wall_math) — so they agree bit for bit by construction. In: the stiffness k, the dashpot
/// coefficient cd, the friction coefficient mu, the overlap delta (<= 0 only for a dashpot acting
/// over part of the window), the dashpot's share phi of the window and the overlap delta_d it sees
/// (active_part; phi = 1, delta_d = delta: sampled), the approach rate (v_i - v_j) . n (> 0
/// closing), the unit normal n (i towards j) and the slip; stick, CappedFriction's h / m_t (0 for
/// the other laws). Out: the force on i (on j: exactly -f), the moment n x F_t per unit lever arm
/// (2D: F_t; the torque on a grain is its own radius times it) and, returned, |F_e|. No branch:
/// every value is computed, then selected (the lanes vectorise it).
/// kTotal (ContactLaw::total_limit, with a dashpot): the Coulomb limit mu |F_n| of the whole
/// normal force, else mu |F_e|; a template argument, so that the default's lanes are as they were.
template <class Law, int D, bool kTotal = false>
[[gnu::always_inline]] inline Real law_point(Real k, Real cd, Real mu, Real v_eps, Real delta, Real phi, Real delta_d,
                                             Real rate, const Real (&n)[D], const Slip<D>& slip, Real stick,
                                             Real (&f)[D], Real (&mo)[kAngDim<D>], Real* limit = nullptr) {
  using Normal = typename Law::normal_law;
  using Friction = typename Law::friction;
  const Real fe_any = Normal::force(k, delta);
  const Real fe = delta > 0 ? fe_any : Real(0);
  Real fn = -fe;  // along n, on i (repulsive: towards -n)
  if constexpr (Law::dashpot::enabled) fn -= phi * Normal::damping(cd, delta_d) * rate;
  for (int c = 0; c < D; ++c) f[c] = fn * n[c];
  // The normal force of the Coulomb limit: |F_e|, or (kTotal) |F_n| with the dashpot's part.
  // limit (out): it, for the spring's record.
  const Real fl = kTotal ? std::abs(fn) : fe;
  if (limit) *limit = fl;
  if constexpr (Friction::spring) {
    // The spring: xi = (xi_0 without its normal part) + tau u, F_t = -k_t xi, at most mu |F_e|.
    // Seen from j, n, u and xi_0 are negated in 3D (the history's records of a pair hold each
    // grain's side: ContactHistory's odd); in 2D xi_0 and the slip are numbers along t, the same
    // from both sides, and the force along t changes sign with t.
    const Real kt_any = slip.ktr * Normal::stiffness(k, delta);
    const Real kt = delta > 0 ? kt_any : Real(0);  // (a dashpot's window before the contact: no spring)
    Real ft[D];
    if constexpr (D == 2) {
      ft[0] = -kt * (slip.xi[0] + slip.tau * slip.s);
    } else {
      const Real xn = (slip.xi[0] * n[0] + slip.xi[1] * n[1]) + slip.xi[2] * n[2];
      for (int c = 0; c < 3; ++c) ft[c] = -kt * ((slip.xi[c] - xn * n[c]) + slip.tau * slip.u[c]);
    }
    if constexpr (Law::dashpot::enabled) {
      // The tangential dashpot ([contact] tangential_damping): -c_t u, c_t the normal dashpot's
      // coefficient at the overlap (LIGGGHTS' gamma_t = gamma_n), capped with the spring below.
      // (Selected, not subtracted, where off: the spring's bits as without it.)
      const Real ct = tangential_damping<Normal>(slip.td, cd, delta);
      if constexpr (D == 2) {
        ft[0] = slip.td != 0 ? ft[0] - ct * slip.s : ft[0];
      } else {
        for (int c = 0; c < 3; ++c) ft[c] = slip.td != 0 ? ft[c] - ct * slip.u[c] : ft[c];
      }
    }
    Real f2 = ft[0] * ft[0];
    if constexpr (D == 3) f2 = (f2 + ft[1] * ft[1]) + ft[2] * ft[2];
    const Real lim = mu * fl;
    const Real fmag = std::sqrt(f2);
    const Real cut = fmag > lim ? lim / fmag : Real(1);  // (0 / 0 never: fmag > lim >= 0)
    if constexpr (D == 2) {
      const Real t = ft[0] * cut;
      f[0] = f[0] + t * -n[1];
      f[1] = f[1] + t * n[0];
      mo[0] = t;
    } else {
      Real ff[3];
      for (int c = 0; c < 3; ++c) ff[c] = ft[c] * cut;
      for (int c = 0; c < 3; ++c) f[c] = f[c] + ff[c];
      mo[0] = n[1] * ff[2] - n[2] * ff[1];
      mo[1] = n[2] * ff[0] - n[0] * ff[2];
      mo[2] = n[0] * ff[1] - n[1] * ff[0];
    }
  } else if constexpr (Friction::enabled && D == 2) {
    // Seen from j (n -> -n, t -> -t) the slip is the same bits, so the force is exactly -f.
    const Real ve = Friction::capped ? mu * fl * stick : v_eps;  // (CappedFriction: the contact's own speed)
    const Real ft = -mu * fl * slip.s * Friction::scale(std::abs(slip.s), ve, slip.floor);
    f[0] = f[0] + ft * -n[1];
    f[1] = f[1] + ft * n[0];
    mo[0] = ft;
  } else if constexpr (Friction::enabled) {
    Real factor = slip.factor;
    if constexpr (Friction::capped) factor = Friction::scale(slip.norm, mu * fl * stick, 0);
    const Real s = -mu * fl * factor;
    Real ff[3];
    for (int c = 0; c < 3; ++c) ff[c] = slip.u[c] * s;
    if constexpr (Friction::project) {  // (ExactFriction: the tangential part only; from j the same bits, negated)
      const Real ffn = (ff[0] * n[0] + ff[1] * n[1]) + ff[2] * n[2];
      for (int c = 0; c < 3; ++c) ff[c] = ff[c] - ffn * n[c];
    }
    for (int c = 0; c < 3; ++c) f[c] = f[c] + ff[c];
    // From j's side n and ff are negated: n x ff has the same bits.
    mo[0] = n[1] * ff[2] - n[2] * ff[1];
    mo[1] = n[2] * ff[0] - n[0] * ff[2];
    mo[2] = n[0] * ff[1] - n[1] * ff[0];
  } else {
    for (int c = 0; c < kAngDim<D>; ++c) mo[c] = 0;
  }
  return fe;
}

template <class Normal, class Dashpot, class Friction>
struct ContactLaw {
  using normal_law = Normal;
  using dashpot = Dashpot;
  using friction = Friction;

  Real v_eps = 1e-6;  ///< regularisation speed (RegularizedFriction)
  void set_v_eps(Real e) { v_eps = e; }
  /// SpringFriction with a dashpot: 1 where its tangential dashpot acts ([contact]
  /// tangential_damping), else 0.
  Real t_damp = 0;
  /// 1: the Coulomb limit mu |F_n| of the whole normal force, the dashpot's part included
  /// ([contact] friction_limit = "total": LAMMPS' and LIGGGHTS' granular pair styles), else
  /// mu |F_e| of the elastic force (law_point's kTotal; the same without a dashpot).
  Real total_limit = 0;

  /// law_point on one contact's ContactState (the kinematics formed here: slip_2d, pair_frame's
  /// slip where c.framed, else slip_from_normal).
  template <int D>
  [[gnu::always_inline]] inline ContactResult<D> evaluate(const particles::PairParams& p,
                                                          const ContactState<D>& c) const {
    Real n[D], rel[D];
    for (int q = 0; q < D; ++q) {
      n[q] = c.n(q);
      rel[q] = c.vi(q) - c.vj(q);
    }
    Real rate = rel[0] * n[0] + rel[1] * n[1];
    if constexpr (D == 3) rate = rate + rel[2] * n[2];
    Slip<D> slip;
    if constexpr (Friction::enabled && D == 2) {
      slip = slip_2d<Friction>(rel, n, c.wi(0) * c.ri + c.wj(0) * c.rj);
    } else if constexpr (Friction::enabled) {
      if (!Friction::spring && !Friction::capped && c.framed) {
        for (int q = 0; q < 3; ++q) slip.u[q] = c.w(q);
        slip.factor = c.fs;
      } else {
        Real sp[3];
        for (int q = 0; q < 3; ++q) sp[q] = c.ri * c.wi(q) + c.rj * c.wj(q);
        slip = slip_from_normal<Friction>(rel, sp, n, v_eps);
      }
    }
    if constexpr (Friction::spring) {
      if (c.half) {  // (the spring's slip from the half-step velocities, the dashpot's rate as above)
        Real hrel[D];
        for (int q = 0; q < D; ++q) hrel[q] = c.hvi(q) - c.hvj(q);
        if constexpr (D == 2) {
          slip = slip_2d<Friction>(hrel, n, c.hwi(0) * c.ri + c.hwj(0) * c.rj);
        } else {
          Real sp[3];
          for (int q = 0; q < 3; ++q) sp[q] = c.ri * c.hwi(q) + c.rj * c.hwj(q);
          slip = slip_from_normal<Friction>(hrel, sp, n, v_eps);
        }
      }
      for (int q = 0; q < (D == 3 ? 3 : 1); ++q) slip.xi[q] = c.xi[q];
      slip.tau = c.tau;
      slip.ktr = c.ktr;
      slip.td = t_damp;
    }
    Real f[D], mo[kAngDim<D>];
    ContactResult<D> r;
    r.elastic = Dashpot::enabled && total_limit != 0
                    ? law_point<ContactLaw, D, Dashpot::enabled>(p.k, c.c_damp, p.mu, v_eps, c.delta, c.phi, c.delta_d,
                                                                 rate, n, slip, c.stick, f, mo)
                    : law_point<ContactLaw, D>(p.k, c.c_damp, p.mu, v_eps, c.delta, c.phi, c.delta_d, rate, n, slip,
                                               c.stick, f, mo);
    for (int q = 0; q < D; ++q) r.force(q) = f[q];
    for (int q = 0; q < kAngDim<D>; ++q) {
      r.moment(q) = mo[q];
      r.torque(q) = c.ri * mo[q];
    }
    return r;
  }
};

}  // namespace granula::contact
