#include "granula/parallel/metis_domain.hpp"

#include <metis.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <tuple>

namespace granula::parallel {
namespace {

constexpr Real kInf = std::numeric_limits<Real>::infinity();

/// Cells in linear order split by the prefix sum of their counts (the fallback partition).
std::vector<int> prefix_split(const std::vector<long long>& counts, int parts) {
  long long total = 0;
  for (long long c : counts) total += c;
  std::vector<int> part(counts.size(), 0);
  long long run = 0;
  for (std::size_t k = 0; k < counts.size(); ++k) {
    part[k] = total > 0 ? static_cast<int>(std::min<long long>(parts - 1, run * parts / total))
                        : static_cast<int>(k * parts / counts.size());
    run += counts[k];
  }
  return part;
}

template <int D>
std::array<int, D> coords_in(const Vec<D>& x, const Vec<D>& lo, const std::array<int, D>& n, Real h) {
  std::array<int, D> c{};
  for (int d = 0; d < D; ++d) {
    const Real t = (x(d) - lo(d)) / h;
    c[d] = !(t >= 0) ? 0 : t >= n[d] ? n[d] - 1 : static_cast<int>(t);  // NaN: cell 0
  }
  return c;
}

template <int D>
std::size_t index_in(const std::array<int, D>& c, const std::array<int, D>& n) {
  std::size_t k = 0;
  for (int d = D - 1; d >= 0; --d) k = k * static_cast<std::size_t>(n[d]) + static_cast<std::size_t>(c[d]);
  return k;
}

template <int D>
std::size_t cell_total(const std::array<int, D>& n) {
  std::size_t k = 1;
  for (int d = 0; d < D; ++d) k *= static_cast<std::size_t>(n[d]);
  return k;
}

}  // namespace

template <int D>
MetisDomain<D>::MetisDomain(MPI_Comm comm, MetisOptions opt) : MpiDomain<D>(comm), opt_(opt) {}

template <int D>
MetisDomain<D>::~MetisDomain() {
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized && std::getenv("GRANULA_TIMERS")) this->print_timers("metis");
}

template <int D>
void MetisDomain<D>::make_grid(const Vec<D>& lo, const Vec<D>& hi, Real edge) {
  h_ = edge > 0 && std::isfinite(edge) ? edge : 1;
  lo_ = lo;
  for (;;) {
    long long cells = 1;
    for (int d = 0; d < D; ++d) {
      const Real ext = hi(d) - lo(d);
      n_[d] = ext > 0 ? static_cast<int>(std::min<Real>(std::ceil(ext / h_), 1 << 30)) : 1;
      n_[d] = std::max(n_[d], 1);
      cells *= n_[d];
    }
    if (cells <= std::max<long long>(opt_.max_cells, 1)) break;
    h_ *= 1.25;
  }
}

template <int D>
std::array<int, D> MetisDomain<D>::cell_coords(const Vec<D>& x) const {
  return coords_in<D>(x, lo_, n_, h_);
}

template <int D>
std::size_t MetisDomain<D>::cell_index(const std::array<int, D>& c) const {
  return index_in<D>(c, n_);
}

template <int D>
int MetisDomain<D>::owner_rank(const Vec<D>& x) const {
  return owner_.empty() ? 0 : owner_[cell_index(cell_coords(x))];
}

template <int D>
void MetisDomain<D>::ghost_ranks(const Vec<D>& x, Real width, std::vector<int>& out) const {
  if (owner_.empty()) return;  // rank 0 owns everything
  const std::array<int, D> c = cell_coords(x);
  const int own = owner_[cell_index(c)];
  // A point within `width` of x lies at most floor(width / h) + 1 cells away along each axis.
  const int k = static_cast<int>(std::min<Real>(std::floor(width / h_), 1 << 20)) + 1;
  std::array<int, D> a{}, b{}, q{};
  for (int d = 0; d < D; ++d) {
    a[d] = std::max(0, c[d] - k);
    b[d] = std::min(n_[d] - 1, c[d] + k);
    q[d] = a[d];
  }
  const Real w2 = width * width;
  for (;;) {
    const int r = owner_[cell_index(q)];
    if (r != own && std::find(out.begin(), out.end(), r) == out.end()) {
      // Distance from x to the cell's box (the outermost cells reach to infinity). Inclusive:
      // a superset of the ranks within `width` never changes a force.
      Real d2 = 0;
      for (int d = 0; d < D; ++d) {
        const Real blo = q[d] == 0 ? -kInf : lo_(d) + q[d] * h_;
        const Real bhi = q[d] == n_[d] - 1 ? kInf : lo_(d) + (q[d] + 1) * h_;
        const Real e = x(d) < blo ? blo - x(d) : x(d) > bhi ? x(d) - bhi : 0;
        d2 += e * e;
      }
      if (d2 <= w2 || !(d2 == d2)) out.push_back(r);
    }
    int d = 0;
    for (; d < D; ++d) {
      if (++q[d] <= b[d]) break;
      q[d] = a[d];
    }
    if (d == D) break;
  }
}

