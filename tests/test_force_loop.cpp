// The contact loop (ForceKernel::compute: the half list, the vectorised pair block of
// pair_block.hpp, the order-free sums of fixed_sum.hpp) against the contact law evaluated pair
// by pair from each grain's own side (ContactLaw::evaluate on a ContactState built here),
// summed in the opposite order of the grain's list: bit for bit, for every law the loop is
// built for, with and without onset resolution, one and two materials, owned grains and
// ghosts, and each instruction set the block is compiled for. And the fixed-point sums
// against plain double sums of the same terms: within a few units of the last place.
// Plus FixedSum itself: exact, symmetric, order-free.
#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "granula/contact/fixed_sum.hpp"
#include "granula/contact/force_loop.hpp"
#include "granula/contact/law_registry.hpp"
#include "granula/contact/pair_block.hpp"
#include "granula/geometry/motion.hpp"
#include "isa_here.hpp"

using namespace granula;
using namespace granula::contact;

namespace {

/// The integrator's step the loops are given (ForceInput::step: CappedFriction's window).
constexpr Real kStep = 1e-5;

template <int D>
struct Scene {
  particles::Store<D> s;
  neighbor::NeighborList<D> nl;
  std::vector<particles::Material> mats;
  particles::PairTable pairs;
  std::vector<geometry::Wall<D>> walls;
  Real vmax = 0;
  std::vector<std::vector<std::uint32_t>> full;  ///< every partner of each owned grain (brute force)
  /// Materials far apart in stiffness: each material's reference force (the loop's per-material
  /// units, ForceInput::force_ref_mat); empty: one unit for all.
  std::vector<Real> ref_mat;
  /// The unit of grain i's sums (the loop's rule).
  template <class N>
  Real unit_of(std::size_t i) const {
    if (!ref_mat.empty()) return FixedSum::unit_for(ref_mat[s.material[i]]);
    Real kmax = 0, rmax = 0;
    for (int a = 0; a < pairs.size(); ++a)
      for (int b = 0; b < pairs.size(); ++b) kmax = std::max(kmax, pairs(a, b).k);
    for (std::size_t g = 0; g < s.size(); ++g) rmax = std::max(rmax, s.radius[g]);
    return FixedSum::unit_for(N::force(kmax, rmax));
  }
};

/// A dense random packing (many overlaps, some closing, some opening), random spins.
template <int D>
Scene<D> make_scene(int n, int n_mats, unsigned seed, Real kratio = 0, bool one_radius = false) {
  Scene<D> sc;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<Real> u(0, 1);
  const Real side = D == 2 ? 0.05 : 0.012;
  for (int i = 0; i < n; ++i) {
    Vec<D> x, v;
    Ang<D> w;
    for (int d = 0; d < D; ++d) {
      x(d) = side * u(rng);
      v(d) = 0.2 * (u(rng) - 0.5);
    }
    for (int d = 0; d < kAngDim<D>; ++d) w(d) = 200 * (u(rng) - 0.5);
    if (i % 17 == 0) v.setZero();  // some grains at rest: zero slip and approach rates occur
    const Real r = one_radius ? 0.0011 : 0.0008 + 0.0008 * u(rng);
    const int mat = n_mats > 1 ? i % n_mats : 0;
    sc.s.push_back(1000 + (i * 7919) % n, mat, r, 1 / (0.001 + 0.002 * u(rng)), 1 / (1e-9 * (1 + u(rng))), x, v, w);
    sc.vmax = std::max(sc.vmax, v.norm());
  }
  sc.s.n_owned = static_cast<std::size_t>(n) * 2 / 3;  // the rest act as ghosts
  sc.nl.build(sc.s, 0, 0.0004);
  sc.nl.build_walls(sc.s, sc.walls, 0, 0.0004);  // none: the loop's pass 2 is about pairs here
  sc.full = neighbor::brute_force_pairs(sc.s, 0.0004);
  for (int k = 0; k < n_mats; ++k) {
    particles::Material m;
    m.stiffness = kratio > 0 ? 1e4 * std::pow(kratio, k) : 1e4 * (1 + k);
    m.friction = 0.3 + 0.2 * k;
    m.damping_ratio = 0.2 + 0.1 * k;
    sc.mats.push_back(m);
  }
  sc.pairs = particles::PairTable(sc.mats);
  if (kratio > 0) {  // (the linear law's reference: k r_max; the Hertz law's differs, below)
    Real rmax = 0;
    for (std::size_t g = 0; g < sc.s.size(); ++g) rmax = std::max(rmax, sc.s.radius[g]);
    for (int a = 0; a < n_mats; ++a) {
      Real kmax = 0;
      for (int b = 0; b < n_mats; ++b) kmax = std::max(kmax, sc.pairs(a, b).k);
      sc.ref_mat.push_back(kmax * rmax);
    }
  }
  return sc;
}

/// The reference: grain i's force and torque, summed over all its partners (brute force) from the
/// last to the first, each pair evaluated from i's side by the law itself; in f, tq through
/// FixedSum (the loop's unit: the stiffest pair at the largest radius), in fd, td as plain
/// doubles, and in fa the sum of the terms' magnitudes (the plain sum's error scale).
template <int D, class Law>
void reference(const Scene<D>& sc, const Law& law, Real window, AlignedVector<Vec<D>>& f, AlignedVector<Ang<D>>& tq,
               AlignedVector<Vec<D>>& fd, AlignedVector<Ang<D>>& td, std::vector<Real>& fa, std::size_t& contacts,
               Real& max_ratio, std::size_t& partial) {
  const auto& s = sc.s;
  const Real hw = 0.5 * window;
  const bool resolve = Law::dashpot::enabled && window > 0;
  const Real kscale = Law::normal_law::stiffness(1, 1);
  f.assign(s.n_owned, Vec<D>::Zero());
  tq.assign(s.n_owned, Ang<D>::Zero());
  fd.assign(s.n_owned, Vec<D>::Zero());
  td.assign(s.n_owned, Ang<D>::Zero());
  fa.assign(s.n_owned, 0);
  contacts = 0;
  max_ratio = 0;
  partial = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const Real unit = sc.template unit_of<typename Law::normal_law>(i);
    constexpr int A = kAngDim<D>;
    std::uint64_t sum[D + A] = {};
    auto add = [&](int c, Real y) { sum[c] += FixedSum::round(y / unit); };
    for (std::size_t k = sc.full[i].size(); k-- > 0;) {
      const std::uint32_t j = sc.full[i][k];
      const Vec<D> d = s.x[j] - s.x[i];
      const Real R = std::sqrt(d.squaredNorm());
      ContactState<D> c;
      c.n = d * (1 / R);
      c.delta = (s.radius[i] + s.radius[j]) - R;
      c.ri = s.radius[i];
      c.rj = s.radius[j];
      c.vi = s.v[i];
      c.vj = s.v[j];
      c.wi = s.w[i];
      c.wj = s.w[j];
      c.delta_d = c.delta;
      // CappedFriction: h / m_t, the loop's (kStep below).
      c.stick = kStep * ((s.inv_mass[i] + s.inv_mass[j]) +
                         (c.ri * c.ri * s.inv_inertia[i] + c.rj * c.rj * s.inv_inertia[j]));
      if constexpr (D == 3 && Law::friction::enabled && !Law::friction::capped && !Law::friction::spring) {  // (pair_frame)
        const Vec<D> dvv = c.vi - c.vj;
        const Ang<D> spin = c.ri * c.wi + c.rj * c.wj;
        const Real dd[3] = {d(0), d(1), d(2)}, dv[3] = {dvv(0), dvv(1), dvv(2)};
        const Real sp[3] = {spin(0), spin(1), spin(2)};
        Real inv, w[3];
        pair_frame<typename Law::friction>(dd, d.squaredNorm(), R, dv, sp, law.v_eps, inv, w, c.fs);
        c.n = d * inv;
        c.w = Vec<D>(w[0], w[1], w[2]);
        c.framed = true;
      }
      // No distance pre-test: vmax bounds every speed, so the loop's reach test only skips
      // pairs for which this exact test fails.
      if (!resolve) {
        if (!(c.delta > 0)) continue;
      } else {
        const Real rate = (c.vi - c.vj).dot(c.n);
        if (c.delta - std::abs(rate) * hw < 0 && !active_part(c.delta, rate, hw, c.phi, c.delta_d)) continue;
      }
      const auto& p = sc.pairs(s.material[i], s.material[j]);
      c.c_damp = p.two_zeta * std::sqrt(kscale * p.k / (s.inv_mass[i] + s.inv_mass[j]));
      const auto r = law.template evaluate<D>(p, c);
      fd[i] += r.force;
      fa[i] += r.force.norm();
      for (int q = 0; q < D; ++q) add(q, r.force(q));
      if constexpr (Law::friction::enabled) {
        td[i] += c.ri * r.moment;
        for (int q = 0; q < A; ++q) add(D + q, r.moment(q));
      }
      ++contacts;
      if (c.phi < 1) ++partial;
      max_ratio = std::max(max_ratio, c.delta / std::min(c.ri, c.rj));
    }
    for (int q = 0; q < D; ++q) f[i](q) = FixedSum::value(sum[q], unit);
    if constexpr (Law::friction::enabled)
      for (int q = 0; q < A; ++q) tq[i](q) = s.radius[i] * FixedSum::value(sum[D + q], unit);
  }
}

