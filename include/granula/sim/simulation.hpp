// granula::sim — one run: particles, walls, materials, the contact kernel, the integrator
// and the domain, advanced step by step. Building it from a case file is sim/builder; the
// time loop with output is sim/runner. Depends on: every module below app.
#pragma once
#include <array>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "granula/clumps/clumps.hpp"
#include "granula/contact/force_loop.hpp"
#include "granula/contact/law_registry.hpp"
#include "granula/contact/rolling_cohesion.hpp"
#include "granula/core/exact_sum.hpp"
#include "granula/diagnostics/stiffest_mode.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/integrate/integrators.hpp"
#include "granula/integrate/stability.hpp"
#include "granula/neighbor/neighbor_list.hpp"
#include "granula/parallel/domain.hpp"
#include "granula/particles/material.hpp"
#include "granula/particles/store.hpp"
#include "granula/sim/exits.hpp"
#include "granula/sim/fixed.hpp"

namespace granula::sim {

template <int D>
struct SimOptions {
  Real dt = 1e-5;
  integrate::Scheme scheme = integrate::Scheme::RK2;
  Vec<D> gravity = Vec<D>::Zero();
  /// > 0: fixed. <= 0: automatic: starts at 0.3 x the smallest radius and follows the rebuild
  /// interval (Simulation::tune_skin). The skin never changes the results (the contact sums
  /// are order-free over the contacts, whatever else the list holds), only the cost.
  Real skin = -1;
  Real disk_thickness = 0;  ///< 2D mass: see grain_volume
  contact::ContactOptions contact;
  /// [[pair]] values in place of the materials' means (PairTable::set_pair): {a, b, mu, zeta}.
  struct PairValues {
    int a, b;
    Real mu, zeta;
  };
  std::vector<PairValues> pair_values;
  bool reorder = true;  ///< sort particles along the cell grid at rebuilds
  // Adaptive step (scheme RK2Adaptive): dt above is the first step.
  integrate::ErrorControl error;  ///< tolerances of the embedded estimate
  Real dt_min = 0;                ///< smallest step (taken even if it fails the tolerance)
  Real dt_max = 0;                ///< largest step (0: no limit but the neighbour-list skin)
  /// Periodic boundaries (parallel/periodic.hpp; none by default): the grains are wrapped into
  /// the box at every rebuild, their periodic coordinates kept on its grid.
  parallel::PeriodicBox<D> periodic;
};

template <int D>
class Simulation final : private integrate::Rhs<D> {
 public:
  Simulation(SimOptions<D> opt, std::vector<particles::Material> materials,
             std::unique_ptr<parallel::Domain<D>> domain = nullptr);

  // ---- set-up ----
  int add_wall(const geometry::Wall<D>& w);
  /// Adds a grain with the next global id; it is stored only on the rank that owns x.
  /// Mass and inertia from the material density. Returns the id.
  Id add_particle(int material, Real radius, const Vec<D>& x, const Vec<D>& v = Vec<D>::Zero(),
                  const Ang<D>& w = Ang<D>::Zero());
  /// Same, with an explicit mass (inertia from the shape factor).
  Id add_particle_with_mass(int material, Real radius, Real mass, const Vec<D>& x, const Vec<D>& v = Vec<D>::Zero(),
                            const Ang<D>& w = Ang<D>::Zero());
  /// Adds many grains with one neighbour-list rebuild (all ranks pass the same list).
  struct NewGrain {
    int material;
    Real radius;
    Vec<D> x, v;
  };
  using NewGrainList = std::vector<NewGrain, Eigen::aligned_allocator<NewGrain>>;
  void add_particles(const NewGrainList& grains);
  /// Rigid clumps (clumps/clumps.hpp): a template (same on every rank), then bodies; a
  /// body takes the ids id .. id + members - 1 (id is returned) and lives on the rank that
  /// owns its centre of mass x. Orientation: clumps::Ori (2D angle, 3D unit quaternion).
  int add_clump_template(clumps::Template<D> t);
  Id add_clump(int tmpl, const Vec<D>& x, const clumps::Ori<D>& q, const Vec<D>& v = Vec<D>::Zero(),
               const Ang<D>& w = Ang<D>::Zero());
  /// Fixed grains (sim/fixed.hpp): a group follows one motion law (static: held in place);
  /// the same calls on every rank, before initialize().
  int add_fixed_group(const geometry::Motion<D>& m) { return fixed_.add_group(m); }
  /// A fixed grain of group g at rest at x: the next global id, stored on the rank that owns
  /// x with Store::kFixed and inv_mass = inv_inertia = 0. Returns the id.
  Id add_fixed_particle(int group, int material, Real radius, const Vec<D>& x);
  const FixedGrains<D>& fixed() const { return fixed_; }
  /// The clump system (null: no clump template in this run).
  const clumps::System<D>* clumps() const { return clumps_.get(); }
  /// This rank's clump bodies (checkpoints), or nullptr for a case without clumps.
  clumps::Bodies<D>* clump_bodies() { return clumps_ ? &clumps_->bodies : nullptr; }
  /// Finish set-up: contact kernel, pair table, neighbour lists, first forces.
  void initialize();
  void set_exit_rules(const ExitRules<D>& r);
  /// The materials grains can have (the case's blocks, clumps and feeders; the same on every
  /// rank): the fixed-point unit of the force sums comes from their pairs only, not from a
  /// stiffer wall material (contact/fixed_sum.hpp). Empty: every material.
  void set_grain_materials(std::vector<char> m) { grain_mat_ = std::move(m); }
  /// The reference force of the fixed-point sums: the stiffest pair of grain materials at an
  /// overlap of the largest radius; of material a's grains: the stiffest pair with a grain
  /// material that a is part of (0 for a material no grain has: ForceLoop uses the largest).
  Real force_reference() const;
  Real force_reference(int a) const;
  const ExitRules<D>& exit_rules() const { return exits_.rules(); }

