// Rolling resistance and cohesion (include/granula/contact/rolling_cohesion.hpp): the pass over
// the pair list and the wall candidates, its laws, and the JKR solution.
#include "granula/contact/rolling_cohesion.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "granula/contact/fixed_sum.hpp"
#include "granula/core/error.hpp"
#include "wall_contacts.hpp"

namespace granula::contact {

SurfaceModels surface_models(const std::vector<particles::Material>& m) {
  SurfaceModels out;
  bool sjkr = false, jkr = false;
  for (const particles::Material& x : m) {
    if (x.rolling_friction > 0) out.rolling = "constant";
    sjkr |= x.cohesion_energy_density > 0;
    jkr |= x.surface_energy > 0;
  }
  if (sjkr && jkr)
    throw InputError(
        "materials give both cohesion_energy_density (simplified JKR) and surface_energy (JKR): one cohesion "
        "model a run");
  if (sjkr) out.cohesion = "sjkr";
  if (jkr) out.cohesion = "jkr";
  return out;
}

Real jkr_neck(Real es, Real R, Real w) { return -0.75 * std::cbrt(kPi * kPi * w * w * R / (es * es)); }

Real jkr_force(Real es, Real R, Real w, Real delta, Real* a_out) {
  // delta = a^2 / R - c sqrt(a), c = sqrt(2 pi w / E*): with s = sqrt(a), g(s) = s^4 - R c s -
  // R delta = 0. On the stable branch (s above s_n = (R c / 4)^(1/3), where g' = 4 s^3 - R c > 0)
  // g is increasing and convex, so Newton's iterates from a point where g >= 0 fall monotonically
  // onto the root: s0 = (R c)^(1/3) + (R max(delta, 0))^(1/4) is one ((a + b)^4 >= a^3 (a + b) + b^4).
  if (a_out) *a_out = 0;
  if (!(delta > jkr_neck(es, R, w))) return 0;
  const Real c = std::sqrt(2 * kPi * w / es);
  const Real rc = R * c;
  Real s = std::cbrt(rc) + std::sqrt(std::sqrt(R * std::max<Real>(delta, 0)));
  const Real sn = std::cbrt(0.25 * rc);
  for (int it = 0; it < 100; ++it) {
    const Real s3 = s * s * s;
    const Real g = s3 * s - rc * s - R * delta;
    const Real step = g / (4 * s3 - rc);
    const Real next = std::max(s - step, sn);
    if (!(next < s)) break;  // (monotone: no further progress is the root, to rounding)
    s = next;
  }
  const Real a = s * s, a3 = a * a * a;
  if (a_out) *a_out = a;
  return 4 * es * a3 / (3 * R) - std::sqrt(8 * kPi * w * es * a3);
}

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
template <int D, class Normal, bool kRoll, bool kSjkr>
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
      if constexpr (kRoll) {
        Real wt[A];
        if constexpr (D == 3) {
          const Real wn_ = (b.wr[0][q] * n[0] + b.wr[1][q] * n[1]) + b.wr[2][q] * n[2];
          for (int c = 0; c < 3; ++c) wt[c] = b.wr[c][q] - wn_ * n[c];
        } else {
          wt[0] = b.wr[0][q];
        }
        Real w2 = wt[0] * wt[0];
        if constexpr (D == 3) w2 = (w2 + wt[1] * wt[1]) + wt[2] * wt[2];
        const Real wn = std::sqrt(w2);
        // |M| = min(mu_r R* F_e, I_r |w_t| / h) (h = 0: the first) as a factor on w_t, with one
        // division: min(A, wn / B) / wn = min(A B, wn) / (wn B), A = mu_r R* F_e, B = h / I_r.
        const Real Am = b.mu_r[q] * rs * fe, B = b.iir[q] * h;
        const Real s_any = h > 0 ? std::min(Am * B, wn) / (wn * B) : Am / wn;
        const bool on = (wn > 0) & (Am > 0);
        const Real sc = on ? s_any : Real(0);
        for (int c = 0; c < A; ++c) mo[c] = wt[c] * -sc;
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

template <int D, class Normal, bool kRoll, bool kSjkr>
LanesFn<D> pick_lanes_of(simd::Isa isa) {
  return simd::pick<LaneMath<D, Normal, kRoll, kSjkr>, SurfaceLanes<D>&, int, Real, Real, Real, Real>(isa);
}

template <int D, class Normal>
LanesFn<D> pick_lanes(simd::Isa isa, bool roll, bool sjkr) {
  if (roll) return sjkr ? pick_lanes_of<D, Normal, true, true>(isa) : pick_lanes_of<D, Normal, true, false>(isa);
  return sjkr ? pick_lanes_of<D, Normal, false, true>(isa) : pick_lanes_of<D, Normal, false, false>(isa);
}

}  // namespace

template <int D>
SurfacePass<D>::~SurfacePass() = default;

template <int D>
SurfacePass<D>::SurfacePass(SurfaceModels models, const std::vector<particles::Material>& m, const NormalLaw& law,
                            const std::string& friction, Real disk_thickness, simd::Isa isa)
    : models_(std::move(models)),
      rolling_(models_.rolling != "none"),
      sjkr_(models_.cohesion == "sjkr"),
      jkr_(models_.cohesion == "jkr"),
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
    if (std::string(law.name) == N::name) lanes_fn_ = pick_lanes<D, N>(simd::supported(isa), rolling_, sjkr_);
  });
  lanes_ = std::make_unique<Lanes>();
  table_.resize(static_cast<std::size_t>(n_mat_) * n_mat_);
  for (int a = 0; a < n_mat_; ++a)
    for (int b = 0; b < n_mat_; ++b) {
      SurfaceParams& p = table_[static_cast<std::size_t>(a) * n_mat_ + b];
      p.mu_r = 0.5 * (m[a].rolling_friction + m[b].rolling_friction);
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
                                                               const Vec<D>& n, const Ang<D>& wr, Real inv_ir,
                                                               Real h) const {
  Term t;
  const Real R = ri;  // (R* of a grain on a wall)
  const Real k = pp.kr > 0 ? pp.kr * std::sqrt(R) : pp.k;  // (the contact loop's k: PairConstants)
  const Real fe = delta > 0 ? law_->force(k, delta) : Real(0);
  if (sjkr_ && delta > 0 && sp.k_coh > 0) {
    const Real a2 = delta * (2 * ri - delta);  // (the circle where the wall cuts the grain)
    const Real area = D == 3 ? kPi * a2 : 2 * std::sqrt(a2) * (thickness_ > 0 ? thickness_ : 2 * ri);
    t.fn = sp.k_coh * area;
  } else if (jkr_ && sp.gamma > 0) {
    t.fn = -(jkr_force(effective_modulus(pp, R), R, 2 * sp.gamma, delta) - fe);
  }
  if (rolling_ && sp.mu_r > 0 && fe > 0) {
    Ang<D> wt = wr;
    if constexpr (D == 3) wt = wr - wr.dot(n) * n;  // (the twist about n is not rolling)
    const Real wn = wt.norm();
    const Real A = sp.mu_r * R * fe, B = inv_ir * h;  // (LaneMath's couple)
    const Real s = h > 0 ? std::min(A * B, wn) / (wn * B) : A / wn;
    if (wn > 0) t.m = wt * -s;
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
      st[w].reach = reach_;
      st[w].centre = G::wall_centre_at(walls[w], st[w].pose);
    }
    const auto& wid = nl.wall_ids();
    const std::uint32_t* toff = nl.wall_tri_offsets().data();
    const std::uint32_t* tris = nl.wall_tris().data();
    typename G::Hit hits[G::kMaxHits];
    for (std::size_t i = 0; i < n; ++i)
      for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
        const auto w = wid[k];
        const geometry::Wall<D>& wall = walls[w];
        const int nh = G::contacts(wall, st[w], toff, tris, k, s.x[i], s.radius[i], hits);
        Ang<D> ww = Ang<D>::Zero();
        if (st[w].pose.rotating) ww = st[w].pose.omega;
        for (int q = 0; q < nh; ++q) {
          const int mi = s.material[i];
          const Term t = wall_term((*in.pairs)(mi, wall.material),
                                   table_[static_cast<std::size_t>(mi) * n_mat_ + wall.material], s.radius[i],
                                   hits[q].delta, hits[q].n, s.w[i] - ww, s.inv_inertia[i], h);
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
      b.kc[q] = table_[0].k_coh;
      b.pair[q] = 0;
    }
  }
  int m = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec<D> xi = s.x[i];
    const Real ri = s.radius[i];
    for (std::uint32_t e = off[i]; e < off[i + 1]; ++e) {
      // From the side the pair is listed under: LaneMath's formulas are symmetric, so a pair with
      // a ghost, evaluated on both ranks from each one's own grain, gives the same bits negated.
      const std::uint32_t j = nbr[e];
      const Vec<D> d = s.x[j] - xi;
      const Real lim = (ri + s.radius[j]) + reach_;
      const Real r2 = d.squaredNorm();
      if (!(r2 < lim * lim) || r2 == 0) continue;
      b.a[m] = static_cast<std::uint32_t>(i);
      b.b[m] = j;
      for (int k = 0; k < D; ++k) b.d[k][m] = d(k);
      b.r2[m] = r2;
      b.ri[m] = ri;
      b.rj[m] = s.radius[j];
      if (rolling_) {
        const Ang<D> wr = s.w[i] - s.w[j];
        for (int k = 0; k < kAngDim<D>; ++k) b.wr[k][m] = wr(k);
        b.iir[m] = s.inv_inertia[i] + s.inv_inertia[j];
      }
      if (!one) {
        const int pi = s.material[i] * n_mat_ + s.material[j];
        const particles::PairParams& pp = pairs(s.material[i], s.material[j]);
        const SurfaceParams& sp = table_[static_cast<std::size_t>(pi)];
        b.k[m] = pp.k;
        b.kr[m] = pp.kr;
        b.mu_r[m] = sp.mu_r;
        b.kc[m] = sp.k_coh;
        b.pair[m] = pi;
      }
      if (++m == Lanes::kSize) {
        flush(b, m, in.step, n);
        m = 0;
      }
    }
  }
  if (m > 0) flush(b, m, in.step, n);
}

