// The damping ratio of a given restitution, per normal law (contact/law_registry.hpp).
#include <cmath>
#include <string>

#include "granula/contact/law_registry.hpp"
#include "granula/core/ode.hpp"
#include "granula/core/error.hpp"

namespace granula::contact {
namespace {

/// The restitution of an impact at unit speed, m_eff = k = 1, with the dashpot of ratio zeta:
/// x'' = -F(x) - c(x) x', F = law.force(1, x), c = law.damping(2 zeta sqrt(k'), x), from x = 0
/// at x' = 1 to the return to x = 0 (its speed there, by linear interpolation of the last step).
Real restitution_at(const NormalLaw& law, Real zeta) {
  const Real c0 = 2 * zeta * std::sqrt(law.stiffness_scale);
  auto acc = [&](Real x, Real v) {
    const Real xp = x > 0 ? x : 0;
    return -law.force(1, xp) - law.damping(c0, xp) * v;
  };
  const Real h = 2e-4;
  Real x = 0, v = 1;
  for (long n = 0; n < 5000000; ++n) {  // (1000 time units: an overdamped contact never returns)
    Real xn = x, vn = v;
    rk4_step_1d(acc, xn, vn, h);
    if (xn <= 0) {
      const Real f = x / (x - xn);  // where the overlap returns to zero within the step
      return -(v + f * (vn - v));
    }
    x = xn;
    v = vn;
  }
  return 0;
}

}  // namespace

Real zeta_for_restitution(const NormalLaw& law, Real e) {
  if (!(e > 0 && e <= 1)) throw InputError("a restitution must be in (0, 1], not " + std::to_string(e));
  if (e == 1) return 0;
  if (law.constant_stiffness) {  // the linear law's closed form
    const Real l = std::log(e);
    return -l / std::sqrt(kPi * kPi + l * l);
  }
  // The secant method on e(zeta) - e from the linear law's zeta times sqrt(5/6) (the mapping
  // of LIGGGHTS' hertz model, within 1e-6 of the solution for Hertz), then bisection should it
  // leave its bracket; restitution_at decreases with zeta.
  const Real l = std::log(e);
  Real z0 = std::sqrt(5.0 / 6.0) * -l / std::sqrt(kPi * kPi + l * l), z1 = 1.02 * z0;
  Real f0 = restitution_at(law, z0) - e, f1 = restitution_at(law, z1) - e;
  for (int it = 0; it < 30 && std::abs(f1) > 1e-12 && f1 != f0; ++it) {
    const Real z2 = z1 - f1 * (z1 - z0) / (f1 - f0);
    if (!(z2 > 0 && z2 < 64)) break;
    z0 = z1;
    f0 = f1;
    z1 = z2;
    f1 = restitution_at(law, z1) - e;
  }
  if (std::abs(f1) <= 1e-10) return z1;
  Real lo = 0, hi = 1;
  while (restitution_at(law, hi) > e && hi < 64) hi *= 2;
  for (int it = 0; it < 200 && hi - lo > 1e-12; ++it) {
    const Real mid = 0.5 * (lo + hi);
    (restitution_at(law, mid) > e ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace granula::contact
