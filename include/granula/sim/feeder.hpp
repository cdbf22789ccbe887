// granula::sim — the feeder: inserts grains into a region at a given rate, without overlaps,
// deterministically from the seed and identically on every rank (each rank sees every grain
// near the region, draws the same candidates, and keeps those it owns).
#pragma once
#include <array>
#include <cstdint>
#include <functional>

#include "granula/io/case_file.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
class Feeder {
 public:
  /// tmpl >= 0: inserts clumps of that template (random orientations, placed by their
  /// bounding sphere) instead of balls.
  Feeder(const io::FeederCfg& cfg, int material, std::uint64_t seed, int index, int tmpl = -1);
  /// Called after every step: inserts the grains due in this step's batch (collective).
  /// Returns the number inserted.
  long long after_step(Simulation<D>& sim);
  long long inserted() const { return inserted_; }
  long long deferred() const { return deferred_; }  ///< candidates that found no free spot yet
  /// The most grains one batch inserts: what the empty region holds by random sequential
  /// insertion of its smallest grains (jamming coverage 0.547 in 2D, 0.385 in 3D). A batch of
  /// rate x interval beyond it is cut to it (the rest wait for later batches).
  long long capacity() const;
  /// Grains a batch is due (rate x interval, rounded up), before the cut to capacity().
  long long per_batch() const;
  /// Checkpoint / restart: inserted, drawn, deferred, next batch.
  std::array<long long, 4> state() const { return {inserted_, drawn_, deferred_, batch_}; }
  /// The feeder's `inside` walls (sim::inside_walls): a grain is inserted only where this
  /// says (x, r, t) is inside them; nullptr: anywhere in the region.
  void set_inside(std::function<bool(const Vec<D>&, Real, Real)> in) { inside_ = std::move(in); }
  void set_state(const std::array<long long, 4>& s) {
    inserted_ = s[0];
    drawn_ = s[1];
    deferred_ = s[2];
    batch_ = s[3];
  }

 private:
  io::FeederCfg cfg_;
  int material_;
  int tmpl_;
  std::uint64_t seed_, stream_;
  long long inserted_ = 0;  ///< grains inserted so far
  long long drawn_ = 0;     ///< candidates drawn so far (counter of the random stream)
  long long deferred_ = 0;
  long long batch_ = 0;  ///< next batch index
  std::function<bool(const Vec<D>&, Real, Real)> inside_;
};

}  // namespace granula::sim
