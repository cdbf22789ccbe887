#include "granula/parallel/slab_domain.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iomanip>
#include <iostream>
#include <limits>
#include <sstream>

#include "granula/core/error.hpp"

namespace granula::parallel {
namespace {

constexpr int kGhostTag = 7101;
constexpr Real kInf = std::numeric_limits<Real>::infinity();

template <class Vec>
using value_of = typename std::decay_t<Vec>::value_type;

/// Raw copies of one value (doubles stay bit-exact; Eigen types are plain arrays of doubles).
template <class T>
void put(char*& p, const T& v) {
  std::memcpy(p, static_cast<const void*>(&v), sizeof(T));
  p += sizeof(T);
}
template <class T>
void get(const char*& p, T& v) {
  std::memcpy(static_cast<void*>(&v), p, sizeof(T));
  p += sizeof(T);
}

/// Bytes of one particle record: every migrating field, in the store's field order.
template <int D>
std::size_t record_bytes() {
  particles::Store<D> probe;
  std::size_t n = 0;
  probe.for_each_migrating_field([&](auto& vec) { n += sizeof(value_of<decltype(vec)>); });
  return n;
}

/// Whole records of idx_of[r] for every rank r, grouped by rank; bytes_to[r] their size.
template <int D>
std::vector<char> pack_records(particles::Store<D>& s, const std::vector<std::vector<std::uint32_t>>& idx_of,
                               std::vector<int>& bytes_to) {
  const std::size_t rec = record_bytes<D>();
  std::size_t total = 0;
  for (const auto& l : idx_of) total += l.size();
  std::vector<char> buf(total * rec);
  bytes_to.assign(idx_of.size(), 0);
  char* p = buf.data();
  for (std::size_t r = 0; r < idx_of.size(); ++r) {
    for (const std::uint32_t i : idx_of[r])
      s.for_each_migrating_field([&](auto& vec) { put(p, vec[i]); });
    bytes_to[r] = static_cast<int>(idx_of[r].size() * rec);
  }
  return buf;
}

/// Appends the records of buf at the end of the store (as they come: source-rank order).
template <int D>
void append_records(particles::Store<D>& s, const std::vector<char>& buf) {
  const std::size_t n = buf.size() / record_bytes<D>(), old = s.size();
  s.for_each_migrating_field([&](auto& vec) { vec.resize(old + n); });
  const char* p = buf.data();
  for (std::size_t k = old; k < old + n; ++k)
    s.for_each_migrating_field([&](auto& vec) { get(p, vec[k]); });
}

/// MPI_Alltoallv of bytes; the counts are exchanged first.
std::vector<char> alltoallv_bytes(MPI_Comm comm, const std::vector<char>& send, const std::vector<int>& send_bytes) {
  const int P = static_cast<int>(send_bytes.size());
  std::vector<int> recv_bytes(P), sdisp(P, 0), rdisp(P, 0);
  MPI_Alltoall(send_bytes.data(), 1, MPI_INT, recv_bytes.data(), 1, MPI_INT, comm);
  for (int r = 1; r < P; ++r) {
    sdisp[r] = sdisp[r - 1] + send_bytes[r - 1];
    rdisp[r] = rdisp[r - 1] + recv_bytes[r - 1];
  }
  std::vector<char> recv(static_cast<std::size_t>(rdisp[P - 1]) + recv_bytes[P - 1]);
  MPI_Alltoallv(send.data(), send_bytes.data(), sdisp.data(), MPI_BYTE, recv.data(), recv_bytes.data(),
                rdisp.data(), MPI_BYTE, comm);
  return recv;
}

/// Bin of x among `bins` equal bins over [lo, hi] (clamped; NaN goes to bin 0).
int bin_of(Real x, Real lo, Real hi, int bins) {
  const Real t = (x - lo) / (hi - lo) * bins;
  if (t >= bins) return bins - 1;
  return t >= 0 ? static_cast<int>(t) : 0;
}

/// Bytes of the x, v, w of one ghost.
template <int D>
constexpr std::size_t kStateBytes = 2 * sizeof(Vec<D>) + sizeof(Ang<D>);

}  // namespace

template <int D>
SlabDomain<D>::SlabDomain(MPI_Comm comm, SlabOptions opt) : opt_(std::move(opt)) {
  MPI_Comm_dup(comm, &comm_);
  MPI_Comm_rank(comm_, &rank_);
  MPI_Comm_size(comm_, &size_);
  // Until decompose() is called, rank 0 owns everything (balance() spreads it).
  b_.assign(size_ + 1, kInf);
  b_[0] = -kInf;
  if (!opt_.boundaries.empty()) {
    if (static_cast<int>(opt_.boundaries.size()) != size_ - 1 ||
        !std::is_sorted(opt_.boundaries.begin(), opt_.boundaries.end()))
      throw InputError("SlabDomain: give P-1 = " + std::to_string(size_ - 1) + " ascending boundaries");
    std::copy(opt_.boundaries.begin(), opt_.boundaries.end(), b_.begin() + 1);
  }
  send_count_.assign(size_, 0);
  recv_count_.assign(size_, 0);
  created_ = MPI_Wtime();
}

template <int D>
SlabDomain<D>::~SlabDomain() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (finalized) return;
  if (std::getenv("GRANULA_TIMERS")) print_timers();
  MPI_Comm_free(&comm_);
}

