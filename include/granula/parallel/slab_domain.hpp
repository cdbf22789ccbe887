// granula::parallel — the MPI domain: slabs along x. Rank r owns the grains whose centre has
// x in [b_r, b_{r+1}) (b_0 = -inf, b_P = +inf); every rank knows every boundary. Migration is
// one MPI_Alltoallv (a grain that crossed several slabs goes straight to its owner); ghosts
// are sent directly by their owner to every rank whose widened slab [b_s - width,
// b_{s+1} + width] holds them, so a slab thinner than the ghost width needs no forwarding.
// The send lists of the last build are kept: update_ghosts re-sends x, v, w of the same
// grains to the same places with non-blocking point-to-point messages. Ghosts are bit copies,
// so forces (summed in partner-id order) do not depend on the rank count.
// Depends on: particles, domain (and MPI).
#pragma once
#include <mpi.h>

#include <cstdint>
#include <string>
#include <vector>

#include "granula/parallel/domain.hpp"

namespace granula::parallel {

struct SlabOptions {
  int balance_every = 20;           ///< rebalance at every K-th balance() call (0: never on schedule)
  Real imbalance_threshold = 1.1;   ///< ... or when max/mean owned count exceeds this
  int bins = 4096;                  ///< fine bins along x for the balancing prefix sum
  std::vector<Real> boundaries;     ///< P-1 interior boundaries to start from (empty: quantiles)
};

/// Counters of one rank (the tests and benchmarks read them).
struct SlabStats {
  long long migrated = 0;             ///< grains this rank sent away in migrate()
  long long far_migrated = 0;         ///< of them, delivered past a neighbouring slab
  long long balances = 0;             ///< times the boundaries were recomputed
  Real max_imbalance = 0;             ///< largest max/mean owned count seen by balance()
  std::size_t ghosts = 0;             ///< ghosts received at the last build
  std::size_t update_bytes = 0;       ///< bytes this rank sends per update_ghosts()
  long long updates = 0;              ///< update_ghosts() calls
  double update_seconds = 0;          ///< wall time in update_ghosts()
  double build_seconds = 0;           ///< wall time in build_ghosts()
  double migrate_seconds = 0;         ///< wall time in migrate() and balance()
};

template <int D>
class SlabDomain final : public Domain<D> {
 public:
  using Store = particles::Store<D>;

  /// Collective on comm (duplicated, so its messages never mix with the caller's).
  explicit SlabDomain(MPI_Comm comm, SlabOptions opt = {});
  ~SlabDomain() override;
  SlabDomain(const SlabDomain&) = delete;
  SlabDomain& operator=(const SlabDomain&) = delete;

  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void decompose(const AlignedVector<Vec<D>>& all_positions) override;
  bool owns(const Vec<D>& x) const override { return owner_of(x(0)) == rank_; }
  void migrate(Store& s) override;
  void build_ghosts(Store& s, Real width) override;
  void update_ghosts(Store& s) override;
  bool balance(const Store& s) override;
  Real max_all(Real v) const override;
  long long sum_all(long long v) const override;
  void sum_all(std::vector<long long>& v) const override;
  std::vector<double> gather_all(const std::vector<double>& local) const override;
  std::string first_message(const std::string& local) const override;
  std::string describe() const override;

  /// The rank whose slab holds x.
  int owner_of(Real x) const;
  /// b_0 = -inf, b_1 ... b_{P-1}, b_P = +inf (identical on every rank).
  const std::vector<Real>& boundaries() const { return b_; }
  Real max_imbalance() const { return stats_.max_imbalance; }
  long long far_migrations() const { return stats_.far_migrated; }
  std::size_t ghost_count() const { return stats_.ghosts; }
  std::size_t ghost_bytes_per_update() const { return stats_.update_bytes; }
  const SlabStats& stats() const { return stats_; }

 private:
  /// Calls fn(s) for every other rank whose widened slab holds x (ascending distance).
  template <class F>
  void for_each_ghost_target(Real x, Real width, F&& fn) const;
  std::vector<Real> balanced_boundaries(const Store& s, long long total) const;
  void print_timers() const;

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1;
  SlabOptions opt_;
  std::vector<Real> b_;
  long long balance_calls_ = 0;
  SlabStats stats_;
  double created_ = 0;

  // Ghost lists of the last build: owned indices sent to each rank (grouped by rank), and
  // the ghost counts received from each rank (ghosts are stored in source-rank order).
  std::vector<std::uint32_t> send_idx_;
  std::vector<int> send_count_, recv_count_;
  std::vector<char> send_buf_, recv_buf_;
  std::vector<MPI_Request> req_;
};

}  // namespace granula::parallel
