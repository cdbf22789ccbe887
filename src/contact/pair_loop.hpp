// The contact loop's pair pass (private to the contact module): every pair of the half list
// once. Candidates (closed, or within the onset reach) are gathered into blocks (pair_block.hpp),
// evaluated a block at a time (law_point in lanes), and each contact's force and moment added at
// once to both of its grains' order-free sums (fixed_sum.hpp; a ghost's sums are not read),
// which end as the owned grains' forces and torques in f and tq.
#pragma once
#include <immintrin.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <vector>

#include "granula/contact/pair_block.hpp"
#include "granula/core/simd.hpp"
#include "onset.hpp"
#include "pair_constants.hpp"

namespace granula::contact {
namespace {

template <int D, class Law>
class PairLoop {
 public:
  using Constants = PairConstants<D, Law>;
  /// A fixed-point sum (FixedSum) kept in the place of a double of f or tq.
  using Sum = std::uint64_t __attribute__((may_alias));
  /// Terms a contact adds to a grain: the force, and with friction the moment.
  static constexpr int kTerms = D + (Law::friction::enabled ? kAngDim<D> : 0);

  /// The pair pass: f and tq (grown to the store's size, owned and ghosts) end with each owned
  /// grain's pair force and torque; bad gets the owned grains with a term out of range.
  [[gnu::hot]] void run(const Law& law, simd::Isa isa, const Constants& pc, const ForceInput<D>& in,
                        const Window<D>& win, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq, ForceStats& st,
                        std::vector<std::uint32_t>& bad) const {
    const auto& s = *in.store;
    // The sums live in f and tq themselves (owned and ghosts; a ghost's are not read and end
    // zero): D and A 64-bit integers in the place of D and A doubles, turned into the doubles
    // at the end (to_doubles), grain by grain.
    if (f.size() < s.size()) f.resize(s.size());
    if (kRot && tq.size() < s.size()) tq.resize(s.size());
    std::fill(f.begin(), f.begin() + static_cast<long>(s.size()), Vec<D>::Zero());  // (0.0: all bits zero)
    if constexpr (kRot) std::fill(tq.begin(), tq.begin() + static_cast<long>(s.size()), Ang<D>::Zero());
    static_assert(sizeof(Vec<D>) == D * sizeof(Sum) && sizeof(Ang<D>) == kAngDim<D> * sizeof(Sum));
    const bool hat = win.hat;
    // One unit and nothing to add to the law's forces (no exact onset impulse, no hat): the
    // block rounds its terms itself (no pass over its forces and moments to round them).
    // 3D only (block_round_fn): in 2D (three terms a pair) the fused loop ran 8-19 % slower
    // in wall time on the trays (Zen 1, AVX2) for 1 % fewer instructions, and the separate
    // pass stays.
    Pass p{law,
           isa,
           pc,
           in,
           st,
           bad,
           reinterpret_cast<Sum*>(f.data()),
           kRot ? reinterpret_cast<Sum*>(tq.data()) : nullptr,
           win.hw,
           win.reach,
           win.x0,
           hat,
           D == 3 && !win.x0 && !hat && !pc.two,
           block_fn(isa, win.resolve, win.x0 != nullptr || hat, in.v_half != nullptr),
           block_round_fn(isa, win.resolve, in.v_half != nullptr)};
    fill_constant_lanes(p);
    const bool entry = !pc.c_pair.empty() || !pc.k_pair.empty() || in.history || in.history_read;
    int m;
    if (entry) {
      m = pc.r_one > 0 ? candidates<true, true>(p) : candidates<true, false>(p);
    } else {
      m = pc.r_one > 0 ? candidates<false, true>(p) : candidates<false, false>(p);
    }
    if (m > 0) flush(p, m);
    to_doubles(isa, pc, s, f, tq);
  }

