// granula::neighbor — cell grid and Verlet lists with a skin. A half list: every pair within
// r_i + r_j + skin once, a pair of two owned particles under the one with the smaller id, a
// pair with a ghost under the owned one (so the pair is listed, and evaluated, from the same
// side whichever rank holds which; the force sums are order-free, contact/fixed_sum.hpp).
// Particle-wall candidates per owned particle. Depends on: particles, geometry.
#pragma once
#include <cstdint>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/particles/store.hpp"

namespace granula::neighbor {

/// A uniform cell grid over a set of points (bucket sort by cell).
template <int D>
class CellGrid {
 public:
  /// Bin points x[0..n) with cells of edge >= cell_size (the grid is coarsened if it
  /// would have far more cells than points).
  void build(const AlignedVector<Vec<D>>& x, std::size_t n, Real cell_size);
  /// Linear cell index of a point (clamped into the grid).
  std::int64_t cell_of(const Vec<D>& p) const;
  std::int64_t cell_index(const Eigen::Matrix<std::int64_t, D, 1>& c) const;
  Eigen::Matrix<std::int64_t, D, 1> coords(const Vec<D>& p) const;

  const std::vector<std::int64_t>& start() const { return start_; }
  const std::vector<std::uint32_t>& items() const { return items_; }
  const Eigen::Matrix<std::int64_t, D, 1>& dims() const { return dims_; }
  Real cell_size() const { return h_; }

 private:
  Vec<D> lo_ = Vec<D>::Zero();
  Real h_ = 1;
  Eigen::Matrix<std::int64_t, D, 1> dims_;
  std::vector<std::int64_t> start_;   // size ncells + 1
  std::vector<std::uint32_t> items_;  // particle indices sorted by cell
};

template <int D>
class NeighborList {
 public:
  /// Rebuild the pair list from the store (owned + ghosts).
  void build(const particles::Store<D>& s, Real t, Real skin);
  /// Is the pair (i owned, j) listed under i (rather than under j, or, for a ghost j, by
  /// the rank that owns j)?
  static bool listed_under(const particles::Store<D>& s, std::size_t i, std::uint32_t j) {
    return j >= s.n_owned || s.id[i] < s.id[j];
  }
  /// Rebuild the particle-wall candidates (walls within r + skin at time t). A mesh wall is one
  /// candidate of a grain, with the mesh's triangles within r + skin as its triangle range.
  void build_walls(const particles::Store<D>& s, const std::vector<geometry::Wall<D>>& walls, Real t, Real skin);

  // Pair list (CSR over owned particles; each pair once, see above).
  const std::vector<std::uint32_t>& offsets() const { return off_; }
  const std::vector<std::uint32_t>& partners() const { return nbr_; }
  // Wall candidates (CSR over owned particles).
  const std::vector<std::uint32_t>& wall_offsets() const { return woff_; }
  const std::vector<std::uint16_t>& wall_ids() const { return wid_; }
  /// Wall candidate k's mesh triangles: wall_tris()[wall_tri_offsets()[k] ..
  /// wall_tri_offsets()[k + 1]), ascending (empty for the other shapes).
  const std::vector<std::uint32_t>& wall_tri_offsets() const { return wtoff_; }
  const std::vector<std::uint32_t>& wall_tris() const { return wtri_; }

  std::size_t pair_count() const { return nbr_.size(); }
  Real skin() const { return skin_; }

 private:
  std::vector<std::uint32_t> off_, nbr_, woff_;
  std::vector<std::uint16_t> wid_;
  std::vector<std::uint32_t> wtoff_, wtri_;
  Real skin_ = 0;
};

/// Brute-force O(N^2) reference (tests): every (i owned, j) pair within r_i + r_j + skin
/// (both sides of a pair of owned particles), sorted by partner id.
template <int D>
std::vector<std::vector<std::uint32_t>> brute_force_pairs(const particles::Store<D>& s, Real skin);

/// Permutation of the owned particles that sorts them by cell of a grid of the given size
/// (cache locality for the pair loop).
template <int D>
std::vector<std::size_t> cell_order(const particles::Store<D>& s, Real cell_size);

}  // namespace granula::neighbor
