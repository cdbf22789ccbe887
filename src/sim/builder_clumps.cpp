// Rigid clumps from the case file: [[clump]] templates and the [[particles]] blocks that
// place them (clump = "name"): the lattice / random generators place the clumps' bounding
// spheres (so clumps never overlap each other, walls or earlier grains), each site gets a
// clump at a random orientation (or, with clump_fraction < 1, a single ball of the block's
// size), all from counter-based random numbers: identical on every rank.
#include <cmath>
#include <sstream>

#include "granula/core/error.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/generators.hpp"
#include "granula/sim/random.hpp"

namespace granula::sim {

namespace {

template <int D>
clumps::Template<D> make(const io::CaseConfig& c, const io::ClumpCfg& k) {
  const int mat = c.material_index(k.material, k.origin, "material");
  AlignedVector<Vec<D>> off;
  for (const auto& o : k.offsets) off.push_back(to_vec<D>(o));
  try {
    return clumps::make_template<D>(k.name, mat, off, k.radii, c.materials[mat].density, c.disk_thickness, k.tolerance,
                                    k.mass, k.inertia);
  } catch (const InputError& e) {
    throw InputError(k.origin.file, k.origin.line, k.origin.key, e.what());
  }
}

const io::ClumpCfg& find(const io::CaseConfig& c, const std::string& name) {
  for (const auto& k : c.clumps)
    if (k.name == name) return k;
  throw InputError("no [[clump]] named '" + name + "'");
}

constexpr std::uint64_t kOrientationStream = 0x636c756d70ULL;  // "clump"

}  // namespace

template <int D>
void add_clump_templates(const io::CaseConfig& c, Simulation<D>& sim) {
  for (const auto& k : c.clumps) sim.add_clump_template(make<D>(c, k));
}

io::BlockCfg clump_sites(const io::CaseConfig& c, const io::BlockCfg& b) {
  if (b.clump.empty()) return b;
  const io::ClumpCfg& k = find(c, b.clump);
  const double extent = c.dimension == 2 ? make<2>(c, k).extent : make<3>(c, k).extent;
  io::BlockCfg s = b;
  s.size = io::SizeCfg{};
  s.size.radius = b.clump_fraction < 1 ? std::max(extent, max_radius(b.size)) : extent;
  return s;
}

template <int D>
void place_clump_block(const io::CaseConfig& c, std::size_t block, const BlockGrains& sites,
                       const std::vector<geometry::Wall<D>>& walls, Simulation<D>& sim) {
  const io::BlockCfg& blk = c.blocks[block];
  int ti = -1;
  for (std::size_t k = 0; k < c.clumps.size(); ++k)
    if (c.clumps[k].name == blk.clump) ti = static_cast<int>(k);
  const auto& t = sim.clumps()->templates.at(ti);
  const int mat = c.material_index(blk.material, blk.origin, "material");
  const Real shell = std::min(c.materials[mat].shell, c.materials[t.material].shell);
  const std::uint64_t stream = kOrientationStream + block;
  // A fixed block of clumps: each clump's members are fixed balls of one group (an
  // infinitely heavy rigid body needs no body: the law moves every member rigidly).
  const int group = blk.fixed ? sim.add_fixed_group(to_motion<D>(blk.motion)) : -1;
  for (std::size_t k = 0; k < sites.size(); ++k) {
    const GrainSpec& g = sites.grains[k];
    const Vec<D> x = to_vec<D>(g.x), v = to_vec<D>(sites.velocity(k));
    const bool clump = blk.clump_fraction >= 1 || uniform01(c.seed, stream, k, 0) < blk.clump_fraction;
    if (!clump) {
      const Real r = sample_radius(blk.size, c.seed, stream + 0x100000, k);
      if (blk.fixed)
        sim.add_fixed_particle(group, mat, r, x);
      else
        sim.add_particle(mat, r, x, v);
      continue;
    }
    clumps::Ori<D> q;
    if constexpr (D == 2) {
      q(0) = 2 * kPi * uniform01(c.seed, stream, k, 1);
    } else {  // uniform on SO(3) (Shoemake)
      const Real u1 = uniform01(c.seed, stream, k, 1), u2 = uniform01(c.seed, stream, k, 2),
                 u3 = uniform01(c.seed, stream, k, 3);
      q << std::sqrt(1 - u1) * std::sin(2 * kPi * u2), std::sqrt(1 - u1) * std::cos(2 * kPi * u2),
          std::sqrt(u1) * std::sin(2 * kPi * u3), std::sqrt(u1) * std::cos(2 * kPi * u3);
      q.normalize();
    }
    const auto R = clumps::rotation<D>(q);
    if (blk.fixed) {  // (fixed grains meet no wall: no overlap check)
      for (std::size_t m = 0; m < t.size(); ++m)
        sim.add_fixed_particle(group, t.material, t.radius[m], Vec<D>(x + R * t.offset[m]));
      continue;
    }
    for (std::size_t m = 0; m < t.size(); ++m) {
      const Vec<D> xm = x + R * t.offset[m];
      for (const auto& w : walls) {
        const Real delta = t.radius[m] - w.gap(xm, 0);
        if (delta > shell * t.radius[m] * (1 + 1e-9)) {
          std::ostringstream o;
          o << "clump " << k << " ('" << blk.clump << "'): member " << m << " overlaps wall '" << w.name << "' by "
            << delta << " m, more than its shell";
          throw InputError(blk.origin.file, blk.origin.line, blk.origin.key, o.str());
        }
      }
    }
    sim.add_clump(ti, x, q, v);
  }
}

template <int D>
void expect_fed_grains(Simulation<D>& sim, const io::CaseConfig& c) {
  for (const auto& f : c.feeders) {
    if (!f.clump.empty()) {
      const int ti = c.clump_index(f.clump);
      if (sim.clumps() && ti >= 0 && ti < static_cast<int>(sim.clumps()->templates.size())) {
        const auto& t = sim.clumps()->templates[static_cast<std::size_t>(ti)];
        for (const Real r : t.radius) sim.expect_grains(t.material, r);
      }
      continue;
    }
    const Real r = min_radius(f.size);
    if (r > 0) sim.expect_grains(c.material_index(f.material, f.origin, "material"), r);
  }
}

template void expect_fed_grains<2>(Simulation<2>&, const io::CaseConfig&);
template void expect_fed_grains<3>(Simulation<3>&, const io::CaseConfig&);
template void add_clump_templates<2>(const io::CaseConfig&, Simulation<2>&);
template void add_clump_templates<3>(const io::CaseConfig&, Simulation<3>&);
template void place_clump_block<2>(const io::CaseConfig&, std::size_t, const BlockGrains&,
                                   const std::vector<geometry::Wall<2>>&, Simulation<2>&);
template void place_clump_block<3>(const io::CaseConfig&, std::size_t, const BlockGrains&,
                                   const std::vector<geometry::Wall<3>>&, Simulation<3>&);

}  // namespace granula::sim