template <class T>
bool same_bits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

template <int D, class N, class Dp, class F>
void check_law(const Scene<D>& sc, const std::string& normal, const std::string& friction, bool dashpot) {
  ContactOptions o;
  o.normal = normal;
  o.friction = friction;
  o.dashpot = dashpot;
  o.v_eps = 1e-3;  // wide enough that some slips fall below it
  ContactLaw<N, Dp, F> law;
  law.set_v_eps(o.v_eps);
  for (const Real window : {0.0, 2e-4}) {
    AlignedVector<Vec<D>> fr, fd;
    AlignedVector<Ang<D>> tr, td;
    std::vector<Real> fa;
    std::size_t nref = 0;
    Real ratio = 0;
    std::size_t partial = 0;
    reference<D>(sc, law, window, fr, tr, fd, td, fa, nref, ratio, partial);
    // The fixed-point sum against the plain one: each term rounded to the unit (2^-47 of the
    // reference force, the stiffest pair at the largest radius, ~8 N here), half a unit per term
    // at most, so within n/2 units; and far below the forces (relative to the sum of |term|).
    Real worst = 0, worst_rel = 0;
    for (std::size_t i = 0; i < sc.s.n_owned; ++i) {
      const Real unit = sc.template unit_of<N>(i);
      const std::size_t terms = sc.full[i].size();
      worst = std::max(worst, (fr[i] - fd[i]).norm() / (std::sqrt(Real(D)) * (0.5 * terms + 1) * unit));
      if (fa[i] > 0) worst_rel = std::max(worst_rel, (fr[i] - fd[i]).norm() / fa[i]);
    }
    EXPECT_LE(worst, 1.0);
    // Relative to the forces, on the one-unit scenes: 1e-11. Not on the far-apart scene: its
    // stiff material (k = 1e8) has grains whose contacts are all light (barely overlapping),
    // and half a unit of theirs is up to 5e-10 of such a force; the promise is the bound in
    // units above (7e-15 of the material's reference force a term).
    if (sc.ref_mat.empty()) {
      EXPECT_LT(worst_rel, 1e-11);
    }
    ASSERT_GT(nref, sc.s.n_owned) << "the scene must have many contacts";
    if (Dp::enabled && window > 0) {
      ASSERT_GT(partial, 10u) << "contacts that start or end inside the window";
    }
    for (const simd::Isa isa : isas_here()) {
      o.isa = isa;
      auto kernel = make_force_kernel<D>(o);
      ForceInput<D> in{&sc.s, &sc.nl, &sc.walls, &sc.pairs, 0.0, window, sc.vmax};
      in.step = kStep;
      if (!sc.ref_mat.empty()) in.force_ref_mat = &sc.ref_mat;
      kernel->prepare_pairs(in);
      kernel->prepare_walls(in);
      AlignedVector<Vec<D>> f(sc.s.n_owned);
      AlignedVector<Ang<D>> tq(sc.s.n_owned);
      const ForceStats st = kernel->compute(in, f, tq);
      const std::string what = kernel->describe() + ", " + simd::name(isa) + ", window " + std::to_string(window);
      std::size_t bad = 0;
      for (std::size_t i = 0; i < sc.s.n_owned; ++i) {
        if (!same_bits(f[i], fr[i])) ++bad;
        if (F::enabled && !same_bits(tq[i], tr[i])) ++bad;
      }
      EXPECT_EQ(bad, 0u) << what;
      // Counted as a full list would: a pair of owned grains twice, a pair with a ghost once.
      EXPECT_EQ(st.contacts, nref) << what;
      EXPECT_DOUBLE_EQ(st.max_overlap_ratio, ratio) << what;
    }
  }
}

}  // namespace

