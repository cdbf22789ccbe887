// granula::integrate — linear stability of the integrators on the stiffest contact mode
// x'' = -w^2 x - gamma x'. The one-step map of each scheme is built by applying the scheme's
// own update formulas to the 2x2 test system, so the estimate is the scheme's, not a rule of
// thumb. Depends on: core.
#pragma once
#include "granula/core/types.hpp"
#include "granula/integrate/integrators.hpp"

namespace granula::integrate {

/// Spectral radius of one step of `scheme` on x'' = -w^2 x - gamma x' with step dt.
Real amplification(Scheme scheme, Real w, Real gamma, Real dt);

struct StabilityReport {
  Real omega = 0;          ///< stiffest contact mode, rad/s
  Real gamma = 0;          ///< its damping rate (viscosity + dashpot), 1/s
  Real contact_time = 0;   ///< pi / omega (undamped half period), s
  Real dt_critical = 0;    ///< largest dt with amplification <= 1 (0: none)
  Real growth_per_step = 0;     ///< amplification at the case's dt, minus 1 (energy ~ square)
  Real growth_per_contact = 0;  ///< amplitude factor over one contact duration, minus 1
  bool stable = false;
};

/// Critical step by bisection on the amplification (<= 1 + 1e-14); 0 if even tiny steps grow
/// (RK2 without damping).
Real critical_step(Scheme scheme, Real w, Real gamma);

StabilityReport analyse(Scheme scheme, Real w, Real gamma, Real dt);

}  // namespace granula::integrate