template <int D>
void SlabDomain<D>::decompose(const AlignedVector<Vec<D>>& all) {
  if (!opt_.boundaries.empty() || all.empty()) return;  // fixed start, or nothing to split
  std::vector<Real> xs(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) xs[i] = all[i](0);
  std::sort(xs.begin(), xs.end());
  const std::size_t n = xs.size();
  for (int r = 1; r < size_; ++r) {
    const std::size_t k = n * static_cast<std::size_t>(r) / static_cast<std::size_t>(size_);
    // Halfway between the k-th and the previous grain: ranks below r get exactly k grains
    // unless grains share that x (then they all go up).
    b_[r] = k == 0 ? xs[0] : xs[k - 1] + (xs[k] - xs[k - 1]) / 2;
  }
}

template <int D>
int SlabDomain<D>::owner_of(Real x) const {
  return static_cast<int>(std::upper_bound(b_.begin() + 1, b_.end() - 1, x) - (b_.begin() + 1));
}

template <int D>
void SlabDomain<D>::migrate(Store& s) {
  const double t0 = MPI_Wtime();
  s.truncate_to_owned();
  std::vector<std::vector<std::uint32_t>> idx_of(size_);
  std::vector<char> keep(s.n_owned, 1);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const int dest = owner_of(s.x[i](0));
    if (dest == rank_) continue;
    idx_of[dest].push_back(static_cast<std::uint32_t>(i));
    keep[i] = 0;
    ++stats_.migrated;
    if (std::abs(dest - rank_) > 1) ++stats_.far_migrated;
  }
  std::vector<int> bytes_to;
  const std::vector<char> out = pack_records(s, idx_of, bytes_to);
  s.compact_owned(keep);
  append_records(s, alltoallv_bytes(comm_, out, bytes_to));
  s.n_owned = s.size();
  stats_.migrate_seconds += MPI_Wtime() - t0;
}

template <int D>
template <class F>
void SlabDomain<D>::for_each_ghost_target(Real x, Real width, F&& fn) const {
  // Inclusive comparisons: a superset of the ranks within `width` never changes a force.
  const int own = owner_of(x);
  for (int r = own - 1; r >= 0 && x - b_[r + 1] <= width; --r) fn(r);
  for (int r = own + 1; r < size_ && b_[r] - x <= width; ++r) fn(r);
}

