#include "granula/integrate/integrators.hpp"

#include <immintrin.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "granula/contact/pair_block.hpp"  // simd_isa, GRANULA_AVX512_TARGET
#include "granula/core/error.hpp"

namespace granula::integrate {

Scheme parse_scheme(const std::string& n) {
  if (n == "rk2" || n == "rk2_midpoint" || n == "midpoint") return Scheme::RK2;
  if (n == "verlet" || n == "velocity_verlet") return Scheme::Verlet;
  if (n == "rk4") return Scheme::RK4;
  if (n == "rk2_adaptive") return Scheme::RK2Adaptive;
  throw InputError("unknown integrator '" + n + "' (rk2 | verlet | rk4 | rk2_adaptive)");
}
const char* scheme_name(Scheme s) {
  switch (s) {
    case Scheme::RK2: return "rk2";
    case Scheme::Verlet: return "verlet";
    case Scheme::RK4: return "rk4";
    case Scheme::RK2Adaptive: return "rk2_adaptive";
  }
  return "?";
}
int force_evaluations(Scheme s) { return s == Scheme::RK4 ? 4 : (s == Scheme::Verlet ? 1 : 2); }

namespace {

/// The store's arrays as raw pointers, and the body terms of the equations of motion. Taken
/// after each force evaluation (it may grow f, tq and the ghosts): through the Store's vectors
/// the compiler reloads each array's address after every store; these it keeps in registers.
/// kVisc false: no material has a viscosity (eta = 0), and its terms are left out (the same
/// values in a finite state: F/m + g - 0 u is F/m + g, whose sign of zero cannot be -0 where F
/// comes from the integer force sums; an infinite u, a blow-up either way, gave NaN for inf).
template <int D, bool kVisc = true>
struct View {
  Vec<D>* x;
  Vec<D>* v;
  Ang<D>* w;
  Vec<D>* x0;
  Vec<D>* v0;
  Ang<D>* w0;
  Vec<D>* sum_v;
  Ang<D>* sum_w;
  const Vec<D>* f;
  const Ang<D>* tq;
  const Real* im;
  const Real* ii;
  const int* mat;
  const Real* eta;
  Vec<D> g;
  View(particles::Store<D>& s, const BodyTerms<D>& b)
      : x(s.x.data()), v(s.v.data()), w(s.w.data()), x0(s.x0.data()), v0(s.v0.data()), w0(s.w0.data()),
        sum_v(s.sum_v.data()), sum_w(s.sum_w.data()), f(s.f.data()), tq(s.tq.data()), im(s.inv_mass.data()),
        ii(s.inv_inertia.data()), mat(s.material.data()), eta(b.eta.data()), g(b.gravity) {}
  Vec<D> dv(std::size_t i) const {
    if constexpr (kVisc) return f[i] * im[i] + g - eta[mat[i]] * v[i];
    return f[i] * im[i] + g;
  }
  Ang<D> dw(std::size_t i) const {
    if constexpr (kVisc) return tq[i] * ii[i] - eta[mat[i]] * w[i];
    return tq[i] * ii[i];
  }
};

// ---- RK2 and velocity Verlet in AVX-512 (no clumps) ----
// Eight grains an iteration: the 8 D components of x (v, f, v0, ...) in D vectors and the 8 A
// of w (tq, w0; A = 1 in 2D, 3 in 3D) in A vectors, each grain's 1/m, 1/J (and viscosity and
// damping factor, gathered by its material) spread over its components by a permute, gravity
// as D patterns. The same operations per component as rk2_of's and verlet_of's loops (so the
// same bits), and in the same passes the state's maxima as Simulation::scan_state forms them
// (StepMaxima): the scan then reads nothing (it was a twentieth of a bed's step). The grains
// after the last whole eight: the scalar loops.

/// Lane q of vector c of an array with C components a grain: the grain (8 c + q) / C.
template <int C>
struct alignas(64) SpreadIdx {
  std::int64_t v[C][8];
  constexpr SpreadIdx() : v{} {
    for (int c = 0; c < C; ++c)
      for (int q = 0; q < 8; ++q) v[c][q] = (8 * c + q) / C;
  }
};
template <int C>
inline constexpr SpreadIdx<C> kSpread{};
// 3D: each component of the eight from the three vectors, a two-source permute of the first
// two (indices 0..15), then of that and the third (8..15: the third's lanes). 2D: one
// two-source permute of the two vectors, the even or the odd lanes.
alignas(64) constexpr std::int64_t kSplit1[3][8] = {{0, 3, 6, 9, 12, 15, 0, 0}, {1, 4, 7, 10, 13, 0, 0, 0}, {2, 5, 8, 11, 14, 0, 0, 0}};
alignas(64) constexpr std::int64_t kSplit2[3][8] = {{0, 1, 2, 3, 4, 5, 10, 13}, {0, 1, 2, 3, 4, 8, 11, 14}, {0, 1, 2, 3, 4, 9, 12, 15}};
alignas(64) constexpr std::int64_t kSplit2D[2][8] = {{0, 2, 4, 6, 8, 10, 12, 14}, {1, 3, 5, 7, 9, 11, 13, 15}};

#define GRANULA_V512 [[gnu::target(GRANULA_AVX512_TARGET), gnu::always_inline]] inline
// GCC 12's permute, gather and 64-bit max intrinsics pass an undefined vector as their unused
// mask source, which -W(maybe-)uninitialized reports at every use (a false positive).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

/// Vector c of a per-grain value p8 spread over C components a grain.
template <int C>
GRANULA_V512 __m512d spread(int c, __m512d p8) {
  if constexpr (C == 1) return p8;
  return _mm512_permutexvar_pd(_mm512_load_si512(kSpread<C>.v[c]), p8);
}

/// The eight grains' |u|^2 from their components in D vectors: (u0^2 + u1^2) + u2^2, as
/// Eigen's squaredNorm and scan_pass sum them.
template <int D>
GRANULA_V512 __m512d squared_norms(const __m512d (&u)[D]) {
  __m512d s[D];
  for (int c = 0; c < D; ++c) s[c] = _mm512_mul_pd(u[c], u[c]);
  __m512d comp[D];
  for (int k = 0; k < D; ++k) {
    if constexpr (D == 3) {
      const __m512d t = _mm512_permutex2var_pd(s[0], _mm512_load_si512(kSplit1[k]), s[1]);
      comp[k] = _mm512_permutex2var_pd(t, _mm512_load_si512(kSplit2[k]), s[2]);
    } else {
      comp[k] = _mm512_permutex2var_pd(s[0], _mm512_load_si512(kSplit2D[k]), s[1]);
    }
  }
  if constexpr (D == 3) return _mm512_add_pd(_mm512_add_pd(comp[0], comp[1]), comp[2]);
  return _mm512_add_pd(comp[0], comp[1]);
}

/// The eight grains' x_build (8 D floats at xb) as doubles in D vectors.
template <int D>
GRANULA_V512 void load_build(const float* xb, __m512d (&out)[D]) {
  const __m512 b16 = _mm512_loadu_ps(xb);
  out[0] = _mm512_cvtps_pd(_mm512_castps512_ps256(b16));
  out[1] = _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(b16), 1)));
  if constexpr (D == 3) out[2] = _mm512_cvtps_pd(_mm256_loadu_ps(xb + 16));
}

