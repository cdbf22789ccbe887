// granula::parallel — the MPI domain as a METIS partition of a coarse cell grid. The grid
// covers the bounding box of the grains (cells of edge >= the ghost width; the outermost
// layer of cells extends to infinity, so every point has a cell); vertex weight = grains in
// the cell, edge weight (face neighbours) = 1 + the smaller of the two counts, a stand-in for
// the halo traffic across the face. METIS_PartGraphKway with a fixed seed runs on rank 0 and
// the cell -> rank map is broadcast, so it is the same everywhere. A grain belongs to the
// rank of the cell holding its centre; a rank needs a grain as a ghost if it owns a cell
// within the ghost width of it. Migration, ghosts and their refresh are MpiDomain's.
// The partition is recomputed (on a fresh grid over the current grains) when max/mean owned
// grains (integer reductions) passes the threshold, and once the ghost width is known if the
// first grid's cells were smaller. New parts are renumbered to keep most grains in place.
// Depends on: particles, domain, mpi_domain (and MPI, METIS).
#pragma once
#include <mpi.h>

#include <array>
#include <string>
#include <vector>

#include "granula/parallel/mpi_domain.hpp"

namespace granula::parallel {

struct MetisOptions {
  Real imbalance_threshold = 1.1;  ///< repartition when max/mean owned count exceeds this
  int balance_every = 0;           ///< also repartition at every K-th balance() call (0: never)
  int min_interval = 5;            ///< balance() calls between two threshold repartitions
  int seed = 1;                    ///< METIS_OPTION_SEED
  long long max_cells = 1 << 18;   ///< the cells grow beyond the ghost width to stay below this
  Real cell_edge = 0;              ///< fixed cell edge, m (0: the ghost width)
};

template <int D>
class MetisDomain final : public MpiDomain<D> {
 public:
  using Store = particles::Store<D>;

  explicit MetisDomain(MPI_Comm comm, MetisOptions opt = {});
  ~MetisDomain() override;

  void decompose(const AlignedVector<Vec<D>>& all_positions) override;
  bool balance(const Store& s) override;
  void build_ghosts(Store& s, Real width) override;
  std::string describe() const override;
  int owner_rank(const Vec<D>& x) const override;

  /// The cell -> rank map (identical on every rank) and the grid.
  const std::vector<int>& cell_owner() const { return owner_; }
  std::size_t cell_count() const { return owner_.size(); }
  Real cell_edge() const { return h_; }

 protected:
  void ghost_ranks(const Vec<D>& x, Real width, std::vector<int>& out) const override;

 private:
  /// A grid over [lo, hi] with cells of edge >= edge (and <= max_cells cells).
  void make_grid(const Vec<D>& lo, const Vec<D>& hi, Real edge);
  std::array<int, D> cell_coords(const Vec<D>& x) const;
  std::size_t cell_index(const std::array<int, D>& c) const;
  /// METIS on rank 0 with these per-cell counts (identical on every rank), then broadcast.
  void partition(const std::vector<long long>& counts);
  /// Regrid over the current grains and partition (collective).
  void repartition(const Store& s);

  using MpiDomain<D>::rank_;
  using MpiDomain<D>::size_;
  using MpiDomain<D>::stats_;
  using MpiDomain<D>::comm_;

  MetisOptions opt_;
  Vec<D> lo_ = Vec<D>::Zero();
  std::array<int, D> n_{};
  Real h_ = 1;
  std::vector<int> owner_;       ///< empty: rank 0 owns everything
  std::vector<int> prev_owner_;  ///< rank 0, during partition(): the old owner of each new cell
  Real width_ = 0;               ///< ghost width of the last build (0: none yet)
  bool provisional_ = true;      ///< the grid's cells were not chosen from the ghost width
  long long balance_calls_ = 0, last_repartition_ = -1000000;
};

}  // namespace granula::parallel
