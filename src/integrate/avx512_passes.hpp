// The hand-written AVX-512 passes of RK2 and velocity Verlet (no clumps), for integrators.cpp:
// eight grains an iteration, the same operations per component as its scalar loops (so the
// same bits), and in the same passes the state's maxima (StepMaxima). Called only where
// the run's instruction set is AVX-512 (BodyTerms::isa). Private to the integrate module.
#pragma once
#include <cstddef>
#include <cstdint>

#include "granula/core/simd.hpp"
#include "granula/core/types.hpp"

namespace granula::integrate::avx512 {

/// The store's arrays as the passes read and write them (8 D doubles of x, v, ... a block).
struct StepArrays {
  Real* x;
  Real* v;
  Real* w;
  Real* v0;
  Real* w0;
  const Real* f;
  const Real* tq;
  const Real* im;
  const Real* ii;
  const int* mat;
  const Real* eta;   ///< viscosity per material (kVisc)
  const Real* damp;  ///< Verlet's implicit damping factor per material (kVisc)
  const float* xb;   ///< x_build (null: not of this store)
};

/// verlet_of's first pass over grains [0, 8 blocks): the half kick, the predicted velocity
/// and the drift; v2: the largest |v predicted|^2 (as std::max over the grains: a NaN is
/// passed over); big: the largest |x component|'s bits; d2: the largest |x - x_build|^2's bits.
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void verlet_first(const StepArrays& a, std::size_t blocks, const Real* gpat, Real hh, Real h, bool rot, Real& v2,
                  std::int64_t& big, std::int64_t& d2);
/// verlet_of's second pass (the closing half kick) over grains [0, 8 blocks); big: the
/// largest |v or w component|'s bits, v2: the largest |v|^2's bits (scan_pass's).
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void verlet_second(const StepArrays& a, std::size_t blocks, const Real* gpat, Real hh, bool rot, std::int64_t& big,
                   std::int64_t& v2);
/// rk2_of's first pass (to the midpoint) over grains [0, 8 blocks); v2: the largest |v_mid|^2
/// (std::max over the grains: a NaN is passed over).
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void rk2_first(const StepArrays& a, Real* x0, std::size_t blocks, const Real* gpat, Real hh, bool rot, Real& v2);
/// rk2_of's second pass (the full step from the midpoint's rates) over grains [0, 8 blocks),
/// and the new state's maxima (big: x, v and w; v2: |v|^2; d2: |x - x_build|^2, as bits).
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void rk2_second(const StepArrays& a, const Real* x0, std::size_t blocks, const Real* gpat, Real h, bool rot,
                std::int64_t& big, std::int64_t& v2, std::int64_t& d2);

}  // namespace granula::integrate::avx512