/// The largest of the eight lanes (stored and compared: GCC 12's reduction intrinsics warn of an
/// uninitialised operand of their own).
GRANULA_V512 Real lane_max(__m512d y) {
  alignas(64) Real l[8];
  _mm512_store_pd(l, y);
  Real m = l[0];
  for (int q = 1; q < 8; ++q) m = std::max(m, l[q]);
  return m;
}
GRANULA_V512 std::int64_t lane_max(__m512i y) {
  alignas(64) std::int64_t l[8];
  _mm512_store_si512(l, y);
  std::int64_t m = l[0];
  for (int q = 1; q < 8; ++q) m = std::max(m, l[q]);
  return m;
}

/// |y|'s bits of each lane (scan_pass's big).
GRANULA_V512 __m512i abs_bits(__m512d y) {
  return _mm512_and_si512(_mm512_castpd_si512(y), _mm512_set1_epi64(std::numeric_limits<std::int64_t>::max()));
}

/// A per-material value of the eight grains (their materials at mat).
GRANULA_V512 __m512d by_material(const Real* of, const int* mat) {
  return _mm512_i32gather_pd(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(mat)), of, 8);
}

/// Component vector c of du/dt = F/m + g - eta u (View::dv's operations; f: that vector of
/// the forces, m8, e8: the eight grains' 1/m and viscosity) and of dw/dt = M/J - eta w (dw).
template <int D, bool kVisc>
GRANULA_V512 __m512d rate_v(const Real* f, int c, __m512d m8, __m512d e8, __m512d u, __m512d g) {
  __m512d r = _mm512_add_pd(_mm512_mul_pd(_mm512_loadu_pd(f), spread<D>(c, m8)), g);
  if constexpr (kVisc) r = _mm512_sub_pd(r, _mm512_mul_pd(spread<D>(c, e8), u));
  return r;
}
template <int A, bool kVisc>
GRANULA_V512 __m512d rate_w(const Real* tq, int c, __m512d j8, __m512d e8, __m512d w) {
  __m512d r = _mm512_mul_pd(_mm512_loadu_pd(tq), spread<A>(c, j8));
  if constexpr (kVisc) r = _mm512_sub_pd(r, _mm512_mul_pd(spread<A>(c, e8), w));
  return r;
}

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
[[gnu::target(GRANULA_AVX512_TARGET)]] void verlet_first_avx512(const StepArrays& a, std::size_t blocks, const Real* gpat,
                                                               Real hh, Real h, bool rot, Real& v2, std::int64_t& big,
                                                               std::int64_t& d2) {
  constexpr int A = kAngDim<D>;
  const __m512d H2 = _mm512_set1_pd(hh), H = _mm512_set1_pd(h);
  __m512d G[D];
  for (int c = 0; c < D; ++c) G[c] = _mm512_loadu_pd(gpat + 8 * c);
  __m512d vmax = _mm512_setzero_pd();
  __m512i bmax = _mm512_setzero_si512(), dmax = _mm512_setzero_si512();
  for (std::size_t k = 0; k < blocks; ++k) {
    const std::size_t o = 8 * D * k, oa = 8 * A * k;
    const __m512d m8 = _mm512_loadu_pd(a.im + 8 * k);
    const __m512d e8 = kVisc ? by_material(a.eta, a.mat + 8 * k) : _mm512_setzero_pd();
    __m512d vp[D], xn[D];
    for (int c = 0; c < D; ++c) {
      const std::size_t p = o + 8 * static_cast<std::size_t>(c);
      const __m512d vs = _mm512_loadu_pd(a.v + p);
      const __m512d acc = _mm512_mul_pd(H2, rate_v<D, kVisc>(a.f + p, c, m8, e8, vs, G[c]));
      const __m512d half = _mm512_add_pd(vs, acc);  // v_{n+1/2}
      vp[c] = _mm512_add_pd(half, acc);            // predicted v_{n+1}
      _mm512_storeu_pd(a.v0 + p, half);
      _mm512_storeu_pd(a.v + p, vp[c]);
      xn[c] = _mm512_add_pd(_mm512_loadu_pd(a.x + p), _mm512_mul_pd(H, half));
      _mm512_storeu_pd(a.x + p, xn[c]);
      bmax = _mm512_max_epi64(bmax, abs_bits(xn[c]));
    }
    if (rot) {
      const __m512d j8 = _mm512_loadu_pd(a.ii + 8 * k);
      for (int c = 0; c < A; ++c) {
        const std::size_t p = oa + 8 * static_cast<std::size_t>(c);
        const __m512d ws = _mm512_loadu_pd(a.w + p);
        const __m512d al = _mm512_mul_pd(H2, rate_w<A, kVisc>(a.tq + p, c, j8, e8, ws));
        const __m512d half = _mm512_add_pd(ws, al);
        _mm512_storeu_pd(a.w0 + p, half);
        _mm512_storeu_pd(a.w + p, _mm512_add_pd(half, al));
      }
    }
    vmax = _mm512_max_pd(squared_norms<D>(vp), vmax);  // (a NaN norm: vmax kept)
    if (a.xb) {
      __m512d xb[D], e[D];
      load_build<D>(a.xb + o, xb);
      for (int c = 0; c < D; ++c) e[c] = _mm512_sub_pd(xn[c], xb[c]);
      dmax = _mm512_max_epi64(dmax, _mm512_castpd_si512(squared_norms<D>(e)));
    }
  }
  v2 = std::max(v2, lane_max(vmax));
  big = std::max<std::int64_t>(big, lane_max(bmax));
  d2 = std::max<std::int64_t>(d2, lane_max(dmax));
}

