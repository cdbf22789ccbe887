// The contact loop ForceLoop<D, Law>, written once for every law of the registry
// (contact/law_registry.hpp). Private to the contact module: it is instantiated by the four
// translation units force_loop_<D>d_<dashpot>.cpp (one dimension and dashpot each, every
// normal and friction law), so a parallel build compiles them side by side.
#pragma once
#include "granula/contact/force_loop.hpp"
#include "granula/contact/law_registry.hpp"

#include <immintrin.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <type_traits>

#include "granula/contact/fixed_sum.hpp"
#include "granula/contact/pair_block.hpp"
#include "granula/core/error.hpp"
#include "granula/core/simd.hpp"

namespace granula::contact {
namespace {

template <int D, class Law>
class ForceLoop final : public ForceKernel<D> {
 public:
  ForceLoop(Law law, simd::Isa isa) : law_(law), isa_(isa) {}

  /// The half list: each pair once. A pair of two owned grains is evaluated from the side of
  /// the smaller id, a pair with a ghost from the owned side; the force goes to both grains
  /// (-F on the partner; a torque is always the own radius x the pair's moment). The law is
  /// antisymmetric bit for bit (ContactResult) and the sums are order-free (fixed_sum.hpp),
  /// so each grain's force is the same whichever rank holds which grain.
  void prepare_pairs(const ForceInput<D>& in) override {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const auto& off = nl.offsets();
    const std::size_t n = s.n_owned;
    // The list is the half list (neighbor_list.hpp): entry h is the pair (hi_[h], partners[h]).
    if (hi_.size() != off[n]) {
      std::vector<std::uint32_t>().swap(
          hi_);  // an exact size: a doubling vector's spare capacity would be a large bed's peak
      hi_.resize(off[n]);
    }
    for (std::size_t i = 0; i < n; ++i)
      std::fill(hi_.begin() + off[i], hi_.begin() + off[i + 1], static_cast<std::uint32_t>(i));
    resolve_units(in);
    // One radius (owned and ghosts): the pair loop reads none (the same bits: r + r,
    // r w_i + r w_j; pass 2 still reads each grain's for its torque and walls).
    r_one_ = s.size() > 0 ? s.radius[0] : 0;
    for (std::size_t i = 1; i < s.size() && r_one_ > 0; ++i)
      if (s.radius[i] != r_one_) r_one_ = 0;
    if constexpr (Law::dashpot::enabled) {
      // c = 2 zeta sqrt(k' m_eff) per half entry, k' the stiffness scale of the law (the
      // Hertz law multiplies by delta^(1/4) at run time).
      const Real kscale = Law::normal_law::stiffness(1, 1);
      // One material and one mass (a monodisperse bed, owned and ghosts alike): every pair has
      // the same coefficient, the same bits as per pair; no array (8 bytes a half entry).
      bool uniform = in.pairs->size() == 1 && !in.match && s.size() > 0;
      for (std::size_t i = 1; i < s.size() && uniform; ++i) uniform = s.inv_mass[i] == s.inv_mass[0];
      if (uniform) {
        const auto& p = (*in.pairs)(0, 0);
        c_one_ = p.two_zeta * std::sqrt(kscale * p.k / (s.inv_mass[0] + s.inv_mass[0]));
        std::vector<Real>().swap(c_pair_);
        return;
      }
      c_pair_.resize(hi_.size());
      if (in.match) k_pair_.resize(hi_.size());
      for (std::size_t h = 0; h < hi_.size(); ++h) {
        const std::uint32_t i = hi_[h], j = nl.partners()[h];
        const auto& p = (*in.pairs)(s.material[i], s.material[j]);
        const Real im = s.inv_mass[i] + s.inv_mass[j];
        if (in.match) {
          matched(*in.match, s.material[i], s.material[j], p.k, im, k_pair_[h], c_pair_[h]);
        } else {
          c_pair_[h] = p.two_zeta * std::sqrt(kscale * p.k / im);
        }
      }
    }
  }

  static particles::PairParams with_k(particles::PairParams p, Real k) {
    p.k = k;
    return p;
  }

  /// Step matching: k' and c' of a contact with inverse effective mass im.
  static void matched(const StepMatch& sm, int a, int b, Real k, Real im, Real& kk, Real& c) {
    Real kf, g;
    sm.factors(a, b, sm.dt * std::sqrt(k * im), kf, g);
    kk = kf * k;
    c = g * std::sqrt(k / im);
  }

  void prepare_walls(const ForceInput<D>& in) override {
    if constexpr (Law::dashpot::enabled) {
      const auto& s = *in.store;
      const auto& nl = *in.list;
      const Real kscale = Law::normal_law::stiffness(1, 1);
      c_wall_.resize(nl.wall_ids().size());
      if (in.match) k_wall_.resize(nl.wall_ids().size());
      for (std::size_t i = 0; i < s.n_owned; ++i)
        for (std::uint32_t k = nl.wall_offsets()[i]; k < nl.wall_offsets()[i + 1]; ++k) {
          const int wm = (*in.walls)[nl.wall_ids()[k]].material;
          const auto& p = (*in.pairs)(s.material[i], wm);
          if (in.match)
            matched(*in.match, s.material[i], wm, p.k, s.inv_mass[i], k_wall_[k], c_wall_[k]);
          else
            c_wall_[k] = p.two_zeta * std::sqrt(kscale * p.k / s.inv_mass[i]);
        }
    }
  }

