// granula::simd — the one home of instruction sets: which ones the CPU runs, which one a run
// uses, and the dispatch of a kernel to its build for that one.
//
// A vectorised kernel is written once, as a struct K with an always-inlined static function
// `run`, in plain C++ the compiler vectorises (the contact block, the wall lanes, the state
// scan) or with intrinsics behind its own target attribute (the AVX-512 integrator passes).
// pick<K, Args...>(isa) returns the build of K::run for isa: the same body compiled three
// times, by the clones below, for SSE2 (the x86-64 baseline), AVX2 and AVX-512. The builds do
// the same IEEE operations in the same order, so they give the same bits (the project builds
// with -ffp-contract=off: no fused multiply-add); tests compare them.
//
// No state: the ISA a run uses is a value (ContactOptions::isa, BodyTerms::isa) that starts as
// detected(), the widest the CPU runs (capped by the environment variable GRANULA_SIMD = sse2
// or avx2), computed once; tests pass another one.
// Depends on: nothing.
#pragma once
#include <type_traits>
#include <utility>

namespace granula::simd {

/// The instruction sets the kernels are built for.
enum class Isa { Baseline, Avx2, Avx512 };

/// The AVX2 build's target (4 doubles an instruction).
#define GRANULA_AVX2_TARGET "avx2"
/// The AVX-512 build's target (8 doubles an instruction): the foundation, double-word,
/// byte-word and vector-length subsets, whose arithmetic is the same IEEE operations as SSE2's
/// and AVX2's.
#define GRANULA_AVX512_TARGET "avx512f,avx512dq,avx512vl,avx512bw,prefer-vector-width=512"

bool cpu_has_avx2();
bool cpu_has_avx512();  ///< AVX-512 F, DQ, VL and BW
/// The widest of `want` and what this CPU runs.
Isa supported(Isa want);
/// The widest the CPU runs, capped by GRANULA_SIMD (sse2 | avx2); fixed at the first call.
Isa detected();
const char* name(Isa isa);  ///< "sse2" | "avx2" | "avx512"

/// The three builds of a kernel K (a struct with a static, always-inlined `run`): the same
/// body compiled for one instruction set each, marked hot (GCC groups them with the contact
/// loop: the 2D trays ran 1-2 % faster so, in interleaved pairs). Their names appear in the symbols, which
/// tests/block_vectorised_test.sh reads (an AVX2 / AVX-512 build must hold packed code).
struct BaselineClone {
  template <class K, class... A>
  [[gnu::hot]] static decltype(auto) run(A... a) {
    return K::run(std::forward<A>(a)...);
  }
};
struct Avx2Clone {
  template <class K, class... A>
  [[gnu::target(GRANULA_AVX2_TARGET), gnu::hot]] static decltype(auto) run(A... a) {
    return K::run(std::forward<A>(a)...);
  }
};
struct Avx512Clone {
  template <class K, class... A>
  [[gnu::target(GRANULA_AVX512_TARGET), gnu::hot]] static decltype(auto) run(A... a) {
    return K::run(std::forward<A>(a)...);
  }
};

/// The build of K::run for isa, as a function pointer taking Args (give reference types as
/// such: pick<K, Block&, int>). Take it once per loop, not per element.
template <class K, class... A>
auto pick(Isa isa) -> decltype(&BaselineClone::run<K, A...>) {
  switch (isa) {
    case Isa::Avx512:
      return &Avx512Clone::run<K, A...>;
    case Isa::Avx2:
      return &Avx2Clone::run<K, A...>;
    case Isa::Baseline:
      break;
  }
  return &BaselineClone::run<K, A...>;
}

/// How call() passes an argument to a build: numbers, enums and pointers by value (a
/// reference to a scalar could alias the kernel's own stores, and the compiler would then
/// reload it after each: 2D trays ran 3-4 % slower so), everything else by reference.
template <class T>
using Param =
    std::conditional_t<std::is_arithmetic_v<std::remove_cvref_t<T>> || std::is_enum_v<std::remove_cvref_t<T>> ||
                           std::is_pointer_v<std::remove_cvref_t<T>>,
                       std::remove_cvref_t<T>, T&&>;

/// Call the build of K::run for isa once.
template <class K, class... A>
decltype(auto) call(Isa isa, A&&... a) {
  return pick<K, Param<A>...>(isa)(std::forward<A>(a)...);
}

}  // namespace granula::simd