/// verlet_of's second pass (the closing half kick) over grains [0, 8 blocks); big: the
/// largest |v or w component|'s bits, v2: the largest |v|^2's bits (scan_pass's).
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void verlet_second_avx512(const StepArrays& a, std::size_t blocks,
                                                                const Real* gpat, Real hh, bool rot, std::int64_t& big,
                                                                std::int64_t& v2) {
  constexpr int A = kAngDim<D>;
  const __m512d H2 = _mm512_set1_pd(hh);
  __m512d G[D];
  for (int c = 0; c < D; ++c) G[c] = _mm512_loadu_pd(gpat + 8 * c);
  __m512i bmax = _mm512_setzero_si512(), vmax = _mm512_setzero_si512();
  for (std::size_t k = 0; k < blocks; ++k) {
    const std::size_t o = 8 * D * k, oa = 8 * A * k;
    const __m512d m8 = _mm512_loadu_pd(a.im + 8 * k);
    const __m512d k8 = kVisc ? by_material(a.damp, a.mat + 8 * k) : _mm512_setzero_pd();
    __m512d vn[D];
    for (int c = 0; c < D; ++c) {
      const std::size_t p = o + 8 * static_cast<std::size_t>(c);
      vn[c] = _mm512_add_pd(_mm512_loadu_pd(a.v0 + p),
                            _mm512_mul_pd(H2, _mm512_add_pd(_mm512_mul_pd(_mm512_loadu_pd(a.f + p), spread<D>(c, m8)), G[c])));
      if constexpr (kVisc) vn[c] = _mm512_mul_pd(vn[c], spread<D>(c, k8));
      _mm512_storeu_pd(a.v + p, vn[c]);
      bmax = _mm512_max_epi64(bmax, abs_bits(vn[c]));
    }
    if (rot) {
      const __m512d j8 = _mm512_loadu_pd(a.ii + 8 * k);
      for (int c = 0; c < A; ++c) {
        const std::size_t p = oa + 8 * static_cast<std::size_t>(c);
        __m512d wn = _mm512_add_pd(_mm512_loadu_pd(a.w0 + p),
                                   _mm512_mul_pd(H2, _mm512_mul_pd(_mm512_loadu_pd(a.tq + p), spread<A>(c, j8))));
        if constexpr (kVisc) wn = _mm512_mul_pd(wn, spread<A>(c, k8));
        _mm512_storeu_pd(a.w + p, wn);
        bmax = _mm512_max_epi64(bmax, abs_bits(wn));
      }
    } else {
      for (int c = 0; c < A; ++c) bmax = _mm512_max_epi64(bmax, abs_bits(_mm512_loadu_pd(a.w + oa + 8 * static_cast<std::size_t>(c))));
    }
    vmax = _mm512_max_epi64(vmax, _mm512_castpd_si512(squared_norms<D>(vn)));
  }
  big = std::max<std::int64_t>(big, lane_max(bmax));
  v2 = std::max<std::int64_t>(v2, lane_max(vmax));
}

