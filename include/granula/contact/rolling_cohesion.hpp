// granula::contact — rolling resistance and cohesion: terms added to the contact law's forces
// and torques in a pass of their own, after the contact loop (ForceKernel::compute), for runs
// whose materials ask for them. A run without them holds no SurfacePass and pays nothing.
//
// * Rolling resistance, constant torque (type A of Ai et al. 2011, LIGGGHTS' `cdt`): a couple
//   M = -mu_r R* F_e w_r / |w_r| on grain i (and -M on j), w_r = w_i - w_j without its part along
//   n (the twist), R* = r_i r_j / (r_i + r_j) (a wall: r_i), F_e the normal law's elastic force.
//   Capped as the friction's capped law is (CappedFriction): |M| <= I_r |w_r| / h, 1 / I_r =
//   1 / J_i + 1 / J_j, h the integrator's window (ForceInput::step), so that the couple stops the
//   relative rolling within the step and does not chatter; outside a step (h = 0) the sign law.
//   Needs a friction law (the grains turn).
// * Rolling resistance, elastic-plastic spring-dashpot (EPSD, Ai et al. 2011, [contact] rolling =
//   "epsd"): a rolling spring M_k = -k_r phi, k_r = 2.25 k_n mu_r^2 R*^2 (k_n = dF/d delta of the
//   normal law), phi the relative rolling angle kept in the contact history (as the tangential
//   spring: phi_0 without its part along n, plus tau w_r at a stage tau into the step; the step's
//   end proposes phi_0 + sum of the stages' weight x w_r, projected and truncated to |k_r phi| <=
//   mu_r R* F_e), and a dashpot M_d = -eta_r 2 sqrt(I_r k_r) w_r while the spring is below its
//   limit, 1 / I_r = sum over the two grains of 1 / (J + m r^2) (a wall: the grain's). In 2D phi
//   is kept as the lower id's angle relative to the other's (the same number from both sides).
// * Cohesion, simplified JKR (`sjkr`, LIGGGHTS' cohesion sjkr): an attraction k_c A along n while
//   the grains overlap, k_c the cohesion energy density (J/m^3) and A the contact's area: pi a^2
//   in 3D, a the radius of the overlap lens' circle; 2D: 2 a t, t the disk thickness (0: as thick
//   as the smaller grain is wide).
// * Cohesion, JKR (Johnson, Kendall & Roberts 1971; 3D, with the Hertz normal law): the normal
//   force is F = 4 E* a^3 / (3 R*) - sqrt(8 pi w E* a^3), delta = a^2 / R* - sqrt(2 pi w a / E*),
//   w = 2 gamma the work of adhesion (gamma: `surface_energy`, J/m^2), E* = (3/4) k / sqrt(R*)
//   from the Hertz stiffness. The pass adds F - k delta^1.5 (the Hertz law gives the rest). A
//   contact forms when the grains touch (delta > 0) and then acts down to the neck delta_c =
//   -(3/4) (pi^2 w^2 R* / E*^2)^(1/3) < 0, where the displacement-controlled separation ends:
//   its formation is kept in the contact history ("jkr": 1, in 3D -1 from the higher id's side,
//   an odd state as the springs' are), so approach and separation
//   differ (JKR's hysteresis: an impact loses the work of the tensile branch from 0 to delta_c);
//   the pull-off force is (3/2) pi w R* = 3 pi gamma R*.
// The friction's Coulomb limit stays mu F_e (cohesion does not raise it).
//
// Rank invariance: a pair is evaluated from the side it is listed under (a pair with a ghost on
// each rank from its own grain), with formulas symmetric in the two grains, so that both sides
// give the same bits negated; its terms are added (+ to one grain, - to the other, where owned)
// to order-free fixed-point sums (fixed_sum.hpp), turned into doubles and added to the contact
// loop's f and tq at the end. The pairs go in blocks of 64 lanes (vectorised, as the contact
// loop's), the walls grain by grain.
// Depends on: contact (force_loop, law_registry), particles.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "granula/contact/force_loop.hpp"
#include "granula/contact/law_registry.hpp"
#include "granula/core/simd.hpp"
#include "granula/particles/material.hpp"