template <int D>
void SurfacePass<D>::flush(Lanes& b, int m, Real h, std::size_t n_owned) const {
  constexpr int A = kAngDim<D>;
  if (!jkr_) {
    // Rounded in the lanes: each lane's integers into both grains' sums.
    lanes_fn_(b, m, h, thickness_, 1 / funit_, 1 / tunit_);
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
  for (int q = 0; q < m; ++q) {
    Vec<D> nv;
    for (int c = 0; c < D; ++c) nv(c) = b.n[c][q];
    Real fn = b.fn[q];
    const SurfaceParams& sp = table_[static_cast<std::size_t>(b.pair[q])];
    if (sp.gamma > 0) {  // JKR's term: its force less the Hertz law's (lane by lane: an iteration)
      const Real es = b.kr[q] > 0 ? 0.75 * b.kr[q] : 0.75 * b.k[q] / std::sqrt(b.rs[q]);
      fn = -(jkr_force(es, b.rs[q], 2 * sp.gamma, b.delta[q]) - b.fe[q]);
    }
    Ang<D> mo = Ang<D>::Zero();
    for (int c = 0; c < A; ++c) mo(c) = b.m[c][q];
    const Vec<D> fv = fn * nv;
    put(b.a[q], 1, fv, mo);
    if (b.b[q] < n_owned) put(b.b[q], -1, fv, mo);
  }
}

template <int D>
std::string SurfacePass<D>::describe() const {
  std::string out;
  if (models_.rolling != "none") out += "rolling resistance: constant torque (capped)";
  if (models_.cohesion != "none") out += std::string(out.empty() ? "" : ", ") + "cohesion: " + models_.cohesion;
  return out;
}

template class SurfacePass<2>;
template class SurfacePass<3>;

}  // namespace granula::contact
