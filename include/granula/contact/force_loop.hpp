// granula::contact — the contact loop, written once and specialised on the contact law.
// One virtual call per force evaluation (ForceKernel::compute), none per contact.
// Depends on: neighbor, particles, geometry.
#pragma once
#include <algorithm>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "granula/contact/history.hpp"
#include "granula/contact/laws.hpp"
#include "granula/core/simd.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/neighbor/neighbor_list.hpp"
#include "granula/particles/material.hpp"
#include "granula/particles/store.hpp"

namespace granula::contact {

template <int D>
class SurfacePass;  // (rolling_cohesion.hpp)

/// What the run asks of the contact model (chosen in the case file).
struct ContactOptions {
  std::string normal = "linear";    ///< linear | hertz
  std::string friction = "capped";  ///< none | exact | regularized | capped (contact/law_registry.hpp)
  bool dashpot = false;             ///< any material has damping_ratio > 0
  /// Contact onset and exit inside the step ([contact] onset = "resolve"): the force of a
  /// contact that starts or ends inside the integrator's window counts only over the part in
  /// contact (overlap linear in time across the window). false: forces sampled at the stage
  /// points only ("sample").
  bool resolve_onset = true;
  /// [contact] match_step: the linear spring and dashpot of each contact adjusted to the
  /// integrator's step (StepMatch), so that an isolated contact is integrated exactly.
  bool match_step = false;
  Real v_eps = 1e-6;  ///< m/s, regularisation speed
  /// The instruction set of the pair block, the wall lanes and the sums' conversion (capped at
  /// what the CPU runs); the results are the same bits in each.
  simd::Isa isa = simd::detected();
  /// [contact] history: the per-contact state the run keeps (ContactHistory; "none": no
  /// memory, nothing kept or paid).
  std::string history = "none";
  /// SpringFriction: k_t / (dF / d delta) ([contact] tangential_stiffness_ratio); 0: 2/7, or
  /// Mindlin's 4 G* / E* for materials given by E and nu (PairTable::set_tangential_ratio).
  Real kt_ratio = 0;
  /// SpringFriction: [contact] tangential_damping, the tangential dashpot -c_t u with the normal
  /// dashpot's coefficient (no effect on pairs without a dashpot).
  bool tangential_damping = false;
  /// [contact] rolling: the rolling resistance of materials with rolling_friction > 0
  /// (contact/rolling_cohesion.hpp): "constant" (type A) or "epsd" (the elastic-plastic spring-
  /// dashpot of Ai et al. 2011, its spring kept in the contact history).
  std::string rolling = "constant";
  /// [contact] friction_limit = "total": the Coulomb limit mu |F_n| of the whole normal force,
  /// the dashpot's part included (LAMMPS' and LIGGGHTS' granular styles); false ("elastic", the
  /// default): mu |F_e| of the elastic force alone. The same without a dashpot.
  bool total_limit = false;
};

/// Step matching: per material pair, the factors (kf, g) over s = dt omega, omega =
/// sqrt(k / m_eff), that make the integrator's one-step map of an isolated linear contact the
/// exact one (integrate::match_step): the contact uses k' = kf(s) k and the dashpot
/// c' = g(s) sqrt(k m_eff) (g = 2 zeta + O(s^2)). Resolved per pair and wall candidate at the
/// list builds (the grains' masses are fixed), linearly interpolated between the nodes;
/// beyond the last node (s > s_max: under pi / s_max steps per contact) its factors.
struct StepMatch {
  Real dt = 0;
  Real ds = 0;  ///< node spacing in s
  int nodes = 0;
  int n_mat = 0;
  std::vector<Real> kf, g;  ///< [(a n_mat + b) nodes + node]
  void factors(int a, int b, Real s, Real& kfac, Real& gfac) const {
    const std::size_t base = (static_cast<std::size_t>(a) * n_mat + b) * nodes;
    const Real u = s / ds;
    const int i = u < nodes - 1 ? static_cast<int>(u) : nodes - 2;
    const Real f = std::min<Real>(u - i, 1);
    kfac = kf[base + i] + f * (kf[base + i + 1] - kf[base + i]);
    gfac = g[base + i] + f * (g[base + i + 1] - g[base + i]);
  }
};

/// Per-evaluation statistics (cheap: a max and a count).
struct ForceStats {
  Real max_overlap_ratio = 0;  ///< largest delta / r_smaller over all contacts
  std::size_t contacts = 0;
};

template <int D>
struct ForceInput {
  const particles::Store<D>* store;
  const neighbor::NeighborList<D>* list;
  const std::vector<geometry::Wall<D>>* walls;
  const particles::PairTable* pairs;
  Real t;  ///< time of the evaluation (wall positions and velocities)
  /// > 0: the forces act over [t - window/2, t + window/2] (Rhs::forces); contacts that start
  /// or end inside it are integrated over their part in contact. 0: sampled at t.
  Real window = 0;
  Real vmax = 0;                     ///< with window: a bound on the speed of every grain the loop reads
  const StepMatch* match = nullptr;  ///< prepare_pairs / prepare_walls: step matching (or none)
  /// With window (the RK2 midpoint stage under step matching): every grain's position at the
  /// step's start (owned and ghosts). A contact that starts or ends inside the step then takes
  /// the dashpot's impulse exactly, c (delta+(x0 + window v) - delta+(x0)), from its overlaps
  /// at the step's two ends as the step will produce them, instead of over its part of the
  /// window at the sampled rate (which misses the dashpot's own deceleration inside it).
  const Vec<D>* x0 = nullptr;
  Real vmax0 = 0;  ///< with x0: a bound on |x - x0| / (window / 2) of every grain the loop reads
  /// With window (velocity Verlet under step matching, window = 2 h): the force sampled at t
  /// stands for its Stormer average, the hat-weighted mean over [t - h, t + h] (h = window / 2:
  /// x_{n+1} - 2 x_n + x_{n-1} = h^2 that mean), and the approach rate the loop is given (the
  /// predicted velocity, the BDF2 derivative of the last three positions) misses the kink that
  /// the dashpot's own onset or exit put into the overlap within the last 2 h. The contacts
  /// whose hat is only partly in contact, or whose onset lies within 2 h before t, take the
  /// hat-weighted dashpot of the linear overlap at the corrected rate (contact::onset::hat_dfn)
  /// instead of the box window's; the spring stays sampled.
  bool hat = false;
  /// prepare_pairs: per material, the reference force of the fixed-point sums of its grains
  /// (fixed_sum.hpp; Simulation::force_reference(a): the stiffest pair of grain materials it is
  /// part of, at an overlap of the run's largest radius; the same on every rank); null: the
  /// whole pair table at this store's largest radius, one unit for all (a serial caller).
  const std::vector<Real>* force_ref_mat = nullptr;
  /// The contact history of a law with memory (null: none), aligned with the list, and this
  /// evaluation's share of the step's proposal (ContactHistory: weight, and whether this is the
  /// step's last stage). The caller brackets compute with begin_stage / end_stage.
  ContactHistory* history = nullptr;
  Real history_weight = 0;
  bool history_last = false;
  /// SpringFriction: the committed states to read (pairs, walls: any evaluation, a step's stage
  /// or not), the walls' history of a stage (as history), and the stage's time since the
  /// step's start (0 outside a step).
  const ContactHistory* history_read = nullptr;
  ContactHistory* wall_history = nullptr;
  const ContactHistory* wall_history_read = nullptr;
  Real history_offset = 0;
  /// The step's length (a stage of a step; truncate_spring_at_stage: the last stage's offset
  /// from the step's end is history_span - history_offset).
  Real history_span = 0;
  /// The velocities the springs (SpringFriction, EPSD's rolling spring) integrate, of the owned
  /// grains and the ghosts (null: v and w). Velocity Verlet's one force call at t sees the
  /// velocities predicted at t (v_{n+1/2} + (h/2) a_n, for the dashpot); its springs add h times
  /// the slip of the half-step ones v_{n+1/2}, w_{n+1/2} (Store::v0, w0), as the positions
  /// did, and the walls' velocities at t_half = t - h/2: the spring is then Verlet's own
  /// (second order, and no growth of a sticking contact's oscillation).
  const Vec<D>* v_half = nullptr;
  const Ang<D>* w_half = nullptr;
  Real t_half = 0;
  /// The walls' loads (null: not kept): per wall, D + kAngDim<D> order-free sums (FixedSum,
  /// in units of wall_impulse_unit) of wall_impulse_weight x the force on the wall and its
  /// torque about geometry::wall_centre: this evaluation's share of the step's impulse (the
  /// caller passes its quadrature weight times the step).
  std::uint64_t* wall_impulse = nullptr;
  Real wall_impulse_unit = 1;
  Real wall_impulse_weight = 0;
  /// CappedFriction: the window its slip is stopped in (integrate::Integrator::friction_window: the
  /// step h, or 2 h for Verlet); 0 outside a step (the law is then the sign law).
  Real step = 0;
  /// ForceKernel::observe: the rolling resistance and cohesion terms to add to each observed
  /// contact (the run's SurfacePass; null: none), and the histories that pass reads (EPSD's
  /// rolling angles, JKR's flags: the law's view may leave them out). Not read by compute.
  const SurfacePass<D>* surface = nullptr;
  const ContactHistory* surface_history = nullptr;
  const ContactHistory* surface_wall_history = nullptr;
};

/// One contact as ForceKernel::observe sees it: the law evaluated at the sampled state (no
/// window, no onset correction), for analysis (forces, contacts, wall loads, energies).
template <int D>
struct ObservedContact {
  std::uint32_t a = 0;  ///< store index of grain a: of a pair, the one with the lower id
  std::int64_t b = 0;   ///< store index of grain b, or -1 - the wall's index
  Vec<D> n;             ///< unit normal from a towards b (towards the wall)
  Real delta = 0;       ///< overlap (> 0)
  Vec<D> force;         ///< on a (on b: exactly -force)
  Ang<D> moment;        ///< n x F_t per unit lever arm: a's torque is r_a * moment, b's r_b * moment
  Real elastic = 0;     ///< |F_e|, the normal law's force
  Real energy = 0;      ///< the normal law's stored energy at delta
  Real mu = 0;          ///< the pair's friction coefficient
  Vec<D> slip;          ///< velocity of a's contact point relative to b's (v_r; a wall's: its velocity)
  Vec<D> wall_velocity = Vec<D>::Zero();  ///< a wall contact: the wall's velocity
  /// A pure couple on a (on b: -couple; a wall takes -couple): rolling resistance
  /// (ForceInput::surface), zero without it. force includes the cohesion along n.
  Ang<D> couple = Ang<D>::Zero();
};

/// Where ForceKernel::observe hands its contacts: in blocks of at most kObserveBlock, each
/// valid only during the call, so that the observation itself holds no table of a state's
/// contacts (a consumer keeps what it needs: diagnostics::Measurer).
template <int D>
using ContactSink = std::function<void(std::span<const ObservedContact<D>>)>;
inline constexpr std::size_t kObserveBlock = 1024;

template <int D>
class ForceKernel {
 public:
  virtual ~ForceKernel() = default;
  /// After every build of the pair list / the wall candidates: resolve the per-entry
  /// constants (dashpot coefficients).
  virtual void prepare_pairs(const ForceInput<D>& in) = 0;
  virtual void prepare_walls(const ForceInput<D>& in) = 0;
  /// Contact forces and torques on the owned particles into f, tq (overwritten; grown to the
  /// store's size if smaller: the loop sums in them, ghosts included, whose entries end zero).
  virtual ForceStats compute(const ForceInput<D>& in, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq) const = 0;
  /// Every contact of this rank's lists that acts at the sampled state (pairs of two owned
  /// grains, of an owned grain and a ghost, and owned grains' walls), handed to sink in
  /// blocks (pairs in the half list's order, then walls in the owned grains' order), each
  /// pair oriented from its lower id (exactly the negated evaluation from the other side, so
  /// the same bits on every rank). in: as for compute; the ghosts current. in.window > 0 (a law
  /// with a dashpot): the dashpot over the part of [t - window/2, t + window/2] in contact (the
  /// onset policy's lane_window), the contacts acting over part of it included (delta <= 0);
  /// else sampled at t, the contacts with delta > 0.
  virtual void observe(const ForceInput<D>& in, const ContactSink<D>& sink) const = 0;
  virtual bool rotation() const = 0;  ///< does this law produce torques?
  virtual std::string describe() const = 0;
};

template <int D>
std::unique_ptr<ForceKernel<D>> make_force_kernel(const ContactOptions& o);

}  // namespace granula::contact
