// Rolling resistance and cohesion (include/granula/contact/rolling_cohesion.hpp): the pass over
// the pair list (in the lanes of surface_lanes.hpp) and the wall candidates. The models' choice
// and JKR's closed forms: surface_laws.cpp.
#include "granula/contact/rolling_cohesion.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "granula/contact/fixed_sum.hpp"
#include "granula/core/error.hpp"
#include "surface_lanes.hpp"
#include "wall_contacts.hpp"

namespace granula::contact {

template <int D>
SurfacePass<D>::~SurfacePass() = default;

template <int D>
SurfacePass<D>::SurfacePass(SurfaceModels models, const std::vector<particles::Material>& m, const NormalLaw& law,
                            const std::string& friction, Real disk_thickness, simd::Isa isa)
    : models_(std::move(models)),
      rolling_(models_.rolling != "none"),
      sjkr_(models_.cohesion == "sjkr"),
      jkr_(models_.cohesion == "jkr"),
      epsd_(models_.rolling == "epsd"),
      col_(friction == "spring" ? 3 : 0),
      marks_(epsd_ && friction != "spring"),
      jcol_((friction == "spring" ? 3 : 0) + (epsd_ ? 3 : 0)),
      law_(&law),
      thickness_(disk_thickness),
      n_mat_(static_cast<int>(m.size())) {
  if (models_.rolling != "none" && friction == "none")
    throw InputError("rolling_friction needs a friction law ([contact] friction): without one the grains do not turn");
  if (models_.cohesion == "jkr") {
    if (D != 3) throw InputError("surface_energy (JKR cohesion) is a 3D model; in 2D use cohesion_energy_density");
    if (std::string(law.name) != "hertz")
      throw InputError("surface_energy (JKR cohesion) needs [contact] normal = \"hertz\" (JKR extends Hertz)");
  }
  for_each_law<NormalLaws>([&]<class N>() {
    if (std::string(law.name) == N::name)
      lanes_fn_ = pick_lanes<D, N>(simd::supported(isa), epsd_ ? 2 : rolling_ ? 1 : 0, sjkr_);
  });
  lanes_ = std::make_unique<Lanes>();
  table_.resize(static_cast<std::size_t>(n_mat_) * n_mat_);
  for (int a = 0; a < n_mat_; ++a)
    for (int b = 0; b < n_mat_; ++b) {
      SurfaceParams& p = table_[static_cast<std::size_t>(a) * n_mat_ + b];
      p.mu_r = 0.5 * (m[a].rolling_friction + m[b].rolling_friction);
      p.eta_r = 0.5 * (m[a].rolling_damping + m[b].rolling_damping);
      p.k_coh = 0.5 * (m[a].cohesion_energy_density + m[b].cohesion_energy_density);
      p.gamma = std::sqrt(m[a].surface_energy * m[b].surface_energy);
    }
}

namespace {
/// E* of a Hertz contact: from the moduli (kr = (4/3) E*), else from its k = (4/3) E* sqrt(R*).
Real effective_modulus(const particles::PairParams& pp, Real R) { return pp.kr > 0 ? 0.75 * pp.kr : 0.75 * pp.k / std::sqrt(R); }
}  // namespace

template <int D>
Real SurfacePass<D>::reach(const particles::PairTable& pairs, Real r_max) const {
  if (models_.cohesion != "jkr") return 0;
  Real out = 0;
  for (int a = 0; a < n_mat_; ++a)
    for (int b = 0; b < n_mat_; ++b) {
      const SurfaceParams& sp = table_[static_cast<std::size_t>(a) * n_mat_ + b];
      if (sp.gamma > 0) out = std::max(out, -jkr_neck(effective_modulus(pairs(a, b), r_max), r_max, 2 * sp.gamma));
    }
  return out;
}

template <int D>
void SurfacePass<D>::set_units(const particles::PairTable& pairs, Real f_ref, Real r_max) {
  reach_ = reach(pairs, r_max);
  Real f = f_ref;
  for (const SurfaceParams& sp : table_) {
    const Real area = D == 3 ? kPi * r_max * r_max : 2 * r_max * (thickness_ > 0 ? thickness_ : 2 * r_max);
    f = std::max(f, sp.k_coh * area);
    f = std::max(f, 3 * kPi * sp.gamma * r_max);
  }
  funit_ = FixedSum::unit_for(f);
  tunit_ = FixedSum::unit_for(f * r_max);
}

template <int D>
struct SurfacePass<D>::Term {
  Real fn = 0;  ///< along n, on i (> 0: towards j: attraction)
  Ang<D> m = Ang<D>::Zero();  ///< the couple on i
};

template <int D>
inline typename SurfacePass<D>::Term SurfacePass<D>::wall_term(const particles::PairParams& pp,
                                                               const SurfaceParams& sp, Real ri, Real delta,
                                                               const Vec<D>& n, const Ang<D>& wr, Real inv_ir, Real h,
                                                               const Ang<D>& phi0, Real tau, Roll* rec, bool before,
                                                               bool* formed) const {
  Term t;
  const Real R = ri;  // (R* of a grain on a wall)
  const Real k = pp.kr > 0 ? pp.kr * std::sqrt(R) : pp.k;  // (the contact loop's k: PairConstants)
  const Real fe = delta > 0 ? law_->force(k, delta) : Real(0);
  if (sjkr_ && delta > 0 && sp.k_coh > 0) {
    const Real a2 = delta * (2 * ri - delta);  // (the circle where the wall cuts the grain)
    const Real area = D == 3 ? kPi * a2 : 2 * std::sqrt(a2) * (thickness_ > 0 ? thickness_ : 2 * ri);
    t.fn = sp.k_coh * area;
  } else if (jkr_ && sp.gamma > 0) {  // (formed: touching, or formed before and short of the neck)
    const Real f_jkr = jkr_force(effective_modulus(pp, R), R, 2 * sp.gamma, delta);
    const bool on = delta > 0 || (before && f_jkr != 0);
    t.fn = on ? -(f_jkr - fe) : Real(0);
    if (formed) *formed = on;
  }
  if (rolling_ && sp.mu_r > 0 && fe > 0) {
    Ang<D> wt = wr;
    if constexpr (D == 3) wt = wr - wr.dot(n) * n;  // (the twist about n is not rolling)
    if (epsd_) {  // (LaneMath's EPSD)
      const Real krr = 2.25 * law_->stiffness(k, delta) * (sp.mu_r * sp.mu_r) * (R * R);
      const Real lim = sp.mu_r * R * fe;
      Ang<D> ph = phi0;
      if constexpr (D == 3) ph = phi0 - phi0.dot(n) * n;
      ph = ph + tau * wt;
      const Real mk = krr * ph.norm();
      const bool plastic = mk > lim;
      const Real cut = plastic ? lim / mk : Real(1);
      const Real cd = plastic ? Real(0) : sp.eta_r * 2 * std::sqrt(krr / inv_ir);
      t.m = -krr * cut * ph - cd * wt;
      if (rec) *rec = Roll{wt, krr, lim};
    } else {
      const Real wn = wt.norm();
      const Real A = sp.mu_r * R * fe, B = inv_ir * h;  // (LaneMath's couple)
      const Real s = h > 0 ? std::min(A * B, wn) / (wn * B) : A / wn;
      if (wn > 0) t.m = wt * -s;
    }
  }
  return t;
}

template <int D>
void SurfacePass<D>::add(const ForceInput<D>& in, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq) const {
  const auto& s = *in.store;
  const auto& nl = *in.list;
  const std::size_t n = s.n_owned;
  const bool rolling = rolling_;
  fsum_.assign(std::size_t{D} * n, 0);
  if (rolling) tsum_.assign(std::size_t{kAngDim<D>} * n, 0);
  bad_.assign(n, 0);
  const Real h = in.step;
  pairs_in_lanes(in);
  // Walls: each owned grain's candidates (wall_contacts.hpp: every kind, moving and meshes).
  const auto& walls = *in.walls;
  const auto& woff = nl.wall_offsets();
  if (woff.size() > n) {
    using G = WallGeometry<D>;
    std::vector<typename G::State, Eigen::aligned_allocator<typename G::State>> st(walls.size());
    for (std::size_t w = 0; w < walls.size(); ++w) {
      st[w].pose = walls[w].motion.pose(in.t);
      if (epsd_ && in.w_half) st[w].pose_half = walls[w].motion.pose(in.t_half);
      st[w].reach = reach_;
      st[w].centre = G::wall_centre_at(walls[w], st[w].pose);
    }
    const auto& wid = nl.wall_ids();
    const std::uint32_t* toff = nl.wall_tri_offsets().data();
    const std::uint32_t* tris = nl.wall_tris().data();
    typename G::Hit hits[G::kMaxHits];
    const ContactHistory* WR = epsd_ ? in.wall_history_read : nullptr;
    ContactHistory* WH = epsd_ ? in.wall_history : nullptr;
    const ContactHistory* WJR = jkr_ ? in.wall_history_read : nullptr;
    ContactHistory* WJ = jkr_ ? in.wall_history : nullptr;
    for (std::size_t i = 0; i < n; ++i)
      for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
        const auto w = wid[k];
        const geometry::Wall<D>& wall = walls[w];
        const int nh = G::contacts(wall, st[w], toff, tris, k, s.x[i], s.radius[i], hits);
        Ang<D> ww = Ang<D>::Zero();
        const bool half = epsd_ && in.w_half;  // (EPSD with velocity Verlet: the half-step spins)
        if (half && st[w].pose_half.rotating) ww = st[w].pose_half.omega;
        if (!half && st[w].pose.rotating) ww = st[w].pose.omega;
        const Ang<D>& wi = half ? in.w_half[i] : s.w[i];
        for (int q = 0; q < nh; ++q) {
          const int mi = s.material[i];
          // EPSD: the candidate's rolling angle, carried by its first (deepest) contact; the
          // rolling inertia 1 / (J + m r^2) (a wall: infinite).
          Ang<D> phi0 = Ang<D>::Zero();
          Real inv_ir = s.inv_inertia[i];
          const bool kept = epsd_ && q == 0;
          const bool keeps_jkr = jkr_ && q == 0 && WJ;  // (JKR's flag: the first contact's)
          const bool before = keeps_jkr && WJR && std::abs(WJR->committed()[k * WJR->width() + jcol_]) > 0.5;
          bool formed = false;
          if (epsd_) {
            const Real ii = s.inv_inertia[i], im = s.inv_mass[i], den = im + s.radius[i] * s.radius[i] * ii;
            inv_ir = den > 0 ? ii * im / den : Real(0);
          }
          if (kept && WR)
            for (int c = 0; c < kAngDim<D>; ++c) phi0(c) = WR->committed()[k * WR->width() + col_ + c];
          Roll rec;
          const Term t =
              wall_term((*in.pairs)(mi, wall.material), table_[static_cast<std::size_t>(mi) * n_mat_ + wall.material],
                        s.radius[i], hits[q].delta, hits[q].n, wi - ww, inv_ir, h, phi0, in.history_offset,
                        kept ? &rec : nullptr, before, &formed);
          if (keeps_jkr && formed) mark_formed(*WJ, k, hits[q].delta > 0, in.history_last, 1);
          if (kept && WH && hits[q].delta > 0 && rec.kr > 0) {
            Real nq[3], wq[3];
            for (int c = 0; c < D; ++c) nq[c] = hits[q].n(c);
            for (int c = 0; c < kAngDim<D>; ++c) wq[c] = rec.wt(c);
            record_roll(WH->proposal(), k * static_cast<std::size_t>(WH->width()) + col_, nq, wq, rec.kr, rec.limit,
                        in.history_weight, in.history_last, 1, in.history_span - in.history_offset);
            if (marks_ && in.history_last) WH->acting()[k] = 1;
          }
          const Vec<D> fv = t.fn * hits[q].n;
          put(i, 1, fv, t.m);
          if (in.wall_impulse) {  // the wall's load: -F at the contact point, and the couple -M
            const Real sc = -in.wall_impulse_weight / in.wall_impulse_unit;
            const Vec<D> fw = sc * fv;
            const Vec<D> point = s.x[i] + (s.radius[i] - hits[q].delta) * hits[q].n;
            const Ang<D> tw = cross<D>(Vec<D>(point - st[w].centre), fw) + sc * t.m;
            std::uint64_t* sum = in.wall_impulse + std::size_t{w} * (D + kAngDim<D>);
            for (int c = 0; c < D; ++c) sum[c] += FixedSum::round(fw(c));
            for (int c = 0; c < kAngDim<D>; ++c) sum[D + c] += FixedSum::round(tw(c));
          }
        }
      }
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (bad_[i]) {  // a term out of range (a blow-up): the guard reports the NaN
      f[i].setConstant(std::numeric_limits<Real>::quiet_NaN());
      continue;
    }
    for (int c = 0; c < D; ++c) f[i](c) += FixedSum::value(fsum_[std::size_t{D} * i + c], funit_);
    if (rolling)
      for (int c = 0; c < kAngDim<D>; ++c) tq[i](c) += FixedSum::value(tsum_[std::size_t{kAngDim<D>} * i + c], tunit_);
  }
}