  // ---- running ----
  void step();
  void run_steps(long long n) {
    for (long long k = 0; k < n; ++k) step();
  }

  Real time() const { return t_; }
  long long step_count() const { return step_; }
  /// The step: fixed, or (adaptive) the one proposed for the next step.
  Real dt() const { return opt_.dt; }
  /// [contact] match_step: the factors the contacts are matched with (granula check prints them).
  const contact::StepMatch& step_match() const { return match_; }
  void set_dt(Real dt) {
    opt_.dt = dt;
    if (initialized_ && opt_.contact.match_step) {  // the contacts are matched to the step
      build_step_match();
      rebuild();
    }
  }
  // ---- adaptive step (RK2Adaptive; time is then the sum of the steps taken) ----
  bool adaptive() const { return scheme().adaptive(); }
  /// The scheme that steps the run (integrate::integrator of SimOptions::scheme).
  const integrate::Integrator& scheme() const { return integrate::integrator(opt_.scheme); }
  /// No step crosses t_stop: the last one before it is shortened to end on it exactly.
  void set_stop_time(Real t_stop) { t_stop_ = t_stop; }
  Real last_dt() const { return last_dt_; }  ///< the step the last step() took
  long long rejected_steps() const { return rejected_; }

  // ---- state ----
  /// (The mutable store: whatever the caller changes, the step's maxima are no longer of it.)
  particles::Store<D>& store() {
    maxima_.valid = false;
    return store_;
  }
  const particles::Store<D>& store() const { return store_; }
  std::vector<geometry::Wall<D>>& walls() { return walls_; }
  const std::vector<geometry::Wall<D>>& walls() const { return walls_; }
  /// The material pairs' parameters (after initialize: Hertz from E and nu at the largest radius).
  const particles::PairTable& pairs() const { return pairs_; }
  const std::vector<particles::Material>& materials() const { return materials_; }
  parallel::Domain<D>& domain() { return *domain_; }
  const parallel::Domain<D>& domain() const { return *domain_; }
  const SimOptions<D>& options() const { return opt_; }
  Real skin() const { return skin_; }
  bool auto_skin() const { return auto_skin_; }  ///< after initialize()
  /// The automatic skin's rule (tune_skin): x kSkinStep while the lists last fewer than
  /// kSkinGrowBelow force evaluations, / kSkinStep above kSkinShrinkAbove, within
  /// [kSkinMin, kSkinMax] x the smallest radius; it starts at kSkinMin (the fixed default).
  static constexpr Real kSkinStep = 1.25, kSkinMin = 0.3, kSkinMax = 1;
  static constexpr long long kSkinGrowBelow = 100, kSkinShrinkAbove = 300;