template <int D>
void SlabDomain<D>::build_ghosts(Store& s, Real width) {
  const double t0 = MPI_Wtime();
  s.truncate_to_owned();
  std::vector<std::vector<std::uint32_t>> idx_of(size_);
  for (std::size_t i = 0; i < s.n_owned; ++i)
    for_each_ghost_target(s.x[i](0), width, [&](int r) { idx_of[r].push_back(static_cast<std::uint32_t>(i)); });
  std::vector<int> bytes_to;
  const std::vector<char> out = pack_records(s, idx_of, bytes_to);
  append_records(s, alltoallv_bytes(comm_, out, bytes_to));

  // Keep the lists for update_ghosts.
  send_idx_.clear();
  for (int r = 0; r < size_; ++r) {
    send_idx_.insert(send_idx_.end(), idx_of[r].begin(), idx_of[r].end());
    send_count_[r] = static_cast<int>(idx_of[r].size());
  }
  MPI_Alltoall(send_count_.data(), 1, MPI_INT, recv_count_.data(), 1, MPI_INT, comm_);
  stats_.ghosts = s.n_ghost();
  stats_.update_bytes = send_idx_.size() * kStateBytes<D>;
  stats_.build_seconds += MPI_Wtime() - t0;
}

template <int D>
void SlabDomain<D>::update_ghosts(Store& s) {
  const double t0 = MPI_Wtime();
  constexpr std::size_t B = kStateBytes<D>;
  send_buf_.resize(send_idx_.size() * B);
  recv_buf_.resize(s.n_ghost() * B);
  char* p = send_buf_.data();
  for (const std::uint32_t i : send_idx_) {
    put(p, s.x[i]);
    put(p, s.v[i]);
    put(p, s.w[i]);
  }
  req_.clear();
  std::size_t roff = 0, soff = 0;
  for (int r = 0; r < size_; ++r) {
    if (recv_count_[r] == 0) continue;
    req_.emplace_back();
    MPI_Irecv(recv_buf_.data() + roff, static_cast<int>(recv_count_[r] * B), MPI_BYTE, r, kGhostTag, comm_, &req_.back());
    roff += recv_count_[r] * B;
  }
  for (int r = 0; r < size_; ++r) {
    if (send_count_[r] == 0) continue;
    req_.emplace_back();
    MPI_Isend(send_buf_.data() + soff, static_cast<int>(send_count_[r] * B), MPI_BYTE, r, kGhostTag, comm_, &req_.back());
    soff += send_count_[r] * B;
  }
  MPI_Waitall(static_cast<int>(req_.size()), req_.data(), MPI_STATUSES_IGNORE);
  // Ghosts were appended in source-rank order, as the receive buffer is laid out.
  const char* q = recv_buf_.data();
  for (std::size_t g = s.n_owned; g < s.size(); ++g) {
    get(q, s.x[g]);
    get(q, s.v[g]);
    get(q, s.w[g]);
  }
  ++stats_.updates;
  stats_.update_seconds += MPI_Wtime() - t0;
}

template <int D>
bool SlabDomain<D>::balance(const Store& s) {
  const double t0 = MPI_Wtime();
  ++balance_calls_;
  long long n = static_cast<long long>(s.n_owned), nmax = 0;
  MPI_Allreduce(&n, &nmax, 1, MPI_LONG_LONG, MPI_MAX, comm_);
  const long long total = sum_all(n);
  if (total == 0) return false;
  // The same integers on every rank, so the same decision everywhere.
  const Real imbalance = static_cast<Real>(nmax) * size_ / static_cast<Real>(total);
  stats_.max_imbalance = std::max(stats_.max_imbalance, imbalance);
  const bool scheduled = opt_.balance_every > 0 && balance_calls_ % opt_.balance_every == 0;
  if (!scheduled && !(imbalance > opt_.imbalance_threshold)) return false;
  const std::vector<Real> nb = balanced_boundaries(s, total);
  if (nb.empty()) return false;
  const bool moved = nb != b_;
  b_ = nb;
  ++stats_.balances;
  stats_.migrate_seconds += MPI_Wtime() - t0;
  return moved;
}

