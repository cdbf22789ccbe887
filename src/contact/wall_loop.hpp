// The contact loop's wall pass (private to the contact module): each owned grain's wall
// candidates, after the pair pass (pair_loop.hpp) has put its pair forces in f and tq. Its
// contacts are added in the grain's wall order: grain by grain (ContactLaw::evaluate) where an
// onset policy (onset.hpp) corrects them, else in lanes (wall_math) — both law_point, so the
// same bits.
#pragma once
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "granula/contact/fixed_sum.hpp"
#include "granula/core/simd.hpp"
#include "onset.hpp"
#include "pair_constants.hpp"
#include "wall_contacts.hpp"

namespace granula::contact {
namespace {

template <int D, class Law>
class WallLoop {
 public:
  using Constants = PairConstants<D, Law>;

  /// The walls' offsets and velocities at this evaluation's time, and how far a grain can
  /// close on each in half the window (with the window; else 0).
  [[gnu::hot]] void begin(const ForceInput<D>& in, const Window<D>& win) {
    const auto& walls = *in.walls;
    const Real hw = win.hw;
    const Vec<D>* X0 = win.x0;
    wstate_.resize(walls.size());
    general_ = false;
    for (const auto& w : walls) general_ = general_ || w.motion.rotating() || w.kind == geometry::Wall<D>::Kind::Mesh;
    for (std::size_t w = 0; w < walls.size(); ++w) {
      const auto& m = walls[w].motion;
      wstate_[w].pose = m.pose(in.t);
      wstate_[w].reach = win.resolve ? (1 + 1e-6) * (win.move + (X0 ? m.max_speed() : m.speed_at(in.t)) * hw) : 0;
      wstate_[w].centre = Geo::wall_centre_at(walls[w], wstate_[w].pose);
      if (X0) {
        wstate_[w].pose0 = m.pose(in.t - hw);
        wstate_[w].pose1 = m.pose(in.t + hw);
      }
      if (kSpring && in.v_half) wstate_[w].pose_half = m.pose(in.t_half);
    }
  }

  /// Adds each owned grain's wall contacts to its force and torque: grain by grain with the
  /// exact onset impulse (x0) or the hat, else in lanes. Built for each, so that a run without
  /// them pays nothing.
  [[gnu::hot]] void run(const Law& law, simd::Isa isa, const Constants& pc, const ForceInput<D>& in,
                        const Window<D>& win, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq,
                        ForceStats& st) const {
    if (win.x0)
      grain_by_grain<true, false>(law, pc, in, win, f, tq, st);
    else if (win.hat)
      grain_by_grain<false, true>(law, pc, in, win, f, tq, st);
    else
      lanes(law, isa, pc, in, win, f, tq, st);
  }

 private:
  static constexpr bool kRot = Law::friction::enabled;
  static constexpr bool kDamp = Law::dashpot::enabled;
  static constexpr bool kSpring = Law::friction::spring;
  static constexpr int kXi = D == 3 ? 3 : 1;

 public:
  using Geo = WallGeometry<D>;  ///< the contacts' geometry (wall_contacts.hpp)
  using WallState = typename Geo::State;
  using WallHit = typename Geo::Hit;
  static constexpr int kMaxHits = Geo::kMaxHits;

