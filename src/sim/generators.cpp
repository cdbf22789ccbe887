#include "granula/sim/generators.hpp"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "granula/core/error.hpp"
#include "granula/sim/random.hpp"

namespace granula::sim {

double sample_radius(const io::SizeCfg& s, std::uint64_t seed, std::uint64_t stream, std::uint64_t k) {
  if (s.distribution == "mono") return s.radius;
  if (s.distribution == "uniform") return s.min + uniform01(seed, stream, k, 1) * (s.max - s.min);
  if (s.distribution == "normal") {
    if (s.sigma == 0) return s.mean;
    for (std::uint64_t a = 0;; ++a) {  // truncated normal by rejection (Box-Muller)
      const double u1 = 1.0 - uniform01(seed, stream, k, 2 + 2 * a);
      const double u2 = uniform01(seed, stream, k, 3 + 2 * a);
      const double z = std::sqrt(-2 * std::log(u1)) * std::cos(2 * 3.14159265358979323846 * u2);
      const double r = s.mean + s.sigma * z;
      if (r >= s.min && r <= s.max) return r;
      if (a > 10000) return std::clamp(s.mean, s.min, s.max);
    }
  }
  // discrete: fractions by number
  const double u = uniform01(seed, stream, k, 1);
  double acc = 0;
  for (std::size_t i = 0; i < s.radii.size(); ++i) {
    acc += s.fractions[i];
    if (u < acc) return s.radii[i];
  }
  return s.radii.back();
}

double max_radius(const io::SizeCfg& s) {
  if (s.distribution == "mono") return s.radius;
  if (s.distribution == "discrete") return *std::max_element(s.radii.begin(), s.radii.end());
  return s.max;
}
double min_radius(const io::SizeCfg& s) {
  if (s.distribution == "mono") return s.radius;
  if (s.distribution == "discrete") return *std::min_element(s.radii.begin(), s.radii.end());
  return s.min;
}

namespace {

/// Hash grid of placed grains for overlap checks during random insertion.
class PlacedGrid {
 public:
  PlacedGrid(int dim, double h) : dim_(dim), h_(h) {}
  void insert(const GrainSpec& g, std::size_t idx) { cells_[key(g.x)].push_back(idx); }
  bool overlaps(const std::vector<GrainSpec>& all, const Coords& x, double r, double rmax) const {
    const long long c[3] = {cell(x[0]), cell(x[1]), dim_ == 3 ? cell(x[2]) : 0};
    const int reach = static_cast<int>(std::ceil((r + rmax) / h_));
    for (int dz = (dim_ == 3 ? -reach : 0); dz <= (dim_ == 3 ? reach : 0); ++dz)
      for (int dy = -reach; dy <= reach; ++dy)
        for (int dx = -reach; dx <= reach; ++dx) {
          auto it = cells_.find(pack(c[0] + dx, c[1] + dy, c[2] + dz));
          if (it == cells_.end()) continue;
          for (std::size_t j : it->second) {
            double d2 = 0;
            for (int d = 0; d < dim_; ++d) d2 += (all[j].x[d] - x[d]) * (all[j].x[d] - x[d]);
            const double rs = r + all[j].radius;
            if (d2 < rs * rs) return true;
          }
        }
    return false;
  }

