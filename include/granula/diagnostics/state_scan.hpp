// granula::diagnostics — the blow-up guard's scan of the owned grains in one pass: the largest
// |component| of x, v and w, the largest |v|^2 and |x - x_build|^2, each as a double's bits
// (sim::Simulation::scan_state, which takes the step's own maxima instead where the
// integrator formed them: integrate::StepMaxima). Built for each instruction set (simd::pick),
// the same bits in each. Depends on: core.
#pragma once
#include <cstddef>
#include <cstdint>

#include "granula/core/simd.hpp"
#include "granula/core/types.hpp"

namespace granula::diagnostics {

/// n grains' x, v (D doubles each), w (kAngDim<D> each) and, where xb is not null, their
/// positions at the last list build (D floats each): out[0] the largest |component| of x, v, w,
/// out[1] the largest |v|^2, out[2] the largest |x - x_build|^2 (0 without xb), as bits.
template <int D>
void scan_state(simd::Isa isa, std::size_t n, const Real* x, const Real* v, const Real* w, const float* xb,
                std::uint64_t* out);

}  // namespace granula::diagnostics
