// The instruction sets this CPU runs, for the tests that compare the kernels' builds (each ISA
// a kernel is built for, simd::pick). Those it does not run are said once per test binary, so
// a run on an older CPU shows what it skipped.
#pragma once
#include <cstdio>
#include <vector>

#include "granula/core/simd.hpp"

inline std::vector<granula::simd::Isa> isas_here() {
  using granula::simd::Isa;
  static const std::vector<Isa> here = [] {
    std::vector<Isa> v{Isa::Baseline};
    if (granula::simd::cpu_has_avx2())
      v.push_back(Isa::Avx2);
    else
      std::printf("[ SKIPPED  ] the AVX2 builds: this CPU has no AVX2\n");
    if (granula::simd::cpu_has_avx512())
      v.push_back(Isa::Avx512);
    else
      std::printf("[ SKIPPED  ] the AVX-512 builds: this CPU has no AVX-512 F/DQ/VL/BW\n");
    return v;
  }();
  return here;
}
