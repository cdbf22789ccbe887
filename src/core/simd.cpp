#include "granula/core/simd.hpp"

#include <cstdlib>
#include <string>

namespace granula::simd {

bool cpu_has_avx2() { return __builtin_cpu_supports("avx2"); }

bool cpu_has_avx512() {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw");
}

Isa supported(Isa want) {
  if (want == Isa::Avx512 && !cpu_has_avx512()) want = Isa::Avx2;
  if (want == Isa::Avx2 && !cpu_has_avx2()) want = Isa::Baseline;
  return want;
}

Isa detected() {
  static const Isa isa = [] {
    const char* e = std::getenv("GRANULA_SIMD");
    const std::string want = e != nullptr ? e : "";
    if (want == "sse2") return Isa::Baseline;
    if (want == "avx2") return supported(Isa::Avx2);
    return supported(Isa::Avx512);
  }();
  return isa;
}

const char* name(Isa isa) {
  switch (isa) {
    case Isa::Avx512:
      return "avx512";
    case Isa::Avx2:
      return "avx2";
    case Isa::Baseline:
      break;
  }
  return "sse2";
}

}  // namespace granula::simd
