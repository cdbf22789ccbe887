#include "granula/integrate/stability.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace granula::integrate {
namespace {

// The one-step map of each scheme on the test mode. Verlet carries the force of its last
// evaluation (which saw the half-step velocity), so its state is (x, v, f).
Eigen::Matrix3d step_map(Scheme s, const Mode& m, Real h) {
  const Real w2 = m.omega * m.omega, eta = m.eta, gd = m.gd;
  auto acc = [&](Real x, Real v) { return -w2 * x - (gd + eta) * v; };
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  for (int c = 0; c < 3; ++c) {
    Real x = c == 0 ? 1 : 0, v = c == 1 ? 1 : 0, f = c == 2 ? 1 : 0;
    switch (s) {
      case Scheme::RK2:
      case Scheme::RK2Adaptive: {  // the same step; the controller is not part of the map
        const Real xm = x + 0.5 * h * v, vm = v + 0.5 * h * acc(x, v);
        const Real xn = x + h * vm, vn = v + h * acc(xm, vm);
        x = xn;
        v = vn;
        break;
      }
      case Scheme::Verlet: {
        const Real vh = v + 0.5 * h * (f - eta * v);
        x = x + h * vh;
        f = -w2 * x - gd * vh;
        v = (vh + 0.5 * h * f) / (1 + 0.5 * h * eta);
        break;
      }
      case Scheme::RK4: {
        const Real k1x = v, k1v = acc(x, v);
        const Real k2x = v + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
        const Real k3x = v + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
        const Real k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
        const Real xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
        const Real vn = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
        x = xn;
        v = vn;
        break;
      }
    }
    M(0, c) = x;
    M(1, c) = v;
    M(2, c) = f;
  }
  if (s != Scheme::Verlet) M(2, 2) = 0;  // f is not part of their state
  // Balance the scales (x ~ 1, v ~ w, f ~ w^2) before the eigen solver: S M S^-1.
  const Eigen::Vector3d sc(1, 1 / m.omega, 1 / w2);
  return sc.asDiagonal() * M * sc.cwiseInverse().asDiagonal();
}

}  // namespace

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
