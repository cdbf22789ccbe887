// granula::contact — the pair contact law (law_point, laws.hpp) over a block of candidate pairs
// in structure-of-arrays form, so that the compiler evaluates several contacts per instruction
// (8 doubles with AVX-512, 4 with AVX2, 2 with SSE2). The pair loop (src/contact/pair_loop.hpp)
// gathers each candidate pair's geometry and kinematics into a PairBlock, evaluates the block,
// and adds the contacts' forces and moments to both grains' order-free sums (fixed_sum.hpp).
//
// Bit for bit the same as ContactLaw::evaluate on the pair's ContactState built as
// tests/test_force_loop.cpp's reference builds it (n = d / |d|, acts_in_window; in 3D with
// friction n and the slip from pair_frame, the one scalar function both call): the same
// operations in the same order (Eigen sums a 3-vector's dot product left to right,
// ((a0 b0 + a1 b1) + a2 b2)), branches replaced by selects of values computed on both sides.
// IEEE addition, multiplication, division and square root are correctly rounded in every
// instruction set, and the project builds without contraction (-ffp-contract=off), so the
// SSE2, AVX2 and AVX-512 builds of this code agree bit for bit: ranks on different nodes may
// take any. tests/test_force_loop.cpp checks each the CPU runs against the scalar law.
// Depends on: core, contact/laws.
#pragma once
#include <cmath>
#include <cstdint>

#include "granula/contact/fixed_sum.hpp"
#include "granula/contact/history.hpp"
#include "granula/contact/laws.hpp"
#include "granula/core/simd.hpp"
#include "granula/core/types.hpp"