  // ---- diagnostics (global, order-fixed where they are doubles) ----
  long long global_count() const;
  long long rebuilds() const { return rebuilds_; }
  long long wall_rebuilds() const { return wall_rebuilds_; }
  /// Largest delta / r over the contacts of the last force evaluation (all ranks).
  Real max_overlap_ratio() const;
  /// Largest delta / (shell r) since the start of the run (all ranks).
  Real max_overlap_over_shell() const;
  Real kinetic_energy() const;  ///< local owned particles (translation + rotation)
  /// Elastic energy stored in the contacts of the local owned particles at their current
  /// positions (linear 0.5 k delta^2, Hertz 0.4 k delta^2.5): pairs of owned grains once, a
  /// pair with a ghost half, walls whole. From the current lists (valid between rebuilds).
  Real elastic_energy() const;
  const contact::ForceKernel<D>& kernel() const { return *kernel_; }
  /// Rolling resistance and cohesion (contact/rolling_cohesion.hpp; null: the materials ask for
  /// neither). After initialize().
  const contact::SurfacePass<D>* surface() const { return surface_.get(); }
  /// Stiffest contact mode (for integrate::analyse): the two lightest grains, the largest
  /// pair stiffness, the smallest viscosity.
  /// Raised to the highest mode of the scene's contact network where that is stiffer.
  integrate::Mode stiffest_mode() const;
  /// Before initialize: grains of this material and radius will be added later (a feeder's
  /// smallest). The stiffest mode counts them from the start, and a scene that starts empty
  /// takes its skin from them (the same call on every rank).
  void expect_grains(int material, Real radius);

  /// Remove the owned particles with keep[i] == false (collective: every rank calls it).
  void remove_owned(const std::vector<char>& keep);

  /// Grains counted per hole of the exit floor (global integer sums; collective).
  std::vector<long long> hole_counts() const;
  /// Grains ever inserted (= in the domain + counted and removed): identical on all ranks.
  long long inserted() const { return next_id_; }
  /// Grains removed after being counted (global; collective).
  long long removed() const { return domain_->sum_all(removed_local_); }

  // ---- checkpoint / restart (io/checkpoint) ----
  /// The run state beyond the grains; counters are global.
  struct RunState {
    Real t = 0, dt = 0, last_dt = 0, max_overlap_shell = 0, skin = 0, r_max = 0;
    long long step = 0, rejected = 0, removed = 0;
    Id next_id = 0;
    std::vector<long long> hole_counts;
  };
  RunState run_state() const;  ///< collective
  /// Before initialize(): replaces the grains by `owned` (this rank's) and the run state by s.
  /// initialize() then keeps the stored forces (Verlet), skin and largest radius. A case with
  /// clumps passes this rank's bodies (those whose members are in `owned`); they replace the
  /// bodies the builder placed.
  void restore(const RunState& s, particles::Store<D> owned, clumps::Bodies<D>* bodies = nullptr);
  /// This rank's contact history as records keyed by grain ids (ContactHistory::detach: the
  /// contacts with a state, under each owned grain of the pair; empty without a history).
  particles::ContactRecords contact_records() const;
  /// Every contact acting at the current state, evaluated by the run's law without a window
  /// (ForceKernel::observe: pairs oriented from the lower id, this rank's owned grains' walls),
  /// after refreshing the ghosts (which changes no value the next step computes); window > 0:
  /// the dashpot over that window (ForceKernel::observe). Handed to sink in blocks (this
  /// holds no table of them). Collective (the ghost exchange).
  void observe_contacts(const contact::ContactSink<D>& sink, Real window = 0);
  /// The same contacts appended to out (tests and small scenes).
  void observe_contacts(std::vector<contact::ObservedContact<D>>& out, Real window = 0);
  /// From now on, the impulse each wall takes from the grains over every step (its force and
  /// its torque about geometry::wall_centre, as the steps apply them: each evaluation's force
  /// times its quadrature weight), summed without order on this rank: per wall, D +
  /// kAngDim<D> ExactSums. The caller reduces them over the ranks and clears them.
  void enable_wall_loads();
  std::vector<ExactSum>& wall_impulses() { return wall_impulse_; }
  /// Before initialize() (a restart): the records of this rank's grains, which the first
  /// rebuild aligns with its list.
  void restore_contact_records(particles::ContactRecords r) { records_ = std::move(r); }
  /// The contact history (null: the run keeps none).
  const contact::ContactHistory* history() const { return history_.get(); }
  const contact::ContactHistory* wall_history() const { return wall_history_.get(); }
  /// Largest delta / r of the last force evaluation on this rank (no reduction).
  Real local_overlap_ratio() const { return last_overlap_ratio_; }