namespace granula::contact {

/// Per material pair: the rolling friction coefficient (the mean), the cohesion energy density
/// (the mean) and the surface energy (the geometric mean).
struct SurfaceParams {
  Real mu_r = 0;
  Real eta_r = 0;  ///< EPSD's rolling dashpot ratio (the mean)
  Real k_coh = 0;
  Real gamma = 0;
};

/// What the materials ask for: "none" | "constant" | "epsd" (rolling), "none" | "sjkr" | "jkr"
/// (cohesion).
struct SurfaceModels {
  std::string rolling = "none";
  std::string cohesion = "none";
  bool any() const { return rolling != "none" || cohesion != "none"; }
};

/// The models the materials imply: rolling_friction > 0 on any material: `rolling` ("constant" or
/// "epsd": [contact] rolling); cohesion_energy_density > 0: "sjkr"; surface_energy > 0: "jkr"
/// (both: an InputError).
SurfaceModels surface_models(const std::vector<particles::Material>& m, const std::string& rolling = "constant");

/// The contact history a run keeps (ContactHistory's kinds): o.history, or with EPSD rolling
/// (o.rolling = "epsd" and a material with rolling_friction > 0) "rolling", "spring+rolling"
/// with the tangential spring.
std::string history_kind(const ContactOptions& o, const std::vector<particles::Material>& m);

/// JKR's normal force (repulsive > 0) at the overlap delta for the effective modulus es, radius
/// R and work of adhesion w, on the stable branch (a above the neck's); 0 at or beyond the neck
/// (delta <= jkr_neck). a: the contact radius (out).
Real jkr_force(Real es, Real R, Real w, Real delta, Real* a = nullptr);
/// The neck: the overlap (< 0) at which a JKR contact separates under a controlled displacement.
Real jkr_neck(Real es, Real R, Real w);

/// A block of pair contacts in structure-of-arrays form (rolling_cohesion.cpp).
template <int D>
struct SurfaceLanes;

template <int D>
class SurfacePass {
 public:
  /// law: the run's normal law (JKR needs "hertz"); disk_thickness: 2D (sjkr's contact area).
  /// Throws InputError for a combination it cannot do (rolling without friction, JKR in 2D or
  /// without the Hertz law).
  /// isa: the pair lanes' instruction set (ContactOptions::isa; the same bits in each).
  SurfacePass(SurfaceModels models, const std::vector<particles::Material>& m, const NormalLaw& law,
              const std::string& friction, Real disk_thickness, simd::Isa isa = simd::detected());
  ~SurfacePass();
  SurfacePass(const SurfacePass&) = delete;
  SurfacePass& operator=(const SurfacePass&) = delete;
  const SurfaceModels& models() const { return models_; }
  /// The largest gap across which a contact acts (JKR's neck at radius r_max and the stiffest
  /// pair k at that radius; 0 for the others): the neighbour lists must cover it.
  Real reach(const particles::PairTable& pairs, Real r_max) const;
  /// The fixed-point units: forces in 2^-47 of f_ref (the contact loop's reference, raised to the
  /// largest cohesive force at r_max), torques in those of f_ref r_max (the same on every rank).
  void set_units(const particles::PairTable& pairs, Real f_ref, Real r_max);
  Real acting_reach() const { return reach_; }  ///< reach() at set_units' radius
  /// Adds the pass's forces and torques to the owned grains' f and tq (the contact loop's, as
  /// doubles), and their loads to in.wall_impulse where kept. in: the contact loop's input.
  void add(const ForceInput<D>& in, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq) const;
  /// What the pass adds to one contact at a sampled state (ForceKernel::observe, which takes it
  /// through ForceInput::surface): the force on grain i (cohesion, along the normal) and the
  /// couple on i (rolling resistance); acts: whether a term acts (a JKR contact acts across a
  /// gap down to its neck). The state as add() reads it at a stage's start (the committed
  /// histories in.surface_history, in.surface_wall_history; tau = in.history_offset), nothing
  /// recorded.
  struct Observed {
    Vec<D> force = Vec<D>::Zero();
    Ang<D> couple = Ang<D>::Zero();
    bool acts = false;
  };
  /// A pair (i, j) from the side of its half-list entry e.
  Observed observe_pair(const ForceInput<D>& in, std::uint32_t i, std::uint32_t j, std::uint32_t e) const;
  /// Grain i's q-th contact with its wall candidate k: the unit normal n towards the wall, the
  /// overlap delta, the wall's spin ww.
  Observed observe_wall(const ForceInput<D>& in, std::size_t i, std::uint32_t k, int q, const Vec<D>& n, Real delta,
                        const Ang<D>& ww) const;
  std::string describe() const;

