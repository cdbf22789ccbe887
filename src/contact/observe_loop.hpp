// The contact loop's observation pass (private to the contact module): every contact of the
// lists evaluated once more, grain by grain, by ContactLaw::evaluate (law_point, the law the
// loop runs), at the sampled state, for what users measure: forces, contacts, wall loads and
// energies (ForceKernel::observe), handed on in blocks of kObserveBlock (the pass holds no
// table of a state's contacts; diagnostics::Measurer keeps only what its request needs). Not
// on the stepping path: a run pays for it only when its output asks for it.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "granula/contact/rolling_cohesion.hpp"
#include "pair_constants.hpp"
#include "pair_loop.hpp"  // (wall_loop.hpp needs its lane window)
#include "wall_contacts.hpp"
#include "wall_loop.hpp"

namespace granula::contact {
namespace {

/// observe_contacts' pass: the evaluation's constants, the window and the block of contacts
/// handed on, and the two loops (pairs, walls) over them.
template <int D, class Law>
struct Observer {
  static constexpr bool kRot = Law::friction::enabled;
  static constexpr bool kDamp = Law::dashpot::enabled;
  static constexpr bool kSpring = Law::friction::spring;
  static constexpr int kXi = D == 3 ? 3 : 1;
  using Normal = typename Law::normal_law;
  Observer(const Law& l, const PairConstants<D, Law>& p, const ForceInput<D>& i, const ContactSink<D>& k)
      : law(l), pc(p), in(i), sink(k) {
    out.reserve(kObserveBlock);
  }
  const Law& law;
  const PairConstants<D, Law>& pc;
  const ForceInput<D>& in;
  const ContactSink<D>& sink;
  const particles::Store<D>& s = *in.store;
  const neighbor::NeighborList<D>& nl = *in.list;
  const particles::PairTable& pairs = *in.pairs;
  // ForceInput::window > 0 (a law with a dashpot): the dashpot over the part of the window
  // [-hw, hw] in contact, as the loop's onset policy takes it (lane_window), the contacts that
  // act over part of it included; else sampled, the contacts that overlap.
  const bool windowed = kDamp && in.window > 0;
  const Real hw = 0.5 * in.window;
  std::vector<ObservedContact<D>> out;  ///< the block for the sink (kObserveBlock)
  /// Rolling resistance and cohesion (ForceInput::surface): their terms added to each contact,
  /// and the contacts that only they make (JKR's, across a gap down to the neck: sreach).
  const SurfacePass<D>* surf = in.surface;
  const Real sreach = surf ? surf->acting_reach() : Real(0);
  static ContactResult<D> none() {
    ContactResult<D> r;
    r.force.setZero();
    r.torque.setZero();
    r.moment.setZero();
    r.elastic = 0;
    return r;
  }

  bool window(ContactState<D>& c, const Vec<D>& rel) const {
    if (!windowed) return c.delta > 0;
    const LaneWindow lw = lane_window<true>(c.delta, rel.dot(c.n), hw, 2 * hw);
    c.phi = lw.phi;
    c.delta_d = lw.delta_d;
    return lw.act;
  }
  Real stick_of(std::size_t i, std::size_t j, bool wall) const {
    const Real ri = s.radius[i];
    Real im = s.inv_mass[i] + (wall ? 0 : s.inv_mass[j]);
    Real rot = ri * ri * s.inv_inertia[i];
    if (!wall) rot += s.radius[j] * s.radius[j] * s.inv_inertia[j];
    return in.step * (im + rot);
  }
  /// The contacts go to the sink a block at a time (the last, partial one at the end: flush).
  void emit(const ObservedContact<D>& o) {
    out.push_back(o);
    if (out.size() == kObserveBlock) flush();
  }
  void flush() {
    if (!out.empty()) sink(std::span<const ObservedContact<D>>(out));
    out.clear();
  }

