// Small scenes for the analytic tests, built through the programmatic API.
#pragma once
#include <cmath>
#include <memory>

#include "granula/sim/simulation.hpp"

namespace granula::test {

inline particles::Material material(Real density, Real k, Real mu = 0, Real eta = 0, Real zeta = 0) {
  particles::Material m;
  m.name = "m";
  m.density = density;
  m.stiffness = k;
  m.friction = mu;
  m.viscosity = eta;
  m.damping_ratio = zeta;
  return m;
}

template <int D>
std::unique_ptr<sim::Simulation<D>> make_sim(const particles::Material& m, Real dt, integrate::Scheme scheme,
                                             const std::string& friction = "none", Real g = 0, Real v_eps = 1e-4,
                                             bool resolve_onset = true, bool match_step = false,
                                             simd::Isa isa = simd::detected()) {
  sim::SimOptions<D> o;
  o.dt = dt;
  o.scheme = scheme;
  o.gravity = Vec<D>::Zero();
  o.gravity(1) = -g;
  o.contact.friction = friction;
  o.contact.dashpot = m.damping_ratio > 0;
  o.contact.v_eps = v_eps;
  o.contact.resolve_onset = resolve_onset;
  o.contact.match_step = match_step;
  o.contact.isa = isa;
  return std::make_unique<sim::Simulation<D>>(o, std::vector<particles::Material>{m});
}

template <int D>
geometry::Wall<D> floor_plane(Real y = 0) {
  geometry::Wall<D> w;
  w.kind = geometry::Wall<D>::Kind::Plane;
  w.name = "floor";
  w.p = Vec<D>::Zero();
  w.p(1) = y;
  w.normal = Vec<D>::Zero();
  w.normal(1) = 1;
  return w;
}

/// Zero crossings of a sampled signal by linear interpolation.
inline Real crossing(Real t0, Real f0, Real t1, Real f1) { return t0 + (t1 - t0) * f0 / (f0 - f1); }

}  // namespace granula::test
