#include "granula/integrate/stability.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace granula::integrate {
namespace {

// One step of each scheme applied to y = (x, v) for a'' = -w^2 x - g v; returns the 2x2 map.
Eigen::Matrix2d step_map(Scheme s, Real w, Real g, Real h) {
  auto acc = [&](Real x, Real v) { return -w * w * x - g * v; };
  Eigen::Matrix2d M;
  for (int c = 0; c < 2; ++c) {
    Real x = c == 0 ? 1 : 0, v = c == 1 ? 1 : 0;
    switch (s) {
      case Scheme::RK2: {
        const Real xm = x + 0.5 * h * v, vm = v + 0.5 * h * acc(x, v);
        const Real xn = x + h * vm, vn = v + h * acc(xm, vm);
        x = xn;
        v = vn;
        break;
      }
      case Scheme::Verlet: {
        // As implemented: the force of the last evaluation, the viscous term with the
        // velocity at hand.
        const Real a0 = acc(x, v);
        const Real vh = v + 0.5 * h * a0;
        x = x + h * vh;
        v = vh + 0.5 * h * acc(x, vh);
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
  }
  return M;
}

}  // namespace

Real amplification(Scheme s, Real w, Real gamma, Real dt) {
  const Eigen::Matrix2d M = step_map(s, w, gamma, dt);
  const auto ev = M.eigenvalues();
  return std::max(std::abs(ev(0)), std::abs(ev(1)));
}

Real critical_step(Scheme s, Real w, Real gamma) {
  if (w <= 0) return 0;
  const Real tol = 1e-14;
  // Largest contiguous stable interval starting at 0: scan upwards, then bisect.
  const Real h0 = 1e-3 / w;
  if (amplification(s, w, gamma, h0) > 1 + tol) return 0;  // unstable for small steps
  Real lo = h0, hi = h0;
  while (hi < 100 / w) {
    hi *= 1.05;
    if (amplification(s, w, gamma, hi) > 1 + tol) break;
    lo = hi;
  }
  for (int it = 0; it < 200 && hi - lo > 1e-14 * hi; ++it) {
    const Real mid = 0.5 * (lo + hi);
    (amplification(s, w, gamma, mid) > 1 + tol ? hi : lo) = mid;
  }
  return lo;
}

StabilityReport analyse(Scheme s, Real w, Real gamma, Real dt) {
  StabilityReport r;
  r.omega = w;
  r.gamma = gamma;
  r.contact_time = w > 0 ? kPi / w : 0;
  r.dt_critical = critical_step(s, w, gamma);
  const Real a = amplification(s, w, gamma, dt);
  r.growth_per_step = a - 1;
  r.growth_per_contact = dt > 0 ? std::pow(a, r.contact_time / dt) - 1 : 0;
  r.stable = a <= 1 + 1e-14;
  return r;
}

}  // namespace granula::integrate