  void pair_contacts() {
    const auto& part = nl.partners();
    const ContactHistory* H = in.history_read;
    const Real* xs = H ? H->committed() : nullptr;
    const auto xw = static_cast<std::size_t>(H ? H->width() : 0);
    // Pairs: from the half list's owner side, as the loop evaluates them; then oriented from the
    // lower id (a negation: law_point is antisymmetric bit for bit).
    const auto& off = nl.offsets();
    const std::uint32_t n_own = pc.entries > 0 ? static_cast<std::uint32_t>(s.n_owned) : 0;
    for (std::uint32_t i = 0; i < n_own; ++i)
      for (std::size_t h = off[i]; h < off[i + 1]; ++h) {
        const std::uint32_t j = part[h];
        const Vec<D> d = s.x[j] - s.x[i];
        const Real rs = s.radius[i] + s.radius[j];
        const Real R2 = d.squaredNorm();
        const bool near = R2 < rs * rs || windowed;
        const bool reach = surf && R2 < (rs + sreach) * (rs + sreach);  // (JKR's neck: across a gap)
        if ((!near && !reach) || R2 == 0) continue;
        const Real R = std::sqrt(R2);
        const particles::PairParams& pp = pairs(s.material[i], s.material[j]);
        ContactState<D> c;
        c.n = d / R;
        c.delta = rs - R;
        c.delta_d = c.delta;
        const bool acts = near && window(c, s.v[i] - s.v[j]);
        typename SurfacePass<D>::Observed sf;
        if (surf) sf = surf->observe_pair(in, i, j, static_cast<std::uint32_t>(h));
        if (!acts && !sf.acts) continue;
        c.ri = s.radius[i];
        c.rj = s.radius[j];
        c.vi = s.v[i];
        c.vj = s.v[j];
        c.wi.setZero();
        c.wj.setZero();
        if constexpr (kRot) {
          c.wi = s.w[i];
          c.wj = s.w[j];
        }
        if constexpr (kDamp) c.c_damp = pc.c_pair.empty() ? pc.c_one : pc.c_pair[h];
        if constexpr (Law::friction::capped) c.stick = stick_of(i, j, false);
        if constexpr (kSpring) {
          for (int q = 0; q < kXi; ++q) c.xi[q] = xs ? xs[h * xw + q] : Real(0);
          c.ktr = pp.kt_ratio;
        }
        particles::PairParams p = pp;
        if (!pc.k_pair.empty()) p.k = pc.k_pair[h];
        if (pc.k_one > 0) p.k = pc.k_one;
        const ContactResult<D> r = acts ? law.template evaluate<D>(p, c) : none();
        ObservedContact<D> o;
        const bool flip = s.id[j] < s.id[i];
        const Real sg = flip ? Real(-1) : Real(1);
        o.a = flip ? j : i;
        o.b = flip ? i : j;
        o.n = sg * c.n;
        o.delta = c.delta;
        o.force = sg * (r.force + sf.force);
        o.moment = r.moment;
        o.couple = sg * sf.couple;
        o.elastic = r.elastic;
        o.energy = c.delta > 0 ? Normal::energy(p.k, c.delta) : Real(0);
        o.mu = p.mu;
        // v_r = (v_i - v_j) + (r_i w_i + r_j w_j) x n: i's contact point relative to j's.
        Ang<D> sp = Ang<D>::Zero();
        if constexpr (kRot) sp = c.ri * c.wi + c.rj * c.wj;
        o.slip = sg * ((c.vi - c.vj) + cross<D>(sp, c.n));
        emit(o);
      }
  }

