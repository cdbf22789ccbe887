// granula::sim — from a parsed case to a ready simulation: walls from their declarative
// shapes, grains from the generators, and the set-up checks that need geometry (grains
// overlapping walls beyond the shell). Depends on: io, sim.
#pragma once
#include <functional>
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

/// Walls of the [tray] and [[hopper]] sections, appended to out.
template <int D>
void append_setup_walls(const io::CaseConfig& c, std::vector<geometry::Wall<D>>& out);

/// Exit rules: the tray floor's holes count grains; leaving the domain box is an error
/// (the case's domain_min/max, or for a tray a box around everything it holds).
template <int D>
void configure_exits(const io::CaseConfig& c, Simulation<D>& sim);

/// "Would a grain here overlap a wall (at rest)?" for random insertion.
template <int D>
std::function<bool(const std::vector<double>&, double)> wall_blocker(const std::vector<geometry::Wall<D>>& walls);

template <int D>
inline Vec<D> to_vec(const io::Vector& v) {
  Vec<D> out = Vec<D>::Zero();
  for (int d = 0; d < D && d < static_cast<int>(v.size()); ++d) out(d) = v[d];
  return out;
}

}  // namespace granula::sim
