// granula::particles — the structure-of-arrays particle store. Owned particles occupy
// [0, n_owned), ghosts follow. The field list (for_each_migrating_field) is written once and
// used by migration, reordering and removal. Depends on: core.
#pragma once
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include "granula/core/types.hpp"

namespace granula::particles {

template <int D>
struct Store {
  using V = Vec<D>;
  using A = Ang<D>;
  static constexpr std::uint8_t kCounted = 1;
  /// A fixed grain: held in place or moved by a prescribed law (sim::FixedGrains), with
  /// inv_mass = inv_inertia = 0 (infinitely heavy for the contact laws).
  static constexpr std::uint8_t kFixed = 2;

  // State and properties (migrate with the particle).
  std::vector<Id> id;
  std::vector<int> material;
  std::vector<Real> radius;
  std::vector<Real> inv_mass;
  std::vector<Real> inv_inertia;
  AlignedVector<V> x;               ///< position
  AlignedVector<V> v;               ///< velocity
  AlignedVector<A> w;               ///< angular velocity
  std::vector<std::uint8_t> flags;  ///< kCounted: fell through a hole and was counted; kFixed
  /// Rigid clumps (clumps/clumps.hpp): the body id of a member ball (the id of its first
  /// member; member k has id body + k), -1 for a single ball. Empty unless with_clumps.
  std::vector<Id> clump;
  /// Periodic boundaries (parallel/periodic.hpp): the periods the grain crossed along each axis
  /// (unwrapped position x + image L). Empty unless with_images.
  std::vector<Eigen::Matrix<std::int32_t, D, 1>> image;
  /// Whether clump and image are kept (one grain each) or empty: a scene pays for them only
  /// where it has clumps or periodic axes (20 bytes a ball in 3D). On in a Store made by hand;
  /// the simulation turns them off (use_optional). Every rank has the same.
  bool with_clumps = true, with_images = true;

  // Forces and torques of the last evaluation. They travel with the particle because velocity
  // Verlet starts each step from them; on ghosts they are never read.
  AlignedVector<V> f;
  AlignedVector<A> tq;

  // Work arrays of the owned particles (not migrated, not sent to ghosts).
  AlignedVector<V> x0, v0;  ///< state at t_n (multi-stage integrators)
  AlignedVector<A> w0;
  AlignedVector<V> sum_x, sum_v;  ///< RK4 accumulators
  AlignedVector<A> sum_w;
  /// Positions at the last neighbour-list build, in single precision (12 instead of 24
  /// bytes a ball: they only bound the displacement since, Simulation::rebuild_due).
  std::vector<Eigen::Matrix<float, V::RowsAtCompileTime, 1>> x_build;

  std::size_t n_owned = 0;

  std::size_t size() const { return id.size(); }
  std::size_t n_ghost() const { return id.size() - n_owned; }

  /// Calls f(vec) for every field that travels with a particle (migration, ghosts, removal):
  /// the optional ones (clump, image) where the store keeps them.
  template <class F>
  void for_each_migrating_field(F&& fn) {
    each_field(fn, [&](auto& vec, bool on, const auto&) {
      if (on) fn(vec);
    });
  }

  /// Every field a checkpoint stores, in its column order: the migrating fields, the optional
  /// ones always (an absent one as a temporary of its default: -1, zero, for a write). A read
  /// goes into a fresh Store, whose optional fields are on (use_optional then drops them).
  template <class F>
  void for_each_stored_field(F&& fn) {
    each_field(fn, [&](auto& vec, bool on, const auto& dflt) {
      if (on) {
        fn(vec);
      } else {
        std::decay_t<decltype(vec)> tmp(n_owned, dflt);
        fn(tmp);
      }
    });
  }

  /// Keeps (filled with the defaults where they were off) or frees the optional fields.
  void use_optional(bool clumps, bool images) {
    if (clumps && !with_clumps) clump.assign(size(), -1);
    if (!clumps) std::vector<Id>().swap(clump);
    if (images && !with_images) image.assign(size(), Eigen::Matrix<std::int32_t, D, 1>::Zero());
    if (!images) std::vector<Eigen::Matrix<std::int32_t, D, 1>>().swap(image);
    with_clumps = clumps;
    with_images = images;
  }

  /// Room for n particles in every field (a set-up that knows its count avoids the
  /// vectors' doubling, which set the peak memory of large beds).
  void reserve(std::size_t n) {
    for_each_migrating_field([&](auto& vec) { vec.reserve(n); });
  }

  void push_back(Id i, int mat, Real r, Real im, Real iJ, const V& xx, const V& vv, const A& ww) {
    id.push_back(i);
    material.push_back(mat);
    radius.push_back(r);
    inv_mass.push_back(im);
    inv_inertia.push_back(iJ);
    x.push_back(xx);
    v.push_back(vv);
    w.push_back(ww);
    flags.push_back(0);
    if (with_clumps) clump.push_back(-1);
    if (with_images) image.push_back(Eigen::Matrix<std::int32_t, D, 1>::Zero());
    f.push_back(V::Zero());
    tq.push_back(A::Zero());
  }

  /// Drop all ghosts (they follow the owned particles).
  void truncate_to_owned() {
    for_each_migrating_field([&](auto& vec) { vec.resize(n_owned); });
  }

  /// Keep owned particles for which keep[i] is true, preserving order. Ghosts are dropped.
  void compact_owned(const std::vector<char>& keep) {
    truncate_to_owned();
    std::size_t k = 0;
    for (std::size_t i = 0; i < n_owned; ++i) {
      if (!keep[i]) continue;
      if (k != i) for_each_migrating_field([&](auto& vec) { vec[k] = vec[i]; });
      ++k;
    }
    n_owned = k;
    truncate_to_owned();
  }

  /// Reorder owned particles by perm (new index j holds old index perm[j]). Ghosts dropped.
  void permute_owned(const std::vector<std::size_t>& perm) {
    truncate_to_owned();
    for_each_migrating_field([&](auto& vec) {
      auto tmp = vec;
      for (std::size_t j = 0; j < perm.size(); ++j) tmp[j] = vec[perm[j]];
      vec.swap(tmp);
    });
  }

 private:
  /// The one list of the per-grain fields, in their order: fn(vec) for each, opt(vec, on,
  /// default) for the optional ones.
  template <class F, class Opt>
  void each_field(F& fn, Opt&& opt) {
    fn(id);
    fn(material);
    fn(radius);
    fn(inv_mass);
    fn(inv_inertia);
    fn(x);
    fn(v);
    fn(w);
    fn(flags);
    opt(clump, with_clumps, Id(-1));
    opt(image, with_images, Eigen::Matrix<std::int32_t, D, 1>::Zero().eval());
    fn(f);
    fn(tq);
  }
};

}  // namespace granula::particles