/// rk2_of's first pass (to the midpoint) over grains [0, 8 blocks); v2: the largest |v_mid|^2
/// (std::max over the grains: a NaN is passed over).
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void rk2_first_avx512(const StepArrays& a, Real* x0, std::size_t blocks,
                                                            const Real* gpat, Real hh, bool rot, Real& v2) {
  constexpr int A = kAngDim<D>;
  const __m512d H2 = _mm512_set1_pd(hh);
  __m512d G[D];
  for (int c = 0; c < D; ++c) G[c] = _mm512_loadu_pd(gpat + 8 * c);
  __m512d vmax = _mm512_setzero_pd();
  for (std::size_t k = 0; k < blocks; ++k) {
    const std::size_t o = 8 * D * k, oa = 8 * A * k;
    const __m512d m8 = _mm512_loadu_pd(a.im + 8 * k);
    const __m512d e8 = kVisc ? by_material(a.eta, a.mat + 8 * k) : _mm512_setzero_pd();
    __m512d vm[D];
    for (int c = 0; c < D; ++c) {
      const std::size_t p = o + 8 * static_cast<std::size_t>(c);
      const __m512d xs = _mm512_loadu_pd(a.x + p), vs = _mm512_loadu_pd(a.v + p);
      const __m512d rate = rate_v<D, kVisc>(a.f + p, c, m8, e8, vs, G[c]);
      _mm512_storeu_pd(x0 + p, xs);
      _mm512_storeu_pd(a.v0 + p, vs);
      _mm512_storeu_pd(a.x + p, _mm512_add_pd(xs, _mm512_mul_pd(H2, vs)));
      vm[c] = _mm512_add_pd(vs, _mm512_mul_pd(H2, rate));
      _mm512_storeu_pd(a.v + p, vm[c]);
    }
    if (rot) {
      const __m512d j8 = _mm512_loadu_pd(a.ii + 8 * k);
      for (int c = 0; c < A; ++c) {
        const std::size_t p = oa + 8 * static_cast<std::size_t>(c);
        const __m512d ws = _mm512_loadu_pd(a.w + p);
        const __m512d al = rate_w<A, kVisc>(a.tq + p, c, j8, e8, ws);
        _mm512_storeu_pd(a.w0 + p, ws);
        _mm512_storeu_pd(a.w + p, _mm512_add_pd(ws, _mm512_mul_pd(H2, al)));
      }
    }
    vmax = _mm512_max_pd(squared_norms<D>(vm), vmax);  // (a NaN norm: vmax kept)
  }
  v2 = std::max(v2, lane_max(vmax));
}