template <int D>
void MetisDomain<D>::partition(const std::vector<long long>& counts) {
  const std::size_t nc = counts.size();
  std::vector<int> part(nc, 0);
  if (rank_ == 0) {
    bool ok = false;
    // (One part: METIS 5's k-way divides by zero there; every cell is rank 0's.)
    if (static_cast<long long>(nc) >= size_ && size_ > 1) {
      // The grid graph: face neighbours (across periodic faces too), edge weight 1 + the smaller count.
      std::vector<idx_t> xadj(nc + 1, 0), adj, adjw, vw(nc);
      adj.reserve(nc * 2 * D);
      adjw.reserve(nc * 2 * D);
      std::array<int, D> c{};
      for (std::size_t k = 0; k < nc; ++k) {
        std::size_t rest = k;
        for (int d = 0; d < D; ++d) {
          c[d] = static_cast<int>(rest % static_cast<std::size_t>(n_[d]));
          rest /= static_cast<std::size_t>(n_[d]);
        }
        vw[k] = static_cast<idx_t>(std::min<long long>(counts[k], std::numeric_limits<idx_t>::max() / 4));
        for (int d = 0; d < D; ++d)
          for (int s : {-1, 1}) {
            std::array<int, D> e = c;
            e[d] += s;
            if (e[d] < 0 || e[d] >= n_[d]) {
              // A periodic axis joins its end cells (the grid spans the grains, which fill the
              // period), so that a part may wrap across the boundary.
              if (!this->box_.axis[static_cast<std::size_t>(d)] || n_[d] < 3) continue;
              e[d] = (e[d] + n_[d]) % n_[d];
            }
            const std::size_t j = cell_index(e);
            adj.push_back(static_cast<idx_t>(j));
            adjw.push_back(static_cast<idx_t>(1 + std::min<long long>(std::min(counts[k], counts[j]), 1 << 20)));
          }
        xadj[k + 1] = static_cast<idx_t>(adj.size());
      }
      idx_t nvtxs = static_cast<idx_t>(nc), ncon = 1, nparts = size_, objval = 0;
      idx_t options[METIS_NOPTIONS];
      METIS_SetDefaultOptions(options);
      options[METIS_OPTION_SEED] = opt_.seed;
      options[METIS_OPTION_NUMBERING] = 0;
      options[METIS_OPTION_CONTIG] = 1;  // connected grid graph: contiguous subdomains
      std::vector<idx_t> p(nc, 0);
      int rc = METIS_PartGraphKway(&nvtxs, &ncon, xadj.data(), adj.data(), vw.data(), nullptr, adjw.data(), &nparts,
                                   nullptr, nullptr, options, &objval, p.data());
      if (rc != METIS_OK) {
        options[METIS_OPTION_CONTIG] = 0;
        rc = METIS_PartGraphKway(&nvtxs, &ncon, xadj.data(), adj.data(), vw.data(), nullptr, adjw.data(), &nparts,
                                 nullptr, nullptr, options, &objval, p.data());
      }
      ok = rc == METIS_OK;
      if (ok)
        for (std::size_t k = 0; k < nc; ++k) part[k] = static_cast<int>(p[k]);
    }
    if (!ok) part = prefix_split(counts, size_);
    // Renumber the parts so that most grains keep their rank: greedy on the overlap of each
    // new part with each old rank (old owner_ is over the previous grid: prev_owner_).
    if (!prev_owner_.empty()) {
      std::vector<long long> ov(static_cast<std::size_t>(size_) * size_, 0);
      for (std::size_t k = 0; k < nc; ++k) ov[static_cast<std::size_t>(part[k]) * size_ + prev_owner_[k]] += counts[k];
      std::vector<std::tuple<long long, int, int>> pairs;
      for (int a = 0; a < size_; ++a)
        for (int b = 0; b < size_; ++b) pairs.emplace_back(-ov[static_cast<std::size_t>(a) * size_ + b], a, b);
      std::sort(pairs.begin(), pairs.end());
      std::vector<int> to(size_, -1), used(size_, 0);
      for (const auto& [neg, a, b] : pairs)
        if (to[a] < 0 && !used[b]) {
          to[a] = b;
          used[b] = 1;
        }
      for (int& pk : part) pk = to[pk];
    }
  }
  MPI_Bcast(part.data(), static_cast<int>(nc), MPI_INT, 0, comm_);
  count_reduction(rank_ == 0 ? nc * sizeof(int) : 0);
  owner_ = std::move(part);
}

