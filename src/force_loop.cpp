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
    ForceStats st;

    // Wall states at this time, once per evaluation.
    std::vector<Vec<D>, Eigen::aligned_allocator<Vec<D>>> wvel(walls.size());
    for (std::size_t w = 0; w < walls.size(); ++w) wvel[w] = walls[w].motion.vel(in.t);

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
        if (R2 >= rs * rs) continue;
        const Real R = std::sqrt(R2);
        ContactState<D> c;
        c.n = d / R;
        c.delta = rs - R;
        c.ri = ri;
        c.rj = s.radius[j];
        c.vi = s.v[i];
        c.vj = s.v[j];
        if constexpr (rot) {
          c.wi = s.w[i];
          c.wj = s.w[j];
        }
        if constexpr (Law::dashpot::enabled) c.m_eff = 1 / (s.inv_mass[i] + s.inv_mass[j]);
        const auto r = law_.template evaluate<D>(pairs(mi, s.material[j]), c);
        fi += r.force;
        if constexpr (rot) ti += r.torque;
        st.max_overlap_ratio = std::max(st.max_overlap_ratio, c.delta / std::min(ri, c.rj));
        ++st.contacts;
      }
      for (std::uint32_t k = woff[i]; k < woff[i + 1]; ++k) {
        const auto& wall = walls[wid[k]];
        ContactState<D> c;
        if (wall.kind == geometry::Wall<D>::Kind::Plane) {
          const Real dist = wall.plane_distance(xi, in.t);
          if (dist >= ri) continue;
          c.n = -wall.normal;
          c.delta = ri - dist;
        } else {
          const Vec<D> d = wall.closest_point(xi, in.t) - xi;
          const Real R2 = d.squaredNorm();
          if (R2 >= ri * ri || R2 == 0) continue;
          const Real R = std::sqrt(R2);
          c.n = d / R;
          c.delta = ri - R;
        }
        c.ri = ri;
        c.rj = 0;
        c.vi = s.v[i];
        c.vj = wvel[wid[k]];
        if constexpr (rot) {
          c.wi = s.w[i];
          c.wj.setZero();
        }
        if constexpr (Law::dashpot::enabled) c.m_eff = 1 / s.inv_mass[i];
        const auto r = law_.template evaluate<D>(pairs(mi, wall.material), c);
        fi += r.force;
        if constexpr (rot) ti += r.torque;
        st.max_overlap_ratio = std::max(st.max_overlap_ratio, c.delta / ri);
        ++st.contacts;
      }
      f[i] = fi;
      if constexpr (rot) tq[i] = ti;
    }
    return st;
  }

  bool rotation() const override { return Law::friction::enabled; }
  std::string describe() const override {
    return std::string(Law::normal_law::name) + (Law::dashpot::enabled ? "+dashpot" : "") +
           ", friction " + Law::friction::name;
  }

 private:
  Law law_;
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