 private:
  static constexpr bool kRot = Law::friction::enabled;
  static constexpr bool kDamp = Law::dashpot::enabled;
  static constexpr bool kSpring = Law::friction::spring;
  static constexpr int kXi = D == 3 ? 3 : 1;  ///< a spring's components (2D: along t)
  using BlockFn = void (*)(const Law&, PairBlock<D>&, int, Real);
  using BlockRoundFn = bool (*)(const Law&, PairBlock<D>&, int, Real, Real, std::size_t, ForceStats&);

  /// One evaluation's constants and outputs, shared by its blocks.
  struct Pass {
    const Law& law;
    simd::Isa isa;
    const Constants& pc;
    const ForceInput<D>& in;
    ForceStats& st;
    std::vector<std::uint32_t>& bad;
    Sum* fs;  ///< the force sums (in f)
    Sum* ts;  ///< the moment sums (in tq; with friction)
    Real hw;
    Real reach;
    const Vec<D>* x0;  ///< the exact onset impulse (ForceInput::x0)
    bool hat;          ///< the Stormer hat (ForceInput::hat)
    bool fused;        ///< the block rounds its own terms (block_round_fn)
    BlockFn eval;
    BlockRoundFn eval_round;
  };

  /// The lanes that hold one value for the whole evaluation: one dashpot coefficient, one
  /// material's stiffness (step matching overwrites it per flush) and friction, one radius.
  void fill_constant_lanes(const Pass& p) const {
    PairBlock<D>& b = block_;
    const Constants& pc = p.pc;
    if constexpr (kDamp) {
      if (pc.c_pair.empty())
        for (int q = 0; q < PairBlock<D>::kSize; ++q) b.cd[q] = pc.c_one;
    }
    if (p.in.pairs->size() == 1) {
      const particles::PairParams p0 = (*p.in.pairs)(0, 0);
      const Real k = pc.k_one > 0 ? pc.k_one : p0.k;  // (Hertz from E and nu: kr sqrt(R*))
      for (int q = 0; q < PairBlock<D>::kSize; ++q) {
        b.k[q] = k;
        b.mu[q] = p0.mu;
        if constexpr (kSpring) b.ktr[q] = p0.kt_ratio;
      }
    }
    if constexpr (kSpring) b.tau = p.in.history_offset;
    if (pc.r_one > 0)
      for (int q = 0; q < PairBlock<D>::kSize; ++q) b.ri[q] = b.rj[q] = pc.r_one;
  }

  /// The candidate test without a branch (it is taken or not at random): every half entry's
  /// grains and geometry are written into the block's next lane, which only a candidate keeps
  /// (m += 1); the kinematics of the lanes kept are gathered when the block is full (flush).
  /// kEntry: the entry's index too (a per-pair array is read: c_pair, k_pair, the history).
  /// kOne: one radius (r_one). Returns the lanes left for the last flush.
  template <bool kEntry, bool kOne>
  [[gnu::hot]] int candidates(const Pass& p) const {
    PairBlock<D>& b = block_;
    const auto& s = *p.in.store;
    const Real r1 = p.pc.r_one;
    const Real rs1 = r1 + r1;
    const Real reach = p.reach;
    // Locals that flush does not see: the loop keeps them (and the lane count) in registers.
    const std::uint32_t* const __restrict off = p.in.list->offsets().data();
    const std::uint32_t* const __restrict hj = p.in.list->partners().data();
    const Vec<D>* const __restrict x = s.x.data();
    const Real* const __restrict rr = s.radius.data();
    const std::uint32_t n = p.pc.entries > 0 ? static_cast<std::uint32_t>(s.n_owned) : 0;
    std::ptrdiff_t mm = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      const Vec<D> xi = x[i];
      const Real ri = kOne ? r1 : rr[i];
      for (std::uint32_t h = off[i], e = off[i + 1]; h < e; ++h) {
        const std::uint32_t j = hj[h];
        const Vec<D> d = x[j] - xi;
        const Real rs = kOne ? rs1 : ri + rr[j];
        const Real R2 = d.squaredNorm();
        // Closed (R2 < rs^2), or within the onset reach (R2 < lim^2): since reach >= 0
        // (0 without the window), lim >= rs and lim^2 >= rs^2 (rounding is monotonic), so the
        // one test R2 < lim^2 is both (and a NaN is kept, as by both).
        const Real lim = rs + reach;
        const bool skip = R2 >= lim * lim;
        if constexpr (kEntry) b.h[mm] = static_cast<std::uint32_t>(h);
        b.i[mm] = i;
        b.j[mm] = j;
        b.r2[mm] = R2;
        for (int c = 0; c < D; ++c) b.d[c][mm] = d(c);
        mm += !skip;
        if (mm == PairBlock<D>::kSize) [[unlikely]] {
          flush(p, static_cast<int>(mm));
          mm = 0;
        }
      }
    }
    return static_cast<int>(mm);
  }

