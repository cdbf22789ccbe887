// granula::sim — counter-based random numbers: a value is a pure function of
// (seed, stream, counter), so every rank draws the same candidates with no shared state.
#pragma once
#include <cstdint>

namespace granula::sim {

inline std::uint64_t splitmix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// Uniform in [0, 1) from (seed, stream, counter, lane).
inline double uniform01(std::uint64_t seed, std::uint64_t stream, std::uint64_t counter, std::uint64_t lane = 0) {
  std::uint64_t h = splitmix64(seed);
  h = splitmix64(h ^ stream);
  h = splitmix64(h ^ counter);
  h = splitmix64(h ^ lane);
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

}  // namespace granula::sim
