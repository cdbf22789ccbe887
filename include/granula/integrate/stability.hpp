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
  /// The binary contact alone: sqrt(k / m_eff) of the stiffest pair between the two lightest
  /// grains, below omega where the contact network's highest mode is stiffer (granula check
  /// judges accuracy by it: an impact's resolution). 0: not computed.
  Real pair_omega = 0;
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

/// An impact under the scheme: a linear contact of frequency omega (undamped, the force
/// -omega^2 delta while the overlap delta > 0, nothing else) met at unit speed, integrated at
/// the step h = w_dt / omega from `phases` onset phases (the contact starting at every fraction
/// of a step); returns the worst (largest) ratio of the rebound's kinetic energy to the
/// approach's. 1 + O(w_dt^2) at small steps; at a few steps per contact an impact gains energy
/// however stable the scheme's map is (the contact is over before any growth compounds): the
/// accuracy limit of `granula check`'s 10 m/s impact (bench/stability). The code's own result for
/// such a contact: the spring is sampled at the stage points whatever the onset option.
/// Steps below 1e-3 / omega are taken as 1e-3 / omega (a gain of 2.4e-7 or less there: an upper bound).
Real impact_rebound_energy(Scheme scheme, Real w_dt, int phases = 16);

/// Step matching ([contact] match_step): the spring and dashpot (k', c') = (kf k,
/// g sqrt(k m)) whose one-step map under `scheme` has exactly the eigenvalues
/// exp(h lambda+-) of the true contact x'' = -w^2 x - 2 zeta w x', with h = dt w (w = 1 in
/// these units). Then the scheme reproduces an isolated linear contact at its step points
/// (restitution and contact duration exact at any step); kf, g = 1 + O(h^2), 2 zeta + O(h^2),
/// so the scheme keeps its order. kf, g: in, the start (the previous node's solution or
/// 1, 2 zeta); out, the solution. Returns false where no solution is found (no real
/// parameters give those eigenvalues, as for RK4 beyond its stable steps).
bool match_step(Scheme scheme, Real h, Real zeta, Real& kf, Real& g);

}  // namespace granula::integrate