template <int D>
void SurfacePass<D>::put(std::size_t g, Real sign, const Vec<D>& fv, const Ang<D>& m) const {
  const Real fu = 1 / funit_, tu = 1 / tunit_;  // (powers of two)
  auto in_range = [](const Real y) { return std::abs(y) < FixedSum::kLimit; };
  for (int c = 0; c < D; ++c) {
    const Real y = sign * fv(c) * fu;
    if (!in_range(y)) bad_[g] = 1;
    fsum_[std::size_t{D} * g + c] += FixedSum::round(in_range(y) ? y : Real(0));
  }
  if (!rolling_) return;
  for (int c = 0; c < kAngDim<D>; ++c) {
    const Real y = sign * m(c) * tu;
    if (!in_range(y)) bad_[g] = 1;
    tsum_[std::size_t{kAngDim<D>} * g + c] += FixedSum::round(in_range(y) ? y : Real(0));
  }
}

template <int D>
void SurfacePass<D>::pairs_in_lanes(const ForceInput<D>& in) const {
  const auto& s = *in.store;
  const auto& nl = *in.list;
  const auto& pairs = *in.pairs;
  const std::size_t n = s.n_owned;
  const auto& off = nl.offsets();
  const auto& nbr = nl.partners();
  Lanes& b = *lanes_;
  const bool one = n_mat_ == 1;  // (the pair's constants once for all lanes)
  if (one) {
    for (int q = 0; q < Lanes::kSize; ++q) {
      b.k[q] = pairs(0, 0).k;
      b.kr[q] = pairs(0, 0).kr;
      b.mu_r[q] = table_[0].mu_r;
      b.eta[q] = table_[0].eta_r;
      b.kc[q] = table_[0].k_coh;
      b.pair[q] = 0;
    }
  }
  // EPSD: the committed rolling angles (none outside a history: a fresh start) and the stage.
  const ContactHistory* H = epsd_ ? in.history_read : nullptr;
  const Real* committed = H ? H->committed() : nullptr;
  const auto hw = static_cast<std::size_t>(H ? H->width() : 0);
  b.tau = in.history_offset;
  int m = 0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t e = off[i]; e < off[i + 1]; ++e) {
      if (!fill_lane(b, m, in, i, nbr[e], e, one, committed, hw)) continue;
      if (++m == Lanes::kSize) {
        flush(b, m, in);
        m = 0;
      }
    }
  if (m > 0) flush(b, m, in);
}