/// rk2_of's second pass (the full step from the midpoint's rates) over grains [0, 8 blocks),
/// and the new state's maxima (big: x, v and w; v2: |v|^2; d2: |x - x_build|^2, as bits).
template <int D, bool kVisc>
[[gnu::target(GRANULA_AVX512_TARGET)]] void rk2_second_avx512(const StepArrays& a, const Real* x0, std::size_t blocks,
                                                             const Real* gpat, Real h, bool rot, std::int64_t& big,
                                                             std::int64_t& v2, std::int64_t& d2) {
  constexpr int A = kAngDim<D>;
  const __m512d H = _mm512_set1_pd(h);
  __m512d G[D];
  for (int c = 0; c < D; ++c) G[c] = _mm512_loadu_pd(gpat + 8 * c);
  __m512i bmax = _mm512_setzero_si512(), vmax = _mm512_setzero_si512(), dmax = _mm512_setzero_si512();
  for (std::size_t k = 0; k < blocks; ++k) {
    const std::size_t o = 8 * D * k, oa = 8 * A * k;
    const __m512d m8 = _mm512_loadu_pd(a.im + 8 * k);
    const __m512d e8 = kVisc ? by_material(a.eta, a.mat + 8 * k) : _mm512_setzero_pd();
    __m512d vn[D], xn[D];
    for (int c = 0; c < D; ++c) {
      const std::size_t p = o + 8 * static_cast<std::size_t>(c);
      const __m512d vmid = _mm512_loadu_pd(a.v + p);
      const __m512d rate = rate_v<D, kVisc>(a.f + p, c, m8, e8, vmid, G[c]);
      xn[c] = _mm512_add_pd(_mm512_loadu_pd(x0 + p), _mm512_mul_pd(H, vmid));
      vn[c] = _mm512_add_pd(_mm512_loadu_pd(a.v0 + p), _mm512_mul_pd(H, rate));
      _mm512_storeu_pd(a.x + p, xn[c]);
      _mm512_storeu_pd(a.v + p, vn[c]);
      bmax = _mm512_max_epi64(bmax, _mm512_max_epi64(abs_bits(xn[c]), abs_bits(vn[c])));
    }
    if (rot) {
      const __m512d j8 = _mm512_loadu_pd(a.ii + 8 * k);
      for (int c = 0; c < A; ++c) {
        const std::size_t p = oa + 8 * static_cast<std::size_t>(c);
        const __m512d al = rate_w<A, kVisc>(a.tq + p, c, j8, e8, _mm512_loadu_pd(a.w + p));
        const __m512d wn = _mm512_add_pd(_mm512_loadu_pd(a.w0 + p), _mm512_mul_pd(H, al));
        _mm512_storeu_pd(a.w + p, wn);
        bmax = _mm512_max_epi64(bmax, abs_bits(wn));
      }
    } else {
      for (int c = 0; c < A; ++c) bmax = _mm512_max_epi64(bmax, abs_bits(_mm512_loadu_pd(a.w + oa + 8 * static_cast<std::size_t>(c))));
    }
    vmax = _mm512_max_epi64(vmax, _mm512_castpd_si512(squared_norms<D>(vn)));
    if (a.xb) {
      __m512d xb[D], e[D];
      load_build<D>(a.xb + o, xb);
      for (int c = 0; c < D; ++c) e[c] = _mm512_sub_pd(xn[c], xb[c]);
      dmax = _mm512_max_epi64(dmax, _mm512_castpd_si512(squared_norms<D>(e)));
    }
  }
  big = std::max<std::int64_t>(big, lane_max(bmax));
  v2 = std::max<std::int64_t>(v2, lane_max(vmax));
  d2 = std::max<std::int64_t>(d2, lane_max(dmax));
}
#pragma GCC diagnostic pop
#undef GRANULA_V512

/// An array's first double (null where it is empty: tq without rotation).
template <class V>
Real* first(V& a) {
  return a.empty() ? nullptr : a.data()->data();
}

/// scan_pass's terms of one grain (the scalar loops after the last whole eight): |y|'s bits,
/// and |u|^2's.
inline std::int64_t abs_bits(Real y) { return std::bit_cast<std::int64_t>(y) & std::numeric_limits<std::int64_t>::max(); }
template <int D>
inline std::int64_t norm2_bits(const Vec<D>& u) {
  Real q = u(0) * u(0) + u(1) * u(1);
  if constexpr (D == 3) q = q + u(2) * u(2);
  return std::bit_cast<std::int64_t>(q);
}

/// The AVX-512 passes' state over one step (rk2_of, verlet_of): whether they run (on), the
/// arrays, gravity's patterns, the grains they take (8 blocks; the scalar loops take the rest,
/// from start) and the maxima so far, with the scalar loops' grains added one at a time.
template <int D>
struct FastStep {
  bool on = false;
  bool built = false;  ///< x_build is of this store (the displacement is formed)
  std::size_t blocks = 0, start = 0;
  std::int64_t big = 0, vm = 0, dm = 0;
  Real gpat[8 * D] = {};
  StepArrays arr{};
  FastStep(particles::Store<D>& s, const BodyTerms<D>& b, bool can, const StepMaxima* maxima) {
    const std::size_t n = s.n_owned;
    on = can && maxima && n > 0 && contact::simd_isa() == contact::SimdIsa::Avx512;
    built = s.x_build.size() == n;
    if (!on) return;
    for (int q = 0; q < 8 * D; ++q) gpat[q] = b.gravity(q % D);
    arr = StepArrays{s.x.data()->data(), s.v.data()->data(), s.w.data()->data(), s.v0.data()->data(),
                     b.rotation ? s.w0.data()->data() : nullptr, s.f.data()->data(), first(s.tq),
                     s.inv_mass.data(), s.inv_inertia.data(), s.material.data(), b.eta.data(), nullptr,
                     built ? s.x_build.data()->data() : nullptr};
    blocks = n / 8;
    start = 8 * blocks;
  }
  /// After a force evaluation (it may have grown f and tq).
  void reload(particles::Store<D>& s) {
    arr.f = s.f.data()->data();
    arr.tq = first(s.tq);
  }
  /// Grain i of the scalar loops: its x's terms, its v's and w's.
  void add_x(const particles::Store<D>& s, std::size_t i) {
    for (int c = 0; c < D; ++c) big = std::max(big, abs_bits(s.x[i](c)));
    if (built) dm = std::max(dm, norm2_bits<D>(s.x[i] - s.x_build[i].template cast<Real>()));
  }
  void add_vw(const particles::Store<D>& s, std::size_t i) {
    for (int c = 0; c < D; ++c) big = std::max(big, abs_bits(s.v[i](c)));
    for (int c = 0; c < kAngDim<D>; ++c) big = std::max(big, abs_bits(s.w[i](c)));
    vm = std::max(vm, norm2_bits<D>(s.v[i]));
  }
  void finish(StepMaxima* maxima) const {
    if (on)
      *maxima = StepMaxima{true, built, static_cast<std::uint64_t>(big), static_cast<std::uint64_t>(vm),
                           static_cast<std::uint64_t>(dm)};
  }
};

