// granula::integrate — explicit integrators of the equations of motion
//   dx/dt = u,  du/dt = F/m + g - eta u,  dw/dt = M/J - eta w
// RK2 midpoint (the paper's), velocity Verlet, classical RK4 (accuracy reference) and the
// adaptive RK2, each an Integrator (one class a scheme, src/integrate/schemes.cpp, found through
// integrator()). They reach the forces only through Rhs::forces(t), which fills store.f and
// store.tq of the owned particles from the current state (after refreshing the ghosts), and
// commit a step through Rhs::commit. Depends on: particles, core.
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
  /// The step is taken: what its stages proposed (the contact history's state) becomes the
  /// state (Integrator::step ends with it; an adaptive step's caller calls it on acceptance).
  virtual void commit() {}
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

/// The schemes (the registry's keys; a case's `integrator` names one). RK2Adaptive: the RK2
/// midpoint step with an embedded error estimate, under sim::Simulation's step-size controller.
enum class Scheme { RK2, Verlet, RK4, RK2Adaptive };

/// Error control of the adaptive RK2: per component |y_rk2 - y_euler| / (atol + rtol |y|) over
/// positions, velocities and the contact-point speeds r |w| (max norm).
struct ErrorControl {
  Real atol = 1e-6;
  Real rtol = 1e-6;
};

/// How a scheme's stages meet a contact that starts or ends inside them under [contact]
/// match_step (the contact module's onset policies, contact/onset.hpp; sim::Simulation::forces
/// hands the one named here to the force loop). None: the scheme cannot be step-matched.
enum class MatchedOnset {
  None,
  /// The exact onset impulse from the step's two ends (ForceInput::x0): RK2's midpoint stage.
  FromStepStart,
  /// The Stormer hat over [t - h, t + h] (ForceInput::hat): velocity Verlet.
  StormerHat,
};

/// One time-stepping scheme: how it advances the state set (the grains of a Store, the rigid
/// clump bodies of BodyTerms::bodies, and the contact history behind the Rhs, which its stages
/// read and propose through ForceCall::staged and its step commits through Rhs::commit), and
/// what the rest of the program asks of it (the number of force evaluations, the capped
/// friction's window, the onset policy, the one-step maps the stability analysis reads). One
/// class a scheme, in src/integrate/schemes.cpp, and one line in its registry (integrator()).
class Integrator {
 public:
  virtual ~Integrator() = default;
  virtual Scheme id() const = 0;
  virtual const char* name() const = 0;
  /// Force evaluations a step.
  virtual int force_evaluations() const = 0;
  /// The window H over which the capped friction (contact::CappedFriction, ForceInput::step)
  /// stops a contact's slip, for steps of h. Its linear regime F_t = -m_t u / H relaxes the
  /// slip at the rate z / h, z = h / H, and each scheme's one-step map of that decay has its
  /// own best z (RK2 and RK4: H = h; velocity Verlet: H = 2 h, schemes.cpp).
  virtual Real friction_window(Real h) const { return h; }
  /// One evaluation a step and none rejected: the contact history's proposal can be its
  /// committed state (contact::ContactHistory::set_in_place).
  virtual bool single_stage() const { return false; }
  /// Its stages hand the springs of the contact history the half-step velocities in Store::v0,
  /// w0 (ForceInput::v_half), as its positions take them (velocity Verlet).
  virtual bool half_step_springs() const { return false; }
  /// The step is chosen by an error estimate (propose, restore).
  virtual bool adaptive() const { return false; }
  virtual MatchedOnset matched_onset() const { return MatchedOnset::None; }
  /// The force of the last evaluation is part of the state between steps (velocity Verlet):
  /// prime() forms it before the first step, and the one-step map carries it.
  virtual bool forces_in_state() const { return false; }

  // ---- the one-dimensional test systems of the stability analysis (stability.cpp) ----
  /// One step h of x'' = -w2 x - (gd + eta) x', where gd is a contact's dashpot (a force) and
  /// eta the artificial viscosity (a body term); f is the last evaluation's contact force
  /// where forces_in_state().
  virtual void oscillator_step(Real& x, Real& v, Real& f, Real h, Real w2, Real eta, Real gd) const = 0;
  /// One step h of x'' = impact_force(x), with f as above.
  virtual void impact_step(Real& x, Real& v, Real& f, Real h) const = 0;
  /// A compression-only linear contact of unit frequency: overlap x > 0 pushes back.
  static Real impact_force(Real x) { return x > 0 ? -x : Real(0); }

  // ---- stepping ----
  /// Before the first step (forces_in_state: the forces of the initial state).
  virtual void prime(Rhs<2>& rhs, Real t) const;
  virtual void prime(Rhs<3>& rhs, Real t) const;
  /// Advance the owned particles of s (and the bodies of b) from t to t + dt, and commit the
  /// step (Rhs::commit). With forces_in_state, s.f / s.tq hold the forces at the current state.
  /// maxima (may be null): the state's maxima after the step, where the scheme forms them in
  /// its passes (StepMaxima::valid; RK2 with a fixed step and velocity Verlet without clumps,
  /// on AVX-512).
  virtual void step(particles::Store<2>& s, Rhs<2>& rhs, const BodyTerms<2>& b, Real t, Real dt,
                    StepMaxima* maxima) const = 0;
  virtual void step(particles::Store<3>& s, Rhs<3>& rhs, const BodyTerms<3>& b, Real t, Real dt,
                    StepMaxima* maxima) const = 0;
  /// adaptive: a step of dt proposed and not committed, with this rank's scaled error norm;
  /// the caller commits it (Rhs::commit) or undoes it (restore). Other schemes throw.
  virtual Real propose(particles::Store<2>& s, Rhs<2>& rhs, const BodyTerms<2>& b, Real t, Real dt,
                       const ErrorControl& ec) const;
  virtual Real propose(particles::Store<3>& s, Rhs<3>& rhs, const BodyTerms<3>& b, Real t, Real dt,
                       const ErrorControl& ec) const;
  /// Back to the state of the last propose (a rejected step).
  virtual void restore(particles::Store<2>& s, const BodyTerms<2>& b) const;
  virtual void restore(particles::Store<3>& s, const BodyTerms<3>& b) const;
};

/// The registry: the scheme of a key, of a case file's name, every key.
const Integrator& integrator(Scheme s);
Scheme parse_scheme(const std::string& name);  ///< a scheme's name or alias; unknown: InputError
const char* scheme_name(Scheme s);
const std::vector<Scheme>& schemes();

}  // namespace granula::integrate