  [[gnu::hot]] ForceStats compute(const ForceInput<D>& in, AlignedVector<Vec<D>>& f,
                                  AlignedVector<Ang<D>>& tq) const override {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const auto& walls = *in.walls;
    const auto& pairs = *in.pairs;
    const auto& woff = nl.wall_offsets();
    const auto& wid = nl.wall_ids();
    constexpr bool rot = Law::friction::enabled;
    constexpr bool damp = Law::dashpot::enabled;
    ForceStats st;
    // One material (the common case): the pair parameters are loop constants.
    const bool single = pairs.size() == 1;
    const particles::PairParams p0 = pairs(0, 0);

    // Wall states at this time, once per evaluation.
    // Onset / exit inside the window: a gap closes by at most 2 vmax hw over half the window
    // (inflated against rounding, so the exact test below alone decides).
    const bool resolve = damp && in.window > 0;  // only the dashpot jumps at the onset
    const Real hw = 0.5 * in.window;
    const Vec<D>* __restrict X0 = resolve ? in.x0 : nullptr;  // exact onset impulse (ForceInput::x0)
    // With X0 the contacts at either end of the step count: a grain is within
    // hw vmax0 of its start and 2 hw vmax + hw vmax0 of its end (x0 + h v = x + h v - hw v0).
    const Real move = X0 ? 2 * hw * in.vmax + hw * in.vmax0 : in.vmax * hw;
    const Real reach = resolve ? 2 * (1 + 1e-6) * move : 0;

    wstate_.resize(walls.size());
    for (std::size_t w = 0; w < walls.size(); ++w) {
      wstate_[w].off = walls[w].motion.offset(in.t);
      wstate_[w].vel = walls[w].motion.vel(in.t);
      wstate_[w].reach =
          resolve ? (1 + 1e-6) * (move + (X0 ? walls[w].motion.max_speed() : wstate_[w].vel.norm()) * hw) : 0;
      if (X0) {
        wstate_[w].off0 = walls[w].motion.offset(in.t - hw);
        wstate_[w].off1 = walls[w].motion.offset(in.t + hw);
      }
    }

    // Pass 1: every pair once (half list). Candidates (closed, or within the onset reach) are
    // gathered into blocks (pair_block.hpp), evaluated a block at a time, and each contact's
    // force and moment added at once to both of its grains' order-free sums (fixed_sum.hpp;
    // a ghost's sums are not read).
    const std::size_t nh = hi_.size();
    const std::size_t n_owned = s.n_owned;
    // The fixed-point units (resolve_units, at the list build). Materials with units of their
    // own: each grain's terms in its material's unit (two roundings a pair).
    const Real to_units = 1 / unit_;  // (powers of two)
    const bool two = two_;
    const Real* __restrict TU = two ? to_units_mat_.data() : nullptr;
    // The sums live in f and tq themselves (owned and ghosts; a ghost's are not read and end
    // zero): D and A 64-bit integers in the place of D and A doubles, turned into the doubles
    // in pass 2, grain by grain.
    if (f.size() < s.size()) f.resize(s.size());
    if (rot && tq.size() < s.size()) tq.resize(s.size());
    std::fill(f.begin(), f.begin() + static_cast<long>(s.size()), Vec<D>::Zero());  // (0.0: all bits zero)
    if constexpr (rot) std::fill(tq.begin(), tq.begin() + static_cast<long>(s.size()), Ang<D>::Zero());
    static_assert(sizeof(Vec<D>) == D * sizeof(Sum) && sizeof(Ang<D>) == kAngDim<D> * sizeof(Sum));
    Sum* __restrict FS = reinterpret_cast<Sum*>(f.data());
    Sum* __restrict TS = rot ? reinterpret_cast<Sum*>(tq.data()) : nullptr;
    bad_.clear();
    const bool hat = resolve && in.hat && !X0;  // ForceInput::hat (Verlet under step matching)
    const auto eval = block_fn(isa_, resolve, in.x0 != nullptr || hat);
    // One unit and nothing to add to the law's forces (no exact onset impulse, no hat): the
    // block rounds its terms itself (no pass over its forces and moments to round them).
    // 3D only (block_round_fn): in 2D (three terms a pair) the fused loop ran 8-19 % slower
    // in wall time on the trays (Zen 1, AVX2) for 1 % fewer instructions, and the separate
    // pass stays.
    const bool fused = D == 3 && !X0 && !hat && !two;
    const auto eval_round = block_round_fn(isa_, resolve);
    PairBlock<D>& b = block_;
    // Raw pointers: the block's stores may not alias the grains' arrays.
    const Vec<D>* __restrict X = s.x.data();
    const Vec<D>* __restrict V = s.v.data();
    const Ang<D>* __restrict W = s.w.data();
    const Real* __restrict rad = s.radius.data();
    const int* __restrict mat = s.material.data();
    const std::uint32_t* __restrict HI = hi_.data();
    const std::uint32_t* __restrict HJ = nl.partners().data();
    const Real* __restrict CP = c_pair_.empty() ? nullptr : c_pair_.data();  // null: c_one_ for all
    const Real* __restrict KP = k_pair_.empty() ? nullptr : k_pair_.data();  // step matching
    ContactHistory* const hist = in.history;  // a law with memory (ContactHistory), or none
    int m = 0;
    if constexpr (damp) {
      if (!CP)  // one coefficient: the block's lanes hold it for the whole evaluation
        for (int q = 0; q < PairBlock<D>::kSize; ++q) b.cd[q] = c_one_;
    }
    if (single)  // one material: so do its stiffness (step matching overwrites it per flush) and friction
      for (int q = 0; q < PairBlock<D>::kSize; ++q) {
        b.k[q] = p0.k;
        b.mu[q] = p0.mu;
      }
    const Real r1 = r_one_;  // > 0: one radius, which the lanes hold (no radius is read)
    if (r1 > 0)
      for (int q = 0; q < PairBlock<D>::kSize; ++q) b.ri[q] = b.rj[q] = r1;
    // The candidates' kinematics and parameters, built twice: with one radius (a constant) or
    // each grain's.
    auto gather = [&](auto one_tag) __attribute__((always_inline)) {
      constexpr bool kOne = decltype(one_tag)::value;
      for (int q = 0; q < m; ++q) {
        const std::uint32_t i = b.i[q], j = b.j[q];  // (the candidate test wrote them)
        const Real ri = kOne ? r1 : rad[i], rj = kOne ? r1 : rad[j];
        if constexpr (!kOne) {
          b.ri[q] = ri;
          b.rj[q] = rj;
        }
        for (int c = 0; c < D; ++c) b.dv[c][q] = V[i](c) - V[j](c);
        if constexpr (rot)  // the spins as the law uses them: r_i w_i + r_j w_j (laws.hpp: the same bits)
          for (int c = 0; c < kAngDim<D>; ++c) b.sp[c][q] = ri * W[i](c) + rj * W[j](c);
        if (TU) {
          b.ui[q] = TU[mat[i]];
          b.uj[q] = TU[mat[j]];
        }
        if (!single) {
          const particles::PairParams& p = pairs(mat[i], mat[j]);
          b.k[q] = p.k;
          b.mu[q] = p.mu;
        }
      }
    };
    auto flush = [&] {
      if (r1 > 0)
        gather(std::true_type{});
      else
        gather(std::false_type{});
      if (KP) [[unlikely]]  // step matching: each pair's own stiffness
        for (int q = 0; q < m; ++q) b.k[q] = KP[b.h[q]];
      if constexpr (damp) {
        if (CP)
          for (int q = 0; q < m; ++q) b.cd[q] = CP[b.h[q]];
      }
      if (fused) {
        // The law with its terms rounded as it forms them, and the lane statistics.
        if (!eval_round(law_, b, m, hw, to_units, n_owned, st)) [[unlikely]] {
          eval(law_, b, m, hw);  // (the forces and moments, to find the lane)
          flag_out_of_range(b, m, n_owned, two, to_units);
        }
      } else {
        eval(law_, b, m, hw);
        if (X0) exact_onset(b, m, V, X0, 2 * hw);
        if (hat) [[unlikely]]
          hat_onset(b, m, s.inv_mass.data(), s.clump.data(), hw);
        // The terms in units, rounded (FixedSum), lanes side by side, and the block's contact
        // statistics; a lane out of range (or not finite: a blow-up) is found and its grains'
        // forces made NaN below.
        if (!round_terms(b, m, to_units, two, n_owned, st)) [[unlikely]]
          flag_out_of_range(b, m, n_owned, two, to_units);
      }
      if (hist) [[unlikely]]
        record_history(b, m, *hist, in.history_weight, in.history_last);
      // The scatter, built twice: with one unit a grain's terms are the pair's (qf), with two
      // j's are in qg (a branch per block, not per lane).
      auto scatter = [&](auto two_tag) __attribute__((always_inline)) {
        constexpr bool kTwo = decltype(two_tag)::value;
        // The lane count and the sums' base pointers in locals: a store through a Sum may
        // alias anything, so values reached through the closure would be reloaded after each.
        const int lanes = m;
        Sum* const fs = FS;
        Sum* const ts = TS;
        // Every lane, without a branch: a lane not acting adds its zeros.
        for (int q = 0; q < lanes; ++q) {
          const std::uint32_t i = b.i[q], j = b.j[q];
          // Every load before the first store: the sums' pointers may alias anything (Sum), so
          // a load after a store would be redone.
          std::uint64_t t[kTerms], g[kTerms];
          for (int c = 0; c < kTerms; ++c) t[c] = b.qf[c][q];
          for (int c = 0; c < kTerms; ++c) g[c] = kTwo ? b.qg[c][q] : t[c];  // j's terms
          Sum* __restrict fi = fs + std::size_t{D} * i;
          Sum* __restrict fj = fs + std::size_t{D} * j;
          for (int c = 0; c < D; ++c) {  // the force: + on i, - on j
            fi[c] += t[c];
            fj[c] -= g[c];
          }
          if constexpr (rot) {  // the moment: the same on both (torque = own radius x it)
            Sum* __restrict ti = ts + std::size_t{kAngDim<D>} * i;
            Sum* __restrict tj = ts + std::size_t{kAngDim<D>} * j;
            for (int c = 0; c < kAngDim<D>; ++c) {
              ti[c] += t[D + c];
              tj[c] += g[D + c];
            }
          }
        }
      };
      if (two)
        scatter(std::true_type{});
      else
        scatter(std::false_type{});
      m = 0;
    };
    // The candidate test without a branch (it is taken or not at random): every half entry's
    // grains and geometry are written into the block's next lane, which only a candidate keeps
    // (m += 1); the kinematics of the lanes kept are gathered when the block is full (flush).
    // The entry's index only where a per-pair array is read (CP, KP): built twice.
    auto candidates = [&](auto entry_tag, auto one_tag) __attribute__((always_inline)) {
      constexpr bool kEntry = decltype(entry_tag)::value;
      constexpr bool kOne = decltype(one_tag)::value;  // one radius (r1)
      const Real rs1 = r1 + r1;
      // Local copies that flush does not capture: the loop keeps them (and the lane count) in
      // registers instead of reloading them from the stack after each entry.
      const std::uint32_t* const __restrict hi = HI;
      const std::uint32_t* const __restrict hj = HJ;
      const Vec<D>* const __restrict x = X;
      const Real* const __restrict rr = rad;
      std::ptrdiff_t mm = 0;
      for (std::size_t h = 0; h < nh; ++h) {
        const std::uint32_t i = hi[h], j = hj[h];
        const Vec<D> d = x[j] - x[i];
        const Real rs = kOne ? rs1 : rr[i] + rr[j];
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
          m = static_cast<int>(mm);
          flush();
          mm = 0;
        }
      }
      m = static_cast<int>(mm);
    };
    if (CP || KP || hist) {
      if (r1 > 0)
        candidates(std::true_type{}, std::true_type{});
      else
        candidates(std::true_type{}, std::false_type{});
    } else if (r1 > 0) {
      candidates(std::false_type{}, std::true_type{});
    } else {
      candidates(std::false_type{}, std::false_type{});
    }
    if (m > 0) flush();