/// The midpoint rule; with ec, also the scaled max-norm difference to the Euler step
/// y0 + h f(y0) it contains: x: h (v_mid - v0), v: h (a_mid - a0), r w: r h (al_mid - al0).
/// kEc: with the error estimate (ec non-null); kClumps: with rigid bodies (b.bodies). Built
/// for each, so that the fixed step without clumps carries no test of either per grain.
template <int D, bool kEc, bool kClumps, bool kVisc>
Real rk2_of(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, const ErrorControl* ec,
            StepMaxima* maxima) {
  const std::size_t n = s.n_owned;
  s.x0.resize(s.size());  // ghosts too: their positions at t (Rhs::forces, step matching)
  s.v0.resize(n);
  s.w0.resize(n);
  if constexpr (kEc) {
    s.sum_v.resize(n);
    s.sum_w.resize(n);
  }
  // (members of rigid clumps follow their body: kClumps)
  const bool rot = b.rotation;
  const Real hh = 0.5 * h;
  rhs.forces(t);
  Real v2 = 0;  // the largest |v_mid|^2 (ForceCall::v2_owned)
  // The AVX-512 passes (fixed step, without clumps), which also form the new state's maxima.
  FastStep<D> fs(s, b, !kEc && !kClumps, maxima);
  if (fs.blocks > 0) rk2_first_avx512<D, kVisc>(fs.arr, s.x0.data()->data(), fs.blocks, fs.gpat, hh, rot, v2);
  const std::size_t start = fs.start;  // the first grain of the scalar loops
  {
    const View<D, kVisc> d(s, b);
    for (std::size_t i = start; i < n; ++i) {
      d.x0[i] = d.x[i];  // clump members too: their positions at t (Rhs::forces, step matching)
      if constexpr (kClumps)
        if (s.clump[i] >= 0) continue;
      const Vec<D> a = d.dv(i);
      if constexpr (kEc) d.sum_v[i] = a;
      d.v0[i] = d.v[i];
      d.x[i] = d.x0[i] + hh * d.v0[i];
      d.v[i] = d.v0[i] + hh * a;
      if constexpr (!kClumps) v2 = std::max(v2, d.v[i].squaredNorm());  // (not passed with bodies)
      if (rot) {
        const Ang<D> al = d.dw(i);
        if constexpr (kEc) d.sum_w[i] = al;
        d.w0[i] = d.w[i];
        d.w[i] = d.w0[i] + hh * al;
      }
    }
  }
  if constexpr (kClumps) b.bodies->rk2_half(s, b, h);
  for (std::size_t g = n; g < s.size(); ++g) s.x0[g] = s.x[g];  // the ghosts at t too, as their owners' x0
  // (with rigid bodies, their members' v are set after the loop: not known)
  rhs.forces(t + 0.5 * h, ForceCall{h, kClumps ? -1 : v2});
  const View<D, kVisc> d(s, b);
  Real err = 0;
  if (fs.blocks > 0) {
    fs.reload(s);
    rk2_second_avx512<D, kVisc>(fs.arr, s.x0.data()->data(), fs.blocks, fs.gpat, h, rot, fs.big, fs.vm, fs.dm);
  }
  for (std::size_t i = start; i < n; ++i) {
    if constexpr (kClumps)
      if (s.clump[i] >= 0) continue;
    const Vec<D> a = d.dv(i);
    if constexpr (kEc) {
      const Vec<D> ex = h * (d.v[i] - d.v0[i]), ev = h * (a - d.sum_v[i]);
      for (int c = 0; c < D; ++c) {
        const Real xn = d.x0[i](c) + h * d.v[i](c), vn = d.v0[i](c) + h * a(c);
        const Real sx = ec->atol + ec->rtol * std::max(std::abs(d.x0[i](c)), std::abs(xn));
        const Real sv = ec->atol + ec->rtol * std::max(std::abs(d.v0[i](c)), std::abs(vn));
        err = std::max({err, std::abs(ex(c)) / sx, std::abs(ev(c)) / sv});
      }
    }
    d.x[i] = d.x0[i] + h * d.v[i];
    d.v[i] = d.v0[i] + h * a;
    if (rot) {
      const Ang<D> al = d.dw(i);
      if constexpr (kEc) {
        const Real r = s.radius[i];
        const Ang<D> ew = (r * h) * (al - d.sum_w[i]);
        for (int c = 0; c < kAngDim<D>; ++c) {
          const Real sw = ec->atol + ec->rtol * r * std::max(std::abs(d.w0[i](c)), std::abs(d.w0[i](c) + h * al(c)));
          err = std::max(err, std::abs(ew(c)) / sw);
        }
      }
      d.w[i] = d.w0[i] + h * al;
    }
    // A non-finite state must never pass as a small error.
    if (kEc && !(d.x[i].allFinite() && d.v[i].allFinite())) err = std::numeric_limits<Real>::infinity();
    if (fs.on) {
      fs.add_x(s, i);
      fs.add_vw(s, i);
    }
  }
  fs.finish(maxima);
  if constexpr (kClumps) err = std::max(err, b.bodies->rk2_full(s, b, h, ec));
  return err;
}

