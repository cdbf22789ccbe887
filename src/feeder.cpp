#include "granula/sim/feeder.hpp"

#include <algorithm>
#include <cmath>

#include "granula/sim/builder.hpp"
#include "granula/sim/generators.hpp"
#include "granula/sim/random.hpp"

namespace granula::sim {

template <int D>
Feeder<D>::Feeder(const io::FeederCfg& cfg, int material, std::uint64_t seed, int index)
    : cfg_(cfg), material_(material), seed_(seed), stream_(0xfeed0000ULL + static_cast<std::uint64_t>(index)) {}

template <int D>
long long Feeder<D>::after_step(Simulation<D>& sim) {
  // Batch k is inserted at the first step at or after start + k * interval. The number due
  // is an exact integer function of time, so every rank inserts the same grains.
  const Real t = sim.time();
  const Real t_batch = cfg_.start + static_cast<Real>(batch_) * cfg_.interval;
  if (t + 1e-12 * cfg_.interval < t_batch || t_batch >= cfg_.stop) return 0;
  ++batch_;
  const Real t_due = std::min(t_batch, cfg_.stop) - cfg_.start;
  long long due = static_cast<long long>(std::floor(cfg_.rate * t_due + 1e-9)) + 1 - inserted_;
  if (cfg_.total >= 0) due = std::min(due, cfg_.total - inserted_);
  if (due <= 0) return 0;

  // Every grain near the region, from every rank: (x..., r) records.
  const Real rmax_new = max_radius(cfg_.size);
  Vec<D> lo = to_vec<D>(cfg_.region_min), hi = to_vec<D>(cfg_.region_max);
  const auto& s = sim.store();
  Real reach = rmax_new;
  for (std::size_t i = 0; i < s.n_owned; ++i) reach = std::max(reach, s.radius[i]);
  reach = sim.domain().max_all(reach) + rmax_new;
  std::vector<double> mine;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    bool near = true;
    for (int d = 0; d < D; ++d) near = near && s.x[i](d) > lo(d) - reach && s.x[i](d) < hi(d) + reach;
    if (!near) continue;
    for (int d = 0; d < D; ++d) mine.push_back(s.x[i](d));
    mine.push_back(s.radius[i]);
  }
  std::vector<double> near = sim.domain().gather_all(mine);
  auto free_at = [&](const Vec<D>& x, Real r) {
    for (std::size_t k = 0; k < near.size(); k += D + 1) {
      Real d2 = 0;
      for (int d = 0; d < D; ++d) d2 += (near[k + d] - x(d)) * (near[k + d] - x(d));
      const Real rs = r + near[k + D];
      if (d2 < rs * rs) return false;
    }
    for (const auto& w : sim.walls()) {
      if (w.gap(x, t) < r) return false;
    }
    return true;
  };

  typename Simulation<D>::NewGrainList batch;
  Vec<D> v0 = Vec<D>::Zero();
  for (int d = 0; d < D && d < static_cast<int>(cfg_.velocity.size()); ++d) v0(d) = cfg_.velocity[d];
  const int attempts = 200;
  for (long long k = 0; k < due; ++k) {
    const std::uint64_t ctr = static_cast<std::uint64_t>(drawn_++);
    const Real r = sample_radius(cfg_.size, seed_, stream_, ctr);
    bool placed = false;
    for (int a = 0; a < attempts && !placed; ++a) {
      Vec<D> x;
      for (int d = 0; d < D; ++d)
        x(d) = lo(d) + r + (hi(d) - lo(d) - 2 * r) * uniform01(seed_, stream_ + 1, ctr * 1024 + static_cast<std::uint64_t>(a), d);
      if (!free_at(x, r)) continue;
      batch.push_back({material_, r, x, v0});
      for (int d = 0; d < D; ++d) near.push_back(x(d));
      near.push_back(r);
      placed = true;
    }
    if (!placed) ++deferred_;
  }
  inserted_ += static_cast<long long>(batch.size());
  // Grains that found no spot are retried in the next batch (the rate is a target).
  sim.add_particles(batch);
  return static_cast<long long>(batch.size());
}

template class Feeder<2>;
template class Feeder<3>;

}  // namespace granula::sim