    // Pass 2: each owned grain's pair sums as its force and torque, in place (the doubles take
    // the sums' place; each is written from its own sum's value), then the walls of the grains
    // that have some, in list order.
    // With one unit (and, for the torques, one radius) and AVX-512, as flat arrays 8 an
    // instruction (sums_to_doubles_avx512: the same conversion and products).
    const bool flat_f = !two && isa_ == simd::Isa::Avx512;
    const bool flat_t = flat_f && r1 > 0;
    if (flat_f) sums_to_doubles_avx512(FS, std::size_t{D} * n_owned, unit_, 1);
    if (rot && flat_t) sums_to_doubles_avx512(TS, std::size_t{kAngDim<D>} * n_owned, unit_, r1);
    if (!flat_f || (rot && !flat_t)) {
      for (std::size_t i = 0; i < n_owned; ++i) {
        const Real ui = unit_mat_[mat[i]];
        if (!flat_f) {
          Vec<D> fi;
          for (int c = 0; c < D; ++c) fi(c) = FixedSum::value(FS[std::size_t{D} * i + c], ui);
          f[i] = fi;
        }
        if constexpr (rot) {
          if (!flat_t) {
            const Real ri = rad[i];
            Ang<D> ti;
            for (int c = 0; c < kAngDim<D>; ++c) ti(c) = ri * FixedSum::value(TS[std::size_t{kAngDim<D>} * i + c], ui);
            tq[i] = ti;
          }
        }
      }
    }
    // Built twice, with and without the exact onset impulse (X0), so that a run without it
    // pays nothing.
    auto pass2 = [&](auto exact_tag, auto hat_tag) __attribute__((always_inline)) {
      constexpr bool kExact = decltype(exact_tag)::value;
      constexpr bool kHat = decltype(hat_tag)::value;
      for (std::size_t i = 0; i < n_owned; ++i) {
        if (woff[i] == woff[i + 1]) continue;
        Vec<D> fi = f[i];
        Ang<D> ti = Ang<D>::Zero();
        if constexpr (rot) ti = tq[i];
        const Vec<D> xi = s.x[i];
        const Real ri = s.radius[i];
        const int mi = s.material[i];
        for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
          const auto& wall = walls[wid[k]];
          const auto& ws = wstate_[wid[k]];
          ContactState<D> c;
          if (!wall_contact(wall, ws.off, ws.reach, xi, ri, c.n, c.delta)) continue;
          c.ri = ri;
          c.rj = 0;
          c.vi = s.v[i];
          c.vj = ws.vel;
          c.delta_d = c.delta;
          const bool acting = acts_in_window(c, resolve, hw);
          // ForceInput::x0 (as exact_onset): the overlaps at the step's two ends, as it will
          // produce them.
          Real da = 0, db = 0, approach = 0;
          bool onset = false;
          if constexpr (kExact) {
            da = ri - wall_gap(wall, X0[i], ws.off0);
            db = ri - wall_gap(wall, X0[i] + (2 * hw) * s.v[i], ws.off1);
            approach = (c.vi - c.vj).dot(c.n);
            onset = onset_step(acting, c.delta - std::abs(approach) * hw<0, da> 0, db > 0);
          }
          if (!acting) {
            // In contact at one end of the step although the linear test from the midpoint
            // misses it: only the dashpot's impulse (the overlap is <= 0 at the midpoint).
            if constexpr (damp)
              if (onset) fi += onset_dfn(c_wall_[k], da, db, 2 * hw, 0) * c.n;
            continue;
          }
          if constexpr (rot) {
            c.wi = s.w[i];
            c.wj.setZero();
          }
          if constexpr (damp) c.c_damp = c_wall_[k];
          const particles::PairParams& pw = pairs(mi, wall.material);
          auto r =
              k_wall_.empty() ? law_.template evaluate<D>(pw, c) : law_.template evaluate<D>(with_k(pw, k_wall_[k]), c);
          if constexpr (damp) {
            if (onset) r.force += onset_dfn(c.c_damp, da, db, 2 * hw, c.phi * approach) * c.n;
            if constexpr (kHat)
              r.force +=
                  hat_dfn(c.c_damp, s.inv_mass[i], c.delta, (c.vi - c.vj).dot(c.n), hw, c.phi, s.clump[i] < 0) * c.n;
          }
          fi += r.force;
          if constexpr (rot) ti += r.torque;
          track_overlap(st, c.delta, ri);
        }
        f[i] = fi;
        if constexpr (rot) tq[i] = ti;
      }
    };
    // Without the exact onset impulse or the hat: each contact's geometry (wall_contact)
    // grain by grain, its law in lanes (wall_math), each grain's
    // contacts added in its wall order as pass 2 adds them.
    auto wall_lanes = [&] {
      WallBlock& wb = wblock_;
      const WallFn wall_eval = wall_fn(isa_, resolve);
      int mw = 0;
      auto add = [&] {
        wall_eval(law_, wb, mw, hw);
        for (int q = 0; q < mw; ++q) {
          if (wb.act[q] == 0) continue;
          const std::uint32_t i = wb.i[q];
          for (int c = 0; c < D; ++c) f[i](c) += wb.f[c][q];
          if constexpr (rot)
            for (int c = 0; c < kAngDim<D>; ++c) tq[i](c) += wb.t[c][q];
          track_overlap(st, wb.delta[q], wb.ri[q]);
        }
        mw = 0;
      };
      for (std::size_t i = 0; i < n_owned; ++i) {
        if (woff[i] == woff[i + 1]) continue;
        const Vec<D> xi = s.x[i];
        const Real ri = s.radius[i];
        const int mi = s.material[i];
        for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
          const auto& wall = walls[wid[k]];
          const auto& ws = wstate_[wid[k]];
          Vec<D> n;
          Real delta;
          if (!wall_contact(wall, ws.off, ws.reach, xi, ri, n, delta)) continue;
          const particles::PairParams& pw = pairs(mi, wall.material);
          wb.i[mw] = static_cast<std::uint32_t>(i);
          for (int c = 0; c < D; ++c) {
            wb.n[c][mw] = n(c);
            wb.rel[c][mw] = s.v[i](c) - ws.vel(c);
          }
          if constexpr (rot)
            for (int c = 0; c < kAngDim<D>; ++c) wb.wi[c][mw] = s.w[i](c);
          wb.delta[mw] = delta;
          wb.ri[mw] = ri;
          wb.k[mw] = k_wall_.empty() ? pw.k : k_wall_[k];
          wb.mu[mw] = pw.mu;
          if constexpr (damp) wb.cd[mw] = c_wall_[k];
          if (++mw == WallBlock::kSize) add();
        }
      }
      if (mw > 0) add();
    };
    if (X0)
      pass2(std::true_type{}, std::false_type{});
    else if (hat)
      pass2(std::false_type{}, std::true_type{});
    else
      wall_lanes();
    for (std::size_t i = s.n_owned; i < s.size(); ++i) {  // the ghosts' sums
      f[i].setZero();
      if constexpr (rot) tq[i].setZero();
    }
    for (std::uint32_t i : bad_) {
      f[i].setConstant(std::numeric_limits<Real>::quiet_NaN());
      if constexpr (rot) tq[i].setConstant(std::numeric_limits<Real>::quiet_NaN());
    }
    return st;
  }

  /// A grain's contact with a wall candidate (pass 2, grain by grain or in lanes): its unit
  /// normal n towards the wall displaced by off (a plane's -normal; else towards the closest
  /// point) and overlap delta. False: beyond reach (ForceLoop::WallState: the contact cannot act
  /// in this window).
  [[gnu::always_inline]] static bool wall_contact(const geometry::Wall<D>& wall, const Vec<D>& off, Real reach,
                                                  const Vec<D>& xi, Real ri, Vec<D>& n, Real& delta) {
    const Real lim = ri + reach;
    if (wall.kind == geometry::Wall<D>::Kind::Plane) {
      const Real dist = wall.plane_distance_at(xi, off);
      if (dist >= lim) return false;
      n = -wall.normal;
      delta = ri - dist;
      return true;
    }
    const Vec<D> d = wall.closest_point_at(xi, off) - xi;
    const Real R2 = d.squaredNorm();
    if (R2 >= lim * lim || R2 == 0) return false;
    const Real R = std::sqrt(R2);
    n = d * (1 / R);
    delta = ri - R;
    return true;
  }

  /// Distance from x to the wall displaced by off (its gap).
  static Real wall_gap(const geometry::Wall<D>& w, const Vec<D>& x, const Vec<D>& off) {
    if (w.kind == geometry::Wall<D>::Kind::Plane) return w.plane_distance_at(x, off);
    return (w.closest_point_at(x, off) - x).norm();
  }

  /// ForceInput::x0, pairs and walls alike: is this an onset or exit step (not a bulk step of
  /// the matched map)? Acting by the linear window test over only part of the window
  /// (partial), or out of contact at an end of the step (in0, in1: in contact at its start /
  /// end as the step produces them); or not acting but in contact at an end.
  static bool onset_step(bool acting, bool partial, bool in0, bool in1) {
    return acting ? (partial || !in0 || !in1) : (in0 || in1);
  }
  /// ... and the normal force on i (along n) that turns the window's dashpot term
  /// (c * windowed: phi * rate, 0 where it did not act) into the exact impulse
  /// c (delta+_end - delta+_start) / h.
  static Real onset_dfn(Real c, Real da, Real db, Real h, Real windowed) {
    return -c * ((std::max<Real>(db, 0) - std::max<Real>(da, 0)) / h - windowed);
  }

  /// ForceInput::x0: the lanes whose window is only partly in contact take the dashpot's
  /// impulse from their overlaps at the step's start (x0) and end (x0 + h v, as the midpoint
  /// step moves them): the block's phi * c * rate is replaced by c (delta+_end - delta+_start) / h
  /// along the normal. Only the linear law's constant coefficient (step matching).
  /// The same bits from either side of the pair (n and the velocity difference change sign,
  /// the overlaps and the rate do not), so the pair's force stays antisymmetric.
  void exact_onset(PairBlock<D>& b, int m, const Vec<D>* V, const Vec<D>* X0, Real h) const {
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
      if (!onset_step(acting, b.part[q] != 0, q0 < rs2, q1 < rs2)) continue;
      const Real da = rs - std::sqrt(q0), db = rs - std::sqrt(q1);
      const Vec<D> n = lane_normal(b, q);
      if (!acting) {
        // In contact at one end of the step although the block's linear test from the
        // midpoint misses it (the overlap is <= 0 there: no spring, no friction): only the
        // dashpot's impulse, as a lane of its own.
        const Real fn = onset_dfn(b.cd[q], da, db, h, 0);
        for (int c = 0; c < D; ++c) b.f[c][q] = fn * n(c);
        for (int c = 0; c < PairBlock<D>::A; ++c) b.m[c][q] = 0;
        b.act[q] = 1;
        continue;
      }
      const Real corr = onset_dfn(b.cd[q], da, db, h, b.phi[q] * b.rate[q]);  // along n, on i
      for (int c = 0; c < D; ++c) b.f[c][q] += corr * n(c);
    }
  }

  /// A lane's unit normal (i to j) as the block forms it (pair_block_math): the same bits.
  Vec<D> lane_normal(const PairBlock<D>& b, int q) const {
    const Real R = std::sqrt(b.r2[q]);
    Real inv = 1 / R;
    if constexpr (Law::friction::enabled && D == 3) {  // (pair_block.hpp: lane_frame)
      Real w[3], fs;
      lane_frame<typename Law::friction>(b, q, R, law_.v_eps, inv, w, fs);
    }
    Vec<D> n;
    for (int c = 0; c < D; ++c) n(c) = b.d[c][q] * inv;
    return n;
  }

  /// ForceInput::hat, pairs and walls alike: the normal force on i (along n) that turns the
  /// law's dashpot, -phi c u (sampled, or over the box window [-h, h] where it is partly in
  /// contact), into its Stormer mean -c u_c W: W the weight in contact of the hat
  /// (h - |s|) / h^2 over [-h, h] on the linear overlap delta + u_c s (U = |u_c|, s0 = -delta / U
  /// the crossing: W = (h - s0)^2 / 2h^2 for 0 <= s0 < h, 1 - (h + s0)^2 / 2h^2 for -h < s0 < 0).
  /// u_c: the predicted rate u is the BDF2 derivative of the last three positions, exact for a
  /// quadratic overlap; the dashpot's onset (or exit) tau = delta / u ago (0 < tau < 2 h) made
  /// the overlap's acceleration jump by Da = -c |u| im, which that stencil sees as an error
  /// Da E(tau), E = tau (3 tau - 4 h) / 4h up to h, -(tau - 2 h)^2 / 4h up to 2 h; u_c = u - Da E.
  /// kink false (a clump member, whose force sees its body's half-step velocity instead):
  /// u_c = u. The spring stays sampled (it is continuous at the onset, and its sample depends on
  /// the positions only: the undamped bounce stays time-reversible, restitution exact; its hat
  /// mean, which needs the rate, gave 8.6e-7 there). 0 for a contact wholly in contact over
  /// the hat and older than 2 h (the matched map's bulk step). Measured in a model of the test
  /// first (1D, the ball-wall impact over 16 onset phases, 50 steps per contact, zeta 0.5): the
  /// worst restitution error -1.31e-3 (box window) -> -1.31e-4, third order in h.
  static Real hat_dfn(Real c, Real im, Real delta, Real u, Real h, Real phi, bool kink) {
    const bool recent = kink && crossed_within(delta, u, 2 * h);  // 0 < tau = delta / u < 2 h
    if (!recent && !(delta - std::abs(u) * h < 0)) return 0;
    Real uc = u;
    if (recent) {
      const Real tau = delta / u;
      const Real e = tau <= h ? tau * (3 * tau - 4 * h) / (4 * h) : -(tau - 2 * h) * (tau - 2 * h) / (4 * h);
      uc = u + c * std::abs(u) * im * e;
    }
    const Real U = std::abs(uc);
    Real w = 1;  // wholly in contact over the hat
    if (delta - U * h < 0) {
      const Real s0 = U > 0 ? -delta / U : (delta > 0 ? -h : h);
      if (s0 >= h) {
        w = 0;
      } else if (s0 >= 0) {
        w = (h - s0) * (h - s0) / (2 * h * h);
      } else {
        w = 1 - (h + s0) * (h + s0) / (2 * h * h);
      }
    }
    return -c * (uc * w - phi * u);
  }

  /// ForceInput::hat: hat_dfn on the block's acting lanes that are partly in contact over the
  /// hat or may have started within 2 h (the rest are bulk steps, left as they are). The same
  /// bits from either side of the pair (n and the velocity difference change sign; the
  /// overlap, the rate and im_i + im_j do not).
  void hat_onset(PairBlock<D>& b, int m, const Real* IM, const Id* CL, Real h) const {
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
      const Vec<D> n = lane_normal(b, q);
      const Real fn = hat_dfn(b.cd[q], IM[i] + IM[j], b.delta[q], b.rate[q], h, b.phi[q], CL[i] < 0 && CL[j] < 0);
      for (int c = 0; c < D; ++c) b.f[c][q] += fn * n(c);
    }
  }

  /// Pairs and walls alike: with the window (resolve), does the dashpot act over part of it
  /// (then c.phi and c.delta_d say how much; a window wholly in contact keeps phi = 1)?
  /// Without it, is the contact closed?
  [[gnu::always_inline]] static bool acts_in_window(ContactState<D>& c, bool resolve, Real hw) {
    if (!resolve) return c.delta > 0;
    const Real rate = (c.vi - c.vj).dot(c.n);
    return !(c.delta - std::abs(rate) * hw < 0) || active_part(c.delta, rate, hw, c.phi, c.delta_d);
  }

  /// The block's terms rounded (round_block) and its lane statistics (lane_stats), in the
  /// instruction set of the pair block: the terms in one unit into qf, or (two) in i's unit into
  /// qf and in j's into qg. False: some acting lane's term is out of range.
  bool round_terms(PairBlock<D>& b, int n, Real to_units, bool two, std::size_t n_owned, ForceStats& st) const {
    return simd::call<RoundKernel>(isa_, b, n, to_units, two, n_owned, st);
  }
  struct RoundKernel {
    [[gnu::always_inline]] static bool run(PairBlock<D>& b, int n, Real to_units, bool two, std::size_t n_owned,
                                           ForceStats& st) {
      return round_all(b, n, to_units, two, n_owned, st);
    }
  };
  [[gnu::always_inline]] static bool round_all(PairBlock<D>& b, int n, Real to_units, bool two, std::size_t n_owned,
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

  /// The fixed-point units (FixedSum), at each list build: 2^-47 of the reference force, from
  /// ForceInput::force_ref_mat (Simulation::force_reference(a): the pairs of the materials grains
  /// can have, the same on every rank) or, for a caller without it, the whole pair table at
  /// this store's largest radius. unit_ (the largest reference) and each material's; two_
  /// where some material's unit differs from unit_ (0: a material no grain has, unit_).
  void resolve_units(const ForceInput<D>& in) {
    const std::size_t nm = static_cast<std::size_t>(in.pairs->size());
    const std::vector<Real>* ref = in.force_ref_mat && in.force_ref_mat->size() >= nm ? in.force_ref_mat : nullptr;
    Real fref = 0;
    if (ref) {
      for (std::size_t a = 0; a < nm; ++a) fref = std::max(fref, (*ref)[a]);
    } else {
      Real kmax = 0, r = 0;
      for (std::size_t a = 0; a < nm; ++a)
        for (std::size_t b = 0; b < nm; ++b)
          kmax = std::max(kmax, (*in.pairs)(static_cast<int>(a), static_cast<int>(b)).k);
      for (std::size_t i = 0; i < in.store->size(); ++i) r = std::max(r, in.store->radius[i]);
      fref = Law::normal_law::force(kmax, r);
    }
    unit_ = FixedSum::unit_for(fref);
    unit_mat_.assign(nm, unit_);
    two_ = false;
    for (std::size_t a = 0; ref && a < nm; ++a) {
      if ((*ref)[a] > 0) unit_mat_[a] = FixedSum::unit_for((*ref)[a]);
      two_ |= unit_mat_[a] != unit_;
    }
    to_units_mat_.resize(nm);
    for (std::size_t a = 0; a < nm; ++a) to_units_mat_[a] = 1 / unit_mat_[a];
  }

  /// Pass 2's wall contacts in lanes (wall_math), in the grains' wall order.
  struct WallBlock {
    static constexpr int kSize = 64;
    alignas(64) Real n[D][kSize];    ///< unit normal from the grain towards the wall
    alignas(64) Real rel[D][kSize];  ///< v_i - v_wall
    alignas(64) Real wi[kAngDim<D>][kSize];
    alignas(64) Real delta[kSize];
    alignas(64) Real ri[kSize];
    alignas(64) Real k[kSize];
    alignas(64) Real mu[kSize];
    alignas(64) Real cd[kSize];
    alignas(64) Real f[D][kSize];           ///< out: the force on the grain
    alignas(64) Real t[kAngDim<D>][kSize];  ///< out: the torque (with friction)
    alignas(64) Real act[kSize];            ///< out: 1 where the contact acts
    std::uint32_t i[kSize];
  };
  /// Lanes [0, m) of a wall block: acts_in_window and ContactLaw::evaluate on the wall's
  /// ContactState (its n and overlap given; r_j = 0, w_j = 0), written out without branches: the
  /// same operations in the same order, so the same bits as pass 2 grain by grain (which the
  /// exact onset impulse and the hat keep). Resolve: the onset window.
  template <bool R>
  [[gnu::always_inline]] static void wall_math(const Law& law, WallBlock& wb, int m, Real hw) {
    constexpr bool damp = Law::dashpot::enabled;
    constexpr bool fric = Law::friction::enabled;
    const Real v_eps = law.v_eps;
    for (int q = 0; q < m; ++q) {
      Real nn[D], rel[D];
      for (int c = 0; c < D; ++c) {
        nn[c] = wb.n[c][q];
        rel[c] = wb.rel[c][q];
      }
      const Real delta = wb.delta[q];
      Real rate = rel[0] * nn[0] + rel[1] * nn[1];
      if constexpr (D == 3) rate = rate + rel[2] * nn[2];
      const LaneWindow win = lane_window<R>(delta, rate, hw, 2 * hw);
      const bool act = win.act;
      Real fe;
      const Real fn = lane_normal_force<Law>(wb.k[q], damp ? wb.cd[q] : Real(0), delta, win, rate, fe);
      Real f[D];
      for (int c = 0; c < D; ++c) f[c] = fn * nn[c];
      const Real ri = wb.ri[q];
      if constexpr (fric && D == 2) {
        const Real t0 = -nn[1], t1 = nn[0];
        const Real slip = (rel[0] * t0 + rel[1] * t1) + (wb.wi[0][q] * ri + Real(0) * Real(0));
        const Real ft = -wb.mu[q] * fe * slip * Law::friction::scale(std::abs(slip), v_eps);
        f[0] = f[0] + ft * t0;
        f[1] = f[1] + ft * t1;
        wb.t[0][q] = ri * ft;
      } else if constexpr (fric) {
        Real sp[3], vr[3], vt[3], ff[3];
        for (int c = 0; c < 3; ++c) sp[c] = ri * wb.wi[c][q] + Real(0) * Real(0);  // (r_j w_j: 0)
        const Real cr[3] = {sp[1] * nn[2] - sp[2] * nn[1], sp[2] * nn[0] - sp[0] * nn[2],
                            sp[0] * nn[1] - sp[1] * nn[0]};
        for (int c = 0; c < 3; ++c) vr[c] = rel[c] + cr[c];
        const Real vrn = (vr[0] * nn[0] + vr[1] * nn[1]) + vr[2] * nn[2];
        for (int c = 0; c < 3; ++c) vt[c] = vr[c] - vrn * nn[c];
        const Real vtn = std::sqrt((vt[0] * vt[0] + vt[1] * vt[1]) + vt[2] * vt[2]);
        const Real sc = -wb.mu[q] * fe * Law::friction::scale(vtn, v_eps);
        for (int c = 0; c < 3; ++c) ff[c] = vt[c] * sc;
        for (int c = 0; c < 3; ++c) f[c] = f[c] + ff[c];
        wb.t[0][q] = ri * (nn[1] * ff[2] - nn[2] * ff[1]);
        wb.t[1][q] = ri * (nn[2] * ff[0] - nn[0] * ff[2]);
        wb.t[2][q] = ri * (nn[0] * ff[1] - nn[1] * ff[0]);
      }
      for (int c = 0; c < D; ++c) wb.f[c][q] = f[c];
      wb.act[q] = act ? Real(1) : Real(0);
    }
  }
  // The vectorised kernels, each built for SSE2, AVX2 and AVX-512 by simd::pick.
  template <bool R>
  struct WallLaneKernel {
    [[gnu::always_inline]] static void run(const Law& law, WallBlock& wb, int m, Real hw) {
      wall_math<R>(law, wb, m, hw);
    }
  };
  template <bool R, bool P>
  struct BlockKernel {
    [[gnu::always_inline]] static void run(const Law& law, PairBlock<D>& b, int n, Real hw) {
      pair_block_math<D, Law, R, P>(law, b, n, hw);
    }
  };
  /// The block with its terms rounded in one unit (pair_block_math's Round) and its lane
  /// statistics. False: some acting lane is out of range.
  template <bool R>
  struct BlockRoundKernel {
    [[gnu::always_inline]] static bool run(const Law& law, PairBlock<D>& b, int n, Real hw, Real to_units,
                                           std::size_t n_owned, ForceStats& st) {
      const bool ok = pair_block_math<D, Law, R, false, true>(law, b, n, hw, to_units);
      lane_stats(b, n, n_owned, st);
      return ok;
    }
  };
  using WallFn = void (*)(const Law&, WallBlock&, int, Real);
  static WallFn wall_fn(simd::Isa isa, bool resolve) {
    return resolve ? simd::pick<WallLaneKernel<true>, const Law&, WallBlock&, int, Real>(isa)
                   : simd::pick<WallLaneKernel<false>, const Law&, WallBlock&, int, Real>(isa);
  }
  using BlockFn = void (*)(const Law&, PairBlock<D>&, int, Real);
  static BlockFn block_fn(simd::Isa isa, bool resolve, bool part) {
    using A = const Law&;
    using B = PairBlock<D>&;
    if (!resolve) return simd::pick<BlockKernel<false, false>, A, B, int, Real>(isa);
    return part ? simd::pick<BlockKernel<true, true>, A, B, int, Real>(isa)
                : simd::pick<BlockKernel<true, false>, A, B, int, Real>(isa);
  }
  using BlockRoundFn = bool (*)(const Law&, PairBlock<D>&, int, Real, Real, std::size_t, ForceStats&);
  /// None in 2D (compute's `fused`: not built there).
  static BlockRoundFn block_round_fn(simd::Isa isa, bool resolve) {
    if constexpr (D == 2) {
      return nullptr;
    } else {
      using A = const Law&;
      using B = PairBlock<D>&;
      return resolve ? simd::pick<BlockRoundKernel<true>, A, B, int, Real, Real, std::size_t, ForceStats&>(isa)
                     : simd::pick<BlockRoundKernel<false>, A, B, int, Real, Real, std::size_t, ForceStats&>(isa);
    }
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

  /// Largest overlap / radius, without a division per contact.
  static void track_overlap(ForceStats& st, Real delta, Real r) {
    if (delta > st.max_overlap_ratio * r) st.max_overlap_ratio = delta / r;
    ++st.contacts;
  }

  /// Some lane's term was out of FixedSum's range or not finite (a blow-up): its owned grains
  /// get NaN forces (the blow-up guard reports them).
  void flag_out_of_range(const PairBlock<D>& b, int m, std::size_t n_owned, bool two, Real to_units) const {
    for (int q = 0; q < m; ++q) {
      bool ok = true;
      if (b.act[q] == 0) continue;
      const Real su = two ? std::max(b.ui[q], b.uj[q]) : to_units;
      for (int c = 0; c < D; ++c) ok &= std::abs(b.f[c][q] * su) < FixedSum::kLimit;
      for (int c = 0; c < kTerms - D; ++c) ok &= std::abs(b.m[c][q] * su) < FixedSum::kLimit;
      if (ok) continue;
      bad_.push_back(b.i[q]);
      if (b.j[q] < n_owned) bad_.push_back(b.j[q]);
    }
  }

  bool rotation() const override { return Law::friction::enabled; }
  std::string describe() const override {
    return std::string(Law::normal_law::name) + (Law::dashpot::enabled ? "+dashpot" : "") + ", friction " +
           Law::friction::name + " (pair block: " + simd::name(isa_) + ")";
  }

 private:
  Law law_;
  simd::Isa isa_;  ///< the instruction set of the block, the wall lanes and the sums' conversion
  /// Terms a contact adds to a grain: the force, and with friction the moment.
  static constexpr int kTerms = D + (Law::friction::enabled ? kAngDim<D> : 0);
  /// A fixed-point sum (FixedSum) kept in the place of a double of f or tq.
  using Sum = std::uint64_t __attribute__((may_alias));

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
  std::vector<std::uint32_t>
      hi_;  ///< the half list's owner of entry h: the pair (hi_[h], partners[h]), evaluated from hi_'s side
  std::vector<Real> c_pair_, c_wall_;  ///< dashpot coefficients per half entry / wall candidate
  Real c_one_ = 0;                     ///< c_pair_ empty: the one coefficient of every pair
  Real r_one_ = 0;                     ///< > 0: every grain's radius (prepare_pairs), else 0
  std::vector<Real> k_pair_, k_wall_;  ///< step matching: the stiffness per half entry / wall candidate (else empty)
  // Per evaluation (capacity kept between steps: no allocation once the contact count is reached).
  mutable std::vector<std::uint32_t> bad_;  ///< owned grains with a term out of range
  mutable WallBlock wblock_;                ///< pass 2's wall contacts
  mutable PairBlock<D> block_;              ///< pass 1's gathered candidates
  Real unit_ = 1;                           ///< resolve_units
  bool two_ = false;
  std::vector<Real> unit_mat_, to_units_mat_;
  struct WallState {
    Vec<D> off, vel;
    Vec<D> off0, off1;  ///< ForceInput::x0: the offsets at the step's start and end
    Real reach;         ///< with onset resolution: how far a grain can close on this wall in half the window
  };
  mutable std::vector<WallState, Eigen::aligned_allocator<WallState>> wstate_;
};

}  // namespace

namespace detail {

/// The loop of (D, Dp) and the normal and friction laws o names (names checked by the caller).
template <int D, class Dp>
std::unique_ptr<ForceKernel<D>> make_loop_for(const ContactOptions& o) {
  std::unique_ptr<ForceKernel<D>> out;
  for_each_law<NormalLaws>([&]<class N>() {
    if (o.normal != N::name) return;
    for_each_law<FrictionLaws>([&]<class F>() {
      if (o.friction != F::name) return;
      ContactLaw<N, Dp, F> law;
      law.set_v_eps(o.v_eps);
      out = std::make_unique<ForceLoop<D, ContactLaw<N, Dp, F>>>(law, simd::supported(o.isa));
    });
  });
  return out;
}

}  // namespace detail
}  // namespace granula::contact