/// Does any material have a viscosity (View's kVisc)?
template <int D>
bool viscous(const BodyTerms<D>& b) {
  return std::any_of(b.eta.begin(), b.eta.end(), [](Real e) { return e != 0; });
}

template <int D>
Real rk2(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, const ErrorControl* ec = nullptr,
         StepMaxima* maxima = nullptr) {
  if (b.bodies) return ec ? rk2_of<D, true, true, true>(s, rhs, b, t, h, ec, maxima) : rk2_of<D, false, true, true>(s, rhs, b, t, h, ec, maxima);
  if (viscous(b)) return ec ? rk2_of<D, true, false, true>(s, rhs, b, t, h, ec, maxima) : rk2_of<D, false, false, true>(s, rhs, b, t, h, ec, maxima);
  return ec ? rk2_of<D, true, false, false>(s, rhs, b, t, h, ec, maxima) : rk2_of<D, false, false, false>(s, rhs, b, t, h, ec, maxima);
}

/// Velocity Verlet. The artificial viscosity is linear in the velocity, so the second half
/// kick treats it implicitly (trapezoidal): the decay exp(-eta t) is then second order too.
/// Velocity-dependent contact forces (dashpot, friction) see the velocity predicted at the
/// new time, v_{n+1/2} + (h/2) a_n (second order; the half-step velocity alone, as most DEM
/// codes use, lags by h/2 and makes the dashpot's restitution first order). Members of
/// rigid clumps see their body's half-step velocity.
template <int D, bool kClumps, bool kVisc>
void verlet_of(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, StepMaxima* maxima) {
  const std::size_t n = s.n_owned;
  s.v0.resize(n);
  if (b.rotation) s.w0.resize(n);
  const bool rot = b.rotation;
  const Real hh = 0.5 * h;
  Real v2 = 0;  // the largest |predicted v|^2 (ForceCall::v2_owned)
  // The AVX-512 passes (without clumps), which also form the state's maxima; w0 is written
  // only with rotation, so without it w stays as it is.
  FastStep<D> fs(s, b, !kClumps, maxima);
  if (fs.blocks > 0) verlet_first_avx512<D, kVisc>(fs.arr, fs.blocks, fs.gpat, hh, h, rot, v2, fs.big, fs.dm);
  const std::size_t start = fs.start;  // the first grain of the scalar loops
  {
    const View<D, kVisc> d(s, b);
    for (std::size_t i = start; i < n; ++i) {
      if constexpr (kClumps)
        if (s.clump[i] >= 0) continue;
      const Vec<D> a = hh * d.dv(i);
      d.v0[i] = d.v[i] + a;  // v_{n+1/2}
      d.v[i] = d.v0[i] + a;  // predicted v_{n+1}, for the forces only
      if constexpr (!kClumps) v2 = std::max(v2, d.v[i].squaredNorm());  // (not passed with bodies)
      if (rot) {
        const Ang<D> al = hh * d.dw(i);
        d.w0[i] = d.w[i] + al;
        d.w[i] = d.w0[i] + al;
      }
      d.x[i] += h * d.v0[i];
      if (fs.on) fs.add_x(s, i);
    }
  }
  if constexpr (kClumps) b.bodies->verlet_drift(s, b, h);
  rhs.forces(t + h, ForceCall{h, kClumps ? -1 : v2});
  if constexpr (kClumps) b.bodies->verlet_kick(s, b, h);
  // The implicit damping factor per material (the same bits as per grain, one division
  // each); the scratch keeps its capacity, so no step after the first allocates.
  static thread_local std::vector<Real> damp_of;
  damp_of.resize(b.eta.size());
  for (std::size_t m = 0; m < b.eta.size(); ++m) damp_of[m] = 1 / (1 + 0.5 * h * b.eta[m]);
  const View<D, kVisc> d(s, b);
  const Real* damp = damp_of.data();
  if (fs.blocks > 0) {
    fs.reload(s);
    fs.arr.damp = damp;
    verlet_second_avx512<D, kVisc>(fs.arr, fs.blocks, fs.gpat, hh, rot, fs.big, fs.vm);
  }
  for (std::size_t i = start; i < n; ++i) {
    if constexpr (kClumps)
      if (s.clump[i] >= 0) continue;
    if constexpr (kVisc) {
      const Real k = damp[d.mat[i]];
      d.v[i] = (d.v0[i] + hh * (d.f[i] * d.im[i] + d.g)) * k;
      if (rot) d.w[i] = (d.w0[i] + hh * (d.tq[i] * d.ii[i])) * k;
    } else {  // (the factor is 1 exactly)
      d.v[i] = d.v0[i] + hh * (d.f[i] * d.im[i] + d.g);
      if (rot) d.w[i] = d.w0[i] + hh * (d.tq[i] * d.ii[i]);
    }
    if (fs.on) fs.add_vw(s, i);
  }
  fs.finish(maxima);
}

