// granula::sim — Exits: where grains leave the domain. Grains (and clumps, by their centre of
// mass) that pass below the exit floor are counted per hole, then removed or kept below the
// floor; a grain that passes through the floor outside its holes, or leaves the domain box, is
// an error (the step is too large or the grains too soft). Each rank counts its own grains;
// the counts are summed over the ranks where they are read (integer sums: rank-invariant).
// Depends on: clumps, geometry, particles.
#pragma once
#include <string>
#include <vector>

#include "granula/clumps/clumps.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/particles/store.hpp"

namespace granula::sim {

/// Where grains may leave: through the holes of one floor (counted per hole, then removed
/// or kept), and nowhere else (leaving the box is an error).
template <int D>
struct ExitRules {
  int floor = -1;             ///< wall index of the floor with holes (-1: none)
  bool keep_counted = false;  ///< keep counted grains (below the floor) instead of removing them
  bool box = false;           ///< check the box
  Vec<D> lo = Vec<D>::Zero(), hi = Vec<D>::Zero();
};

template <int D>
class Exits {
 public:
  /// The rules (their floor must be a floor wall of walls); the counters start at zero.
  void set_rules(const ExitRules<D>& r, const std::vector<geometry::Wall<D>>& walls);
  const ExitRules<D>& rules() const { return rules_; }
  bool active() const { return rules_.floor >= 0 || rules_.box; }

  /// What one step's scan found on this rank.
  struct Scan {
    std::vector<char> keep;  ///< per owned grain (empty: none to remove)
    long long removed = 0;   ///< grains to remove here
    std::string error;       ///< a grain or clump that left other than through a hole ("" if none)
  };
  /// Counts the grains and clumps that passed below the floor since the last scan, flags the
  /// kept ones, and finds those to remove and any that left otherwise. The clumps counted and
  /// not kept are removed from the body table here; their members are in keep.
  Scan scan(particles::Store<D>& s, const std::vector<geometry::Wall<D>>& walls, clumps::System<D>* clumps, Real t,
            long long step);

  /// This rank's counts per hole of the floor (checkpoints: rank 0 holds the global ones).
  std::vector<long long>& local_counts() { return counts_; }
  const std::vector<long long>& local_counts() const { return counts_; }

 private:
  ExitRules<D> rules_;
  std::vector<long long> counts_;
};

}  // namespace granula::sim