template <int D>
inline bool SurfacePass<D>::fill_lane(Lanes& b, int m, const ForceInput<D>& in, std::size_t i, std::uint32_t j,
                                      std::uint32_t e, bool one, const Real* committed, std::size_t hw) const {
  const auto& s = *in.store;
  const auto& pairs = *in.pairs;
  const Vec<D> xi = s.x[i];
  const Real ri = s.radius[i];
  // From the side the pair is listed under: LaneMath's formulas are symmetric, so a pair with
  // a ghost, evaluated on both ranks from each one's own grain, gives the same bits negated.
  const Vec<D> d = s.x[j] - xi;
  const Real lim = (ri + s.radius[j]) + reach_;
  const Real r2 = d.squaredNorm();
  if (!(r2 < lim * lim) || r2 == 0) return false;
  b.a[m] = static_cast<std::uint32_t>(i);
  b.b[m] = j;
  b.h[m] = e;
  for (int k = 0; k < D; ++k) b.d[k][m] = d(k);
  b.r2[m] = r2;
  b.ri[m] = ri;
  b.rj[m] = s.radius[j];
  if (rolling_) {
    // (EPSD with velocity Verlet: the half-step spins, which its spring integrates, for the
    // spring and its dashpot: ForceInput::w_half)
    const Ang<D>* W = epsd_ && in.w_half ? in.w_half : s.w.data();
    const Ang<D> wr = W[i] - W[j];
    for (int k = 0; k < kAngDim<D>; ++k) b.wr[k][m] = wr(k);
    b.iir[m] = s.inv_inertia[i] + s.inv_inertia[j];
  }
  if (epsd_) {
    // 1 / (J + m r^2) = ii im / (im + r^2 ii) (0 for a fixed grain: ii = im = 0).
    auto roll_inertia = [&](std::uint32_t g) {
      const Real ii = s.inv_inertia[g], im = s.inv_mass[g], den = im + s.radius[g] * s.radius[g] * ii;
      return den > 0 ? ii * im / den : Real(0);
    };
    b.iia[m] = roll_inertia(static_cast<std::uint32_t>(i)) + roll_inertia(j);
    const Real sg = D == 2 && s.id[j] < s.id[i] ? Real(-1) : Real(1);  // (2D: kept from the lower id)
    b.sg[m] = sg;
    for (int k = 0; k < kAngDim<D>; ++k) b.phi[k][m] = committed ? sg * committed[e * hw + col_ + k] : Real(0);
  }
  if (!one) {
    const int pi = s.material[i] * n_mat_ + s.material[j];
    const particles::PairParams& pp = pairs(s.material[i], s.material[j]);
    const SurfaceParams& sp = table_[static_cast<std::size_t>(pi)];
    b.k[m] = pp.k;
    b.kr[m] = pp.kr;
    b.mu_r[m] = sp.mu_r;
    b.eta[m] = sp.eta_r;
    b.kc[m] = sp.k_coh;
    b.pair[m] = pi;
  }
  return true;
}