  void wall_contacts() {
    // Walls: each owned grain's candidates.
    const auto& walls = *in.walls;
    const auto& woff = nl.wall_offsets();
    const auto& wid = nl.wall_ids();
    const ContactHistory* WH = in.wall_history_read;
    const Real* ws = WH ? WH->committed() : nullptr;
    const auto ww = static_cast<std::size_t>(WH ? WH->width() : 0);
    using WL = WallGeometry<D>;
    std::vector<typename WL::State, Eigen::aligned_allocator<typename WL::State>> wst(walls.size());
    for (std::size_t w = 0; w < walls.size(); ++w) {
      wst[w].pose = walls[w].motion.pose(in.t);
      wst[w].reach = 0;
    }
    const std::uint32_t* toff = nl.wall_tri_offsets().data();
    const std::uint32_t* tris = nl.wall_tris().data();
    typename WL::Hit hits[WL::kMaxHits];
    for (std::size_t i = 0; i < s.n_owned && woff.size() > s.n_owned; ++i) {
      for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
        const auto w = wid[k];
        const auto& wall = walls[w];
        // A mesh's contacts (WallGeometry::mesh_contacts), the first with the candidate's spring.
        // (With a window: the reach of a grain closing on the wall in half of it.)
        typename WL::State wsl = wst[w];
        if (windowed) wsl.reach = (s.v[i] - wsl.pose.vel).norm() * hw * (1 + 1e-6);
        wsl.reach = std::max(wsl.reach, sreach);  // (JKR's neck)
        const int nh = WL::contacts(wall, wsl, toff, tris, k, s.x[i], s.radius[i], hits);
        for (int hq = 0; hq < nh; ++hq) {
          ContactState<D> c;
          c.n = hits[hq].n;
          c.delta = hits[hq].delta;
          c.delta_d = c.delta;
          const bool acts = window(c, s.v[i] - hits[hq].vw);
          typename SurfacePass<D>::Observed sf;
          if (surf) {
            Ang<D> spin = Ang<D>::Zero();  // (the wall's, as SurfacePass::add takes it)
            if (wsl.pose.rotating) spin = wsl.pose.omega;
            sf = surf->observe_wall(in, i, k, hq, c.n, c.delta, spin);
          }
          if (!acts && !sf.acts) continue;
          const particles::PairParams& pw = pairs(s.material[i], wall.material);
          c.ri = s.radius[i];
          c.rj = 0;
          c.vi = s.v[i];
          c.vj = hits[hq].vw;
          c.wi.setZero();
          c.wj.setZero();
          if constexpr (kRot) c.wi = s.w[i];
          if constexpr (kDamp) c.c_damp = pc.c_wall[k];
          if constexpr (Law::friction::capped) c.stick = stick_of(i, i, true);
          if constexpr (kSpring) {
            for (int q = 0; q < kXi; ++q) c.xi[q] = ws && hq == 0 ? ws[k * ww + q] : Real(0);
            c.ktr = pw.kt_ratio;
          }
          particles::PairParams p = pw;
          if (!pc.k_wall.empty()) p.k = pc.k_wall[k];
          const ContactResult<D> r = acts ? law.template evaluate<D>(p, c) : none();
          ObservedContact<D> o;
          o.a = static_cast<std::uint32_t>(i);
          o.b = -1 - static_cast<std::int64_t>(w);
          o.n = c.n;
          o.delta = c.delta;
          o.force = r.force + sf.force;
          o.moment = r.moment;
          o.couple = sf.couple;
          o.elastic = r.elastic;
          o.energy = c.delta > 0 ? Normal::energy(p.k, c.delta) : Real(0);
          o.mu = p.mu;
          Ang<D> sp = Ang<D>::Zero();
          if constexpr (kRot) sp = c.ri * c.wi;
          o.slip = (c.vi - c.vj) + cross<D>(sp, c.n);
          o.wall_velocity = c.vj;
          emit(o);
        }
      }
    }
  }
};

template <int D, class Law>
void observe_contacts(const Law& law, const PairConstants<D, Law>& pc, const ForceInput<D>& in,
                      const ContactSink<D>& sink) {
  Observer<D, Law> ob(law, pc, in, sink);
  ob.pair_contacts();
  ob.wall_contacts();
  ob.flush();
}

}  // namespace
}  // namespace granula::contact