 private:
  long long cell(double v) const { return static_cast<long long>(std::floor(v / h_)); }
  static long long pack(long long a, long long b, long long c) {
    return (a & 0x1fffff) | ((b & 0x1fffff) << 21) | ((c & 0x1fffff) << 42);
  }
  long long key(const Coords& x) const { return pack(cell(x[0]), cell(x[1]), dim_ == 3 ? cell(x[2]) : 0); }
  int dim_;
  double h_;
  std::unordered_map<long long, std::vector<std::size_t>> cells_;
};

/// A block's error: the key under the block's table, with its file and line.
[[noreturn]] void block_fail(const io::BlockCfg& b, const std::string& key, const std::string& what) {
  throw InputError(b.origin.file, b.origin.line, b.origin.key + "." + key, what);
}

/// generator = "file": the grains (and their velocities, spins) as read.
void from_file(const io::BlockCfg& b, int dim, int adim, BlockGrains& res) {
  std::vector<GrainSpec>& out = res.grains;
  const std::size_t n = b.file_x.size() / static_cast<std::size_t>(dim);
  out.reserve(n);
  if (!b.file_v.empty()) res.v.assign(n, res.v0);
  if (!b.file_w.empty()) res.w.assign(n, res.w0);
  for (std::size_t k = 0; k < n; ++k) {
    GrainSpec g;
    g.x.n = static_cast<std::size_t>(dim);
    for (int d = 0; d < dim; ++d) g.x[d] = b.file_x[k * dim + d];
    if (!b.file_v.empty())
      for (int d = 0; d < dim; ++d) res.v[k][d] = b.file_v[k * dim + d];
    if (!b.file_w.empty())
      for (int d = 0; d < adim; ++d) res.w[k][d] = b.file_w[k * adim + d];
    g.radius = b.radii.empty() ? b.size.radius : b.radii[k];
    out.push_back(g);
  }
}

/// generator = "list": the grains given in the case.
void from_list(const io::BlockCfg& b, BlockGrains& res) {
  std::vector<GrainSpec>& out = res.grains;
  out.reserve(b.positions.size());
  for (std::size_t k = 0; k < b.positions.size(); ++k) {
    GrainSpec g;
    g.x = b.positions[k];
    if (!b.velocities.empty()) res.v.emplace_back(b.velocities[k]);
    if (!b.angular_velocities.empty()) res.w.emplace_back(b.angular_velocities[k]);
    g.radius = b.radii.empty() ? b.size.radius : b.radii[k];
    out.push_back(g);
  }
}

/// generator = "lattice": count sites of the region's lattice, each jittered within its gap.
void lattice(const io::BlockCfg& b, int dim, std::uint64_t seed, std::uint64_t stream, const Blocked& outside,
             BlockGrains& res) {
  std::vector<GrainSpec>& out = res.grains;
  const double rmax = max_radius(b.size);
  double s[3];
  for (int d = 0; d < 3; ++d) s[d] = b.spacing_along(d) > 0 ? b.spacing_along(d) : 2.05 * rmax;
  // A spacing below the diameter makes touching, slightly overlapping neighbours (a dense
  // bed in contact); the builder limits the overlap to the shell.
  // Sites fill the region bottom-up (y slowest), then z, then x.
  long long n[3] = {1, 1, 1};
  for (int d = 0; d < dim; ++d) {
    const double span = b.region_max[d] - b.region_min[d] - 2 * rmax;
    n[d] = span < 0 ? 0 : static_cast<long long>(std::floor(span / s[d] + 1e-9)) + 1;
  }
  const long long capacity = n[0] * n[1] * n[2];
  if (capacity < b.count)
    block_fail(b, "count",
               "the region holds only " + std::to_string(capacity) + " lattice sites for " + std::to_string(b.count) +
                   " grains of radius up to " + std::to_string(rmax) + " m");
  // count <= capacity (checked); capped so that an absurd count fails where it runs out, not here
  out.reserve(static_cast<std::size_t>(std::clamp<long long>(b.count, 0, 1LL << 26)));
  long long k = 0, skipped = 0;
  for (long long iy = 0; iy < n[1] && k < b.count; ++iy)
    for (long long iz = 0; iz < n[2] && k < b.count; ++iz)
      for (long long ix = 0; ix < n[0] && k < b.count; ++ix) {
        GrainSpec g;
        g.radius = sample_radius(b.size, seed, stream, static_cast<std::uint64_t>(k));
        const long long idx[3] = {ix, iy, iz};
        g.x.resize(dim);
        // Each grain may move by up to jitter * (its half gap): neighbours never overlap.
        for (int d = 0; d < dim; ++d) {
          const double play = std::max(0.0, 0.5 * (s[d] - 2 * g.radius));
          const double u = 2 * uniform01(seed, stream, static_cast<std::uint64_t>(k), 100 + d) - 1;
          g.x[d] = b.region_min[d] + rmax + idx[d] * s[d] + b.jitter * play * u;
        }
        if (outside && outside(g.x, g.radius)) {  // (the next site takes grain k's numbers)
          ++skipped;
          continue;
        }
        out.push_back(g);
        ++k;
      }
  if (k < b.count)
    block_fail(b, "count",
               "the region holds only " + std::to_string(k) + " lattice sites inside " + b.inside.front() +
                   (b.inside.size() > 1 ? " and the other 'inside' walls" : "") + " (" + std::to_string(skipped) +
                   " outside) for " + std::to_string(b.count) + " grains of radius up to " + std::to_string(rmax) +
                   " m");
}

/// Random sequential insertion: each grain at the first of up to 2000 random places that
/// overlaps no grain placed so far (nor one's periodic image), no wall (blocked) and lies inside.
void random_insertion(const io::BlockCfg& b, int dim, std::uint64_t seed, std::uint64_t stream,
                      const std::vector<GrainSpec>& placed, const Blocked& blocked, const std::array<double, 3>& period,
                      const Blocked& outside, BlockGrains& res) {
  std::vector<GrainSpec>& out = res.grains;
  double rmax = max_radius(b.size);
  for (const auto& p : placed) rmax = std::max(rmax, p.radius);
  PlacedGrid grid(dim, 2 * rmax);
  for (std::size_t j = 0; j < placed.size(); ++j) grid.insert(placed[j], j);
  std::vector<GrainSpec> all = placed;
  const long long max_attempts = 2000;
  for (long long k = 0; k < b.count; ++k) {
    GrainSpec g;
    g.radius = sample_radius(b.size, seed, stream, static_cast<std::uint64_t>(k));
    g.x.resize(dim);
    bool ok = false;
    for (long long a = 0; a < max_attempts && !ok; ++a) {
      for (int d = 0; d < dim; ++d) {
        const double lo = b.region_min[d] + g.radius, hi = b.region_max[d] - g.radius;
        if (hi < lo) block_fail(b, "region", "is smaller than a grain of radius " + std::to_string(g.radius) + " m");
        const std::uint64_t ctr = static_cast<std::uint64_t>(k) * 4096 + static_cast<std::uint64_t>(a);
        g.x[d] = lo + (hi - lo) * uniform01(seed, stream + 1, ctr, d);
      }
      ok = !(outside && outside(g.x, g.radius)) && !grid.overlaps(all, g.x, g.radius, rmax) &&
           !(blocked && blocked(g.x, g.radius));
      // Periodic axes: nor through a periodic face (the images one period away).
      for (int mask = 1; ok && mask < (1 << dim); ++mask) {
        Coords y = g.x;
        bool any = true;
        for (int d = 0; d < dim && any; ++d) {
          if (!((mask >> d) & 1)) continue;
          any = period[d] > 0;
          y[d] += g.x[d] - b.region_min[d] < period[d] / 2 ? period[d] : -period[d];
        }
        if (any) ok = !grid.overlaps(all, y, g.radius, rmax);
      }
    }
    if (!ok)
      block_fail(b, "count",
                 "random insertion placed only " + std::to_string(k) + " of " + std::to_string(b.count) +
                     " grains without overlap (the region" + (outside ? " inside its 'inside' walls" : "") +
                     " is too small or too full)");
    grid.insert(g, all.size());
    all.push_back(g);
    out.push_back(g);
  }
}

}  // namespace

BlockGrains generate_block(const io::BlockCfg& b, int dim, std::uint64_t seed, int index,
                           std::vector<GrainSpec>& placed, const Blocked& blocked, const std::array<double, 3>& period,
                           const Blocked& outside) {
  BlockGrains res;
  const int adim = dim == 2 ? 1 : 3;
  const std::uint64_t stream = 1000003ULL * static_cast<std::uint64_t>(index + 1);
  const std::vector<double> v0 = b.velocity.empty() ? std::vector<double>(dim, 0.0) : b.velocity;
  res.v0 = v0;
  res.w0.assign(static_cast<std::size_t>(adim), 0.0);
  if (b.generator == "file")
    from_file(b, dim, adim, res);
  else if (b.generator == "list")
    from_list(b, res);
  else if (b.generator == "lattice")
    lattice(b, dim, seed, stream, outside, res);
  else
    random_insertion(b, dim, seed, stream, placed, blocked, period, outside, res);
  const std::vector<GrainSpec>& out = res.grains;
  placed.reserve(placed.size() + out.size());
  placed.insert(placed.end(), out.begin(), out.end());
  return res;
}

}  // namespace granula::sim