  /// The candidates' kinematics and parameters; kOne: one radius (a constant), else each
  /// grain's.
  template <bool kOne>
  [[gnu::hot]] void gather(const Pass& p, int m) const {
    PairBlock<D>& b = block_;
    const auto& s = *p.in.store;
    const auto& pairs = *p.in.pairs;
    const bool single = pairs.size() == 1;
    const Real r1 = p.pc.r_one;
    // Raw pointers: the block's stores may not alias the grains' arrays.
    const Vec<D>* __restrict V = s.v.data();
    const Ang<D>* __restrict W = kSpring && p.in.w_half ? p.in.w_half : s.w.data();
    [[maybe_unused]] const Vec<D>* __restrict VH = kSpring ? p.in.v_half : nullptr;
    const Real* __restrict rad = s.radius.data();
    const int* __restrict mat = s.material.data();
    const Real* __restrict TU = p.pc.two ? p.pc.to_units_mat.data() : nullptr;
    [[maybe_unused]] const Real* __restrict IM = s.inv_mass.data();
    [[maybe_unused]] const Real* __restrict II = s.inv_inertia.data();
    [[maybe_unused]] const Real step = p.in.step;
    for (int q = 0; q < m; ++q) {
      const std::uint32_t i = b.i[q], j = b.j[q];  // (the candidate test wrote them)
      const Real ri = kOne ? r1 : rad[i], rj = kOne ? r1 : rad[j];
      if constexpr (!kOne) {
        b.ri[q] = ri;
        b.rj[q] = rj;
      }
      for (int c = 0; c < D; ++c) b.dv[c][q] = V[i](c) - V[j](c);
      // The spins as the law uses them: r_i w_i + r_j w_j (laws.hpp: the same bits); a spring's
      // slip is all they enter, so with Verlet's half-step velocities (ForceInput::v_half) its
      // spins are those, and hv the centres' (the block's half).
      if constexpr (kRot)
        for (int c = 0; c < kAngDim<D>; ++c) b.sp[c][q] = ri * W[i](c) + rj * W[j](c);
      if constexpr (Law::friction::capped)  // h / m_t, 1 / m_t = 1 / m_i + 1 / m_j + r_i^2 / J_i + r_j^2 / J_j
        b.st[q] = step * ((IM[i] + IM[j]) + (ri * ri * II[i] + rj * rj * II[j]));
      if (TU) {
        b.ui[q] = TU[mat[i]];
        b.uj[q] = TU[mat[j]];
      }
      if (!single) {
        const particles::PairParams& pp = pairs(mat[i], mat[j]);
        b.k[q] = pp.k;
        b.mu[q] = pp.mu;
        if constexpr (kSpring) b.ktr[q] = pp.kt_ratio;
      }
    }
    if constexpr (kSpring)
      if (VH)
        for (int q = 0; q < m; ++q)
          for (int c = 0; c < D; ++c) b.hv[c][q] = VH[b.i[q]](c) - VH[b.j[q]](c);
    if constexpr (kSpring) {  // the committed displacements (none: a fresh start)
      const ContactHistory* H = p.in.history_read;
      const Real* xs = H ? H->committed() : nullptr;
      const auto w = static_cast<std::size_t>(H ? H->width() : 0);
      for (int q = 0; q < m; ++q)
        for (int c = 0; c < kXi; ++c) b.xi[c][q] = xs ? xs[b.h[q] * w + c] : Real(0);
    }
  }

