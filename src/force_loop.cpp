// The explicit instantiations of the contact loop: dimension x normal law x dashpot x friction.
#include "granula/contact/force_loop.hpp"

#include <algorithm>
#include <cmath>

#include "granula/core/error.hpp"

namespace granula::contact {
namespace {

template <int D, class Law>
class ForceLoop final : public ForceKernel<D> {
 public:
  explicit ForceLoop(Law law) : law_(law) {}

  void prepare_pairs(const ForceInput<D>& in) override {
    if constexpr (Law::dashpot::enabled) {
      // c = 2 zeta sqrt(k' m_eff) per listed pair, k' the stiffness scale
      // of the law (the Hertz law multiplies by delta^(1/4) at run time).
      const auto& s = *in.store;
      const auto& nl = *in.list;
      const Real kscale = Law::normal_law::stiffness(1, 1);
      c_pair_.resize(nl.partners().size());
      for (std::size_t i = 0; i < s.n_owned; ++i)
        for (std::uint32_t k = nl.offsets()[i]; k < nl.offsets()[i + 1]; ++k) {
          const std::uint32_t j = nl.partners()[k];
          const auto& p = (*in.pairs)(s.material[i], s.material[j]);
          c_pair_[k] = p.two_zeta * std::sqrt(kscale * p.k / (s.inv_mass[i] + s.inv_mass[j]));
        }
    }
  }

  void prepare_walls(const ForceInput<D>& in) override {
    if constexpr (Law::dashpot::enabled) {
      const auto& s = *in.store;
      const auto& nl = *in.list;
      const Real kscale = Law::normal_law::stiffness(1, 1);
      c_wall_.resize(nl.wall_ids().size());
      for (std::size_t i = 0; i < s.n_owned; ++i)
        for (std::uint32_t k = nl.wall_offsets()[i]; k < nl.wall_offsets()[i + 1]; ++k) {
          const auto& p = (*in.pairs)(s.material[i], (*in.walls)[nl.wall_ids()[k]].material);
          c_wall_[k] = p.two_zeta * std::sqrt(kscale * p.k / s.inv_mass[i]);
        }
    }
  }

  ForceStats compute(const ForceInput<D>& in, AlignedVector<Vec<D>>& f,
                     AlignedVector<Ang<D>>& tq) const override {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const auto& walls = *in.walls;
    const auto& pairs = *in.pairs;
    const auto& off = nl.offsets();
    const auto& nbr = nl.partners();
    const auto& woff = nl.wall_offsets();
    const auto& wid = nl.wall_ids();
    constexpr bool rot = Law::friction::enabled;
    constexpr bool damp = Law::dashpot::enabled;
    ForceStats st;
    // One material (the common case): the pair parameters are loop constants.
    const bool single = pairs.size() == 1;
    const particles::PairParams p0 = pairs(0, 0);

    // Wall states at this time, once per evaluation.
    wstate_.resize(walls.size());
    for (std::size_t w = 0; w < walls.size(); ++w) {
      wstate_[w].off = walls[w].motion.offset(in.t);
      wstate_[w].vel = walls[w].motion.vel(in.t);
    }

    // Onset / exit inside the window: a gap closes by at most 2 vmax hw over half the window
    // (inflated against rounding, so the exact test below alone decides).
    const bool resolve = damp && in.window > 0;  // only the dashpot jumps at the onset
    const Real hw = 0.5 * in.window;
    const Real reach = resolve ? 2 * (1 + 1e-6) * in.vmax * hw : 0;

    for (std::size_t i = 0; i < s.n_owned; ++i) {
      Vec<D> fi = Vec<D>::Zero();
      Ang<D> ti = Ang<D>::Zero();
      const Vec<D> xi = s.x[i];
      const Real ri = s.radius[i];
      const int mi = s.material[i];
      for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
        const std::uint32_t j = nbr[k];
        const Vec<D> d = s.x[j] - xi;
        const Real rs = ri + s.radius[j];
        const Real R2 = d.squaredNorm();
        if (R2 >= rs * rs && (!resolve || R2 >= (rs + reach) * (rs + reach))) continue;
        const Real R = std::sqrt(R2);
        ContactState<D> c;
        c.n = d * (1 / R);
        c.delta = rs - R;
        c.ri = ri;
        c.rj = s.radius[j];
        c.vi = s.v[i];
        c.vj = s.v[j];
        c.delta_d = c.delta;
        if (resolve) {
          const Real rate = (c.vi - c.vj).dot(c.n);
          if (c.delta - std::abs(rate) * hw < 0 && !active_part(c.delta, rate, hw, c.phi, c.delta_d)) continue;
        }
        if constexpr (rot) {
          c.wi = s.w[i];
          c.wj = s.w[j];
        }
        if constexpr (damp) c.c_damp = c_pair_[k];
        const auto r = law_.template evaluate<D>(single ? p0 : pairs(mi, s.material[j]), c);
        fi += r.force;
        if constexpr (rot) ti += r.torque;
        track_overlap(st, c.delta, std::min(ri, c.rj));
      }
      for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
        const auto& wall = walls[wid[k]];
        const auto& ws = wstate_[wid[k]];
        const Real reach_w = resolve ? (1 + 1e-6) * (in.vmax + ws.vel.norm()) * hw : 0;
        const Real lim = ri + reach_w;
        ContactState<D> c;
        if (wall.kind == geometry::Wall<D>::Kind::Plane) {
          const Real dist = wall.plane_distance_at(xi, ws.off);
          if (dist >= lim) continue;
          c.n = -wall.normal;
          c.delta = ri - dist;
        } else {
          const Vec<D> d = wall.closest_point_at(xi, ws.off) - xi;
          const Real R2 = d.squaredNorm();
          if (R2 >= lim * lim || R2 == 0) continue;
          const Real R = std::sqrt(R2);
          c.n = d * (1 / R);
          c.delta = ri - R;
        }
        c.ri = ri;
        c.rj = 0;
        c.vi = s.v[i];
        c.vj = ws.vel;
        c.delta_d = c.delta;
        if (resolve) {
          const Real rate = (c.vi - c.vj).dot(c.n);
          if (c.delta - std::abs(rate) * hw < 0 && !active_part(c.delta, rate, hw, c.phi, c.delta_d)) continue;
        } else if (!(c.delta > 0)) {
          continue;
        }
        if constexpr (rot) {
          c.wi = s.w[i];
          c.wj.setZero();
        }
        if constexpr (damp) c.c_damp = c_wall_[k];
        const auto r = law_.template evaluate<D>(pairs(mi, wall.material), c);
        fi += r.force;
        if constexpr (rot) ti += r.torque;
        track_overlap(st, c.delta, ri);
      }
      f[i] = fi;
      if constexpr (rot) tq[i] = ti;
    }
    return st;
  }

