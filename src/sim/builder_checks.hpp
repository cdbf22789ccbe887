// The set-up's checks of the grains (builder_checks.cpp), private to sim/builder*.cpp.
#pragma once
#include <string>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/parallel/domain.hpp"
#include "granula/sim/generators.hpp"

namespace granula::sim::detail {

/// "(x, y[, z])" for a message.
std::string position(const Coords& x);
/// The overlap a block's grains may start with, as a fraction of the (smaller) radius: the
/// shell, or for a grain file (generator = "file"), which may hold the state of an earlier run
/// compressed beyond it, up to the blow-up guard's max_overlap (the state a run accepts).
Real allowed_overlap(const io::CaseConfig& c, const io::BlockCfg& b);
/// Grains must not overlap each other beyond allowed_overlap (an InputError naming the block).
void check_grain_overlaps(const io::CaseConfig& c, const std::vector<BlockGrains>& blocks);
/// Every grain's mass, moment of inertia and kinetic energy are finite and its mass positive
/// (a density of 1.7e308 kg/m^3, or a grain file's speed of 1e300 m/s, once ran and wrote NaN
/// energies): an InputError naming the material's density or the block.
void check_grain_masses(const io::CaseConfig& c, const std::vector<BlockGrains>& blocks);
/// A case whose grains cannot fit in the machine's memory stops before they are generated,
/// naming the largest block's count (an InputError). Collective.
template <int D>
void require_memory(const io::CaseConfig& c, const parallel::Domain<D>& dom);

}  // namespace granula::sim::detail
