#include "granula/sim/feeder.hpp"

#include <algorithm>
#include <cmath>

#include "granula/sim/builder.hpp"
#include "granula/sim/generators.hpp"
#include "granula/sim/random.hpp"
#include "granula/sim/run_control.hpp"

namespace granula::sim {

template <int D>
Feeder<D>::Feeder(const io::FeederCfg& cfg, int material, std::uint64_t seed, int index, int tmpl)
    : cfg_(cfg),
      material_(material),
      tmpl_(tmpl),
      seed_(seed),
      stream_(0xfeed0000ULL + static_cast<std::uint64_t>(index)) {}

template <int D>
long long Feeder<D>::capacity() const {
  const Real r = min_radius(cfg_.size);
  double region = 1;
  for (int d = 0; d < D; ++d) region *= std::max(0.0, cfg_.region_max[d] - cfg_.region_min[d] - 2 * r);
  const double grain = D == 2 ? kPi * r * r : 4.0 / 3.0 * kPi * r * r * r;
  const double n = (D == 2 ? 0.547 : 0.385) * region / grain;
  return std::isfinite(n) ? std::max(1LL, static_cast<long long>(std::min(n, 1e15))) : 1LL;
}

template <int D>
long long Feeder<D>::per_batch() const {
  return static_cast<long long>(std::min(std::ceil(cfg_.rate * cfg_.interval - 1e-9), 1e15));
}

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
  due = std::min(due, capacity());  // (more cannot fit: each would take 200 failed draws)
  if (due <= 0) return 0;

  // Every grain near the region, from every rank: (x..., r) records.
  const clumps::Template<D>* tp = nullptr;
  if (tmpl_ >= 0) {
    if (!sim.clumps() || tmpl_ >= static_cast<int>(sim.clumps()->templates.size()))
      throw std::logic_error("feeder: unknown clump template");
    tp = &sim.clumps()->templates[tmpl_];
  }
  const Real rmax_new = tp ? tp->extent : max_radius(cfg_.size);
  Vec<D> lo = to_vec<D>(cfg_.region_min), hi = to_vec<D>(cfg_.region_max);
  const auto& s = sim.store();
  Real reach = rmax_new;
  for (std::size_t i = 0; i < s.n_owned; ++i) reach = std::max(reach, s.radius[i]);
  reach = sim.domain().max_all(reach) + rmax_new;
  std::vector<double> mine;
  auto consider = [&](const Vec<D>& x, Real r) {
    bool near = true;
    for (int d = 0; d < D; ++d) near = near && x(d) > lo(d) - reach && x(d) < hi(d) + reach;
    if (!near) return;
    for (int d = 0; d < D; ++d) mine.push_back(x(d));
    mine.push_back(r);
  };
  const auto& box = sim.options().periodic;  // (periodic axes: the images near the region too)
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    consider(s.x[i], s.radius[i]);
    if (box.any())
      box.for_each_image(s.x[i], reach, [&](int code) { consider(box.shifted(s.x[i], code), s.radius[i]); });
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
    return !inside_ || inside_(x, r, t);
  };

  typename Simulation<D>::NewGrainList batch;
  struct NewClump {
    Vec<D> x;
    clumps::Ori<D> q;
  };
  std::vector<NewClump, Eigen::aligned_allocator<NewClump>> clumps_due;
  Vec<D> v0 = Vec<D>::Zero();
  for (int d = 0; d < D && d < static_cast<int>(cfg_.velocity.size()); ++d) v0(d) = cfg_.velocity[d];
  const int attempts = 200;
  for (long long k = 0; k < due; ++k) {
    // A stop signal ends a long batch within a second: every 16 grains, agreed by all ranks
    // (which all reach the same k); the grains not yet drawn are due in the next batch.
    if (k % 16 == 15 && sim.domain().max_all(StopSignals::raised() ? 1.0 : 0.0) > 0) break;
    const std::uint64_t ctr = static_cast<std::uint64_t>(drawn_++);
    const Real r = tp ? tp->extent : sample_radius(cfg_.size, seed_, stream_, ctr);
    bool placed = false;
    for (int a = 0; a < attempts && !placed; ++a) {
      Vec<D> x;
      for (int d = 0; d < D; ++d)
        x(d) = lo(d) + r +
               (hi(d) - lo(d) - 2 * r) * uniform01(seed_, stream_ + 1, ctr * 1024 + static_cast<std::uint64_t>(a), d);
      if (!free_at(x, r)) continue;
      if (tp) {  // a random orientation, from the same counters on every rank
        clumps::Ori<D> q;
        const std::uint64_t oc = ctr * 1024 + static_cast<std::uint64_t>(a);
        if constexpr (D == 2) {
          q(0) = 2 * kPi * uniform01(seed_, stream_ + 2, oc, 0);
        } else {  // uniform on SO(3) (Shoemake)
          const Real u1 = uniform01(seed_, stream_ + 2, oc, 0), u2 = uniform01(seed_, stream_ + 2, oc, 1),
                     u3 = uniform01(seed_, stream_ + 2, oc, 2);
          q << std::sqrt(1 - u1) * std::sin(2 * kPi * u2), std::sqrt(1 - u1) * std::cos(2 * kPi * u2),
              std::sqrt(u1) * std::sin(2 * kPi * u3), std::sqrt(u1) * std::cos(2 * kPi * u3);
        }
        clumps_due.push_back({x, q});
      } else {
        batch.push_back({material_, r, x, v0});
      }
      for (int d = 0; d < D; ++d) near.push_back(x(d));
      near.push_back(r);
      if (box.any())
        box.for_each_image(x, reach, [&](int code) {
          const Vec<D> p = box.shifted(x, code);
          for (int d = 0; d < D; ++d) near.push_back(p(d));
          near.push_back(r);
        });
      placed = true;
    }
    if (!placed) ++deferred_;
  }
  // Grains that found no spot are retried in the next batch (the rate is a target).
  if (tp) {
    for (const auto& nc : clumps_due) sim.add_clump(tmpl_, nc.x, nc.q, v0);  // collective, same order everywhere
    inserted_ += static_cast<long long>(clumps_due.size());
    return static_cast<long long>(clumps_due.size());
  }
  inserted_ += static_cast<long long>(batch.size());
  sim.add_particles(batch);
  return static_cast<long long>(batch.size());
}

template class Feeder<2>;
template class Feeder<3>;

}  // namespace granula::sim