namespace granula::contact {

template <int D>
struct PairBlock {
  static constexpr int kSize = 64;
  static constexpr int A = kAngDim<D>;
  // In, per candidate pair (i, j), seen from i.
  alignas(64) Real d[D][kSize];   ///< x_j - x_i
  alignas(64) Real dv[D][kSize];  ///< v_i - v_j
  alignas(64) Real sp[A][kSize];  ///< r_i w_i + r_j w_j (with friction; the gather forms it)
  alignas(64) Real r2[kSize];     ///< |d|^2
  alignas(64) Real ri[kSize];
  alignas(64) Real rj[kSize];
  alignas(64) Real k[kSize];
  alignas(64) Real mu[kSize];
  alignas(64) Real cd[kSize];  ///< dashpot coefficient (PairConstants::c_pair)
  alignas(64) Real st[kSize];  ///< CappedFriction: h / m_t (the gather forms it)
  // SpringFriction: in, the committed displacement (2D: xi[0]) and k_t / (dF / d delta); the
  // stage's time since the step's start (one for the block); out, the slip and |F_e|.
  alignas(64) Real xi[3][kSize];
  alignas(64) Real ktr[kSize];
  /// pair_block_math's Half (ForceInput::v_half: velocity Verlet's springs): v_i - v_j of the
  /// half-step velocities, from which the slip is formed (sp is then of the half-step spins
  /// too; dv gives the approach rate). Else the slip is formed from dv.
  alignas(64) Real hv[D][kSize];
  alignas(64) Real ut[3][kSize];
  alignas(64) Real fe[kSize];
  alignas(64) Real nrm[3][kSize];  ///< out: the unit normal (the end of step's projection)
  const auto& normal_rows() const { return nrm; }  ///< (SpringRecordKernel)
  alignas(64) Real kt[kSize];      ///< out: k_t (0 out of contact)
  alignas(64) Real ct[kSize];      ///< out, with a dashpot: the tangential dashpot's c_t (0: none)
  Real tau = 0;
  std::uint32_t h[kSize];  ///< half-list entry (set only where a per-pair array is read)
  std::uint32_t i[kSize];  ///< its grains (hi_[h] and the list's partner)
  std::uint32_t j[kSize];
  // Out.
  alignas(64) Real f[D][kSize];  ///< force on i
  alignas(64) Real m[A][kSize];  ///< moment n x F_t (2D: F_t)
  alignas(64) Real delta[kSize];
  alignas(64) Real act[kSize];   ///< 1: in contact, or its dashpot acts over part of the window
  alignas(64) Real part[kSize];  ///< Part: 1 where the window is only partly in contact
  alignas(64) Real phi[kSize];   ///< Part: the dashpot's share of the window
  alignas(64) Real rate[kSize];  ///< Part, SpringFriction: the approach rate (v_i - v_j) . n, > 0 closing
  /// Part: 1 where the lane acts and is partly in contact over the window, or its overlap
  /// crossed zero less than one window ago (crossed_within: ForceInput::hat's lanes)
  alignas(64) Real fix[kSize];
  // The contact loop's order-free sums (fixed_sum.hpp): each acting lane's force (D terms)
  // and moment (A terms) in units, rounded; 0 for a lane not acting.
  alignas(64) std::uint64_t qf[D + A][kSize];
  // Grains of materials with different units (ForceInput::force_ref_mat): each lane's terms
  // for j in j's unit (qf: i's), and both grains' scales (1 / unit).
  alignas(64) std::uint64_t qg[D + A][kSize];
  alignas(64) Real ui[kSize];
  alignas(64) Real uj[kSize];
};

/// 3D: lane q's pair_frame (laws.hpp) from its d, r2, dv and sp (R = |d|): the normal's
/// factor inv, the slip w and its factor fs. The block and the loop's lane_normal call it, so
/// both have the same bits.
template <class Friction, int D>
[[gnu::always_inline]] inline void lane_frame(const PairBlock<D>& b, int q, Real R, Real v_eps, Real& inv, Real (&w)[3],
                                              Real& fs) {
  static_assert(D == 3);
  const Real d[3] = {b.d[0][q], b.d[1][q], b.d[2][q]};
  const Real dv[3] = {b.dv[0][q], b.dv[1][q], b.dv[2][q]};
  const Real sp[3] = {b.sp[0][q], b.sp[1][q], b.sp[2][q]};
  pair_frame<Friction>(d, b.r2[q], R, dv, sp, v_eps, inv, w, fs);
}

/// One term of lanes [0, n) in units, rounded (FixedSum) into out: src[q] * scale(q), scale
/// the inverse unit (one for all lanes, or each lane's grain's). False: some acting lane's term
/// is out of FixedSum's range or not finite (a blow-up).
/// One lane's term y (in units) rounded, 0 where the lane does not act; bad counts an acting
/// lane's term out of range or not finite. Unconditional arithmetic, then an integer select (a
/// lane not acting may hold anything): a loop of these vectorises.
[[gnu::always_inline]] inline std::uint64_t round_term(Real y, bool on, std::int64_t& bad) {
  bad += on & !(std::abs(y) < FixedSum::kLimit);
  const std::uint64_t r = FixedSum::round(y);
  return r & (std::uint64_t{0} - static_cast<std::uint64_t>(on));  // (on ? r : 0 as a mask: kept as a select)
}

template <class Scale>
[[gnu::always_inline]] inline bool round_lanes(const Real* __restrict src, const Real* __restrict act, int n,
                                               Scale scale, std::uint64_t* __restrict out) {
  std::int64_t bad = 0;
  for (int q = 0; q < n; ++q) out[q] = round_term(src[q] * scale(q), act[q] != 0, bad);
  return bad == 0;
}

/// The force and the first `moments` moment components of lanes [0, n), rounded into out
/// (qf: i's terms; qg: j's, where the two grains' units differ).
template <int D, class Scale>
[[gnu::always_inline]] inline bool round_block(PairBlock<D>& b, int n, int moments, Scale scale,
                                               std::uint64_t (&out)[D + PairBlock<D>::A][PairBlock<D>::kSize]) {
  bool ok = true;
  for (int c = 0; c < D; ++c) ok &= round_lanes(b.f[c], b.act, n, scale, out[c]);
  for (int c = 0; c < moments; ++c) ok &= round_lanes(b.m[c], b.act, n, scale, out[D + c]);
  return ok;
}

/// A lane's onset window [-hw, hw] (acts_in_window / active_part without branches: both sides
/// computed, then selected; one division, active_part's closed form), from its overlap and
/// approach rate (two_hw = 2 hw). Without Resolve: in contact where delta > 0, sampled.
struct LaneWindow {
  bool act;      ///< in contact, or its dashpot acts over part of the window
  bool full;     ///< in contact over the whole window
  bool part;     ///< delta + |rate| hw > 0 (where not full: partly in contact)
  Real phi;      ///< the dashpot's share of the window
  Real delta_d;  ///< the overlap its dashpot sees
};
template <bool Resolve>
[[gnu::always_inline]] inline LaneWindow lane_window(Real delta, Real rate, Real hw, Real two_hw) {
  if constexpr (Resolve) {
    const Real uh = std::abs(rate) * hw;
    const bool full = !(delta - uh < 0);
    const Real x = delta + uh;
    const bool part = x > 0;
    const Real phi_p = x / (std::abs(rate) * two_hw);
    const bool act = full | part;
    return LaneWindow{act, full, part, full ? Real(1) : phi_p, full ? delta : Real(0.5) * x};
  } else {
    return LaneWindow{delta > 0, true, false, Real(1), delta};
  }
}

/// Evaluates lanes [0, n) of the block. Resolve: the onset window [-hw, hw] (acts_in_window).
/// Part (with Resolve): also writes part and phi (the exact onset impulse, pair_loop.hpp).
/// Round: the terms go straight into qf in units (to_units, one unit for all lanes: the
/// same bits as round_block on the f and m this writes otherwise, which it then does not);
/// false: some acting lane's term is out of FixedSum's range or not finite (then f and m
/// are not written: the caller evaluates the block again without Round to find the lane).
/// Half (SpringFriction): the slip from hv (velocity Verlet's half-step velocities), not dv.
/// (pair_block_math's lanes; kTotal: law_point's.)
template <int D, class Law, bool Resolve, bool Part, bool Round, bool Half, bool kTotal>
[[gnu::always_inline]] inline bool pair_block_lanes(const Law& law, PairBlock<D>& b, int n, Real hw, Real to_units) {
  constexpr bool damp = Law::dashpot::enabled;
  constexpr bool fric = Law::friction::enabled;
  // (CappedFriction, SpringFriction: slip_from_normal)
  constexpr bool framed = fric && D == 3 && !Law::friction::capped && !Law::friction::spring;
  constexpr bool spring = Law::friction::spring;
  constexpr int A = PairBlock<D>::A;
  const Real v_eps = law.v_eps;
  const Real two_hw = 2 * hw;
  [[maybe_unused]] const auto& sv = Half ? b.hv : b.dv;  // (the spring's slip)
  std::int64_t bad = 0;
  for (int q = 0; q < n; ++q) {
    const Real R = std::sqrt(b.r2[q]);
    Real inv;
    [[maybe_unused]] Real w[3], fs;
    if constexpr (framed) {  // (pair_frame: one division for n and the friction)
      lane_frame<typename Law::friction>(b, q, R, v_eps, inv, w, fs);
    } else {
      inv = 1 / R;
    }
    Real nn[D];
    for (int c = 0; c < D; ++c) nn[c] = b.d[c][q] * inv;
    const Real delta = (b.ri[q] + b.rj[q]) - R;
    Real rate = b.dv[0][q] * nn[0] + b.dv[1][q] * nn[1];
    if constexpr (D == 3) rate = rate + b.dv[2][q] * nn[2];
    const LaneWindow win = lane_window<Resolve>(delta, rate, hw, two_hw);
    const bool act = win.act;
    if constexpr (Resolve && Part) {
      b.part[q] = win.full ? Real(0) : Real(1);
      b.phi[q] = win.phi;
      b.rate[q] = rate;
      b.fix[q] = (win.act & (!win.full | crossed_within(delta, rate, two_hw))) ? Real(1) : Real(0);
    }
    // The law (law_point: no branch) on the lane's slip: 2D the tangential one, 3D pair_frame's.
    Slip<D> slip;
    if constexpr (spring && D == 2) {
      const Real rel[2] = {sv[0][q], sv[1][q]};
      slip = slip_2d<typename Law::friction>(rel, nn, b.sp[0][q]);
    } else if constexpr (fric && D == 2) {
      const Real rel[2] = {b.dv[0][q], b.dv[1][q]};
      slip = slip_2d<typename Law::friction>(rel, nn, b.sp[0][q]);
    } else if constexpr (framed) {
      for (int c = 0; c < 3; ++c) slip.u[c] = w[c];
      slip.factor = fs;
    } else if constexpr (spring) {  // (from sv: the half-step velocities with Verlet, else dv)
      const Real rel[3] = {sv[0][q], sv[1][q], sv[2][q]};
      const Real sp[3] = {b.sp[0][q], b.sp[1][q], b.sp[2][q]};
      slip = slip_from_normal<typename Law::friction>(rel, sp, nn, v_eps);
    } else if constexpr (fric) {
      const Real rel[3] = {b.dv[0][q], b.dv[1][q], b.dv[2][q]};
      const Real sp[3] = {b.sp[0][q], b.sp[1][q], b.sp[2][q]};
      slip = slip_from_normal<typename Law::friction>(rel, sp, nn, v_eps);
    }
    const Real stick = Law::friction::capped ? b.st[q] : Real(0);
    if constexpr (spring) {
      for (int c = 0; c < (D == 3 ? 3 : 1); ++c) slip.xi[c] = b.xi[c][q];
      slip.tau = b.tau;
      slip.ktr = b.ktr[q];
      slip.td = law.t_damp;
    }
    Real f[D], mo[A], fl;
    (void)law_point<Law, D, kTotal>(b.k[q], damp ? b.cd[q] : Real(0), b.mu[q], v_eps, delta, win.phi, win.delta_d, rate,
                                    nn, slip, stick, f, mo, &fl);
    if constexpr (spring) {
      if constexpr (D == 2) {
        b.ut[0][q] = slip.s;
      } else {
        for (int c = 0; c < 3; ++c) b.ut[c][q] = slip.u[c];
      }
      b.fe[q] = fl;      // (the record's Coulomb limit: law_point's)
      b.rate[q] = rate;  // (spring_onset_share)
      for (int c = 0; c < D; ++c) b.nrm[c][q] = nn[c];
      const Real kt_any = b.ktr[q] * Law::normal_law::stiffness(b.k[q], delta);
      b.kt[q] = delta > 0 ? kt_any : Real(0);
      if constexpr (damp) b.ct[q] = tangential_damping<typename Law::normal_law>(law.t_damp, b.cd[q], delta);
    }
    if constexpr (Round) {
      for (int c = 0; c < D; ++c) b.qf[c][q] = round_term(f[c] * to_units, act, bad);
      if constexpr (fric)
        for (int c = 0; c < A; ++c) b.qf[D + c][q] = round_term(mo[c] * to_units, act, bad);
    } else {
      for (int c = 0; c < D; ++c) b.f[c][q] = f[c];
      if constexpr (fric)
        for (int c = 0; c < A; ++c) b.m[c][q] = mo[c];
    }
    b.delta[q] = delta;
    b.act[q] = act ? Real(1) : Real(0);
  }
  return bad == 0;
}

/// The block's lanes, with the Coulomb limit of the law (ContactLaw::total_limit: its lanes are
/// built only for a law with a dashpot, the only one where it differs).
template <int D, class Law, bool Resolve, bool Part = false, bool Round = false, bool Half = false>
[[gnu::always_inline]] inline bool pair_block_math(const Law& law, PairBlock<D>& b, int n, Real hw, Real to_units = 1) {
  if constexpr (Law::dashpot::enabled)
    if (law.total_limit != 0)
      return pair_block_lanes<D, Law, Resolve, Part, Round, Half, true>(law, b, n, hw, to_units);
  return pair_block_lanes<D, Law, Resolve, Part, Round, Half, false>(law, b, n, hw, to_units);
}

/// A lane without a history entry (a mesh's further contacts of one grain: wall_loop.hpp).
inline constexpr std::uint32_t kNoHistorySlot = 0xffffffffu;

/// record_spring_lanes' arithmetic on lanes [0, m) of a pair or wall block, without a branch (a
/// simd::call kernel: its AVX-512 and AVX2 builds take 8 and 4 lanes an instruction, the same
/// IEEE operations in the same order, so the same bits). xs (kXi rows of kSize): each lane's
/// proposal as it stands, then its new one; fresh: 1 where it was still zero, else 0 (doubles,
/// as the lanes: a byte array made GCC size the loop for bytes and vectorise nothing). Last: the step's
/// last stage (the proposal is truncated); Damp: the law has a dashpot (b.ct holds c_t). Block:
/// PairBlock<D> or the wall loop's block (the same rows: delta, rate, ut, kt, mu, fe, ct, tau
/// and normal_rows()).
template <int D, bool Last, bool Damp, class Block = PairBlock<D>>
struct SpringRecordKernel {
  static constexpr int kXi = D == 3 ? 3 : 1;  // a spring's components (2D: along t)
  [[gnu::always_inline]] static void run(const Block& b, int m, Real* __restrict xs, const Real* __restrict fresh_of,
                                         Real weight, Real h, Real span) {
    constexpr int S = Block::kSize;
    const auto& nrm = b.normal_rows();
    for (int q = 0; q < m; ++q) {
      const bool fresh = fresh_of[q] != 0;
      Real x[3] = {0, 0, 0};
      const Real share = spring_onset_share(b.delta[q], b.rate[q], b.tau, h, fresh);
      const Real wq = weight * share;
      for (int c = 0; c < kXi; ++c) x[c] = xs[c * S + q] + wq * b.ut[c][q];
      if constexpr (Last) {
        Real nn[D];
        for (int c = 0; c < D; ++c) nn[c] = nrm[c][q];
        // (Not truncated in the step the contact closed in: spring_onset_share.)
        // (kt times 0 where fresh & (share != 1), else 1: the same value for the k_t >= 0 of a
        // finite state; a select there became a select of masks, which GCC 12 does not vectorise)
        const Real hold = share != 1 ? fresh_of[q] : Real(0);
        const Real kt = b.kt[q] * (1 - hold);
        const Real u[3] = {b.ut[0][q], kXi > 1 ? b.ut[1 % kXi][q] : Real(0), kXi > 2 ? b.ut[2 % kXi][q] : Real(0)};
        truncate_spring_at_stage<D>(x, u, span - b.tau, nn, kt, b.mu[q] * b.fe[q], Damp ? b.ct[q] : Real(0));
      }
      for (int c = 0; c < kXi; ++c) xs[c * S + q] = x[c];
    }
  }
};

/// SpringFriction's share of a stage for lanes [0, m) of a pair or wall block: each acting
/// lane's slip times the stage's weight (its part in contact where the contact closed within
/// the window h: spring_onset_share) added to its displacement's proposal; at the last stage
/// the proposal is projected on the lane's tangent plane and truncated to |k_t xi + c_t u| <=
/// mu |F_e| at the last stage's time (truncate_spring_at_stage; span: the step; damp: the law
/// has a dashpot, so b.ct holds the tangential dashpot's c_t). slot: each lane's history entry
/// (kNoHistorySlot: none, the lane is left). The proposals are gathered, every lane's new one
/// formed by SpringRecordKernel in isa's build, and stored back for the acting lanes only.
/// xi_of_block: the block's xi was gathered from hist's committed state (ForceInput::
/// history_read is hist); where the proposal still holds it, xi is taken instead.
template <int D, class Block>
inline void record_spring_lanes(const Block& b, int m, const std::uint32_t* slot, ContactHistory& hist, Real weight,
                                bool last, Real h, Real span, bool damp, simd::Isa isa, bool xi_of_block) {
  // A stage of weight 0 that is not the last (RK2's first, at the step's start) adds 0 times
  // each slip: the proposal keeps its value (its bits but for the sign of a zero: -0 + 0 is
  // +0, a sign nothing reads), so the stage is skipped.
  if (weight == 0 && !last) return;
  constexpr int kXi = SpringRecordKernel<D, true, true, Block>::kXi;
  constexpr int S = Block::kSize;
  Real* __restrict next = hist.proposal();
  char* __restrict seen = hist.acting().data();
  const auto w = static_cast<std::size_t>(hist.width());
  alignas(64) Real xs[kXi * S];
  alignas(64) Real fresh[S];
  if (xi_of_block && hist.proposal_is_committed()) {
    for (int q = 0; q < m; ++q) {      // (vectorises)
      bool f = true;
      for (int c = 0; c < kXi; ++c) {
        const Real v = b.xi[c][q];
        xs[c * S + q] = v;
        f = f & (v == 0);
      }
      fresh[q] = f ? Real(1) : Real(0);
    }
  } else {
    for (int q = 0; q < m; ++q) {
      const bool has = slot[q] != kNoHistorySlot;
      const std::size_t at = has ? slot[q] * w : 0;
      bool f = true;
      for (int c = 0; c < kXi; ++c) {
        const Real v = has ? next[at + c] : Real(0);
        xs[c * S + q] = v;
        f = f & (v == 0);
      }
      fresh[q] = f ? Real(1) : Real(0);
    }
  }
  const Real* fr = &fresh[0];
  if (!last)  // (no truncation: no dashpot's term)
    simd::call<SpringRecordKernel<D, false, false, Block>>(isa, b, m, &xs[0], fr, weight, h, span);
  else if (damp)
    simd::call<SpringRecordKernel<D, true, true, Block>>(isa, b, m, &xs[0], fr, weight, h, span);
  else
    simd::call<SpringRecordKernel<D, true, false, Block>>(isa, b, m, &xs[0], fr, weight, h, span);
  for (int q = 0; q < m; ++q) {
    if (b.act[q] == 0 || slot[q] == kNoHistorySlot) continue;
    const std::size_t at = slot[q] * w;
    for (int c = 0; c < kXi; ++c) next[at + c] = xs[c * S + q];
    if (last) seen[slot[q]] = 1;
  }
}

/// record_spring_lanes for a pair block (each lane's entry: its half-list entry b.h).
template <int D>
inline void record_pair_spring(const PairBlock<D>& b, int m, ContactHistory& hist, Real weight, bool last, Real h,
                               Real span, bool damp, simd::Isa isa, bool xi_of_hist) {
  record_spring_lanes<D>(b, m, b.h, hist, weight, last, h, span, damp, isa, xi_of_hist);
}

}  // namespace granula::contact