template <int D>
void SurfacePass<D>::flush(Lanes& b, int m, const ForceInput<D>& in) const {
  constexpr int A = kAngDim<D>;
  const Real h = in.step;
  const std::size_t n_owned = in.store->n_owned;
  // EPSD: the stage's share of each acting lane's rolling angle (after the lanes, below).
  auto record = [&]() {
    if (!epsd_ || !in.history) return;
    ContactHistory& H = *in.history;
    Real* next = H.proposal();
    char* seen = H.acting().data();
    const auto w = static_cast<std::size_t>(H.width());
    for (int q = 0; q < m; ++q) {
      if (!(b.delta[q] > 0)) continue;  // (not acting: the entry opens, its proposal zero)
      Real nq[3], wq[3];
      for (int c = 0; c < D; ++c) nq[c] = b.n[c][q];
      for (int c = 0; c < A; ++c) wq[c] = b.wt[c][q];
      record_roll(next, b.h[q] * w + col_, nq, wq, b.krr[q], b.mm[q], in.history_weight, in.history_last, b.sg[q],
                  in.history_span - in.history_offset);
      if (marks_ && in.history_last) seen[b.h[q]] = 1;
    }
  };
  if (!jkr_) {
    // Rounded in the lanes: each lane's integers into both grains' sums.
    lanes_fn_(b, m, h, thickness_, 1 / funit_, 1 / tunit_);
    record();
    std::uint64_t* const F = fsum_.data();
    std::uint64_t* const T = rolling_ ? tsum_.data() : nullptr;
    for (int q = 0; q < m; ++q) {
      const std::uint32_t i = b.a[q], j = b.b[q];
      if (b.ok[q] == 0) {  // (a term out of range: a blow-up, the guard's)
        bad_[i] = 1;
        if (j < n_owned) bad_[j] = 1;
        continue;
      }
      const bool jo = j < n_owned;
      for (int c = 0; c < D; ++c) {
        F[std::size_t{D} * i + c] += b.q[c][q];
        if (jo) F[std::size_t{D} * j + c] -= b.q[c][q];
      }
      if (T)
        for (int c = 0; c < A; ++c) {
          T[std::size_t{A} * i + c] += b.q[D + c][q];
          if (jo) T[std::size_t{A} * j + c] -= b.q[D + c][q];
        }
    }
    return;
  }
  lanes_fn_(b, m, h, thickness_, 0, 0);
  record();
  // JKR's flag: a contact formed (touching now, or formed before and not yet past the neck).
  ContactHistory* HW = in.history;
  for (int q = 0; q < m; ++q) {
    Vec<D> nv;
    for (int c = 0; c < D; ++c) nv(c) = b.n[c][q];
    bool formed = false;
    const Term t = lane_term(b, q, in.history_read, &formed);
    if (HW && formed) {
      // The flag as an odd state in 3D (-1 from the higher id's side: the records negate it under
      // the partner), +1 in 2D (even); read by its magnitude.
      const Real sign = D == 3 && in.store->id[b.b[q]] < in.store->id[b.a[q]] ? Real(-1) : Real(1);
      mark_formed(*HW, b.h[q], b.delta[q] > 0, in.history_last, sign);
    }
    const Vec<D> fv = t.fn * nv;
    put(b.a[q], 1, fv, t.m);
    if (b.b[q] < n_owned) put(b.b[q], -1, fv, t.m);
  }
}

