// granula::integrate — explicit integrators of the equations of motion
//   dx/dt = u,  du/dt = F/m + g - eta u,  dw/dt = M/J - eta w
// RK2 midpoint (the paper's), velocity Verlet, classical RK4 (accuracy reference). They reach
// the forces only through Rhs::forces(t), which fills store.f and store.tq of the owned
// particles from the current state (after refreshing the ghosts). Depends on: particles, core.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "granula/core/simd.hpp"
#include "granula/core/types.hpp"
#include "granula/particles/store.hpp"

namespace granula::integrate {

/// What an integrator tells Rhs::forces besides the time.
struct ForceCall {
  /// > 0: the integrator applies these forces over [t - window/2, t + window/2] (the RK2
  /// midpoint stage, Verlet's two half kicks), so a contact that starts or ends inside it
  /// may count only over its part in contact (ContactOptions::resolve_onset).
  Real window = 0;
  /// >= 0: the largest |v|^2 of the owned grains as they are now, which the integrator has
  /// just written (the onset window's speed bound then needs no pass of its own over them).
  /// < 0: not known.
  Real v2_owned = -1;
  /// The contact history's stage (contact::ContactHistory): this evaluation is a stage of a
  /// step (stage), the step's first (its proposal starts from the committed state) and/or
  /// last (it decides which contacts are still closed), with its quadrature weight times the
  /// step (RK2 midpoint: 0 and h; Verlet: h; RK4: h/6, h/3, h/3, h/6). Not a stage: the
  /// history is left as it is (the first forces, diagnostics).
  bool stage = false, first = false, last = false;
  Real weight = 0;
  Real span = 0;  ///< the step's length h
  /// This call as stage (first, last, weight) of a step h long.
  ForceCall staged(bool is_first, bool is_last, Real w, Real h) const {
    ForceCall c = *this;
    c.stage = true;
    c.first = is_first;
    c.last = is_last;
    c.weight = w;
    c.span = h;
    return c;
  }
};

/// The state's maxima as Simulation::scan_state forms them (its pass: the largest |component|
/// of x, v and w, the largest |v|^2 and |x - x_build|^2, each as a double's bits), formed by
/// the step's own passes over the grains where the integrator can (valid): then the scan needs
/// no pass of its own. built: x_build was of this store (d2 formed).
struct StepMaxima {
  bool valid = false;
  bool built = false;
  std::uint64_t big = 0, v2 = 0, d2 = 0;
};

template <int D>
class Rhs {
 public:
  virtual ~Rhs() = default;
  /// Forces and torques on the owned particles at time t from the store's current state.
  virtual void forces(Real t, const ForceCall& call) = 0;
  void forces(Real t) { forces(t, ForceCall{}); }
};

template <int D>
struct BodyTerms;
struct ErrorControl;

/// Rigid bodies advanced with the balls (clumps::System, clumps/clumps.hpp). With one
/// attached, the integrators skip the balls that belong to a body (Store::clump >= 0) and
/// call these at the same stage points: each reads the member forces of the evaluation just
/// done, advances the bodies and sets the members' x, v, w from the new body state.
template <int D>
class RigidBodies {
 public:
  virtual ~RigidBodies() = default;
  virtual void rk2_half(particles::Store<D>& s, const BodyTerms<D>& b, Real h) = 0;
  /// Returns the bodies' scaled error norm of the contained Euler step (0 without ec).
  virtual Real rk2_full(particles::Store<D>& s, const BodyTerms<D>& b, Real h, const ErrorControl* ec) = 0;
  virtual void verlet_drift(particles::Store<D>& s, const BodyTerms<D>& b, Real h) = 0;
  virtual void verlet_kick(particles::Store<D>& s, const BodyTerms<D>& b, Real h) = 0;
  virtual void rk4_stage(particles::Store<D>& s, const BodyTerms<D>& b, int k, Real h) = 0;
  virtual void restore(particles::Store<D>& s) = 0;
};

/// Body terms of the equations of motion: gravity and the artificial viscosity.
template <int D>
struct BodyTerms {
  Vec<D> gravity = Vec<D>::Zero();
  std::vector<Real> eta;             ///< viscosity per material
  bool rotation = true;              ///< integrate angular velocities (false: no torques exist)
  RigidBodies<D>* bodies = nullptr;  ///< rigid clumps (null: none in the scene)
  /// The instruction set of the schemes' vectorised passes (RK2 and Verlet in AVX-512 where
  /// it is that and the CPU runs it; the same bits as the scalar loops).
  simd::Isa isa = simd::detected();
  /// Periodic boundaries (parallel::PeriodicBox): along the axes snap_axis, each position
  /// increment is rounded to the box's grid ((d + snap_magic) - snap_magic) before it is added
  /// to a position on the grid, so the sum is exact and on the grid too, and a grain's path is
  /// the same bits whenever it is wrapped (x - L + d = (x + d) - L). 0: no periodic axis.
  Real snap_magic = 0;
  std::array<bool, 3> snap_axis{};
  /// d with its periodic components on the grid (nothing to do without periodic axes).
  Vec<D> grid_step(Vec<D> d) const {
    if (snap_magic != 0)
      for (int c = 0; c < D; ++c)
        if (snap_axis[static_cast<std::size_t>(c)]) {
          const Real t = d(c) + snap_magic;
          d(c) = t - snap_magic;
        }
    return d;
  }
};

/// RK2Adaptive: the RK2 midpoint step with an embedded error estimate and a step-size
/// controller (sim::Simulation chooses the step; see rk2_embedded).
enum class Scheme { RK2, Verlet, RK4, RK2Adaptive };

Scheme parse_scheme(const std::string& name);  ///< "rk2" | "verlet" | "rk4" | "rk2_adaptive"
const char* scheme_name(Scheme s);
int force_evaluations(Scheme s);  ///< per step
/// The window H over which the capped friction (contact::CappedFriction, ForceInput::step)
/// stops a contact's slip, for steps of h. Its linear regime F_t = -m_t u / H relaxes the slip
/// at the rate z / h, z = h / H, and each scheme's one-step map of that decay has its own best z:
/// RK2 and RK4 H = h (RK2's factor 1 - z + z^2 / 2 is smallest, 1/2, at z = 1); velocity
/// Verlet H = 2 h (its forces see the predicted velocity v_n + h a_n, and its two-step map has
/// the eigenvalues of l^2 - (1 - 3z/2) l - z/2: at z = 1 one is -1, no decay; at z = 1/2,
/// 0.64 and -0.39).
Real capped_friction_window(Scheme s, Real h);

/// Advance the owned particles of s from t to t + dt.
/// For Verlet, s.f / s.tq must hold the forces at the current state (call prime first).
/// maxima (may be null): the state's maxima after the step, where the scheme forms them in
/// its passes (StepMaxima::valid; now RK2 with a fixed step and velocity Verlet without
/// clumps, on AVX-512).
template <int D>
void step(Scheme scheme, particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& body, Real t, Real dt,
          StepMaxima* maxima = nullptr);

/// Error control of the adaptive RK2: per component |y_rk2 - y_euler| / (atol + rtol |y|) over
/// positions, velocities and the contact-point speeds r |w| (max norm).
struct ErrorControl {
  Real atol = 1e-6;
  Real rtol = 1e-6;
};

/// One RK2 midpoint step (as step(Scheme::RK2, ...)) that also returns this rank's scaled
/// error norm of the Euler step it contains: the RK2 result is kept (local extrapolation).
/// s.x0, s.v0, s.w0 keep the state at t, so a rejected step is undone by restore().
template <int D>
Real rk2_embedded(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& body, Real t, Real dt,
                  const ErrorControl& ec);

/// Back to the state saved by the last rk2_embedded (a rejected step).
template <int D>
void restore(particles::Store<D>& s, const BodyTerms<D>& body);

/// Verlet needs the forces of the initial state before its first step.
template <int D>
void prime(Scheme scheme, Rhs<D>& rhs, Real t);

}  // namespace granula::integrate
