// granula::sim — from a parsed case to a ready simulation: walls from their declarative
// shapes, grains from the generators, and the set-up checks that need geometry (grains
// overlapping walls beyond the shell). Depends on: io, sim.
#pragma once
#include <functional>
#include <memory>

#include "granula/io/case_file.hpp"
#include "granula/sim/generators.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
std::vector<geometry::Wall<D>> build_walls(const io::CaseConfig& c);

/// Builds the simulation (grains, walls) on the given domain (serial if null). Not yet
/// initialised: call initialize() (the runner does).
template <int D>
std::unique_ptr<Simulation<D>> build_simulation(const io::CaseConfig& c,
                                                std::unique_ptr<parallel::Domain<D>> domain = nullptr);

/// The feeders' smallest balls, for the stiffest mode from the start (the step's stability
/// and the blow-up guard's figures; call before initialize). A clump feeder's: its template's
/// members, each as the single ball the stiffest mode takes a placed member for.
template <int D>
void expect_fed_grains(Simulation<D>& sim, const io::CaseConfig& c);

/// Walls of the [tray] and [[hopper]] sections, appended to out.
template <int D>
void append_setup_walls(const io::CaseConfig& c, std::vector<geometry::Wall<D>>& out);

/// Exit rules: the tray floor's holes count grains; leaving the domain box is an error
/// (the case's domain_min/max, or for a tray a box around everything it holds).
template <int D>
void configure_exits(const io::CaseConfig& c, Simulation<D>& sim);

/// "Would a grain here overlap a wall (at rest)?" for random insertion.
template <int D>
Blocked wall_blocker(const std::vector<geometry::Wall<D>>& walls, const io::CaseConfig* c = nullptr);

/// The `inside` key of a block or feeder: where a grain of radius r centred at x at time t lies
/// inside every named wall (a closed mesh, at its pose then) a radius or more from its surface.
/// Throws InputError at origin for a name no wall has, or a wall without an inside.
template <int D>
using InsideWalls = std::function<bool(const Vec<D>& x, Real r, Real t)>;
template <int D>
InsideWalls<D> inside_walls(const std::vector<std::string>& names, const io::Origin& origin,
                            const std::vector<geometry::Wall<D>>& walls);

/// Rigid clumps (builder_clumps.cpp): the [[clump]] templates, added to sim in case order;
/// the block whose sites are the clumps' bounding spheres (other blocks: unchanged); the
/// clumps (random orientations) and single balls of a clump block at its sites.
template <int D>
void add_clump_templates(const io::CaseConfig& c, Simulation<D>& sim);
io::BlockCfg clump_sites(const io::CaseConfig& c, const io::BlockCfg& b);
template <int D>
void place_clump_block(const io::CaseConfig& c, std::size_t block, const BlockGrains& sites,
                       const std::vector<geometry::Wall<D>>& walls, Simulation<D>& sim);

template <int D, class V>
inline Vec<D> to_vec(const V& v) {  // io::Vector or Coords
  Vec<D> out = Vec<D>::Zero();
  for (int d = 0; d < D && d < static_cast<int>(v.size()); ++d) out(d) = v[d];
  return out;
}

template <int D>
inline geometry::Motion<D> to_motion(const io::MotionCfg& m) {
  geometry::Motion<D> out;
  if (m.type == "harmonic") out = geometry::Motion<D>::harmonic(to_vec<D>(m.axis), m.amplitude, m.frequency, m.phase);
  if (m.type == "linear") out = geometry::Motion<D>::linear(to_vec<D>(m.velocity));
  const Vec<3> axis = D == 3 ? to_vec<3>(m.rot_axis) : Vec<3>(0, 0, 1);
  if (m.rotation == "constant") out.rotate(to_vec<D>(m.center), axis, m.omega, m.rot_phase);
  if (m.rotation == "harmonic") out.oscillate(to_vec<D>(m.center), axis, m.rot_amplitude, m.rot_frequency, m.rot_phase);
  return out;
}

}  // namespace granula::sim