 private:
  template <bool kExact, bool kHat>
  void grain_by_grain(const Law& law, const Constants& pc, const ForceInput<D>& in, const Window<D>& win,
                      AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq, ForceStats& st) const {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const auto& walls = *in.walls;
    const auto& pairs = *in.pairs;
    const auto& woff = nl.wall_offsets();
    const auto& wid = nl.wall_ids();
    const std::uint32_t* toff = nl.wall_tri_offsets().data();
    const std::uint32_t* tris = nl.wall_tris().data();
    const Real hw = win.hw;
    const Vec<D>* X0 = win.x0;
    WallHit hits[kMaxHits];
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      if (woff[i] == woff[i + 1]) continue;
      Vec<D> fi = f[i];
      Ang<D> ti = Ang<D>::Zero();
      if constexpr (kRot) ti = tq[i];
      const Vec<D> xi = s.x[i];
      const Real ri = s.radius[i];
      const int mi = s.material[i];
      for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
        const auto& wall = walls[wid[k]];
        const auto& ws = wstate_[wid[k]];
        const int nh = Geo::contacts(wall, ws, toff, tris, k, xi, ri, hits);
        for (int hq = 0; hq < nh; ++hq) {
          const WallHit& hit = hits[hq];
          ContactState<D> c;
          c.n = hit.n;
          c.delta = hit.delta;
          c.ri = ri;
          c.rj = 0;
          c.vi = s.v[i];
          c.vj = hit.vw;
          c.delta_d = c.delta;
          const bool acting = onset::acts_in_window(c, win.resolve, hw);
          // ForceInput::x0 (as the pair loop's exact_onset): the overlaps at the step's two
          // ends, as it will produce them.
          Real da = 0, db = 0, approach = 0;
          bool onset = false;
          if constexpr (kExact) {
            da = ri - Geo::wall_gap(wall, hit.tri, X0[i], ws.pose0);
            db = ri - Geo::wall_gap(wall, hit.tri, X0[i] + (2 * hw) * s.v[i], ws.pose1);
            approach = (c.vi - c.vj).dot(c.n);
            onset = onset::onset_step(acting, c.delta - std::abs(approach) * hw<0, da> 0, db > 0);
          }
          if (!acting) {
            // In contact at one end of the step although the linear test from the midpoint
            // misses it: only the dashpot's impulse (the overlap is <= 0 at the midpoint).
            if constexpr (kDamp)
              if (onset) fi += onset::onset_dfn(pc.c_wall[k], da, db, 2 * hw, 0) * c.n;
            continue;
          }
          if constexpr (kRot) {
            c.wi = s.w[i];
            c.wj.setZero();
          }
          if constexpr (kSpring)
            if (in.v_half) {
              c.half = true;
              c.hvi = in.v_half[i];
              c.hvj = half_wall_velocity(ws, hit, xi, ri);
              c.hwi = in.w_half[i];
            }
          if constexpr (kDamp) c.c_damp = pc.c_wall[k];
          if constexpr (Law::friction::capped) c.stick = wall_stick(in, i);
          const particles::PairParams& pw = pairs(mi, wall.material);
          auto r = pc.k_wall.empty() ? law.template evaluate<D>(pw, c)
                                     : law.template evaluate<D>(with_k(pw, pc.k_wall[k]), c);
          if constexpr (kDamp) {
            if (onset) r.force += onset::onset_dfn(c.c_damp, da, db, 2 * hw, c.phi * approach) * c.n;
            if constexpr (kHat)
              r.force += onset::hat_dfn(c.c_damp, s.inv_mass[i], c.delta, (c.vi - c.vj).dot(c.n), hw, c.phi,
                                        !s.with_clumps || s.clump[i] < 0) *
                         c.n;
          }
          fi += r.force;
          if constexpr (kRot) ti += r.torque;
          if (in.wall_impulse) [[unlikely]]
            add_load(in, wid[k], xi + (ri - c.delta) * c.n, r.force);
          track_overlap(st, c.delta, ri);
        }
      }
      f[i] = fi;
      if constexpr (kRot) tq[i] = ti;
    }
  }

  /// The wall's velocity at a contact at ForceInput::t_half (its pose_half): a translating
  /// wall's, or a rotating one's at the contact point x_i + (r_i - delta) n.
  static Vec<D> half_wall_velocity(const WallState& ws, const WallHit& hit, const Vec<D>& xi, Real ri) {
    const geometry::Pose<D>& P = ws.pose_half;
    return P.rotating ? P.velocity_at(xi + (ri - hit.delta) * hit.n) : P.vel;
  }

