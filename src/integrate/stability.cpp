#include "granula/integrate/stability.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace granula::integrate {
namespace {

// The one-step map of each scheme on the test mode, unscaled, from the scheme's own test-system
// step (Integrator::oscillator_step). A scheme whose force is part of its state (Verlet) has
// the state (x, v, f); the others (x, v).
Eigen::Matrix3d raw_map(Scheme s, const Mode& m, Real h) {
  const Integrator& sc = integrator(s);
  const Real w2 = m.omega * m.omega;
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (int c = 0; c < 3; ++c) {
    Real x = c == 0 ? 1 : 0, v = c == 1 ? 1 : 0, f = c == 2 ? 1 : 0;
    sc.oscillator_step(x, v, f, h, w2, m.eta, m.gd);
    M(0, c) = x;
    M(1, c) = v;
    M(2, c) = f;
  }
  if (!sc.forces_in_state()) M(2, 2) = 0;  // f is not part of their state
  return M;
}

Eigen::Matrix3d step_map(Scheme s, const Mode& m, Real h) {
  // Balance the scales (x ~ 1, v ~ w, f ~ w^2) before the eigen solver: S M S^-1.
  const Real w2 = m.omega * m.omega;
  const Eigen::Vector3d sc(1, 1 / m.omega, 1 / w2);
  return sc.asDiagonal() * raw_map(s, m, h) * sc.cwiseInverse().asDiagonal();
}

// Step matching: the residual of (k', c') = (kf k, g sqrt(k m)) against the exact one-step
// eigenvalues. With omega = 1 and h = s the map M has the characteristic polynomial
// mu^3 - t mu^2 + c1 mu - d; the exact pair exp(s lambda+-) are the roots of
// mu^2 - T mu + P. M has them when the quadratic divides the cubic: the cubic is
// (mu^2 - T mu + P)(mu - r) with r = t - T, so c1 = P + T r and d = P r (RK2 and RK4 have
// no third state: r = 0, t = T, c1 = P).
Eigen::Vector2d match_residual(Scheme s, Real h, Real kf, Real g, Real T, Real P) {
  Mode m;
  m.omega = std::sqrt(kf);
  m.gd = g;
  const Eigen::Matrix3d M = raw_map(s, m, h);
  const Real t = M.trace();
  const Real c1 = (M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0)) + (M(0, 0) * M(2, 2) - M(0, 2) * M(2, 0)) +
                  (M(1, 1) * M(2, 2) - M(1, 2) * M(2, 1));
  const Real d = M.determinant();
  const Real r = t - T;
  // Both lines scaled by 1 / s^2: the residuals are O(s^3) and the unknowns enter at O(s^2).
  return Eigen::Vector2d(c1 - P - T * r, d - P * r) / (h * h);
}

}  // namespace

bool match_step(Scheme s, Real h, Real zeta, Real& kf, Real& g) {
  if (!(h > 0) || !(zeta >= 0)) return false;
  // The exact pair exp(h lambda+-), lambda = -zeta +- sqrt(zeta^2 - 1) (omega = 1).
  Real T, P = std::exp(-2 * zeta * h);
  if (zeta < 1)
    T = 2 * std::exp(-zeta * h) * std::cos(h * std::sqrt(1 - zeta * zeta));
  else
    T = 2 * std::exp(-zeta * h) * std::cosh(h * std::sqrt(zeta * zeta - 1));
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector2d F = match_residual(s, h, kf, g, T, P);
    if (!F.allFinite()) return false;
    const Real e = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (match_residual(s, h, kf + e, g, T, P) - F) / e;
    J.col(1) = (match_residual(s, h, kf, g + e, T, P) - F) / e;
    const Eigen::Vector2d dx = J.fullPivLu().solve(-F);
    if (!dx.allFinite()) return false;
    kf += dx(0);
    g += dx(1);
    if (dx.cwiseAbs().maxCoeff() < 1e-15) break;
  }
  const Eigen::Vector2d F = match_residual(s, h, kf, g, T, P);
  if (!(F.allFinite() && F.cwiseAbs().maxCoeff() < 1e-9 && kf > 0 && g > -1e-12)) return false;
  g = std::max<Real>(g, 0);  // Verlet without a dashpot: g = 0 up to rounding
  return true;
}

Real impact_rebound_energy(Scheme s, Real w_dt, int phases) {
  if (!(w_dt > 0) || phases < 1) return 0;
  // Below 1e-3 the gain is under 2.4e-7 and falls with the step: reported as at 1e-3, so that
  // the contact's pi / h steps stay few.
  const Real h = std::max<Real>(w_dt, 1e-3);
  const Integrator& sc = integrator(s);
  Real worst = 0;
  for (int p = 0; p < phases; ++p) {
    Real x = -(1 + static_cast<Real>(p) / phases) * h, v = 1, f = Integrator::impact_force(x);  // omega = 1
    bool touched = false;
    int after = -1;
    for (long long k = 0; k < 10000 && after < 3; ++k) {  // pi / h + a few steps
      sc.impact_step(x, v, f, h);
      if (x > 0) touched = true;
      if (touched && x <= 0 && v < 0) ++after;  // out of contact and receding: 3 more steps
    }
    worst = std::max(worst, v * v);
  }
  return worst;
}

Real amplification(Scheme s, const Mode& m, Real dt) {
  const auto ev = step_map(s, m, dt).eigenvalues();
  Real r = 0;
  for (int i = 0; i < 3; ++i) r = std::max(r, std::abs(ev(i)));
  return r;
}

Real critical_step(Scheme s, const Mode& m) {
  const Real w = m.omega;
  if (w <= 0) return 0;
  const Real tol = 1e-14;
  // The stable interval that starts at small steps: scan upwards, then bisect its end.
  const Real h0 = 1e-3 / w;
  if (amplification(s, m, h0) > 1 + tol) return 0;
  Real lo = h0, hi = h0;
  while (hi < 100 / w) {
    hi *= 1.05;
    if (amplification(s, m, hi) > 1 + tol) break;
    lo = hi;
  }
  for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
    const Real mid = 0.5 * (lo + hi);
    (amplification(s, m, mid) > 1 + tol ? hi : lo) = mid;
  }
  return lo;
}

StabilityReport analyse(Scheme s, const Mode& m, Real dt) {
  StabilityReport r;
  r.contact_time = m.omega > 0 ? kPi / m.omega : 0;
  r.dt_critical = critical_step(s, m);
  const Real a = amplification(s, m, dt);
  r.growth_per_step = a - 1;
  r.growth_per_contact = dt > 0 ? std::pow(a, r.contact_time / dt) - 1 : 0;
  r.stable = a <= 1 + 1e-14;
  return r;
}

}  // namespace granula::integrate
