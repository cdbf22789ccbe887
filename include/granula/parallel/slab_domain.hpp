// granula::parallel — the MPI domain: slabs along x. Rank r owns the grains whose centre has
// x in [b_r, b_{r+1}) (b_0 = -inf, b_P = +inf); every rank knows every boundary. Migration,
// ghosts and their refresh are MpiDomain's (parallel/mpi_domain.hpp): ghosts go directly
// from their owner to every rank whose widened slab [b_s - width, b_{s+1} + width] holds
// them, so a slab thinner than the ghost width needs no forwarding.
// Depends on: particles, domain, mpi_domain (and MPI).
#pragma once
#include <mpi.h>

#include <string>
#include <vector>

#include "granula/parallel/mpi_domain.hpp"

namespace granula::parallel {

struct SlabOptions {
  int balance_every = 20;          ///< rebalance at every K-th balance() call (0: never on schedule)
  Real imbalance_threshold = 1.1;  ///< ... or when max/mean owned count exceeds this
  int bins = 4096;                 ///< fine bins along x for the balancing prefix sum
  std::vector<Real> boundaries;    ///< P-1 interior boundaries to start from (empty: quantiles)
};

/// Counters of one rank (the tests and benchmarks read them).
using SlabStats = DomainStats;

template <int D>
class SlabDomain final : public MpiDomain<D> {
 public:
  using Store = particles::Store<D>;

  /// Collective on comm (duplicated, so its messages never mix with the caller's).
  explicit SlabDomain(MPI_Comm comm, SlabOptions opt = {});
  ~SlabDomain() override;

  void decompose(const AlignedVector<Vec<D>>& all_positions) override;
  bool balance(const Store& s) override;
  std::string describe() const override;
  int owner_rank(const Vec<D>& x) const override { return owner_of(x(0)); }

  /// The rank whose slab holds x.
  int owner_of(Real x) const;
  /// b_0 = -inf, b_1 ... b_{P-1}, b_P = +inf (identical on every rank).
  const std::vector<Real>& boundaries() const { return b_; }

 protected:
  void ghost_ranks(const Vec<D>& x, Real width, std::vector<int>& out) const override;
  bool far_move(int from, int to) const override { return to - from > 1 || from - to > 1; }

 private:
  std::vector<Real> balanced_boundaries(const Store& s, long long total) const;
  using MpiDomain<D>::rank_;
  using MpiDomain<D>::size_;
  using MpiDomain<D>::stats_;
  using MpiDomain<D>::comm_;

  SlabOptions opt_;
  std::vector<Real> b_;
  long long balance_calls_ = 0;
};

}  // namespace granula::parallel
