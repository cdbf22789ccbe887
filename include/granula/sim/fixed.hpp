// granula::sim — fixed grains: grains held in place or moved by a prescribed law (the
// geometry::Motion of the walls), each block rigidly with its law. A fixed grain carries
// Store::kFixed and inv_mass = inv_inertia = 0, so that every contact law sees it as
// infinitely heavy; its x, v, w are set from its rest position and its group's law at every
// force evaluation and after every step (FixedGrains::apply). The table is the same on every
// rank (it is built from the case by every rank); a scene without fixed grains has an empty
// table and pays nothing. Depends on: geometry, particles.
#pragma once
#include <cstddef>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/geometry/motion.hpp"
#include "granula/particles/store.hpp"

namespace granula::sim {

template <int D>
class FixedGrains {
 public:
  /// A group of grains that follow one law (a [[particles]] block); returns its index.
  int add_group(const geometry::Motion<D>& m);
  /// Grain `id` (ids added in ascending order) of group g, at rest at x.
  void add(Id id, int group, const Vec<D>& x);

  bool empty() const { return ids_.empty(); }
  std::size_t size() const { return ids_.size(); }
  /// Whether the grain of this id is in the table.
  bool contains(Id id) const { return find(id) != kNone; }
  /// Sets every owned fixed grain's x, v, w to its law at time t: x = R (x_rest - c) + c +
  /// off, v = vel + omega x (x - c - off), w = omega (held grains: x_rest, 0, 0, bit for bit).
  void apply(particles::Store<D>& s, Real t) const;
  /// The owned fixed grains' v0, w0: their law's velocities at t (velocity Verlet's half-step
  /// velocities, which the springs integrate: contact::ForceInput::v_half).
  void half_velocities(particles::Store<D>& s, Real t) const;
  /// The largest speed a fixed grain ever has (m/s; the blow-up guard's default, the
  /// adaptive step's bound).
  Real max_speed() const;
  const std::vector<geometry::Motion<D>>& groups() const { return groups_; }

 private:
  static constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::size_t find(Id id) const;
  /// f(i, k, group, its pose at t) for each owned fixed grain i (k: its table entry).
  template <class F>
  void each_owned(const particles::Store<D>& s, Real t, F&& f) const;
  std::vector<geometry::Motion<D>> groups_;  ///< (Motion::radius: the farthest rest position from the centre)
  std::vector<Id> ids_;                      ///< ascending
  std::vector<int> group_;
  AlignedVector<Vec<D>> rest_;
};

}  // namespace granula::sim
