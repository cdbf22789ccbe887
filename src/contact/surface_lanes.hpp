// The pair lanes of the rolling and cohesion pass (private to the contact module): a block of
// pair contacts in structure-of-arrays form and its law, written once and built for each
// instruction set (simd::pick) as the contact loop's pair block is. SurfacePass
// (rolling_cohesion.cpp) gathers the blocks, calls the law and scatters the terms.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "granula/contact/fixed_sum.hpp"
#include "granula/contact/rolling_cohesion.hpp"
#include "granula/core/simd.hpp"

namespace granula::contact {

template <int D>
struct SurfaceLanes {
  static constexpr int kSize = 64;
  static constexpr int A = kAngDim<D>;
  // In: the pair (a, b) from the side it is listed under (d = x_b - x_a), radii, w_a - w_b,
  // 1 / I_r, the pair's k (or kr of Hertz from E and nu), mu_r and k_c. Every formula below is
  // symmetric in a and b (or negated exactly), so the pair's other side gives the same bits.
  alignas(64) Real d[D][kSize];
  alignas(64) Real r2[kSize];
  alignas(64) Real ri[kSize];
  alignas(64) Real rj[kSize];
  alignas(64) Real wr[A][kSize];
  alignas(64) Real iir[kSize];
  alignas(64) Real k[kSize];
  alignas(64) Real kr[kSize];
  alignas(64) Real mu_r[kSize];
  alignas(64) Real kc[kSize];
  // EPSD: the committed rolling angle (a's side), eta_r, 1 / I_r (sum of 1 / (J + m r^2)), 2D's
  // orientation of the stored angle (+1: a has the lower id), the history entry; the stage's tau.
  alignas(64) Real phi[A][kSize];
  alignas(64) Real eta[kSize];
  alignas(64) Real iia[kSize];
  alignas(64) Real sg[kSize];
  std::uint32_t h[kSize];
  Real tau = 0;
  // EPSD out: the rolling rate (without its twist), the spring's stiffness and limit.
  alignas(64) Real wt[A][kSize];
  alignas(64) Real krr[kSize];
  alignas(64) Real mm[kSize];
  // Out: the unit normal, the overlap, R*, the elastic force, the cohesion along n (on a) and
  // the couple on a.
  alignas(64) Real n[D][kSize];
  alignas(64) Real delta[kSize];
  alignas(64) Real rs[kSize];
  alignas(64) Real fe[kSize];
  alignas(64) Real fn[kSize];
  alignas(64) Real m[A][kSize];
  /// The force on a (D) and the couple on a (A) in fixed-point units (FixedSum), and whether
  /// they are in range.
  alignas(64) std::uint64_t q[D + A][kSize];
  alignas(64) Real ok[kSize];
  std::uint32_t a[kSize], b[kSize];
  int pair[kSize];  ///< the material pair's index (a n_mat + b)
};

namespace {

/// The pair lanes' law (SurfacePass::wall_term's, for pairs), every value computed, then
/// selected: the loop vectorises. t: the 2D disk thickness (0: the smaller disk's diameter); h:
/// the capped couple's window. Without JKR (whose term flush adds lane by lane) the terms are
/// rounded to fixed point here (fu, tu: 1 / the units; 0: not rounded).
template <int D, class Normal, int kRoll, bool kSjkr>
struct LaneMath {
  [[gnu::always_inline]] static void run(SurfaceLanes<D>& b, int m, Real h, Real t, Real fu, Real tu) {
    constexpr int A = kAngDim<D>;
    for (int q = 0; q < m; ++q) {
      const Real R = std::sqrt(b.r2[q]);
      const Real inv = 1 / R;
      Real n[D];
      for (int c = 0; c < D; ++c) n[c] = b.d[c][q] * inv;
      for (int c = 0; c < D; ++c) b.n[c][q] = n[c];
      const Real ri = b.ri[q], rj = b.rj[q];
      const Real rsum = ri + rj;
      const Real delta = rsum - R;
      const Real rs = ri * rj / rsum;
      const Real kk = b.kr[q] > 0 ? b.kr[q] * std::sqrt(rs) : b.k[q];
      const Real fe_any = Normal::force(kk, delta);
      const Real fe = delta > 0 ? fe_any : Real(0);
      b.delta[q] = delta;
      b.rs[q] = rs;
      b.fe[q] = fe;
      Real fn = 0;
      if constexpr (kSjkr) {
        // The lens' circle from the three sides: 4 R^2 a^2 = (rsum - R)(rsum + R)(R + dr)(R - dr),
        // dr = r_a - r_b (from b's side -dr: the same two factors, swapped).
        const Real dr = ri - rj;
        const Real p1 = (rsum - R) * (rsum + R), p2 = (R + dr) * (R - dr);
        const Real a2 = std::max<Real>(p1 * p2 * (0.25 * inv * inv), 0);
        Real area;
        if constexpr (D == 3) {
          area = kPi * a2;
        } else {
          const Real tt = t > 0 ? t : 2 * std::min(ri, rj);
          area = 2 * std::sqrt(a2) * tt;
        }
        fn = delta > 0 ? b.kc[q] * area : Real(0);
      }
      b.fn[q] = fn;
      Real mo[A];
      for (int c = 0; c < A; ++c) mo[c] = 0;
      if constexpr (kRoll != 0) {
        Real wt[A];
        if constexpr (D == 3) {
          const Real wn_ = (b.wr[0][q] * n[0] + b.wr[1][q] * n[1]) + b.wr[2][q] * n[2];
          for (int c = 0; c < 3; ++c) wt[c] = b.wr[c][q] - wn_ * n[c];
        } else {
          wt[0] = b.wr[0][q];
        }
        Real w2 = wt[0] * wt[0];
        if constexpr (D == 3) w2 = (w2 + wt[1] * wt[1]) + wt[2] * wt[2];
        if constexpr (kRoll == 1) {
          const Real wn = std::sqrt(w2);
          // |M| = min(mu_r R* F_e, I_r |w_t| / h) (h = 0: the first) as a factor on w_t, with one
          // division: min(A, wn / B) / wn = min(A B, wn) / (wn B), A = mu_r R* F_e, B = h / I_r.
          const Real Am = b.mu_r[q] * rs * fe, B = b.iir[q] * h;
          const Real s_any = h > 0 ? std::min(Am * B, wn) / (wn * B) : Am / wn;
          const bool on = (wn > 0) & (Am > 0);
          const Real sc = on ? s_any : Real(0);
          for (int c = 0; c < A; ++c) mo[c] = wt[c] * -sc;
        } else {
          // EPSD: M_k = -k_r (phi_0 without its part along n + tau w_t), at most mu_r R* F_e;
          // below it the dashpot -eta_r 2 sqrt(I_r k_r) w_t.
          const Real kn_any = Normal::stiffness(kk, delta);
          const Real kn = delta > 0 ? kn_any : Real(0);
          const Real krr = 2.25 * kn * (b.mu_r[q] * b.mu_r[q]) * (rs * rs);
          const Real lim = b.mu_r[q] * rs * fe;
          Real ph[A];
          if constexpr (D == 3) {
            const Real pn = (b.phi[0][q] * n[0] + b.phi[1][q] * n[1]) + b.phi[2][q] * n[2];
            for (int c = 0; c < 3; ++c) ph[c] = (b.phi[c][q] - pn * n[c]) + b.tau * wt[c];
          } else {
            ph[0] = b.phi[0][q] + b.tau * wt[0];
          }
          Real p2 = ph[0] * ph[0];
          if constexpr (D == 3) p2 = (p2 + ph[1] * ph[1]) + ph[2] * ph[2];
          const Real mk = krr * std::sqrt(p2);
          const bool plastic = mk > lim;
          const Real cut = plastic ? lim / mk : Real(1);  // (0 / 0 never: mk > lim >= 0)
          const Real cr = b.eta[q] * 2 * std::sqrt(krr / b.iia[q]);
          const Real cd = plastic ? Real(0) : cr;
          for (int c = 0; c < A; ++c) mo[c] = fe > 0 ? -krr * ph[c] * cut - cd * wt[c] : Real(0);
          for (int c = 0; c < A; ++c) b.wt[c][q] = wt[c];
          b.krr[q] = krr;
          b.mm[q] = lim;
        }
      }
      for (int c = 0; c < A; ++c) b.m[c][q] = mo[c];
      if (fu > 0) {  // (the terms rounded: FixedSum::round, in range |y| < kLimit)
        bool ok = true;
        for (int c = 0; c < D; ++c) {
          const Real y = fn * n[c] * fu;
          ok &= std::abs(y) < FixedSum::kLimit;
          b.q[c][q] = FixedSum::round(y);
        }
        for (int c = 0; c < A; ++c) {
          const Real y = mo[c] * tu;
          ok &= std::abs(y) < FixedSum::kLimit;
          b.q[D + c][q] = FixedSum::round(y);
        }
        b.ok[q] = ok ? Real(1) : Real(0);
      }
    }
  }
};

template <int D>
using LanesFn = void (*)(SurfaceLanes<D>&, int, Real, Real, Real, Real);

template <int D, class Normal, int kRoll, bool kSjkr>
LanesFn<D> pick_lanes_of(simd::Isa isa) {
  return simd::pick<LaneMath<D, Normal, kRoll, kSjkr>, SurfaceLanes<D>&, int, Real, Real, Real, Real>(isa);
}

template <int D, class Normal, int kRoll>
LanesFn<D> pick_lanes(simd::Isa isa, bool sjkr) {
  return sjkr ? pick_lanes_of<D, Normal, kRoll, true>(isa) : pick_lanes_of<D, Normal, kRoll, false>(isa);
}
/// roll: 0 none, 1 constant, 2 EPSD.
template <int D, class Normal>
LanesFn<D> pick_lanes(simd::Isa isa, int roll, bool sjkr) {
  if (roll == 2) return pick_lanes<D, Normal, 2>(isa, sjkr);
  return roll == 1 ? pick_lanes<D, Normal, 1>(isa, sjkr) : pick_lanes<D, Normal, 0>(isa, sjkr);
}

}  // namespace

}  // namespace granula::contact