template <int D>
void check_all(int n_mats, unsigned seed, Real kratio = 0, bool one_radius = false) {
  const auto sc = make_scene<D>(D == 2 ? 1500 : 2500, n_mats, seed, kratio, one_radius);
  // Every combination of the registry's laws (contact/law_registry.hpp) and the two dashpots.
  for_each_law<NormalLaws>([&]<class N>() {
    for_each_law<FrictionLaws>([&]<class F>() {
      check_law<D, N, NoDashpot, F>(sc, N::name, F::name, false);
      check_law<D, N, LinearDashpot, F>(sc, N::name, F::name, true);
    });
  });
}

TEST(ForceLoop, BlockMatchesTheLawPairByPair2D) { check_all<2>(1, 3); }
TEST(ForceLoop, BlockMatchesTheLawPairByPair3D) { check_all<3>(1, 4); }
// One radius (the pair loop then reads no radius: ForceLoop::r_one_): the same bits as the law.
TEST(ForceLoop, BlockMatchesTheLawPairByPairOneRadius) {
  check_all<2>(1, 9, 0, true);
  check_all<3>(1, 10, 0, true);
}
// Two materials 1e4 apart in stiffness: each grain's sums in its own material's unit (the
// loop's two roundings a pair), bit for bit against the reference summed that way.
TEST(ForceLoop, BlockMatchesTheLawPairByPairFarApartMaterials) {
  check_all<2>(2, 7, 1e4);
  check_all<3>(2, 8, 1e4);
}
TEST(ForceLoop, BlockMatchesTheLawPairByPairTwoMaterials) {
  check_all<2>(2, 5);
  check_all<3>(2, 6);
}

