// granula::contact — the contact law as small value types: a normal law, an optional normal
// dashpot and a friction law, combined in ContactLaw<...>::evaluate, which knows nothing of
// neighbour lists, MPI or I/O (it is tested on two particles). Depends on: core, particles.
#pragma once
#include <algorithm>
#include <cmath>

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
struct NoFriction {
  static constexpr bool enabled = false;
  static constexpr const char* name = "none";
};
/// The paper's law: direction -v_t/|v_t| exactly (zero when v_t = 0).
struct ExactFriction {
  static constexpr bool enabled = true;
  static constexpr const char* name = "exact";
  static Real scale(Real vt, Real /*v_eps*/) {
    const Real inv = 1 / vt;  // computed either way, then selected: no branch (pair_block.hpp)
    return vt > 0 ? inv : 0;
  }
  /// pair_frame: the divisor of w = r2 v_t (any positive number where there is no slip) and
  /// whether the slip force acts.
  static Real divisor(Real w, Real /*v_eps*/, Real r2) { return w > 0 ? w : r2; }
  static bool slips(Real w) { return w > 0; }
};
/// Regularised: -v_t / max(|v_t|, v_eps), linear below v_eps (no sign flip at rest).
struct RegularizedFriction {
  static constexpr bool enabled = true;
  static constexpr const char* name = "regularized";
  static Real scale(Real vt, Real v_eps) { return 1 / std::max(vt, v_eps); }
  static Real divisor(Real w, Real v_eps, Real r2) { return std::max(w, v_eps * r2); }  ///< (pair_frame)
  static bool slips(Real /*w*/) { return true; }
};

/// The 3D pair law's normal and slip from the centre-to-centre vector d (x_j - x_i, r2 =
/// |d|^2) with one division instead of two. With R = |d| and n = d / R, the slip of the contact
/// points is v_t = W / r2, W = r2 dv + R (sp x d) - (dv . d) d (dv = v_i - v_j, sp = r_i w_i +
/// r_j w_j; sp x d is normal to d, so v_r . n = dv . n), and the friction's factor
/// 1 / max(|v_t|, v_eps) on v_t is 1 / max(|W|, v_eps r2) on W. Both reciprocals, 1 / R for n
/// and 1 / M (M = max(|W|, v_eps r2): Friction::divisor) for the friction, come from the one
/// division 1 / (R M): inv = M / (R M), fs = R / (R M). (Zen 1 divides a vector of four
/// doubles in two halves, and the law's square roots and divisions were a third of the
/// block's time.)
/// Seen from j, d, dv and W change sign and r2, R, M do not: n and the friction force are
/// exactly negated. The exact law (ExactFriction) divides by |W| where it is > 0 and has no
/// slip force where it is 0 (Friction::slips). The same scalar code serves the pair block (one
/// lane) and ContactLaw::evaluate (ContactState::framed), so that the two agree bit for bit.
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
  const Real m = Friction::divisor(wn, v_eps, r2);
  const Real ib = 1 / (R * m);
  inv = m * ib;
  const Real f = R * ib;
  fs = Friction::slips(wn) ? f : Real(0);
}

/// Geometry and kinematics of one contact, from i's point of view.
template <int D>
struct ContactState {
  Vec<D> n;       ///< unit normal from i towards j (or towards the wall)
  Real delta;     ///< overlap > 0
  Real ri;        ///< lever arm on i (its radius)
  Real rj;        ///< lever arm on j (its radius; 0 for a wall)
  Vec<D> vi, vj;  ///< centre velocities (vj: the wall's velocity)
  Ang<D> wi, wj;  ///< angular velocities (wj = 0 for a wall)
  Real c_damp;    ///< dashpot: 2 zeta sqrt(k' m_eff), resolved per pair at list builds
  /// Dashpot over part of the window (onset / exit inside the step, active_part): its force
  /// is phi * c(delta_d) * approach. phi = 1, delta_d = delta: sampled.
  Real phi = 1;
  Real delta_d = 0;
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

template <class Normal, class Dashpot, class Friction>
struct ContactLaw {
  using normal_law = Normal;
  using dashpot = Dashpot;
  using friction = Friction;

  Real v_eps = 1e-6;  ///< regularisation speed (RegularizedFriction)
  void set_v_eps(Real e) { v_eps = e; }

  template <int D>
  [[gnu::always_inline]] inline ContactResult<D> evaluate(const particles::PairParams& p,
                                                          const ContactState<D>& c) const {
    ContactResult<D> r;
    // delta <= 0 only for a dashpot that acts over part of the window (ContactState::phi).
    const Real fe = c.delta > 0 ? Normal::force(p.k, c.delta) : 0;
    r.elastic = fe;
    Real fn = -fe;  // along n, on i (repulsive: towards -n)
    if constexpr (Dashpot::enabled) {
      const Real approach = (c.vi - c.vj).dot(c.n);  // > 0 when closing
      fn -= c.phi * Normal::damping(c.c_damp, c.delta_d) * approach;
    }
    r.force = fn * c.n;
    if constexpr (Friction::enabled && D == 2) {
      // In 2D the tangent is t = (-n_y, n_x) and the slip one number, s = v_r . t =
      // (v_i - v_j) . t + (w_i r_i + w_j r_j): no square root. Seen from j (n -> -n, t -> -t)
      // s is the same bits (the angular sum is commutative), so the force is exactly -ff.
      const Vec<D> t(-c.n(1), c.n(0));
      const Real slip = (c.vi - c.vj).dot(t) + (c.wi(0) * c.ri + c.wj(0) * c.rj);
      const Real ft = -p.mu * fe * slip * Friction::scale(std::abs(slip), v_eps);
      r.force += ft * t;
      r.moment(0) = ft;
      r.torque(0) = c.ri * ft;
    } else if constexpr (Friction::enabled) {
      // Framed (a pair: pair_frame gave the slip and its factor), or from n (walls):
      // v_r = (v_i + w_i x r_i n) - (v_j + w_j x (-r_j n)) = (v_i - v_j) + (r_i w_i + r_j w_j) x n,
      // one cross product; from j's side the spin sum is the same bits and n, v_i - v_j are
      // negated, so v_r is exactly -v_r.
      Vec<D> ff;
      if (c.framed) {
        ff = c.w * (-p.mu * fe * c.fs);
      } else {
        const Ang<D> spin = c.ri * c.wi + c.rj * c.wj;
        const Vec<D> vr = (c.vi - c.vj) + cross<D>(spin, c.n);
        const Vec<D> vt = vr - vr.dot(c.n) * c.n;
        ff = vt * (-p.mu * fe * Friction::scale(vt.norm(), v_eps));
      }
      r.force += ff;
      // From j's side n and ff are negated: cross(-n, -ff) has the same bits as cross(n, ff).
      r.moment = cross<D>(c.n, ff);
      r.torque = c.ri * r.moment;
    } else {
      r.moment.setZero();
      r.torque.setZero();
    }
    return r;
  }
};

}  // namespace granula::contact
