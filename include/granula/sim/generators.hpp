// granula::sim — particle generators: explicit lists, lattices with jitter and random
// sequential insertion without overlaps, with sizes from a distribution; all reproducible
// from the seed and identical on every rank. Depends on: io (case config), core.
#pragma once
#include <algorithm>
#include <array>
#include <functional>
#include <stdexcept>
#include <vector>

#include "granula/io/case_file.hpp"

namespace granula::sim {

/// Up to 3 components held inline: a grain spec costs no heap (a set-up of a million grains
/// holds several lists of them at once; small vectors there once doubled its peak).
struct Coords {
  std::array<double, 3> c{};
  std::size_t n = 0;
  Coords() = default;
  Coords(const std::vector<double>& v) { assign(v); }  // NOLINT: implicit, from the case file
  Coords& operator=(const std::vector<double>& v) {
    assign(v);
    return *this;
  }
  void assign(const std::vector<double>& v) {
    if (v.size() > c.size()) throw std::logic_error("Coords: more than 3 components");
    n = v.size();
    c.fill(0);
    std::copy(v.begin(), v.end(), c.begin());
  }
  void assign(std::size_t k, double value) {
    n = std::min(k, c.size());
    c.fill(0);
    std::fill_n(c.begin(), n, value);
  }
  void resize(std::size_t k) { n = std::min(k, c.size()); }
  std::size_t size() const { return n; }
  double& operator[](std::size_t i) { return c[i]; }
  double operator[](std::size_t i) const { return c[i]; }
};

/// Where a grain goes: its centre (D components) and radius. The random insertion and the
/// overlap checks read only these; the velocities are the block's (BlockGrains).
struct GrainSpec {
  Coords x;
  double radius = 0;
};

/// A block's grains and their velocities: each grain's, where the block gives them grain by
/// grain (a list's velocities, a file's columns), else the block's velocity and no spin for
/// every grain (a set-up of a million grains then holds 40 bytes a grain, not 104).
struct BlockGrains {
  std::vector<GrainSpec> grains;
  std::vector<Coords> v, w;  ///< per grain (D and 1 or 3 components), or empty
  Coords v0, w0;             ///< every grain's, where v / w are empty
  std::size_t size() const { return grains.size(); }
  const Coords& velocity(std::size_t k) const { return v.empty() ? v0 : v[k]; }
  const Coords& spin(std::size_t k) const { return w.empty() ? w0 : w[k]; }
};

/// Draw one radius of a size distribution for grain `k` of stream `stream`.
double sample_radius(const io::SizeCfg& s, std::uint64_t seed, std::uint64_t stream, std::uint64_t k);
/// Largest radius a distribution can produce.
double max_radius(const io::SizeCfg& s);
double min_radius(const io::SizeCfg& s);

/// True where a grain of radius r centred at x would overlap a wall.
using Blocked = std::function<bool(const Coords& x, double r)>;

/// The grains of block `index`. `placed` holds grains placed by earlier blocks (random
/// insertion avoids them, and the walls where `blocked` says so); the new grains are
/// appended to it too. period: the periods of the periodic axes (0: not periodic), through
/// which random insertion sees the images of the grains placed.
/// outside: where a grain may not be placed by the block's `inside` walls (the lattice skips
/// those sites and fills the next; random insertion draws again); nullptr: everywhere.
BlockGrains generate_block(const io::BlockCfg& b, int dim, std::uint64_t seed, int index,
                           std::vector<GrainSpec>& placed, const Blocked& blocked = nullptr,
                           const std::array<double, 3>& period = {}, const Blocked& outside = nullptr);

}  // namespace granula::sim