// Walls (the loop's pass 2 evaluates their contacts in lanes, in each grain's wall order)
// against the law on each grain's wall ContactState (plane: n = -normal; other shapes: towards
// the closest point; r_j = 0, w_j = 0; acts_in_window as pass 2 builds it) added in the grain's
// wall order: bit for bit, for each law and instruction set, with and without onset
// resolution, a moving wall among them, a segment (2D) or rectangle (3D) lid, grains in
// corners (two or three walls) and near the onset (overlaps within |rate| h/2 of zero).
namespace {
template <int D, class N, class Dp, class F>
void check_walls(const std::string& normal, const std::string& friction, bool dashpot) {
  Scene<D> sc;
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<Real> u(0, 1);
  const Real L = 0.04, r0 = 0.001, t = 0.013;
  auto plane = [](const Vec<D>& p, const Vec<D>& nrm) {
    geometry::Wall<D> w;
    w.kind = geometry::Wall<D>::Kind::Plane;
    w.p = p;
    w.normal = nrm;
    return w;
  };
  Vec<D> e0 = Vec<D>::Zero(), e1 = Vec<D>::Zero();
  e0(0) = 1;
  e1(1) = 1;
  sc.walls.push_back(plane(Vec<D>::Zero(), e1));  // the floor, shaken along x
  sc.walls.back().motion = geometry::Motion<D>::harmonic(e0, 0.01, 9);
  sc.walls.push_back(plane(Vec<D>::Zero(), e0));
  sc.walls.push_back(plane(L * e0, -e0));
  const int m = static_cast<int>(L / (3 * r0));
  // The lid: its height at x is lid + tilt x / L (tilted, so that its normal is not an axis);
  // the third row's grains touch it from below.
  const Real lid = 3 * r0 * 3, tilt = 2 * r0;
  {
    geometry::Wall<D> w;
    w.p = lid * e1;
    if constexpr (D == 2) {
      w.kind = geometry::Wall<D>::Kind::Segment;
      w.q = w.p + L * e0 + tilt * e1;
    } else {
      w.kind = geometry::Wall<D>::Kind::Rectangle;
      w.p += 0.5 * L * (e0 + Vec<D>::UnitZ()) + 0.5 * tilt * e1;
      w.u = 0.5 * L * e0 + 0.5 * tilt * e1;
      w.v = 0.5 * L * Vec<D>::UnitZ();
    }
    sc.walls.push_back(w);
  }
  if constexpr (D == 3) {
    Vec<D> e2 = Vec<D>::Zero();
    e2(2) = 1;
    sc.walls.push_back(plane(Vec<D>::Zero(), e2));
  }
  // A grid 3 r apart (no pair touches), each grain pressed into the walls it is next to, by up
  // to 0.02 r, or held off by up to 0.005 r (within the onset window of the faster ones).
  int id = 0;
  for (int a = 0; a < m; ++a)
    for (int b = 0; b < 3; ++b)
      for (int c = 0; c < (D == 3 ? 3 : 1); ++c) {
        Vec<D> x, v;
        Ang<D> w;
        auto gap = [&] { return r0 * (1 - 0.02 * u(rng) + 0.005 * u(rng)); };
        x(0) = a == 0 ? gap() : (a == m - 1 ? L - gap() : 3 * r0 * a + r0);
        x(1) = b == 0 ? gap() : (b == 2 ? lid + tilt * x(0) / L - gap() : 3 * r0 * b + r0);
        if constexpr (D == 3) x(2) = c == 0 ? gap() : 3 * r0 * c + r0;
        for (int d = 0; d < D; ++d) v(d) = 0.4 * (u(rng) - 0.5);
        for (int d = 0; d < kAngDim<D>; ++d) w(d) = 200 * (u(rng) - 0.5);
        if (id % 11 == 0) v.setZero();
        sc.s.push_back(id, 0, r0, 1 / (0.002 + 0.002 * u(rng)), 1 / (1e-9 * (1 + u(rng))), x, v, w);
        sc.vmax = std::max(sc.vmax, v.norm());
        ++id;
      }
  sc.s.n_owned = sc.s.size();
  particles::Material mat;
  mat.stiffness = 1e4;
  mat.friction = 0.4;
  mat.damping_ratio = 0.3;
  sc.mats.push_back(mat);
  sc.pairs = particles::PairTable(sc.mats);
  sc.nl.build(sc.s, t, 0.0004);
  sc.nl.build_walls(sc.s, sc.walls, t, 0.0004);
  ContactOptions o;
  o.normal = normal;
  o.friction = friction;
  o.dashpot = dashpot;
  o.v_eps = 1e-3;
  ContactLaw<N, Dp, F> law;
  law.set_v_eps(o.v_eps);
  const Real kscale = N::stiffness(1, 1);
  const auto& s = sc.s;
  for (const Real window : {0.0, 2e-3}) {
    const Real hw = 0.5 * window;
    const bool resolve = Dp::enabled && window > 0;
    // The reference, grain by grain in its wall order.
    AlignedVector<Vec<D>> fr(s.n_owned, Vec<D>::Zero());
    AlignedVector<Ang<D>> tr(s.n_owned, Ang<D>::Zero());
    std::size_t acting = 0, partial = 0, corners = 0, lid_contacts = 0;
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      const auto& wo = sc.nl.wall_offsets();
      int here = 0;
      for (std::uint32_t k = wo[i]; k < wo[i + 1]; ++k) {
        const auto& wall = sc.walls[sc.nl.wall_ids()[k]];
        ContactState<D> c;
        if (wall.kind == geometry::Wall<D>::Kind::Plane) {
          c.n = -wall.normal;
          c.delta = s.radius[i] - wall.plane_distance_at(s.x[i], wall.motion.offset(t));
        } else {
          const Vec<D> d = wall.closest_point_at(s.x[i], wall.motion.offset(t)) - s.x[i];
          const Real R = std::sqrt(d.squaredNorm());
          c.n = d * (1 / R);
          c.delta = s.radius[i] - R;
          ++lid_contacts;
        }
        c.ri = s.radius[i];
        c.rj = 0;
        c.vi = s.v[i];
        c.vj = wall.motion.vel(t);
        c.delta_d = c.delta;
        if (!resolve) {
          if (!(c.delta > 0)) continue;
        } else {
          const Real rate = (c.vi - c.vj).dot(c.n);
          if (c.delta - std::abs(rate) * hw < 0 && !active_part(c.delta, rate, hw, c.phi, c.delta_d)) continue;
        }
        c.wi = s.w[i];
        c.wj.setZero();
        c.stick = kStep * (s.inv_mass[i] + s.radius[i] * s.radius[i] * s.inv_inertia[i]);
        const auto& p = sc.pairs(s.material[i], wall.material);
        c.c_damp = p.two_zeta * std::sqrt(kscale * p.k / s.inv_mass[i]);
        const auto res = law.template evaluate<D>(p, c);
        fr[i] += res.force;
        if constexpr (F::enabled) tr[i] += res.torque;
        ++acting;
        ++here;
        if (c.phi < 1) ++partial;
      }
      if (here > 1) ++corners;
    }
    ASSERT_GT(acting, s.n_owned / 3) << "the scene must have many wall contacts";
    EXPECT_EQ(sc.nl.partners().size(), 0u) << "no pair touches";
    ASSERT_GE(corners, D == 3 ? 10u : 2u);
    ASSERT_GE(lid_contacts, D == 3 ? 20u : 8u) << "grains under the lid";
    if (resolve) {
      ASSERT_GT(partial, 4u) << "wall contacts that start or end inside the window";
    }
    for (const simd::Isa isa : isas_here()) {
      o.isa = isa;
      auto kernel = make_force_kernel<D>(o);
      ForceInput<D> in{&sc.s, &sc.nl, &sc.walls, &sc.pairs, t, window, sc.vmax};
      in.step = kStep;
      kernel->prepare_pairs(in);
      kernel->prepare_walls(in);
      AlignedVector<Vec<D>> f(s.n_owned);
      AlignedVector<Ang<D>> tq(s.n_owned);
      const ForceStats st = kernel->compute(in, f, tq);
      const std::string what = kernel->describe() + ", " + simd::name(isa) + ", window " + std::to_string(window);
      std::size_t bad = 0;
      for (std::size_t i = 0; i < s.n_owned; ++i) {
        if (!same_bits(f[i], fr[i])) ++bad;
        if (F::enabled && !same_bits(tq[i], tr[i])) ++bad;
      }
      EXPECT_EQ(bad, 0u) << what;
      EXPECT_EQ(st.contacts, acting) << what;
    }
  }
}

