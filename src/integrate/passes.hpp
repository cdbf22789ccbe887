// The integrators' passes over the grains (src/integrate/integrators.cpp), which the schemes of
// src/integrate/schemes.cpp step with. Private to the integrate module.
#pragma once
#include "granula/integrate/integrators.hpp"

namespace granula::integrate::passes {

/// The midpoint rule from t to t + h; with ec, also the scaled max-norm difference to the
/// Euler step y0 + h f(y0) it contains (x: h (v_mid - v0), v: h (a_mid - a0), r w: r h (al_mid -
/// al0)), with s.x0, s.v0, s.w0 keeping the state at t (restore). maxima: as Integrator::step.
template <int D>
Real rk2(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, const ErrorControl* ec,
         StepMaxima* maxima);
/// Velocity Verlet (s.f, s.tq: the forces at t).
template <int D>
void verlet(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, StepMaxima* maxima);
/// Classical RK4.
template <int D>
void rk4(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h);
/// Back to the state rk2 saved in x0, v0, w0 (and the bodies' own).
template <int D>
void restore(particles::Store<D>& s, const BodyTerms<D>& b);

}  // namespace granula::integrate::passes
