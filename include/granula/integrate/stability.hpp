// granula::integrate — linear stability of the integrators on the stiffest contact mode
// x'' = -w^2 x - (eta + gd) x', where eta is the artificial viscosity and gd = 2 zeta w the
// normal dashpot. The one-step map of each scheme is built by applying the scheme's own
// update formulas to this test system, so the estimate is the scheme's, not a rule of thumb.
// Depends on: core.
#pragma once
#include "granula/core/types.hpp"
#include "granula/integrate/integrators.hpp"

namespace granula::integrate {

/// The stiffest contact mode of a scene.
struct Mode {
  Real omega = 0;  ///< sqrt(k / m_eff), rad/s
  Real eta = 0;    ///< viscosity, 1/s
  Real gd = 0;     ///< dashpot rate 2 zeta omega, 1/s
};

/// Spectral radius of one step of `scheme` on the mode with step dt.
Real amplification(Scheme scheme, const Mode& m, Real dt);

struct StabilityReport {
  Real contact_time = 0;        ///< pi / omega (undamped half period), s
  Real dt_critical = 0;         ///< largest dt with amplification <= 1 (0: none)
  Real growth_per_step = 0;     ///< amplification at the case's dt, minus 1
  Real growth_per_contact = 0;  ///< amplitude factor over one contact duration, minus 1
  bool stable = false;
};

/// Critical step by bisection on the amplification (<= 1 + 1e-14); 0 if even tiny steps grow
/// (RK2 without damping).
Real critical_step(Scheme scheme, const Mode& m);

StabilityReport analyse(Scheme scheme, const Mode& m, Real dt);

}  // namespace granula::integrate