template <int D>
void check_walls_all() {
  for_each_law<NormalLaws>([&]<class N>() {
    for_each_law<FrictionLaws>([&]<class F>() {
      check_walls<D, N, NoDashpot, F>(N::name, F::name, false);
      check_walls<D, N, LinearDashpot, F>(N::name, F::name, true);
    });
  });
}
}  // namespace

TEST(ForceLoop, WallsMatchTheLawGrainByGrain2D) { check_walls_all<2>(); }
TEST(ForceLoop, WallsMatchTheLawGrainByGrain3D) { check_walls_all<3>(); }

// FixedSum: a sum of many terms of mixed signs and magnitudes (1e-12 .. 10 of the reference)
// against the exact sum in integers of the terms rounded to the unit; the same bits in any
// order; a term and its negative cancel exactly; the bound.
TEST(FixedSum, ExactSymmetricOrderFree) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<Real> u(-1, 1);
  const Real fref = 37.5;
  const Real unit = FixedSum::unit_for(fref);
  EXPECT_LT(fref, std::ldexp(unit, FixedSum::kUnitBits));
  EXPECT_GE(fref, std::ldexp(unit, FixedSum::kUnitBits - 1));
  EXPECT_GE(FixedSum::kLimit * unit, 16 * fref);
  std::vector<Real> terms;
  for (int k = 0; k < 5000; ++k) terms.push_back(fref * u(rng) * std::pow(10.0, -12 + 13 * std::abs(u(rng))));
  std::int64_t exact = 0;
  std::uint64_t sum = 0;
  for (Real t : terms) {
    exact += static_cast<std::int64_t>(std::nearbyint(t / unit));  // ties to even, as round
    const std::uint64_t r = FixedSum::round(t / unit);
    sum += r;
    EXPECT_EQ(r + FixedSum::round(-t / unit), 0u);
  }
  const Real v = FixedSum::value(sum, unit);
  EXPECT_EQ(v, static_cast<Real>(exact) * unit);
  std::shuffle(terms.begin(), terms.end(), rng);
  std::uint64_t sum2 = 0;
  for (Real t : terms) sum2 += FixedSum::round(t / unit);
  EXPECT_EQ(FixedSum::value(sum2, unit), v);
  // A large term that nearly cancels: the small one survives (a double sum would lose it),
  // to the unit's resolution.
  std::uint64_t s3 = 0;
  for (Real t : {10 * fref, 1e-9 * fref, -10 * fref}) s3 += FixedSum::round(t / unit);
  EXPECT_NEAR(FixedSum::value(s3, unit), 1e-9 * fref, unit);
  // Ties go to even, both signs.
  EXPECT_EQ(static_cast<std::int64_t>(FixedSum::round(2.5)), 2);
  EXPECT_EQ(static_cast<std::int64_t>(FixedSum::round(-2.5)), -2);
  EXPECT_EQ(static_cast<std::int64_t>(FixedSum::round(3.5)), 4);
  EXPECT_EQ(static_cast<std::int64_t>(FixedSum::round(-0x1p51 + 1)), -(std::int64_t(1) << 51) + 1);
}