template <int D>
typename SurfacePass<D>::Term SurfacePass<D>::lane_term(const Lanes& b, int q, const ContactHistory* HR,
                                                        bool* formed) const {
  Term t;
  t.fn = b.fn[q];
  for (int c = 0; c < kAngDim<D>; ++c) t.m(c) = b.m[c][q];
  const SurfaceParams& sp = table_[static_cast<std::size_t>(b.pair[q])];
  if (jkr_ && sp.gamma > 0) {  // JKR's term: its force less the Hertz law's (lane by lane: an iteration)
    const auto hwr = static_cast<std::size_t>(HR ? HR->width() : 0);
    const Real es = b.kr[q] > 0 ? 0.75 * b.kr[q] : 0.75 * b.k[q] / std::sqrt(b.rs[q]);
    const bool before = HR && std::abs(HR->committed()[b.h[q] * hwr + jcol_]) > 0.5;
    const Real f_jkr = jkr_force(es, b.rs[q], 2 * sp.gamma, b.delta[q]);
    const bool on = b.delta[q] > 0 || (before && f_jkr != 0);  // (f_jkr = 0: at or past the neck)
    t.fn = on ? -(f_jkr - b.fe[q]) : Real(0);
    if (formed) *formed = on;
  }
  return t;
}

template <int D>
typename SurfacePass<D>::Observed SurfacePass<D>::observe_pair(const ForceInput<D>& in, std::uint32_t i,
                                                               std::uint32_t j, std::uint32_t e) const {
  Observed out;
  Lanes& b = *lanes_;  // (outside add: the block is free)
  const ContactHistory* H = epsd_ ? in.surface_history : nullptr;
  b.tau = in.history_offset;
  if (!fill_lane(b, 0, in, i, j, e, false, H ? H->committed() : nullptr, static_cast<std::size_t>(H ? H->width() : 0)))
    return out;
  lanes_fn_(b, 1, in.step, thickness_, 0, 0);
  const Term t = lane_term(b, 0, in.surface_history, nullptr);
  for (int c = 0; c < D; ++c) out.force(c) = t.fn * b.n[c][0];
  out.couple = t.m;
  out.acts = t.fn != 0 || !t.m.isZero(0);
  return out;
}