  /// This rank's owned grains in one pass (no reduction): whether every x, v, w is finite
  /// and the largest |v|^2 (the blow-up guard), and the largest squared displacement since
  /// the lists were built, which the next step's rebuild test takes instead of a pass of its
  /// own while the state is unchanged (the same step, grains and lists, the same arrays).
  /// The step's own passes form the same figures where its integrator can
  /// (integrate::StepMaxima): then the first call after the step reads them (from_step).
  struct StateScan {
    bool finite = true;
    Real v2 = 0;
    Real d2 = 0;             ///< the largest |x - x_build|^2 (0 where the lists are not of these grains)
    bool from_step = false;  ///< formed by the step's passes, not by a pass of its own
  };
  StateScan scan_state();

  /// The step's closing reduction (collective; the run loop's blow-up guard makes it once a
  /// step, after everything that moves or adds grains). `flags`: bits below 1 << 8 that any rank
  /// may raise; they come back ORed over the ranks. The same reduction (one element-wise max)
  /// carries the next fixed step's list test, the global displacement bound of rebuild_due,
  /// which that test then takes instead of a reduction of its own: one reduction a step where
  /// there were two. The bound is the same value either way (the same local figure, the same
  /// max), so the run is the same bit for bit.
  int reduce_flags(int flags);

 private:
  void forces(Real t, const integrate::ForceCall& call) override;
  void rebuild();
  /// Automatic skin (kSkin* above), before a rebuild the displacements made due
  /// (deterministic, from a global step count: the same on every rank).
  void tune_skin();
  enum class Rebuild { None, Walls, All };
  Rebuild rebuild_due(Real& dp, Real h);  ///< h: the step about to be taken
  /// rebuild_due's local figures: the largest displacement since the build and the largest
  /// speed of this rank's grains (before the max over the ranks, each apart: a bound formed
  /// of the two before the reduction would take them from one rank's grains, and the rebuilds
  /// would come at steps that depend on how the grains are split).
  std::array<Real, 2> local_motion() const;
  /// The global bound on a grain's displacement since the build over the coming step of h,
  /// from the global maxima m of local_motion.
  Real displacement_bound(const std::array<Real, 2>& m, Real h) const { return m[0] + x_build_err_ + 2 * h * m[1]; }
  void step_adaptive();
  /// What the diagnostics read (diagnostics::ModeInput; global_count left 0: not collective).
  diagnostics::ModeInput<D> mode_input() const;
  /// The normal law in use (the registry's view of it: contact/law_registry.hpp).
  const contact::NormalLaw& normal_law() const { return contact::normal_law(opt_.contact.normal); }
  void rebuild_walls(Real dp, particles::ContactRecords* records = nullptr);
  /// (integrate::Rhs) The step is taken: the pairs' and the walls' contact histories commit
  /// their proposals, and the wall loads their impulses.
  void commit() override {
    if (history_) history_->commit();
    if (wall_history_) wall_history_->commit();
    if (wall_loads_) commit_wall_loads();
  }
  void process_exits();
  Id insert(int material, Real radius, Real mass, const Vec<D>& x, const Vec<D>& v, const Ang<D>& w);

  SimOptions<D> opt_;
  std::vector<particles::Material> materials_;
  particles::PairTable pairs_;
  contact::StepMatch match_;                          ///< [contact] match_step: the factor table (build_step_match)
  std::unique_ptr<contact::ContactHistory> history_;  ///< a law with memory, else null
  /// SpringFriction: the wall contacts' history (aligned with the wall candidates), else null.
  std::unique_ptr<contact::ContactHistory> wall_history_;
  particles::ContactRecords records_;                 ///< the history between detach and attach (a rebuild, a restart)
  void build_step_match();
  contact::ForceInput<D> build_input() const;  ///< for prepare_pairs / prepare_walls (with the match table)
  /// The contact law's view of an evaluation: without the history where it holds only
  /// SurfacePass's state (EPSD's rolling spring, JKR's flag: the law keeps nothing there).
  contact::ForceInput<D> law_input(contact::ForceInput<D> in) const {
    const std::string& kind = opt_.contact.history;
    if (kind != "impulse" && !contact::history_has(kind, "spring")) {
      in.history = in.wall_history = nullptr;
      in.history_read = in.wall_history_read = nullptr;
    }
    return in;
  }
  std::unique_ptr<parallel::Domain<D>> domain_;
  std::unique_ptr<contact::ForceKernel<D>> kernel_;
  std::unique_ptr<contact::SurfacePass<D>> surface_;  ///< rolling resistance and cohesion, else null
  integrate::BodyTerms<D> body_;
  particles::Store<D> store_;
  neighbor::NeighborList<D> list_;
  std::vector<geometry::Wall<D>> walls_;
  std::vector<Vec<D>, Eigen::aligned_allocator<Vec<D>>> wall_offset_build_;