  /// A full block (or the last): gathered, evaluated, its onset policy applied, its terms
  /// rounded and scattered into both grains' sums.
  [[gnu::hot]] void flush(const Pass& p, int m) const {
    PairBlock<D>& b = block_;
    const Constants& pc = p.pc;
    const Real to_units = 1 / pc.unit;  // (powers of two)
    const std::size_t n_owned = p.in.store->n_owned;
    if (pc.r_one > 0)
      gather<true>(p, m);
    else
      gather<false>(p, m);
    if (!pc.k_pair.empty()) [[unlikely]]  // step matching: each pair's own stiffness
      for (int q = 0; q < m; ++q) b.k[q] = pc.k_pair[b.h[q]];
    if constexpr (kDamp) {
      if (!pc.c_pair.empty())
        for (int q = 0; q < m; ++q) b.cd[q] = pc.c_pair[b.h[q]];
    }
    if (p.fused) {
      // The law with its terms rounded as it forms them, and the lane statistics.
      if (!p.eval_round(p.law, b, m, p.hw, to_units, n_owned, p.st)) [[unlikely]] {
        p.eval(p.law, b, m, p.hw);  // (the forces and moments, to find the lane)
        flag_out_of_range(p, m, to_units);
      }
    } else {
      p.eval(p.law, b, m, p.hw);
      if (p.x0) exact_onset(p, m);
      if (p.hat) [[unlikely]]
        hat_onset(p, m);
      // The terms in units, rounded (FixedSum), lanes side by side, and the block's contact
      // statistics; a lane out of range (or not finite: a blow-up) is found and its grains'
      // forces made NaN (ForceLoop::compute).
      if (!simd::call<RoundKernel>(p.isa, b, m, to_units, pc.two, n_owned, p.st)) [[unlikely]]
        flag_out_of_range(p, m, to_units);
    }
    if (p.in.history) [[unlikely]] {
      if constexpr (kSpring)
        record_pair_spring<D>(b, m, *p.in.history, p.in.history_weight, p.in.history_last, 2 * p.hw, p.in.history_span,
                              kDamp, p.isa, p.in.history_read == p.in.history);
      else
        record_history(b, m, *p.in.history, p.in.history_weight, p.in.history_last);
    }
    if (pc.two)
      scatter<true>(b, m, p.fs, p.ts);
    else
      scatter<false>(b, m, p.fs, p.ts);
  }

  /// The block's terms into both grains' sums, every lane without a branch (a lane not acting
  /// adds its zeros). kTwo: j's terms are in qg (its material's unit), else the pair's (qf).
  template <bool kTwo>
  [[gnu::hot]] static void scatter(const PairBlock<D>& b, int lanes, Sum* const fs, Sum* const ts) {
    // The lane count and the sums' base pointers are arguments: a store through a Sum may
    // alias anything, so values reached through memory would be reloaded after each.
    for (int q = 0; q < lanes; ++q) {
      const std::uint32_t i = b.i[q], j = b.j[q];
      // Every load before the first store (the same reason).
      std::uint64_t t[kTerms], g[kTerms];
      for (int c = 0; c < kTerms; ++c) t[c] = b.qf[c][q];
      for (int c = 0; c < kTerms; ++c) g[c] = kTwo ? b.qg[c][q] : t[c];  // j's terms
      Sum* __restrict fi = fs + std::size_t{D} * i;
      Sum* __restrict fj = fs + std::size_t{D} * j;
      for (int c = 0; c < D; ++c) {  // the force: + on i, - on j
        fi[c] += t[c];
        fj[c] -= g[c];
      }
      if constexpr (kRot) {  // the moment: the same on both (torque = own radius x it)
        Sum* __restrict ti = ts + std::size_t{kAngDim<D>} * i;
        Sum* __restrict tj = ts + std::size_t{kAngDim<D>} * j;
        for (int c = 0; c < kAngDim<D>; ++c) {
          ti[c] += t[D + c];
          tj[c] += g[D + c];
        }
      }
    }
  }