template <int D>
typename SurfacePass<D>::Observed SurfacePass<D>::observe_wall(const ForceInput<D>& in, std::size_t i, std::uint32_t k,
                                                               int q, const Vec<D>& n, Real delta,
                                                               const Ang<D>& ww) const {
  Observed out;
  const auto& s = *in.store;
  const geometry::Wall<D>& wall = (*in.walls)[in.list->wall_ids()[k]];
  const int mi = s.material[i];
  // As add(): EPSD's rolling angle and JKR's flag are the candidate's first contact's.
  const ContactHistory* WR = in.surface_wall_history;
  const auto ww_ = static_cast<std::size_t>(WR ? WR->width() : 0);
  Ang<D> phi0 = Ang<D>::Zero();
  Real inv_ir = s.inv_inertia[i];
  if (epsd_) {
    const Real ii = s.inv_inertia[i], im = s.inv_mass[i], den = im + s.radius[i] * s.radius[i] * ii;
    inv_ir = den > 0 ? ii * im / den : Real(0);
    if (q == 0 && WR)
      for (int c = 0; c < kAngDim<D>; ++c) phi0(c) = WR->committed()[k * ww_ + col_ + c];
  }
  const bool before = jkr_ && q == 0 && WR && std::abs(WR->committed()[k * ww_ + jcol_]) > 0.5;
  bool formed = false;
  const Term t =
      wall_term((*in.pairs)(mi, wall.material), table_[static_cast<std::size_t>(mi) * n_mat_ + wall.material],
                s.radius[i], delta, n, s.w[i] - ww, inv_ir, in.step, phi0, in.history_offset, nullptr, before, &formed);
  out.force = t.fn * n;
  out.couple = t.m;
  out.acts = t.fn != 0 || !t.m.isZero(0);
  return out;
}

