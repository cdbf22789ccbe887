// granula::sim — particle generators: explicit lists, lattices with jitter and random
// sequential insertion without overlaps, with sizes from a distribution; all reproducible
// from the seed and identical on every rank. Depends on: io (case config), core.
#pragma once
#include <functional>
#include <vector>

#include "granula/io/case_file.hpp"

namespace granula::sim {

struct GrainSpec {
  std::vector<double> x, v, w;  ///< D, D and 1 or 3 components
  double radius = 0;
};

/// Draw one radius of a size distribution for grain `k` of stream `stream`.
double sample_radius(const io::SizeCfg& s, std::uint64_t seed, std::uint64_t stream, std::uint64_t k);
/// Largest radius a distribution can produce.
double max_radius(const io::SizeCfg& s);
double min_radius(const io::SizeCfg& s);

/// True where a grain of radius r centred at x would overlap a wall.
using Blocked = std::function<bool(const std::vector<double>& x, double r)>;

/// The grains of block `index`. `placed` holds grains placed by earlier blocks (random
/// insertion avoids them, and the walls where `blocked` says so); the new grains are
/// appended to it too.
std::vector<GrainSpec> generate_block(const io::BlockCfg& b, int dim, std::uint64_t seed, int index,
                                      std::vector<GrainSpec>& placed, const Blocked& blocked = nullptr);

}  // namespace granula::sim