  /// Largest overlap / radius, without a division per contact.
  static void track_overlap(ForceStats& st, Real delta, Real r) {
    if (delta > st.max_overlap_ratio * r) st.max_overlap_ratio = delta / r;
    ++st.contacts;
  }

  bool rotation() const override { return Law::friction::enabled; }
  std::string describe() const override {
    return std::string(Law::normal_law::name) + (Law::dashpot::enabled ? "+dashpot" : "") +
           ", friction " + Law::friction::name;
  }

 private:
  Law law_;
  std::vector<Real> c_pair_, c_wall_;  ///< dashpot coefficients per list entry
  struct WallState {
    Vec<D> off, vel;
  };
  mutable std::vector<WallState, Eigen::aligned_allocator<WallState>> wstate_;
};

template <int D, class N, class Dp>
std::unique_ptr<ForceKernel<D>> pick_friction(const ContactOptions& o) {
  if (o.friction == "none") return std::make_unique<ForceLoop<D, ContactLaw<N, Dp, NoFriction>>>(ContactLaw<N, Dp, NoFriction>{o.v_eps});
  if (o.friction == "exact") return std::make_unique<ForceLoop<D, ContactLaw<N, Dp, ExactFriction>>>(ContactLaw<N, Dp, ExactFriction>{o.v_eps});
  if (o.friction == "regularized") return std::make_unique<ForceLoop<D, ContactLaw<N, Dp, RegularizedFriction>>>(ContactLaw<N, Dp, RegularizedFriction>{o.v_eps});
  throw InputError("unknown friction law '" + o.friction + "' (none | exact | regularized)");
}

template <int D, class N>
std::unique_ptr<ForceKernel<D>> pick_dashpot(const ContactOptions& o) {
  if (o.dashpot) return pick_friction<D, N, LinearDashpot>(o);
  return pick_friction<D, N, NoDashpot>(o);
}

}  // namespace

template <int D>
std::unique_ptr<ForceKernel<D>> make_force_kernel(const ContactOptions& o) {
  if (o.normal == "linear") return pick_dashpot<D, LinearSpring>(o);
  if (o.normal == "hertz") return pick_dashpot<D, HertzSpring>(o);
  throw InputError("unknown normal law '" + o.normal + "' (linear | hertz)");
}

template std::unique_ptr<ForceKernel<2>> make_force_kernel<2>(const ContactOptions&);
template std::unique_ptr<ForceKernel<3>> make_force_kernel<3>(const ContactOptions&);

}  // namespace granula::contact