template <int D>
void SurfacePass<D>::mark_formed(ContactHistory& H, std::size_t h, bool touching, bool last, Real sign) const {
  const auto w = static_cast<std::size_t>(H.width());
  Real* next = H.proposal();
  // Past touching (in the neck) the springs keep nothing: no tangential or rolling force acts
  // there, and the contact that closes again starts them afresh.
  if (!touching)
    for (int c = 0; c < jcol_; ++c) next[h * w + static_cast<std::size_t>(c)] = 0;
  next[h * w + static_cast<std::size_t>(jcol_)] = sign;
  if (last) H.acting()[h] = 1;
}

template <int D>
void SurfacePass<D>::record_roll(Real* next, std::size_t at, const Real* n, const Real* wt, Real kr, Real limit,
                                 Real weight, bool last, Real sign, Real r) const {
  constexpr int A = kAngDim<D>;
  Real x[3] = {0, 0, 0};
  for (int c = 0; c < A; ++c) x[c] = sign * next[at + c] + weight * wt[c];  // (2D: from the lane's side)
  if (last) {  // truncated at the time of the last stage's couple, r before the step's end
    Real u[3] = {0, 0, 0}, nn[D];
    for (int c = 0; c < A; ++c) u[c] = wt[c];
    for (int c = 0; c < D; ++c) nn[c] = n[c];
    truncate_spring_at_stage<D>(x, u, r, nn, kr, limit);
  }
  for (int c = 0; c < A; ++c) next[at + c] = sign * x[c];
}

template <int D>
std::string SurfacePass<D>::describe() const {
  std::string out;
  if (models_.rolling == "constant") out += "rolling resistance: constant torque (capped)";
  if (models_.rolling == "epsd") out += "rolling resistance: EPSD (spring in the history)";
  if (models_.cohesion != "none") out += std::string(out.empty() ? "" : ", ") + "cohesion: " + models_.cohesion;
  return out;
}

template class SurfacePass<2>;
template class SurfacePass<3>;

}  // namespace granula::contact