template <int D>
std::vector<Real> SlabDomain<D>::balanced_boundaries(const Store& s, long long total) const {
  Real lo = kInf, hi = -kInf;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    lo = std::min(lo, s.x[i](0));
    hi = std::max(hi, s.x[i](0));
  }
  lo = -max_all(-lo);
  hi = max_all(hi);
  if (!(hi > lo) || !std::isfinite(hi - lo)) return {};
  const int bins = std::max(opt_.bins, 1);
  std::vector<long long> count(bins, 0);
  for (std::size_t i = 0; i < s.n_owned; ++i) ++count[bin_of(s.x[i](0), lo, hi, bins)];
  MPI_Allreduce(MPI_IN_PLACE, count.data(), bins, MPI_LONG_LONG, MPI_SUM, comm_);
  // prefix[k] = grains in bins [0, k); boundary r sits on the bin edge closest to r N / P.
  std::vector<long long> prefix(bins + 1, 0);
  for (int k = 0; k < bins; ++k) prefix[k + 1] = prefix[k] + count[k];
  std::vector<Real> nb(size_ + 1, kInf);
  nb[0] = -kInf;
  for (int r = 1; r < size_; ++r) {
    const long long target = total * r / size_;
    int k = static_cast<int>(std::lower_bound(prefix.begin(), prefix.end(), target) - prefix.begin());
    if (k > 0 && target - prefix[k - 1] < prefix[k] - target) --k;
    nb[r] = lo + (hi - lo) * (static_cast<Real>(k) / bins);
  }
  return nb;
}

template <int D>
Real SlabDomain<D>::max_all(Real v) const {
  Real out = v;
  MPI_Allreduce(&v, &out, 1, MPI_DOUBLE, MPI_MAX, comm_);
  return out;
}

template <int D>
long long SlabDomain<D>::sum_all(long long v) const {
  long long out = v;
  MPI_Allreduce(&v, &out, 1, MPI_LONG_LONG, MPI_SUM, comm_);
  return out;
}

template <int D>
void SlabDomain<D>::sum_all(std::vector<long long>& v) const {
  if (!v.empty()) MPI_Allreduce(MPI_IN_PLACE, v.data(), static_cast<int>(v.size()), MPI_LONG_LONG, MPI_SUM, comm_);
}

template <int D>
std::vector<double> SlabDomain<D>::gather_all(const std::vector<double>& local) const {
  const int n = static_cast<int>(local.size());
  std::vector<int> counts(size_), displs(size_, 0);
  MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, comm_);
  for (int r = 1; r < size_; ++r) displs[r] = displs[r - 1] + counts[r - 1];
  std::vector<double> all(static_cast<std::size_t>(displs[size_ - 1]) + counts[size_ - 1]);
  MPI_Allgatherv(local.data(), n, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, comm_);
  return all;
}

template <int D>
std::string SlabDomain<D>::first_message(const std::string& local) const {
  int mine = local.empty() ? size_ : rank_, first = size_;
  MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, comm_);
  if (first == size_) return "";
  int len = static_cast<int>(local.size());
  MPI_Bcast(&len, 1, MPI_INT, first, comm_);
  std::string msg = rank_ == first ? local : std::string(static_cast<std::size_t>(len), ' ');
  MPI_Bcast(msg.data(), len, MPI_CHAR, first, comm_);
  return msg;
}

template <int D>
std::string SlabDomain<D>::describe() const {
  return "slabs along x over " + std::to_string(size_) + " ranks";
}

template <int D>
void SlabDomain<D>::print_timers() const {
  const double life = MPI_Wtime() - created_;
  std::ostringstream o;
  o << std::setprecision(4) << "granula timers, rank " << rank_ << "/" << size_ << ": update_ghosts "
    << stats_.update_seconds << " s in " << stats_.updates << " calls (" << 100 * stats_.update_seconds / life
    << "% of " << life << " s), build_ghosts " << stats_.build_seconds << " s, migrate+balance "
    << stats_.migrate_seconds << " s; " << stats_.ghosts << " ghosts, " << stats_.update_bytes
    << " bytes sent per update, max imbalance " << stats_.max_imbalance << ", " << stats_.balances
    << " balances, " << stats_.migrated << " migrated (" << stats_.far_migrated << " past a neighbour)\n";
  std::cerr << o.str() << std::flush;
}

template class SlabDomain<2>;
template class SlabDomain<3>;

}  // namespace granula::parallel
