// granula::parallel — what every MPI domain shares: the communicator and the reductions,
// migration (one sparse exchange: a grain goes straight to its owner), ghost building (each
// owner sends a grain directly to every rank that needs it, so no forwarding; one sparse
// exchange) and the ghost refresh (non-blocking point-to-point x, v, w of the same grains to
// the same places). A sparse exchange (exchange_bytes) messages only the ranks with data.
// A concrete domain only says who owns a point and which other ranks need a grain as a
// ghost: SlabDomain (slabs along x) and MetisDomain (a METIS partition of a cell grid) are
// two such maps. Ghosts are bit copies and are stored in source-rank order, and forces are
// order-free fixed-point sums (contact/fixed_sum.hpp), so they do not depend on the rank count
// or on the decomposition.
// Depends on: particles, domain (and MPI).
#pragma once
#include <mpi.h>

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "granula/parallel/comm_counts.hpp"
#include "granula/parallel/domain.hpp"

namespace granula::parallel {

/// Collective on comm: send[r] (send_bytes[r] bytes, grouped by rank) to every rank r, as
/// MPI_Alltoallv would; returns what every rank sent this one, concatenated in source-rank
/// order (this rank's own part in its place), and recv_bytes[r] the sizes. A sparse protocol,
/// the nonblocking consensus ("NBX", Hoefler, Siebert and Lumsdaine 2010): a synchronous send
/// to each rank that has data, receives of what arrives, and a nonblocking barrier that a rank
/// enters once its own sends are received; when the barrier completes, every message has
/// arrived. It costs the partners' messages and a barrier (log P latencies) where
/// MPI_Alltoall(v) costs P. Consecutive calls alternate two tags (tag and tag + 1), so that a
/// rank already in the next exchange never sends into this one's receives.
class SparseExchange {
 public:
  SparseExchange() = default;
  explicit SparseExchange(MPI_Comm comm, int tag = 7102);
  std::vector<char> operator()(const std::vector<char>& send, const std::vector<int>& send_bytes,
                               std::vector<int>& recv_bytes);

 private:
  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1, tag_ = 7102;
  unsigned round_ = 0;
};

/// Counters of one rank (the tests, the run summary and the benchmarks read them).
struct DomainStats {
  long long migrated = 0;        ///< grains this rank sent away in migrate()
  long long far_migrated = 0;    ///< of them, delivered past a neighbouring subdomain
  long long balances = 0;        ///< times the subdomains were recomputed
  Real max_imbalance = 0;        ///< largest max/mean owned count seen by balance()
  Real last_imbalance = 0;       ///< max/mean owned count at the last balance() call
  std::size_t ghosts = 0;        ///< ghosts received at the last build
  std::size_t update_bytes = 0;  ///< bytes this rank sends per update_ghosts()
  int ghost_partners = 0;        ///< ranks this rank sends ghosts to (last build)
  long long updates = 0;         ///< update_ghosts() calls
  double update_seconds = 0;     ///< wall time in update_ghosts()
  double build_seconds = 0;      ///< wall time in build_ghosts()
  double migrate_seconds = 0;    ///< wall time in migrate() and balance()
  CommCounts comm;               ///< this process's MPI calls and bytes (parallel/comm_counts.hpp)
};

template <int D>
class MpiDomain : public Domain<D> {
 public:
  using Store = particles::Store<D>;

  /// Collective on comm (duplicated, so its messages never mix with the caller's).
  explicit MpiDomain(MPI_Comm comm);
  ~MpiDomain() override;
  MpiDomain(const MpiDomain&) = delete;
  MpiDomain& operator=(const MpiDomain&) = delete;

  int rank() const override { return rank_; }
  int size() const override { return size_; }
  bool owns(const Vec<D>& x) const override { return owner_rank(x) == rank_; }
  void migrate(Store& s, particles::ContactRecords* records = nullptr) override;
  void build_ghosts(Store& s, Real width) override;
  void update_ghosts(Store& s, bool half = false) override;
  Real max_all(Real v) const override;
  long long sum_all(long long v) const override;
  void sum_all(std::vector<long long>& v) const override;
  void max_all(std::vector<Real>& v) const override;
  std::vector<double> gather_all(const std::vector<double>& local) const override;
  std::string first_message(const std::string& local) const override;

  Real max_imbalance() const { return stats_.max_imbalance; }
  long long far_migrations() const { return stats_.far_migrated; }
  std::size_t ghost_count() const { return stats_.ghosts; }
  std::size_t ghost_bytes_per_update() const { return stats_.update_bytes; }
  /// The counters, with this process's MPI traffic so far.
  DomainStats stats() const {
    DomainStats s = stats_;
    s.comm = comm_counts();
    return s;
  }
  MPI_Comm comm() const { return comm_; }

  /// The rank owning a grain centred at x (identical on every rank).
  virtual int owner_rank(const Vec<D>& x) const = 0;

 protected:
  /// Appends to out every rank other than owner_rank(x) that needs a grain at x as a ghost
  /// (a superset of the ranks owning a point within `width` of x; no duplicates).
  virtual void ghost_ranks(const Vec<D>& x, Real width, std::vector<int>& out) const = 0;
  /// Counted as a far migration (the slab domain: past a neighbouring slab).
  virtual bool far_move(int /*from*/, int /*to*/) const { return false; }
  /// max/mean owned count (integer reductions: the same value on every rank); also counted.
  Real measure_imbalance(const Store& s, long long* total = nullptr);
  void print_timers(const std::string& kind) const;

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1;
  DomainStats stats_;
  double created_ = 0;

 private:
  void migrate_contact_records(particles::ContactRecords& rec, const std::unordered_map<Id, int>& leaving);
  SparseExchange exchange_;
  // Ghost lists of the last build: owned indices sent to each rank (grouped by rank), and
  // the ghost counts received from each rank (ghosts are stored in source-rank order).
  std::vector<std::uint32_t> send_idx_;
  std::vector<std::uint8_t> send_shift_;  ///< per entry of send_idx_ (periodic images; else empty)
  std::vector<int> send_count_, recv_count_;
  std::vector<char> send_buf_, recv_buf_;
  std::vector<MPI_Request> req_;
  mutable std::vector<int> targets_;
};

}  // namespace granula::parallel