// A term out of FixedSum's range (a dashpot force beyond 16 reference forces: an approach far
// faster than any unbroken run reaches) or not finite: that pair's grains get NaN forces (the
// blow-up guard's signal), a grain elsewhere keeps its finite force.
TEST(FixedSum, OutOfRangeTermsMakeNaN) {
  for (const Real speed : {1e9, std::numeric_limits<Real>::quiet_NaN()}) {
    Scene<3> sc;
    const Real r = 0.001;
    const Vec<3> w = Vec<3>::Zero();
    // Pair A (0, 1) overlapping, closing at `speed`; pair B (2, 3) overlapping, at rest.
    sc.s.push_back(0, 0, r, 1000, 1e9, Vec<3>(0, 0, 0), Vec<3>(speed, 0, 0), w);
    sc.s.push_back(1, 0, r, 1000, 1e9, Vec<3>(1.9 * r, 0, 0), Vec<3>(0, 0, 0), w);
    sc.s.push_back(2, 0, r, 1000, 1e9, Vec<3>(0, 0.01, 0), Vec<3>(0, 0, 0), w);
    sc.s.push_back(3, 0, r, 1000, 1e9, Vec<3>(1.9 * r, 0.01, 0), Vec<3>(0, 0, 0), w);
    sc.s.n_owned = 4;
    sc.nl.build(sc.s, 0, 0.0004);
    sc.nl.build_walls(sc.s, sc.walls, 0, 0.0004);
    particles::Material m;
    m.stiffness = 1e4;
    m.damping_ratio = 0.3;
    sc.mats.push_back(m);
    sc.pairs = particles::PairTable(sc.mats);
    ContactOptions o;
    o.dashpot = true;
    auto kernel = make_force_kernel<3>(o);
    ForceInput<3> in{&sc.s, &sc.nl, &sc.walls, &sc.pairs, 0.0};
    kernel->prepare_pairs(in);
    kernel->prepare_walls(in);
    AlignedVector<Vec<3>> f(4);
    AlignedVector<Ang<3>> tq(4);
    kernel->compute(in, f, tq);
    EXPECT_TRUE(std::isnan(f[0](0))) << speed;
    EXPECT_TRUE(std::isnan(f[1](0))) << speed;
    // Pair B: the spring only, k * 0.1 r, equal and opposite.
    EXPECT_DOUBLE_EQ(f[2](0), -1e4 * 0.1 * r);
    EXPECT_DOUBLE_EQ(f[3](0), 1e4 * 0.1 * r);
  }
}