  /// Each owned grain's sums as its force and torque, in place (the doubles take the sums'
  /// place; each is written from its own sum's value). With one unit (and, for the torques,
  /// one radius) and AVX-512, as flat arrays 8 an instruction (sums_to_doubles_avx512: the
  /// same conversion and products).
  [[gnu::hot]] static void to_doubles(simd::Isa isa, const Constants& pc, const particles::Store<D>& s,
                                      AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq) {
    Sum* const FS = reinterpret_cast<Sum*>(f.data());
    Sum* const TS = kRot ? reinterpret_cast<Sum*>(tq.data()) : nullptr;
    const std::size_t n_owned = s.n_owned;
    const bool flat_f = !pc.two && isa == simd::Isa::Avx512;
    const bool flat_t = flat_f && pc.r_one > 0;
    if (flat_f) sums_to_doubles_avx512(FS, std::size_t{D} * n_owned, pc.unit, 1);
    if (kRot && flat_t) sums_to_doubles_avx512(TS, std::size_t{kAngDim<D>} * n_owned, pc.unit, pc.r_one);
    if (flat_f && (!kRot || flat_t)) return;
    for (std::size_t i = 0; i < n_owned; ++i) {
      const Real ui = pc.unit_mat[s.material[i]];
      if (!flat_f) {
        Vec<D> fi;
        for (int c = 0; c < D; ++c) fi(c) = FixedSum::value(FS[std::size_t{D} * i + c], ui);
        f[i] = fi;
      }
      if constexpr (kRot) {
        if (!flat_t) {
          const Real ri = s.radius[i];
          Ang<D> ti;
          for (int c = 0; c < kAngDim<D>; ++c) ti(c) = ri * FixedSum::value(TS[std::size_t{kAngDim<D>} * i + c], ui);
          tq[i] = ti;
        }
      }
    }
  }

  /// n sums in place as doubles, scale x FixedSum::value(sum, unit) (a force: scale 1, exact;
  /// a torque: the grain's radius), with AVX-512: 8 sums an instruction (the packed int64 ->
  /// double conversion rounds as the scalar one, to nearest), the rest one at a time.
  [[gnu::target(GRANULA_AVX512_TARGET)]] static void sums_to_doubles_avx512(Sum* s, std::size_t n, Real unit,
                                                                            Real scale) {
    const __m512d vu = _mm512_set1_pd(unit), vs = _mm512_set1_pd(scale);
    std::size_t k = 0;
    for (; k + 8 <= n; k += 8)
      _mm512_storeu_pd(reinterpret_cast<Real*>(s + k),
                       _mm512_mul_pd(vs, _mm512_mul_pd(_mm512_cvtepi64_pd(_mm512_loadu_si512(s + k)), vu)));
    for (; k < n; ++k) {
      const Real z = scale * FixedSum::value(s[k], unit);
      std::memcpy(s + k, &z, sizeof z);
    }
  }