template <int D>
void verlet(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h, StepMaxima* maxima) {
  if (b.bodies) verlet_of<D, true, true>(s, rhs, b, t, h, maxima);
  else if (viscous(b)) verlet_of<D, false, true>(s, rhs, b, t, h, maxima);
  else verlet_of<D, false, false>(s, rhs, b, t, h, maxima);
}

template <int D>
void rk4(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real h) {
  const std::size_t n = s.n_owned;
  s.x0.resize(n);
  s.v0.resize(n);
  s.w0.resize(n);
  s.sum_x.resize(n);
  s.sum_v.resize(n);
  s.sum_w.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    s.x0[i] = s.x[i];
    s.v0[i] = s.v[i];
    s.w0[i] = s.w[i];
  }
  const Real c[4] = {0.5 * h, 0.5 * h, h, 0};
  const Real wgt[4] = {1, 2, 2, 1};
  const Real ts[4] = {t, t + 0.5 * h, t + 0.5 * h, t + h};
  const bool clumps = b.bodies != nullptr;
  for (int k = 0; k < 4; ++k) {
    rhs.forces(ts[k]);
    if (clumps) b.bodies->rk4_stage(s, b, k, h);
    const View<D> d(s, b);  // (after the evaluation: it may grow f and tq)
    for (std::size_t i = 0; i < n; ++i) {
      if (clumps && s.clump[i] >= 0) continue;
      const Vec<D> kx = s.v[i];
      const Vec<D> kv = d.dv(i);
      if (k == 0) {
        s.sum_x[i] = kx;
        s.sum_v[i] = kv;
      } else {
        s.sum_x[i] += wgt[k] * kx;
        s.sum_v[i] += wgt[k] * kv;
      }
      Ang<D> kw = Ang<D>::Zero();
      if (b.rotation) {
        kw = d.dw(i);
        if (k == 0) s.sum_w[i] = kw; else s.sum_w[i] += wgt[k] * kw;
      }
      if (k < 3) {
        s.x[i] = s.x0[i] + c[k] * kx;
        s.v[i] = s.v0[i] + c[k] * kv;
        if (b.rotation) s.w[i] = s.w0[i] + c[k] * kw;
      } else {
        s.x[i] = s.x0[i] + (h / 6) * s.sum_x[i];
        s.v[i] = s.v0[i] + (h / 6) * s.sum_v[i];
        if (b.rotation) s.w[i] = s.w0[i] + (h / 6) * s.sum_w[i];
      }
    }
  }
}

}  // namespace

template <int D>
void step(Scheme scheme, particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt,
          StepMaxima* maxima) {
  if (maxima) *maxima = StepMaxima{};
  switch (scheme) {
    case Scheme::RK2: rk2(s, rhs, b, t, dt, nullptr, maxima); break;
    case Scheme::RK2Adaptive: rk2(s, rhs, b, t, dt); break;
    case Scheme::Verlet: verlet(s, rhs, b, t, dt, maxima); break;
    case Scheme::RK4: rk4(s, rhs, b, t, dt); break;
  }
}

template <int D>
void prime(Scheme scheme, Rhs<D>& rhs, Real t) {
  if (scheme == Scheme::Verlet) rhs.forces(t);
}

template <int D>
Real rk2_embedded(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt,
                  const ErrorControl& ec) {
  return rk2(s, rhs, b, t, dt, &ec);
}

template <int D>
void restore(particles::Store<D>& s, const BodyTerms<D>& b) {
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (b.bodies && s.clump[i] >= 0) continue;
    s.x[i] = s.x0[i];
    s.v[i] = s.v0[i];
    if (b.rotation) s.w[i] = s.w0[i];
  }
  if (b.bodies) b.bodies->restore(s);
}

template Real rk2_embedded<2>(particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real, const ErrorControl&);
template Real rk2_embedded<3>(particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real, const ErrorControl&);
template void restore<2>(particles::Store<2>&, const BodyTerms<2>&);
template void restore<3>(particles::Store<3>&, const BodyTerms<3>&);
template void step<2>(Scheme, particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real, StepMaxima*);
template void step<3>(Scheme, particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real, StepMaxima*);
template void prime<2>(Scheme, Rhs<2>&, Real);
template void prime<3>(Scheme, Rhs<3>&, Real);

}  // namespace granula::integrate