  /// Without the exact onset impulse or the hat: each contact's geometry (wall_contact) grain
  /// by grain, its law in lanes (wall_math), each grain's contacts added in its wall order as
  /// grain_by_grain adds them.
  [[gnu::hot]] void lanes(const Law& law, simd::Isa isa, const Constants& pc, const ForceInput<D>& in,
                          const Window<D>& win, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq,
                          ForceStats& st) const {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const auto& walls = *in.walls;
    const auto& pairs = *in.pairs;
    const auto& woff = nl.wall_offsets();
    const auto& wid = nl.wall_ids();
    const std::uint32_t* toff = nl.wall_tri_offsets().data();
    const std::uint32_t* tris = nl.wall_tris().data();
    const Real hw = win.hw;
    WallBlock& wb = wblock_;
    WallHit hits[kMaxHits];
    [[maybe_unused]] const Ang<D>* WI = kSpring && in.w_half ? in.w_half : s.w.data();
    const WallFn wall_eval = wall_fn(isa, win.resolve, in.v_half != nullptr);
    // Locals, not loads through pc or this: the block's stores may alias those.
    const Real* const KW = pc.k_wall.empty() ? nullptr : pc.k_wall.data();
    [[maybe_unused]] const Real* const CW = pc.c_wall.data();
    const WallState* const WS = wstate_.data();
    int mw = 0;
    [[maybe_unused]] const Real* XS = in.wall_history_read ? in.wall_history_read->committed() : nullptr;
    [[maybe_unused]] const auto xw = static_cast<std::size_t>(in.wall_history_read ? in.wall_history_read->width() : 0);
    if constexpr (kSpring) wb.tau = in.history_offset;
    auto add = [&] {
      wall_eval(law, wb, mw, hw);
      if constexpr (kSpring)
        if (in.wall_history)
          record_spring(wb, mw, *in.wall_history, in.history_weight, in.history_last, 2 * hw, in.history_span, isa);
      for (int q = 0; q < mw; ++q) {
        if (wb.act[q] == 0) continue;
        const std::uint32_t i = wb.i[q];
        for (int c = 0; c < D; ++c) f[i](c) += wb.f[c][q];
        if constexpr (kRot)
          for (int c = 0; c < kAngDim<D>; ++c) tq[i](c) += wb.t[c][q];
        if (in.wall_impulse) [[unlikely]] {
          Vec<D> fq, nq;
          for (int c = 0; c < D; ++c) {
            fq(c) = wb.f[c][q];
            nq(c) = wb.n[c][q];
          }
          add_load(in, wb.w[q], s.x[i] + (wb.ri[q] - wb.delta[q]) * nq, fq);
        }
        track_overlap(st, wb.delta[q], wb.ri[q]);
      }
      mw = 0;
    };
    // The candidates' contacts: built twice, for walls that are all translated shapes (one
    // contact a candidate) and for any (meshes, rotations), so the first pays nothing for them.
    auto each = [&]<bool kGeneral>() {
      for (std::size_t i = 0; i < s.n_owned; ++i) {
        if (woff[i] == woff[i + 1]) continue;
        const Vec<D> xi = s.x[i];
        const Real ri = s.radius[i];
        const int mi = s.material[i];
        for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
          const auto& wall = walls[wid[k]];
          const WallState& ws = WS[wid[k]];
          // Without a mesh or a rotating wall, the one contact in place (plain_contact).
          const int nh = kGeneral ? Geo::contacts(wall, ws, toff, tris, k, xi, ri, hits)
                                  : (Geo::plain_contact(wall, ws, xi, ri, hits[0]) ? 1 : 0);
          for (int hq = 0; hq < nh; ++hq) {
            const Vec<D>& n = hits[hq].n;
            const Real delta = hits[hq].delta;
            const particles::PairParams& pw = pairs(mi, wall.material);
            wb.i[mw] = static_cast<std::uint32_t>(i);
            wb.w[mw] = wid[k];
            for (int c = 0; c < D; ++c) {
              wb.n[c][mw] = n(c);
              wb.rel[c][mw] = s.v[i](c) - hits[hq].vw(c);
            }
            // (A spring's slip is all the spin enters: with Verlet's half-step velocities,
            // ForceInput::v_half, the half-step spin, and hrel the half-step rel.)
            if constexpr (kRot)
              for (int c = 0; c < kAngDim<D>; ++c) wb.wi[c][mw] = WI[i](c);
            if constexpr (kSpring)
              if (in.v_half) {
                const Vec<D> vh = half_wall_velocity(ws, hits[hq], xi, ri);
                for (int c = 0; c < D; ++c) wb.hrel[c][mw] = in.v_half[i](c) - vh(c);
              }
            wb.delta[mw] = delta;
            wb.ri[mw] = ri;
            wb.k[mw] = KW ? KW[k] : pw.k;
            wb.mu[mw] = pw.mu;
            if constexpr (kDamp) wb.cd[mw] = CW[k];
            if constexpr (Law::friction::capped) wb.st[mw] = wall_stick(in, i);
            if constexpr (kSpring) {
              // A candidate's history entry is its first contact's (a mesh's deepest: see
              // mesh_contacts); a mesh's further contacts of the same grain keep none.
              const bool slot = hq == 0;
              wb.cand[mw] = slot ? k : kNoSlot;
              wb.ktr[mw] = pw.kt_ratio;
              for (int c = 0; c < kXi; ++c) wb.xi[c][mw] = XS && slot ? XS[k * xw + c] : Real(0);
            }
            if (++mw == WallBlock::kSize) add();
          }
        }
      }
    };
    if (general_)
      each.template operator()<true>();
    else
      each.template operator()<false>();
    if (mw > 0) add();
  }

  /// ForceInput::wall_impulse: the wall's share of this contact, weight x (the force on the
  /// wall, its torque about the wall's centre), rounded into the wall's order-free sums.
  void add_load(const ForceInput<D>& in, std::uint32_t w, const Vec<D>& point, const Vec<D>& force_on_grain) const {
    const Real s = -in.wall_impulse_weight / in.wall_impulse_unit;  // (on the wall: -F)
    const Vec<D> fw = s * force_on_grain;
    const Ang<D> tw = cross<D>(Vec<D>(point - wstate_[w].centre), fw);
    std::uint64_t* sum = in.wall_impulse + std::size_t{w} * (D + kAngDim<D>);
    for (int c = 0; c < D; ++c) sum[c] += FixedSum::round(fw(c));
    for (int c = 0; c < kAngDim<D>; ++c) sum[D + c] += FixedSum::round(tw(c));
  }

  /// CappedFriction: h / m_t of grain i on a wall (1 / m_t = 1 / m_i + r_i^2 / J_i).
  static Real wall_stick(const ForceInput<D>& in, std::size_t i) {
    const auto& s = *in.store;
    return in.step * (s.inv_mass[i] + s.radius[i] * s.radius[i] * s.inv_inertia[i]);
  }

  static particles::PairParams with_k(particles::PairParams p, Real k) {
    p.k = k;
    return p;
  }

  static constexpr std::uint32_t kNoSlot = kNoHistorySlot;

 private:
  /// Largest overlap / radius, without a division per contact.
  static void track_overlap(ForceStats& st, Real delta, Real r) {
    if (delta > st.max_overlap_ratio * r) st.max_overlap_ratio = delta / r;
    ++st.contacts;
  }

  /// The wall contacts in lanes (wall_math), in the grains' wall order.
  struct WallBlock {
    static constexpr int kSize = 64;
    alignas(64) Real n[D][kSize];    ///< unit normal from the grain towards the wall
    alignas(64) Real rel[D][kSize];  ///< v_i - v_wall
    alignas(64) Real hrel[D][kSize];  ///< ForceInput::v_half (wall_math's H): rel of the half-step velocities
    alignas(64) Real wi[kAngDim<D>][kSize];
    alignas(64) Real delta[kSize];
    alignas(64) Real ri[kSize];
    alignas(64) Real k[kSize];
    alignas(64) Real mu[kSize];
    alignas(64) Real cd[kSize];
    alignas(64) Real st[kSize];  ///< CappedFriction: h / m_t
    // SpringFriction (PairBlock's): in, the committed displacement and k_t's ratio; out, the
    // slip and |F_e|; each lane's wall candidate (its history entry).
    alignas(64) Real xi[3][kSize];
    alignas(64) Real ktr[kSize];
    alignas(64) Real ut[3][kSize];
    alignas(64) Real fe[kSize];
    alignas(64) Real ct[kSize];  ///< with a dashpot: the tangential dashpot's c_t (0: none)
    alignas(64) Real rate[kSize];                  ///< out: the approach rate (v_i - v_wall) . n (spring_onset_share)
    alignas(64) Real kt[kSize];                    ///< out: k_t (0 out of contact)
    std::uint32_t cand[kSize];                     ///< the lane's history entry (kNoSlot: none)
    const auto& normal_rows() const { return n; }  ///< (SpringRecordKernel)
    Real tau = 0;
    alignas(64) Real f[D][kSize];           ///< out: the force on the grain
    alignas(64) Real t[kAngDim<D>][kSize];  ///< out: the torque (with friction)
    alignas(64) Real act[kSize];            ///< out: 1 where the contact acts
    std::uint32_t i[kSize];
    std::uint32_t w[kSize];  ///< the lane's wall
  };

  /// SpringFriction's share of this stage for the wall lanes (record_spring_lanes, the pair
  /// lanes' own: h the window, for spring_onset_share; span the step, for
  /// truncate_spring_at_stage); each lane's entry its wall candidate (wb.cand), the proposal
  /// read from hist.
  static void record_spring(const WallBlock& wb, int m, ContactHistory& hist, Real weight, bool last, Real h, Real span,
                            simd::Isa isa) {
    record_spring_lanes<D>(wb, m, wb.cand, hist, weight, last, h, span, kDamp, isa, false);
  }

  /// Lanes [0, m) of a wall block: acts_in_window and law_point on the wall's contact (its n
  /// and overlap given; r_j = 0, w_j = 0), without branches: the same operations in the same
  /// order as ContactLaw::evaluate, so the same bits as grain_by_grain. R: the onset window.
  /// H (SpringFriction): the slip from hrel (velocity Verlet's half-step velocities), not rel.
  template <bool R, bool H = false>
  [[gnu::always_inline]] static void wall_math(const Law& law, WallBlock& wb, int m, Real hw) {
    // (law_point's kTotal lanes only for a law with a dashpot: the only one where it differs)
    if constexpr (Law::dashpot::enabled)
      if (law.total_limit != 0) return wall_lanes<R, H, true>(law, wb, m, hw);
    wall_lanes<R, H, false>(law, wb, m, hw);
  }
  template <bool R, bool H, bool kTotal>
  [[gnu::always_inline]] static void wall_lanes(const Law& law, WallBlock& wb, int m, Real hw) {
    constexpr bool damp = Law::dashpot::enabled;
    constexpr bool fric = Law::friction::enabled;
    const Real v_eps = law.v_eps;
    [[maybe_unused]] const auto& sv = H ? wb.hrel : wb.rel;  // (the spring's slip)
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
      const Real ri = wb.ri[q];
      // The spin terms as ContactLaw::evaluate forms them, r_i w_i + 0 * 0.
      Slip<D> slip;
      if constexpr (Law::friction::spring) {  // (from sv: the half-step velocities with Verlet, else rel)
        Real hr[D];
        for (int c = 0; c < D; ++c) hr[c] = sv[c][q];
        if constexpr (D == 2) {
          slip = slip_2d<typename Law::friction>(hr, nn, wb.wi[0][q] * ri + Real(0) * Real(0));
        } else {
          Real sp[3];
          for (int c = 0; c < 3; ++c) sp[c] = ri * wb.wi[c][q] + Real(0) * Real(0);
          slip = slip_from_normal<typename Law::friction>(hr, sp, nn, v_eps);
        }
      } else if constexpr (fric && D == 2) {
        slip = slip_2d<typename Law::friction>(rel, nn, wb.wi[0][q] * ri + Real(0) * Real(0));
      } else if constexpr (fric) {
        Real sp[3];
        for (int c = 0; c < 3; ++c) sp[c] = ri * wb.wi[c][q] + Real(0) * Real(0);
        slip = slip_from_normal<typename Law::friction>(rel, sp, nn, v_eps);
      }
      const Real stick = Law::friction::capped ? wb.st[q] : Real(0);
      if constexpr (Law::friction::spring) {
        for (int c = 0; c < kXi; ++c) slip.xi[c] = wb.xi[c][q];
        slip.tau = wb.tau;
        slip.ktr = wb.ktr[q];
        slip.td = law.t_damp;
      }
      Real f[D], mo[kAngDim<D>], fl;
      (void)law_point<Law, D, kTotal>(wb.k[q], damp ? wb.cd[q] : Real(0), wb.mu[q], v_eps, delta, win.phi, win.delta_d,
                                      rate, nn, slip, stick, f, mo, &fl);
      if constexpr (Law::friction::spring) {
        if constexpr (D == 2) {
          wb.ut[0][q] = slip.s;
        } else {
          for (int c = 0; c < 3; ++c) wb.ut[c][q] = slip.u[c];
        }
        wb.fe[q] = fl;  // (the record's Coulomb limit: law_point's)
        wb.rate[q] = rate;
        const Real kt_any = wb.ktr[q] * Law::normal_law::stiffness(wb.k[q], delta);
        wb.kt[q] = delta > 0 ? kt_any : Real(0);
        if constexpr (damp) wb.ct[q] = tangential_damping<typename Law::normal_law>(law.t_damp, wb.cd[q], delta);
      }
      if constexpr (fric)
        for (int c = 0; c < kAngDim<D>; ++c) wb.t[c][q] = ri * mo[c];
      for (int c = 0; c < D; ++c) wb.f[c][q] = f[c];
      wb.act[q] = act ? Real(1) : Real(0);
    }
  }
  /// wall_math built for SSE2, AVX2 and AVX-512 (simd::pick).
  template <bool R, bool H>
  struct WallLaneKernel {
    [[gnu::always_inline]] static void run(const Law& law, WallBlock& wb, int m, Real hw) {
      wall_math<R, H>(law, wb, m, hw);
    }
  };
  using WallFn = void (*)(const Law&, WallBlock&, int, Real);
  /// half: a spring law's slip from the half-step velocities (built only for those).
  static WallFn wall_fn(simd::Isa isa, bool resolve, bool half) {
    if constexpr (kSpring)
      if (half) return wall_fn_of<true>(isa, resolve);
    return wall_fn_of<false>(isa, resolve);
  }
  template <bool H>
  static WallFn wall_fn_of(simd::Isa isa, bool resolve) {
    return resolve ? simd::pick<WallLaneKernel<true, H>, const Law&, WallBlock&, int, Real>(isa)
                   : simd::pick<WallLaneKernel<false, H>, const Law&, WallBlock&, int, Real>(isa);
  }

  // Per evaluation (capacity kept between steps).
  std::vector<WallState, Eigen::aligned_allocator<WallState>> wstate_;
  mutable WallBlock wblock_;
  bool general_ = false;  ///< a mesh or a rotating wall among the walls (begin)
};

}  // namespace
}  // namespace granula::contact
