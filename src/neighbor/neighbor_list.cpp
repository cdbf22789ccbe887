#include "granula/neighbor/neighbor_list.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "granula/core/error.hpp"

namespace granula::neighbor {

template <int D>
void CellGrid<D>::build(const AlignedVector<Vec<D>>& x, std::size_t n, Real cell_size) {
  Vec<D> lo = Vec<D>::Constant(std::numeric_limits<Real>::max());
  Vec<D> hi = Vec<D>::Constant(std::numeric_limits<Real>::lowest());
  for (std::size_t i = 0; i < n; ++i) {
    lo = lo.cwiseMin(x[i]);
    hi = hi.cwiseMax(x[i]);
  }
  if (n == 0) lo = hi = Vec<D>::Zero();
  h_ = cell_size > 0 ? cell_size : 1;
  // Coarsen if the box is sparse, so the grid never has far more cells than points.
  const double max_cells = 8.0 * static_cast<double>(std::max<std::size_t>(n, 64));
  for (;;) {
    double cells = 1;
    for (int d = 0; d < D; ++d) cells *= std::floor((hi(d) - lo(d)) / h_) + 1;
    if (cells <= max_cells) break;
    h_ *= 1.5;
  }
  lo_ = lo;
  for (int d = 0; d < D; ++d) dims_(d) = static_cast<std::int64_t>(std::floor((hi(d) - lo(d)) / h_)) + 1;
  std::int64_t nc = 1;
  for (int d = 0; d < D; ++d) nc *= dims_(d);
  start_.assign(static_cast<std::size_t>(nc) + 1, 0);
  std::vector<std::int64_t> cell(n);
  for (std::size_t i = 0; i < n; ++i) {
    cell[i] = cell_of(x[i]);
    ++start_[static_cast<std::size_t>(cell[i]) + 1];
  }
  for (std::int64_t c = 0; c < nc; ++c) start_[c + 1] += start_[c];
  items_.resize(n);
  std::vector<std::int64_t> fill(start_.begin(), start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i) items_[fill[cell[i]]++] = static_cast<std::uint32_t>(i);
}

template <int D>
Eigen::Matrix<std::int64_t, D, 1> CellGrid<D>::coords(const Vec<D>& p) const {
  Eigen::Matrix<std::int64_t, D, 1> c;
  for (int d = 0; d < D; ++d) {
    auto k = static_cast<std::int64_t>(std::floor((p(d) - lo_(d)) / h_));
    c(d) = std::clamp<std::int64_t>(k, 0, dims_(d) - 1);
  }
  return c;
}

template <int D>
std::int64_t CellGrid<D>::cell_index(const Eigen::Matrix<std::int64_t, D, 1>& c) const {
  std::int64_t idx = 0;
  for (int d = D - 1; d >= 0; --d) idx = idx * dims_(d) + c(d);
  return idx;
}

template <int D>
std::int64_t CellGrid<D>::cell_of(const Vec<D>& p) const {
  return cell_index(coords(p));
}

namespace {
template <int D, class F>
void for_each_neighbor_cell(const CellGrid<D>& g, const Eigen::Matrix<std::int64_t, D, 1>& c, F&& fn) {
  const auto& dims = g.dims();
  if constexpr (D == 2) {
    for (std::int64_t dy = -1; dy <= 1; ++dy) {
      const std::int64_t y = c(1) + dy;
      if (y < 0 || y >= dims(1)) continue;
      for (std::int64_t dx = -1; dx <= 1; ++dx) {
        const std::int64_t xx = c(0) + dx;
        if (xx < 0 || xx >= dims(0)) continue;
        fn(y * dims(0) + xx);
      }
    }
  } else {
    for (std::int64_t dz = -1; dz <= 1; ++dz) {
      const std::int64_t z = c(2) + dz;
      if (z < 0 || z >= dims(2)) continue;
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        const std::int64_t y = c(1) + dy;
        if (y < 0 || y >= dims(1)) continue;
        for (std::int64_t dx = -1; dx <= 1; ++dx) {
          const std::int64_t xx = c(0) + dx;
          if (xx < 0 || xx >= dims(0)) continue;
          fn((z * dims(1) + y) * dims(0) + xx);
        }
      }
    }
  }
}
}  // namespace