template <int D>
void MetisDomain<D>::decompose(const AlignedVector<Vec<D>>& all) {
  if (all.empty()) return;
  Vec<D> lo = Vec<D>::Constant(kInf), hi = Vec<D>::Constant(-kInf);
  for (const auto& x : all)
    if (x.allFinite()) {
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
    }
  if (!lo.allFinite()) return;
  // The ghost width is not known yet: cells about twice the mean grain spacing.
  Real ext_max = (hi - lo).maxCoeff(), vol = 1;
  for (int d = 0; d < D; ++d) vol *= std::max(hi(d) - lo(d), 1e-3 * ext_max);
  Real edge = ext_max > 0 ? 2 * std::pow(vol / static_cast<Real>(all.size()), Real(1) / D) : 1;
  provisional_ = opt_.cell_edge <= 0;
  if (!provisional_) edge = opt_.cell_edge;
  prev_owner_.clear();
  make_grid(lo, hi, edge);
  std::vector<long long> counts(cell_total<D>(n_), 0);
  for (const auto& x : all) ++counts[cell_index(cell_coords(x))];
  partition(counts);
}

template <int D>
void MetisDomain<D>::repartition(const Store& s) {
  Vec<D> lo = Vec<D>::Constant(kInf), hi = Vec<D>::Constant(-kInf);
  for (std::size_t i = 0; i < s.n_owned; ++i)
    if (s.x[i].allFinite()) {
      lo = lo.cwiseMin(s.x[i]);
      hi = hi.cwiseMax(s.x[i]);
    }
  // The box of all ranks' grains in one max: -lo and hi side by side.
  std::array<Real, 2 * D> box{};
  for (int d = 0; d < D; ++d) {
    box[d] = -lo(d);
    box[D + d] = hi(d);
  }
  MPI_Allreduce(MPI_IN_PLACE, box.data(), 2 * D, MPI_DOUBLE, MPI_MAX, comm_);
  count_reduction(box.size() * sizeof(Real));
  for (int d = 0; d < D; ++d) {
    lo(d) = -box[d];
    hi(d) = box[D + d];
  }
  if (!lo.allFinite() || !hi.allFinite()) return;
  const Real edge = opt_.cell_edge > 0 ? opt_.cell_edge : width_ > 0 ? width_ : h_;
  // The old owner of every new cell's centre, for the renumbering.
  const Vec<D> old_lo = lo_;
  const std::array<int, D> old_n = n_;
  const Real old_h = h_;
  make_grid(lo, hi, edge);
  prev_owner_.assign(owner_.empty() ? 0 : cell_total<D>(n_), 0);
  for (std::size_t k = 0; k < prev_owner_.size(); ++k) {
    Vec<D> centre;
    std::size_t rest = k;
    for (int d = 0; d < D; ++d) {
      centre(d) = lo_(d) + (static_cast<Real>(rest % static_cast<std::size_t>(n_[d])) + 0.5) * h_;
      rest /= static_cast<std::size_t>(n_[d]);
    }
    prev_owner_[k] = owner_[index_in<D>(coords_in<D>(centre, old_lo, old_n, old_h), old_n)];
  }
  std::vector<long long> counts(cell_total<D>(n_), 0);
  for (std::size_t i = 0; i < s.n_owned; ++i) ++counts[cell_index(cell_coords(s.x[i]))];
  MPI_Allreduce(MPI_IN_PLACE, counts.data(), static_cast<int>(counts.size()), MPI_LONG_LONG, MPI_SUM, comm_);
  count_reduction(counts.size() * sizeof(long long));
  provisional_ = false;
  partition(counts);
}

template <int D>
bool MetisDomain<D>::balance(const Store& s) {
  const double t0 = MPI_Wtime();
  ++balance_calls_;
  long long total = 0;
  const Real imbalance = this->measure_imbalance(s, &total);  // the same on every rank
  if (total == 0) return false;
  const bool regrid = width_ > 0 && opt_.cell_edge <= 0 && (provisional_ || h_ < width_);
  const bool scheduled = opt_.balance_every > 0 && balance_calls_ % opt_.balance_every == 0;
  const bool over = imbalance > opt_.imbalance_threshold && balance_calls_ - last_repartition_ >= opt_.min_interval;
  if (!regrid && !scheduled && !over) return false;
  repartition(s);
  last_repartition_ = balance_calls_;
  ++stats_.balances;
  stats_.migrate_seconds += MPI_Wtime() - t0;
  return true;
}

template <int D>
void MetisDomain<D>::build_ghosts(Store& s, Real width) {
  width_ = width;
  MpiDomain<D>::build_ghosts(s, width);
}

template <int D>
std::string MetisDomain<D>::describe() const {
  std::ostringstream o;
  o << "METIS partition of " << owner_.size() << " cells (edge " << h_ << " m) over " << size_ << " ranks";
  return o.str();
}

template class MetisDomain<2>;
template class MetisDomain<3>;

}  // namespace granula::parallel
