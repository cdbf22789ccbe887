// granula::sim — from a parsed case to a ready simulation: walls from their declarative
// shapes, grains from the generators, and the set-up checks that need geometry (grains
// overlapping walls beyond the shell). Depends on: io, sim.
#pragma once
#include <memory>

#include "granula/io/case_file.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
std::vector<geometry::Wall<D>> build_walls(const io::CaseConfig& c);

/// Builds the simulation (grains, walls) on the given domain (serial if null). Not yet
/// initialised: call initialize() (the runner does).
template <int D>
std::unique_ptr<Simulation<D>> build_simulation(const io::CaseConfig& c,
                                                std::unique_ptr<parallel::Domain<D>> domain = nullptr);

template <int D>
inline Vec<D> to_vec(const io::Vector& v) {
  Vec<D> out = Vec<D>::Zero();
  for (int d = 0; d < D && d < static_cast<int>(v.size()); ++d) out(d) = v[d];
  return out;
}

}  // namespace granula::sim