template <int D>
void NeighborList<D>::build(const particles::Store<D>& s, Real /*t*/, Real skin) {
  skin_ = skin;
  const std::size_t n = s.size(), no = s.n_owned;
  Real rmax = 0;
  for (std::size_t i = 0; i < n; ++i) rmax = std::max(rmax, s.radius[i]);
  // The grid lives only while the list is built (its cells and items: ~9 bytes a grain of a
  // dense bed, more where it is sparse).
  CellGrid<D> grid;
  grid.build(s.x, n, 2 * rmax + skin);
  const auto& start = grid.start();
  const auto& items = grid.items();

  off_.assign(no + 1, 0);
  auto scan = [&](std::size_t i, auto&& take) {
    const Vec<D> xi = s.x[i];
    const Real ri = s.radius[i];
    const Id ci = s.with_clumps ? s.clump[i] : Id(-1);  // balls of one rigid clump never interact
    // nor do two fixed grains (both infinitely heavy: no effective mass)
    const bool fi = (s.flags[i] & particles::Store<D>::kFixed) != 0;
    for_each_neighbor_cell<D>(grid, grid.coords(xi), [&](std::int64_t c) {
      for (std::int64_t k = start[c]; k < start[c + 1]; ++k) {
        const std::uint32_t j = items[k];
        if (j == i || !listed_under(s, i, j) || (ci >= 0 && s.clump[j] == ci)) continue;
        if (fi && (s.flags[j] & particles::Store<D>::kFixed)) continue;
        const Real cut = ri + s.radius[j] + skin;
        if ((s.x[j] - xi).squaredNorm() < cut * cut) take(j);
      }
    });
  };
  if (nbr_.capacity() == 0) {
    // The first build: counted first, so that the list is reserved exactly (a doubling
    // vector's spare capacity would be a large bed's set-up peak). Later builds keep the
    // capacity and grow it only if the list grew.
    std::size_t total = 0;
    for (std::size_t i = 0; i < no; ++i) scan(i, [&](std::uint32_t) { ++total; });
    nbr_.reserve(total);
  }
  nbr_.clear();
  for (std::size_t i = 0; i < no; ++i) {
    const std::size_t first = nbr_.size();
    scan(i, [&](std::uint32_t j) { nbr_.push_back(j); });
    std::sort(nbr_.begin() + static_cast<long>(first), nbr_.end());  // by index: the gathers walk memory forward
    if (nbr_.size() >= 0xffffffffULL) throw RunError("neighbour list: more than 2^32 - 1 pairs on one rank");
    off_[i + 1] = static_cast<std::uint32_t>(nbr_.size());
  }
}

template <int D>
void NeighborList<D>::build_walls(const particles::Store<D>& s, const std::vector<geometry::Wall<D>>& walls, Real t,
                                  Real skin) {
  const std::size_t no = s.n_owned;
  woff_.assign(no + 1, 0);
  wid_.clear();
  wtoff_.assign(1, 0);
  wtri_.clear();
  std::vector<geometry::Pose<D>> pose(walls.size());
  for (std::size_t w = 0; w < walls.size(); ++w) pose[w] = walls[w].motion.pose(t);
  [[maybe_unused]] std::vector<std::uint32_t> near;
  for (std::size_t i = 0; i < no; ++i) {
    // A fixed grain meets no wall (both infinitely heavy).
    for (std::size_t w = 0; w < walls.size() && !(s.flags[i] & particles::Store<D>::kFixed); ++w) {
      const Real cut = s.radius[i] + skin;
      if (walls[w].kind == geometry::Wall<D>::Kind::Mesh) {
        if constexpr (D == 3) {
          // The triangles within r + skin of the centre in the mesh's rest frame.
          const geometry::TriMesh& m = *walls[w].mesh;
          const Vec<D> xr = pose[w].to_rest(s.x[i]);
          m.near(xr, cut, near);
          const std::size_t first = wtri_.size();
          for (std::uint32_t tr : near) {
            geometry::Feature f;
            if ((m.closest(tr, xr, f) - xr).squaredNorm() < cut * cut) wtri_.push_back(tr);
          }
          if (wtri_.size() == first) continue;
          if (wtri_.size() >= 0xffffffffULL) throw RunError("wall candidates: more than 2^32 - 1 mesh triangles");
          wid_.push_back(static_cast<std::uint16_t>(w));
          wtoff_.push_back(static_cast<std::uint32_t>(wtri_.size()));
        }
        continue;
      }
      if (walls[w].gap_pose(s.x[i], pose[w]) < cut) {
        wid_.push_back(static_cast<std::uint16_t>(w));
        wtoff_.push_back(static_cast<std::uint32_t>(wtri_.size()));
      }
    }
    woff_[i + 1] = static_cast<std::uint32_t>(wid_.size());
  }
}

template <int D>
std::vector<std::vector<std::uint32_t>> brute_force_pairs(const particles::Store<D>& s, Real skin) {
  std::vector<std::vector<std::uint32_t>> out(s.n_owned);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    for (std::size_t j = 0; j < s.size(); ++j) {
      if (j == i || (s.with_clumps && s.clump[i] >= 0 && s.clump[j] == s.clump[i])) continue;
      if ((s.flags[i] & s.flags[j]) & particles::Store<D>::kFixed) continue;
      const Real cut = s.radius[i] + s.radius[j] + skin;
      if ((s.x[j] - s.x[i]).squaredNorm() < cut * cut) out[i].push_back(static_cast<std::uint32_t>(j));
    }
    std::sort(out[i].begin(), out[i].end(), [&](auto a, auto b) { return s.id[a] < s.id[b]; });
  }
  return out;
}

template <int D>
std::vector<std::size_t> cell_order(const particles::Store<D>& s, Real cell_size) {
  CellGrid<D> g;
  g.build(s.x, s.n_owned, cell_size);
  std::vector<std::size_t> perm(g.items().begin(), g.items().end());
  return perm;
}

template class CellGrid<2>;
template class CellGrid<3>;
template class NeighborList<2>;
template class NeighborList<3>;
template std::vector<std::vector<std::uint32_t>> brute_force_pairs<2>(const particles::Store<2>&, Real);
template std::vector<std::vector<std::uint32_t>> brute_force_pairs<3>(const particles::Store<3>&, Real);
template std::vector<std::size_t> cell_order<2>(const particles::Store<2>&, Real);
template std::vector<std::size_t> cell_order<3>(const particles::Store<3>&, Real);

}  // namespace granula::neighbor