  /// ForceInput::x0: the lanes whose window is only partly in contact take the dashpot's
  /// impulse from their overlaps at the step's start (x0) and end (x0 + h v, as the midpoint
  /// step moves them): the block's phi * c * rate is replaced by c (delta+_end - delta+_start) / h
  /// along the normal. Only the linear law's constant coefficient (step matching).
  /// The same bits from either side of the pair (n and the velocity difference change sign,
  /// the overlaps and the rate do not), so the pair's force stays antisymmetric.
  void exact_onset(const Pass& p, int m) const {
    PairBlock<D>& b = block_;
    const Vec<D>* V = p.in.store->v.data();
    const Vec<D>* X0 = p.x0;
    const Real h = 2 * p.hw;
    for (int q = 0; q < m; ++q) {
      const std::uint32_t i = b.i[q], j = b.j[q];
      const Real rs = b.ri[q] + b.rj[q];
      const Vec<D> d0 = X0[j] - X0[i], d1 = (X0[j] + h * V[j]) - (X0[i] + h * V[i]);
      // In contact at both ends of the step and over the whole window by the block's linear
      // test: the step is a bulk step (the matched map), left as it is. Else the contact
      // starts or ends inside the step, whatever the linear test said. (Squared distances
      // first: most lanes are bulk steps, and the square roots are only for the others.)
      const Real q0 = d0.squaredNorm(), q1 = d1.squaredNorm(), rs2 = rs * rs;
      const bool acting = b.act[q] != 0;
      if (!onset::onset_step(acting, b.part[q] != 0, q0 < rs2, q1 < rs2)) continue;
      const Real da = rs - std::sqrt(q0), db = rs - std::sqrt(q1);
      const Vec<D> n = lane_normal(p.law, b, q);
      if (!acting) {
        // In contact at one end of the step although the block's linear test from the
        // midpoint misses it (the overlap is <= 0 there: no spring, no friction): only the
        // dashpot's impulse, as a lane of its own.
        const Real fn = onset::onset_dfn(b.cd[q], da, db, h, 0);
        for (int c = 0; c < D; ++c) b.f[c][q] = fn * n(c);
        for (int c = 0; c < PairBlock<D>::A; ++c) b.m[c][q] = 0;
        b.act[q] = 1;
        continue;
      }
      const Real corr = onset::onset_dfn(b.cd[q], da, db, h, b.phi[q] * b.rate[q]);  // along n, on i
      for (int c = 0; c < D; ++c) b.f[c][q] += corr * n(c);
    }
  }

  /// ForceInput::hat: hat_dfn on the block's acting lanes that are partly in contact over the
  /// hat or may have started within 2 h (the rest are bulk steps, left as they are). The same
  /// bits from either side of the pair (n and the velocity difference change sign; the
  /// overlap, the rate and im_i + im_j do not).
  void hat_onset(const Pass& p, int m) const {
    PairBlock<D>& b = block_;
    const Real* IM = p.in.store->inv_mass.data();
    const Id* CL = p.in.store->with_clumps ? p.in.store->clump.data() : nullptr;  // (no clumps: none)
    // The lanes (PairBlock::fix, set by the block without branches), gathered without them.
    int idx[PairBlock<D>::kSize];
    int nfix = 0;
    for (int q = 0; q < m; ++q) {
      idx[nfix] = q;
      nfix += b.fix[q] != 0;
    }
    for (int k = 0; k < nfix; ++k) {
      const int q = idx[k];
      const std::uint32_t i = b.i[q], j = b.j[q];
      const Vec<D> n = lane_normal(p.law, b, q);
      const Real fn = onset::hat_dfn(b.cd[q], IM[i] + IM[j], b.delta[q], b.rate[q], p.hw, b.phi[q],
                                     !CL || (CL[i] < 0 && CL[j] < 0));
      for (int c = 0; c < D; ++c) b.f[c][q] += fn * n(c);
    }
  }

  /// A lane's unit normal (i to j) as the block forms it (pair_block_math): the same bits.
  static Vec<D> lane_normal(const Law& law, const PairBlock<D>& b, int q) {
    const Real R = std::sqrt(b.r2[q]);
    Real inv = 1 / R;
    if constexpr (Law::friction::enabled && D == 3 && !Law::friction::capped && !kSpring) {  // (lane_frame)
      Real w[3], fs;
      lane_frame<typename Law::friction>(b, q, R, law.v_eps, inv, w, fs);
    }
    Vec<D> n;
    for (int c = 0; c < D; ++c) n(c) = b.d[c][q] * inv;
    return n;
  }