 private:
  struct Term;
  using Lanes = SurfaceLanes<D>;
  using LanesFn = void (*)(Lanes&, int, Real, Real, Real, Real);
  /// The pairs in blocks: gathered (scalar), their law in lanes (lanes_fn_), scattered.
  void pairs_in_lanes(const ForceInput<D>& in) const;
  /// Entry e (grains i, j) into lane m when within the pass's reach (else false); one: the
  /// pair's constants are the block's (pairs_in_lanes), else written; committed, hw: EPSD's
  /// committed rolling angles and their row width (null: none).
  [[gnu::always_inline]] inline bool fill_lane(Lanes& b, int m, const ForceInput<D>& in, std::size_t i, std::uint32_t j,
                                               std::uint32_t e, bool one, const Real* committed, std::size_t hw) const;
  /// Lane q's term after the lanes' law: JKR's from its flag in the committed history HR
  /// (formed, out: whether it acts), else the lanes' cohesion and couple.
  Term lane_term(const Lanes& b, int q, const ContactHistory* HR, bool* formed) const;
  void flush(Lanes& b, int m, const ForceInput<D>& in) const;
  /// Adds sign x (force, couple) to owned grain g's sums.
  void put(std::size_t g, Real sign, const Vec<D>& fv, const Ang<D>& m) const;
  /// A wall contact of grain i (radius ri, overlap delta, unit normal n towards the wall, wr =
  /// w_i - the wall's, inv_ir = 1 / J_i for the capped couple, 1 / (J_i + m_i r_i^2) for EPSD's).
  /// EPSD: phi0, the committed rolling angle, and tau; rec (out, where given): what the stage
  /// adds to the proposal, and the spring's stiffness and limit. JKR: before, whether the contact
  /// had formed (its flag); formed (out): whether it acts now (the memoryless walls' further
  /// contacts with a mesh: only while touching).
  struct Roll {
    Ang<D> wt = Ang<D>::Zero();
    Real kr = 0, limit = 0;
  };
  [[gnu::always_inline]] inline Term wall_term(const particles::PairParams& pp, const SurfaceParams& sp, Real ri,
                                               Real delta, const Vec<D>& n, const Ang<D>& wr, Real inv_ir, Real h,
                                               const Ang<D>& phi0, Real tau, Roll* rec, bool before,
                                               bool* formed) const;
  /// EPSD's proposal for history entry `at` (its first component) of a stage: + weight x wt, and
  /// at the last stage projected on n's plane (3D) and truncated to |k_r phi| <= limit at the last
  /// stage's time, r before the step's end (contact::truncate_spring_at_stage); sign: 2D's
  /// orientation of the stored angle.
  void record_roll(Real* next, std::size_t at, const Real* n, const Real* wt, Real kr, Real limit, Real weight,
                   bool last, Real sign, Real r) const;
  /// JKR: entry h's contact is formed at this stage (its flag in the proposal; the entry acting).
  void mark_formed(ContactHistory& H, std::size_t h, bool touching, bool last, Real sign) const;
  /// One contact, from i's side: rj = 0 for a wall; dist: the centres' distance (a pair's; R* and
  /// the lens from it); n: the unit normal i to j (to the wall); wr = w_i - w_j; inv_ir = 1 / I_r.
  [[gnu::always_inline]] inline Term evaluate(const particles::PairParams& pp, const SurfaceParams& sp, Real ri,
                                              Real rj, Real delta, Real dist, const Vec<D>& n, const Ang<D>& wr,
                                              Real inv_ir, Real h) const;
  SurfaceModels models_;
  bool rolling_ = false, sjkr_ = false, jkr_ = false;  ///< models_, as flags for the loop
  bool epsd_ = false;        ///< rolling is EPSD: its spring in the history's columns [col_, col_ + 3)
  int col_ = 0;              ///< 3 after the tangential spring's (friction = "spring"), else 0
  bool marks_ = false;       ///< the history holds only the rolling spring: this pass marks the acting entries
  int jcol_ = 0;             ///< JKR: its flag's column (after the springs')
  const NormalLaw* law_;
  Real thickness_;
  int n_mat_;
  std::vector<SurfaceParams> table_;  ///< [a n_mat + b]
  Real reach_ = 0;
  Real funit_ = 1, tunit_ = 1;
  LanesFn lanes_fn_ = nullptr;
  std::unique_ptr<Lanes> lanes_;
  mutable std::vector<std::uint64_t> fsum_, tsum_;
  mutable std::vector<char> bad_;
};

}  // namespace granula::contact