  Real t_ = 0;
  long long step_ = 0;
  Real t_stop_ = std::numeric_limits<Real>::infinity();
  Real last_dt_ = 0;
  long long rejected_ = 0;
  Id next_id_ = 0;
  Real skin_ = 0;
  bool auto_skin_ = false;            ///< the skin follows the rebuild interval
  Real skin_lo_ = 0, skin_hi_ = 0;    ///< its bounds (kSkinMin and kSkinMax x the smallest radius)
  long long last_rebuild_step_ = -1;  ///< step of the last rebuild of the lists
  Real r_max_ = 0;
  Real expected_mmin_ = std::numeric_limits<Real>::max();  ///< expect_grains: the lightest grain to come
  Real expected_rmin_ = std::numeric_limits<Real>::max();  ///< ... and the smallest
  Real dp_at_wall_build_ = 0;
  Real wall_time_build_ = 0;  ///< the time of the last wall-candidate build (rotating walls)
  Real x_build_err_ = 0;         ///< the largest distance from a grain to its x_build (single precision) at the build
  std::vector<char> grain_mat_;  ///< set_grain_materials
  std::vector<Real> force_ref_mat_;  ///< force_reference(a) for each material, at the last list build
  long long rebuilds_ = 0;
  long long wall_rebuilds_ = 0;
  bool initialized_ = false;
  bool restored_ = false;  ///< restore() ran: initialize() keeps forces, skin, r_max
  Real last_overlap_ratio_ = 0;
  struct ScanCache {  ///< scan_state's figures for rebuild_due, and the state they are of
    long long step = -1, builds = -1;
    std::size_t n = 0;
    const void* x = nullptr;
    Real d2 = 0, v2 = 0;
  };
  ScanCache scan_;
  struct ReducedBound {                ///< reduce_flags' global bound for rebuild_due, and the state it is of
    long long step = -1, builds = -1;  // (global counters: every rank agrees whether it applies)
    Real h = 0, dp = 0;
  };
  ReducedBound reduced_;
  /// The last step's state maxima as its integrator formed them (integrate::StepMaxima), for
  /// scan_state instead of its pass: taken once, and only of the state as the step left it
  /// (the same step, grains and arrays; insert, rebuild, restore and the mutable store() drop
  /// them).
  integrate::StepMaxima maxima_;
  long long maxima_step_ = -1;
  std::size_t maxima_n_ = 0;
  const void* maxima_x_ = nullptr;
  Real max_overlap_shell_ = 0;
  // enable_wall_loads: the step's sums (the contact loop's, in wall_unit_), then the run's.
  bool wall_loads_ = false;
  Real wall_unit_ = 1;
  std::vector<std::uint64_t> wall_pending_;
  std::vector<ExactSum> wall_impulse_;
  void commit_wall_loads();
  std::vector<Real> shell_of_material_;
  Exits<D> exits_;  ///< the exit floor's holes and counters, the domain box
  long long removed_local_ = 0;
  std::unique_ptr<clumps::System<D>> clumps_;
  FixedGrains<D> fixed_;  ///< empty: no fixed grain in this run
  /// Velocity Verlet with springs in the history: they integrate the half-step velocities
  /// (contact::ForceInput::v_half).
  bool half_springs_ = false;
  /// The fixed grains' x, v, w at time t (FixedGrains::apply); nothing without fixed grains.
  void apply_fixed(Real t) {
    if (fixed_.empty()) return;
    fixed_.apply(store_, t);
    if (opt_.periodic.any()) unwrap_fixed();
    maxima_.valid = false;  // (the step's maxima were formed before)
  }
  /// Periodic boundaries: a fixed grain's law gives its unwrapped place; it is kept wrapped
  /// (minus its image counter's periods) and on the grid, like a free grain.
  void unwrap_fixed();
  /// Periodic boundaries: the periods must exceed twice the lists' reach (the skin is held
  /// below that, or the run stops with the box it needs).
  void fit_skin_to_period();
};

}  // namespace granula::sim