  /// The history's share of this stage (ContactHistory; kind "impulse": the elastic normal
  /// force, weighted): added to the proposal of every acting lane's entry, which the last stage
  /// marks as still closed.
  static void record_history(const PairBlock<D>& b, int m, ContactHistory& hist, Real weight, bool last) {
    Real* next = hist.proposal();
    char* seen = hist.acting().data();
    const auto w = static_cast<std::size_t>(hist.width());  // (the impulse: its one component)
    for (int q = 0; q < m; ++q) {
      if (b.act[q] == 0) continue;
      const std::uint32_t h = b.h[q];
      const Real delta = b.delta[q];
      next[h * w] += weight * (delta > 0 ? Law::normal_law::force(b.k[q], delta) : Real(0));
      if (last) seen[h] = 1;
    }
  }

  /// The block's terms rounded (round_block) and its lane statistics (lane_stats), in the
  /// instruction set of the pair block: the terms in one unit into qf, or (two) in i's unit into
  /// qf and in j's into qg. False: some acting lane's term is out of range.
  struct RoundKernel {
    [[gnu::always_inline]] static bool run(PairBlock<D>& b, int n, Real to_units, bool two, std::size_t n_owned,
                                           ForceStats& st) {
      lane_stats(b, n, n_owned, st);
      constexpr int kMoments = kTerms - D;
      if (!two)
        return round_block<D>(
            b, n, kMoments, [to_units](int) { return to_units; }, b.qf);
      const Real* ui = b.ui;
      const Real* uj = b.uj;
      const bool ok_i = round_block<D>(
          b, n, kMoments, [ui](int q) { return ui[q]; }, b.qf);
      return round_block<D>(
                 b, n, kMoments, [uj](int q) { return uj[q]; }, b.qg) &
             ok_i;
    }
  };

  /// The block's contact count (as a full list would count them: a pair of owned grains twice,
  /// a pair with a ghost once) and largest overlap / smaller radius, over its acting lanes.
  [[gnu::always_inline]] static void lane_stats(const PairBlock<D>& b, int m, std::size_t n_owned, ForceStats& st) {
    alignas(64) Real ratio[PairBlock<D>::kSize];
    std::uint32_t count = 0;
    const auto own = static_cast<std::uint32_t>(n_owned);  // (grain indices are 32-bit: the list)
    // Every lane's smaller radius the first's (a monodisperse bed): the largest ratio is the
    // largest overlap over that radius, one division for the block (dividing by a positive
    // number is monotonic in rounding too, so the same bits as the largest quotient).
    const Real r0 = m > 0 ? std::min(b.ri[0], b.rj[0]) : Real(1);
    std::uint32_t other = 0;
    for (int q = 0; q < m; ++q) {  // (vectorises)
      const bool on = b.act[q] != 0;
      other |= static_cast<std::uint32_t>(std::min(b.ri[q], b.rj[q]) != r0);
      ratio[q] = on ? b.delta[q] : Real(0);
      count += static_cast<std::uint32_t>(on) * (1 + static_cast<std::uint32_t>(b.j[q] < own));
    }
    if (other != 0)
      for (int q = 0; q < m; ++q) {  // (vectorises: the division for all lanes at once)
        const bool on = b.act[q] != 0;
        const Real r = b.delta[q] / std::min(b.ri[q], b.rj[q]);
        ratio[q] = on ? r : Real(0);
      }
    // The max over four lanes at a time (a max is exact: any order gives the same value).
    for (int q = m; q < ((m + 3) & ~3); ++q) ratio[q] = 0;
    Real mx[4] = {0, 0, 0, 0};
    for (int q = 0; q < m; q += 4)
      for (int k = 0; k < 4; ++k) mx[k] = ratio[q + k] > mx[k] ? ratio[q + k] : mx[k];
    Real top = std::max(std::max(mx[0], mx[1]), std::max(mx[2], mx[3]));
    if (other == 0) top = top / r0;  // (the largest overlap: now its ratio)
    if (top > st.max_overlap_ratio) st.max_overlap_ratio = top;
    st.contacts += count;
  }

