// The integrators' onset policies (private to the contact module): how a contact that starts
// or ends inside a step is integrated, pairs (pair_loop.hpp) and walls (wall_loop.hpp) alike.
// ForceInput says which one an evaluation takes: the window (acts_in_window: the dashpot over
// the part in contact), the exact onset impulse from the step's ends (x0: the RK2 midpoint
// under step matching) or the Stormer hat (hat: velocity Verlet under step matching).
#pragma once
#include <algorithm>
#include <cmath>

#include "granula/contact/laws.hpp"

namespace granula::contact::onset {

/// With the window (resolve), does the dashpot act over part of it (then c.phi and c.delta_d
/// say how much; a window wholly in contact keeps phi = 1)? Without it, is the contact closed?
template <int D>
[[gnu::always_inline]] inline bool acts_in_window(ContactState<D>& c, bool resolve, Real hw) {
  if (!resolve) return c.delta > 0;
  const Real rate = (c.vi - c.vj).dot(c.n);
  return !(c.delta - std::abs(rate) * hw < 0) || active_part(c.delta, rate, hw, c.phi, c.delta_d);
}

/// ForceInput::x0, pairs and walls alike: is this an onset or exit step (not a bulk step of
/// the matched map)? Acting by the linear window test over only part of the window
/// (partial), or out of contact at an end of the step (in0, in1: in contact at its start /
/// end as the step produces them); or not acting but in contact at an end.
inline bool onset_step(bool acting, bool partial, bool in0, bool in1) {
  return acting ? (partial || !in0 || !in1) : (in0 || in1);
}

/// ... and the normal force on i (along n) that turns the window's dashpot term
/// (c * windowed: phi * rate, 0 where it did not act) into the exact impulse
/// c (delta+_end - delta+_start) / h.
inline Real onset_dfn(Real c, Real da, Real db, Real h, Real windowed) {
  return -c * ((std::max<Real>(db, 0) - std::max<Real>(da, 0)) / h - windowed);
}

/// ForceInput::hat, pairs and walls alike: the normal force on i (along n) that turns the
/// law's dashpot, -phi c u (sampled, or over the box window [-h, h] where it is partly in
/// contact), into its Stormer mean -c u_c W: W the weight in contact of the hat
/// (h - |s|) / h^2 over [-h, h] on the linear overlap delta + u_c s (U = |u_c|, s0 = -delta / U
/// the crossing: W = (h - s0)^2 / 2h^2 for 0 <= s0 < h, 1 - (h + s0)^2 / 2h^2 for -h < s0 < 0).
/// u_c: the predicted rate u is the BDF2 derivative of the last three positions, exact for a
/// quadratic overlap; the dashpot's onset (or exit) tau = delta / u ago (0 < tau < 2 h) made
/// the overlap's acceleration jump by Da = -c |u| im, which that stencil sees as an error
/// Da E(tau), E = tau (3 tau - 4 h) / 4h up to h, -(tau - 2 h)^2 / 4h up to 2 h; u_c = u - Da E.
/// kink false (a clump member, whose force sees its body's half-step velocity instead):
/// u_c = u. The spring stays sampled (it is continuous at the onset, and its sample depends on
/// the positions only: the undamped bounce stays time-reversible, restitution exact; its hat
/// mean, which needs the rate, gave 8.6e-7 there). 0 for a contact wholly in contact over
/// the hat and older than 2 h (the matched map's bulk step). Measured in a model of the test
/// first (1D, the ball-wall impact over 16 onset phases, 50 steps per contact, zeta 0.5): the
/// worst restitution error -1.31e-3 (box window) -> -1.31e-4, third order in h.
inline Real hat_dfn(Real c, Real im, Real delta, Real u, Real h, Real phi, bool kink) {
  const bool recent = kink && crossed_within(delta, u, 2 * h);  // 0 < tau = delta / u < 2 h
  if (!recent && !(delta - std::abs(u) * h < 0)) return 0;
  Real uc = u;
  if (recent) {
    const Real tau = delta / u;
    const Real e = tau <= h ? tau * (3 * tau - 4 * h) / (4 * h) : -(tau - 2 * h) * (tau - 2 * h) / (4 * h);
    uc = u + c * std::abs(u) * im * e;
  }
  const Real U = std::abs(uc);
  Real w = 1;  // wholly in contact over the hat
  if (delta - U * h < 0) {
    const Real s0 = U > 0 ? -delta / U : (delta > 0 ? -h : h);
    if (s0 >= h) {
      w = 0;
    } else if (s0 >= 0) {
      w = (h - s0) * (h - s0) / (2 * h * h);
    } else {
      w = 1 - (h + s0) * (h + s0) / (2 * h * h);
    }
  }
  return -c * (uc * w - phi * u);
}

}  // namespace granula::contact::onset
