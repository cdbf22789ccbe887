#include "granula/parallel/slab_domain.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "granula/core/error.hpp"

namespace granula::parallel {
namespace {

constexpr Real kInf = std::numeric_limits<Real>::infinity();

/// Bin of x among `bins` equal bins over [lo, hi] (clamped; NaN goes to bin 0).
int bin_of(Real x, Real lo, Real hi, int bins) {
  const Real t = (x - lo) / (hi - lo) * bins;
  if (t >= bins) return bins - 1;
  return t >= 0 ? static_cast<int>(t) : 0;
}

}  // namespace

template <int D>
SlabDomain<D>::SlabDomain(MPI_Comm comm, SlabOptions opt) : MpiDomain<D>(comm), opt_(std::move(opt)) {
  // Until decompose() is called, rank 0 owns everything (balance() spreads it).
  b_.assign(size_ + 1, kInf);
  b_[0] = -kInf;
  if (!opt_.boundaries.empty()) {
    if (static_cast<int>(opt_.boundaries.size()) != size_ - 1 ||
        !std::is_sorted(opt_.boundaries.begin(), opt_.boundaries.end()))
      throw InputError("SlabDomain: give P-1 = " + std::to_string(size_ - 1) + " ascending boundaries");
    std::copy(opt_.boundaries.begin(), opt_.boundaries.end(), b_.begin() + 1);
  }
}

template <int D>
SlabDomain<D>::~SlabDomain() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized && std::getenv("GRANULA_TIMERS")) this->print_timers("slabs");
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
void SlabDomain<D>::ghost_ranks(const Vec<D>& p, Real width, std::vector<int>& out) const {
  // Inclusive comparisons: a superset of the ranks within `width` never changes a force.
  const Real x = p(0);
  const int own = owner_of(x);
  for (int r = own - 1; r >= 0 && x - b_[r + 1] <= width; --r) out.push_back(r);
  for (int r = own + 1; r < size_ && b_[r] - x <= width; ++r) out.push_back(r);
}

template <int D>
bool SlabDomain<D>::balance(const Store& s) {
  const double t0 = MPI_Wtime();
  ++balance_calls_;
  long long total = 0;
  // The same integers on every rank, so the same decision everywhere.
  const Real imbalance = this->measure_imbalance(s, &total);
  if (total == 0) return false;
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
  lo = -this->max_all(-lo);
  hi = this->max_all(hi);
  if (!(hi > lo) || !std::isfinite(hi - lo)) return {};
  const int bins = std::max(opt_.bins, 1);
  std::vector<long long> count(bins, 0);
  for (std::size_t i = 0; i < s.n_owned; ++i) ++count[bin_of(s.x[i](0), lo, hi, bins)];
  MPI_Allreduce(MPI_IN_PLACE, count.data(), bins, MPI_LONG_LONG, MPI_SUM, comm_);
  count_reduction(count.size() * sizeof(long long));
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
std::string SlabDomain<D>::describe() const {
  return "slabs along x over " + std::to_string(size_) + " ranks";
}

template class SlabDomain<2>;
template class SlabDomain<3>;

}  // namespace granula::parallel
