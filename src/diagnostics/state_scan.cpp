#include "granula/diagnostics/state_scan.hpp"

#include <algorithm>
#include <bit>
#include <limits>

namespace granula::diagnostics {
namespace {

/// The pass over n grains: the largest |component| of x, v and w, and the largest
/// |v|^2 and (kBuilt) |x - x_build|^2, each as the bits of a double (out[0..2]). A double >= 0
/// orders as its bits do, so the maxima are integer maxima, which vectorise (a floating-point
/// max or sum reduction would not without reordering); |component| >= the bits of infinity:
/// not finite. The squared norms summed as Eigen's squaredNorm sums them (the same bits).
template <int D, bool kBuilt>
[[gnu::always_inline]] inline void scan_pass(std::size_t n, const Real* __restrict x, const Real* __restrict v,
                                             const Real* __restrict w, const float* __restrict xb,
                                             std::uint64_t* __restrict out) {
  constexpr int A = kAngDim<D>;
  // Signed (AVX2 has a signed 64-bit compare, no unsigned one): |component|'s bits and a
  // finite square's are >= 0 either way; a NaN square (a NaN component) may order
  // differently, but then big says not finite, which decides (BlowupGuard, ScanCache).
  constexpr std::int64_t kAbs = std::numeric_limits<std::int64_t>::max();
  auto bits = [](Real y) { return std::bit_cast<std::int64_t>(y); };
  std::int64_t big = 0, vm = 0, dm = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Real* xi = x + D * i;
    const Real* vi = v + D * i;
    const Real* wi = w + A * i;
    for (int c = 0; c < D; ++c) big = std::max(big, std::max(bits(xi[c]) & kAbs, bits(vi[c]) & kAbs));
    for (int c = 0; c < A; ++c) big = std::max(big, bits(wi[c]) & kAbs);
    Real s = vi[0] * vi[0] + vi[1] * vi[1];
    if constexpr (D == 3) s = s + vi[2] * vi[2];
    vm = std::max(vm, bits(s));
    if constexpr (kBuilt) {
      Real e[D];
      for (int c = 0; c < D; ++c) e[c] = xi[c] - static_cast<Real>(xb[D * i + c]);
      Real q = e[0] * e[0] + e[1] * e[1];
      if constexpr (D == 3) q = q + e[2] * e[2];
      dm = std::max(dm, bits(q));
    }
  }
  out[0] = static_cast<std::uint64_t>(big);
  out[1] = static_cast<std::uint64_t>(vm);
  out[2] = static_cast<std::uint64_t>(dm);
}
/// The scan pass as a kernel of simd::pick (built for SSE2, AVX2 and AVX-512).
template <int D, bool kBuilt>
struct ScanKernel {
  [[gnu::always_inline]] static void run(std::size_t n, const Real* x, const Real* v, const Real* w, const float* xb,
                                         std::uint64_t* out) {
    scan_pass<D, kBuilt>(n, x, v, w, xb, out);
  }
};

}  // namespace

template <int D>
void scan_state(simd::Isa isa, std::size_t n, const Real* x, const Real* v, const Real* w, const float* xb,
                std::uint64_t* out) {
  if (xb)
    simd::call<ScanKernel<D, true>>(isa, n, x, v, w, xb, out);
  else
    simd::call<ScanKernel<D, false>>(isa, n, x, v, w, xb, out);
}

template void scan_state<2>(simd::Isa, std::size_t, const Real*, const Real*, const Real*, const float*,
                            std::uint64_t*);
template void scan_state<3>(simd::Isa, std::size_t, const Real*, const Real*, const Real*, const float*,
                            std::uint64_t*);

}  // namespace granula::diagnostics
