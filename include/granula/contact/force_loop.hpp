// granula::contact — the contact loop, written once and specialised on the contact law.
// One virtual call per force evaluation (ForceKernel::compute), none per contact.
// Depends on: neighbor, particles, geometry.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "granula/contact/laws.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/neighbor/neighbor_list.hpp"
#include "granula/particles/material.hpp"
#include "granula/particles/store.hpp"

namespace granula::contact {

/// What the run asks of the contact model (chosen in the case file).
struct ContactOptions {
  std::string normal = "linear";        ///< linear | hertz
  std::string friction = "regularized"; ///< none | exact | regularized
  bool dashpot = false;                 ///< any material has damping_ratio > 0
  /// Contact onset and exit inside the step ([contact] onset = "resolve"): the force of a
  /// contact that starts or ends inside the integrator's window counts only over the part in
  /// contact (overlap linear in time across the window). false: forces sampled at the stage
  /// points only ("sample").
  bool resolve_onset = true;
  Real v_eps = 1e-6;                    ///< m/s, regularisation speed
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
  Real vmax = 0;  ///< with window: a bound on the speed of every grain the loop reads
};

template <int D>
class ForceKernel {
 public:
  virtual ~ForceKernel() = default;
  /// After every build of the pair list / the wall candidates: resolve the per-entry
  /// constants (dashpot coefficients).
  virtual void prepare_pairs(const ForceInput<D>& in) = 0;
  virtual void prepare_walls(const ForceInput<D>& in) = 0;
  /// Contact forces and torques on the owned particles into f, tq (overwritten).
  virtual ForceStats compute(const ForceInput<D>& in, AlignedVector<Vec<D>>& f,
                             AlignedVector<Ang<D>>& tq) const = 0;
  virtual bool rotation() const = 0;  ///< does this law produce torques?
  virtual std::string describe() const = 0;
};

template <int D>
std::unique_ptr<ForceKernel<D>> make_force_kernel(const ContactOptions& o);

}  // namespace granula::contact
