// granula::integrate — explicit integrators of the equations of motion
//   dx/dt = u,  du/dt = F/m + g - eta u,  dw/dt = M/J - eta w
// RK2 midpoint (the paper's), velocity Verlet, classical RK4 (accuracy reference). They reach
// the forces only through Rhs::forces(t), which fills store.f and store.tq of the owned
// particles from the current state (after refreshing the ghosts). Depends on: particles, core.
#pragma once
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/particles/store.hpp"

namespace granula::integrate {

template <int D>
class Rhs {
 public:
  virtual ~Rhs() = default;
  /// Forces and torques on the owned particles at time t from the store's current state.
  virtual void forces(Real t) = 0;
};

/// Body terms of the equations of motion: gravity and the artificial viscosity.
template <int D>
struct BodyTerms {
  Vec<D> gravity = Vec<D>::Zero();
  std::vector<Real> eta;  ///< viscosity per material
  bool rotation = true;   ///< integrate angular velocities (false: no torques exist)
};

enum class Scheme { RK2, Verlet, RK4 };

Scheme parse_scheme(const std::string& name);  ///< "rk2" | "verlet" | "rk4"
const char* scheme_name(Scheme s);
int force_evaluations(Scheme s);  ///< per step

/// Advance the owned particles of s from t to t + dt.
/// For Verlet, s.f / s.tq must hold the forces at the current state (call prime first).
template <int D>
void step(Scheme scheme, particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& body, Real t,
          Real dt);

/// Verlet needs the forces of the initial state before its first step.
template <int D>
void prime(Scheme scheme, Rhs<D>& rhs, Real t);

}  // namespace granula::integrate