  /// Some lane's term was out of FixedSum's range or not finite (a blow-up): its owned grains
  /// go into bad (their forces are made NaN: the blow-up guard reports them).
  void flag_out_of_range(const Pass& p, int m, Real to_units) const {
    const PairBlock<D>& b = block_;
    const std::size_t n_owned = p.in.store->n_owned;
    for (int q = 0; q < m; ++q) {
      bool ok = true;
      if (b.act[q] == 0) continue;
      const Real su = p.pc.two ? std::max(b.ui[q], b.uj[q]) : to_units;
      for (int c = 0; c < D; ++c) ok &= std::abs(b.f[c][q] * su) < FixedSum::kLimit;
      for (int c = 0; c < kTerms - D; ++c) ok &= std::abs(b.m[c][q] * su) < FixedSum::kLimit;
      if (ok) continue;
      p.bad.push_back(b.i[q]);
      if (b.j[q] < n_owned) p.bad.push_back(b.j[q]);
    }
  }

  // The vectorised kernels, each built for SSE2, AVX2 and AVX-512 by simd::pick.
  template <bool R, bool P, bool H>
  struct BlockKernel {
    [[gnu::always_inline]] static void run(const Law& law, PairBlock<D>& b, int n, Real hw) {
      pair_block_math<D, Law, R, P, false, H>(law, b, n, hw);
    }
  };
  /// The block with its terms rounded in one unit (pair_block_math's Round) and its lane
  /// statistics. False: some acting lane is out of range.
  template <bool R, bool H>
  struct BlockRoundKernel {
    [[gnu::always_inline]] static bool run(const Law& law, PairBlock<D>& b, int n, Real hw, Real to_units,
                                           std::size_t n_owned, ForceStats& st) {
      const bool ok = pair_block_math<D, Law, R, false, true, H>(law, b, n, hw, to_units);
      lane_stats(b, n, n_owned, st);
      return ok;
    }
  };
  /// half: a spring law's slip from the half-step velocities (built only for those).
  static BlockFn block_fn(simd::Isa isa, bool resolve, bool part, bool half) {
    if constexpr (kSpring)
      if (half) return block_fn_of<true>(isa, resolve, part);
    return block_fn_of<false>(isa, resolve, part);
  }
  template <bool H>
  static BlockFn block_fn_of(simd::Isa isa, bool resolve, bool part) {
    using A = const Law&;
    using B = PairBlock<D>&;
    if (!resolve) return simd::pick<BlockKernel<false, false, H>, A, B, int, Real>(isa);
    return part ? simd::pick<BlockKernel<true, true, H>, A, B, int, Real>(isa)
                : simd::pick<BlockKernel<true, false, H>, A, B, int, Real>(isa);
  }
  /// None in 2D (run's `fused`: not built there).
  static BlockRoundFn block_round_fn(simd::Isa isa, bool resolve, bool half) {
    if constexpr (D == 2) {
      return nullptr;
    } else {
      if constexpr (kSpring)
        if (half) return block_round_fn_of<true>(isa, resolve);
      return block_round_fn_of<false>(isa, resolve);
    }
  }
  template <bool H>
  static BlockRoundFn block_round_fn_of(simd::Isa isa, bool resolve) {
    using A = const Law&;
    using B = PairBlock<D>&;
    return resolve ? simd::pick<BlockRoundKernel<true, H>, A, B, int, Real, Real, std::size_t, ForceStats&>(isa)
                   : simd::pick<BlockRoundKernel<false, H>, A, B, int, Real, Real, std::size_t, ForceStats&>(isa);
  }

  mutable PairBlock<D> block_;  ///< the gathered candidates (capacity kept between evaluations)
};

}  // namespace
}  // namespace granula::contact
