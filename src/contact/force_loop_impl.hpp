// The contact loop ForceLoop<D, Law>, written once for every law of the registry
// (contact/law_registry.hpp): a pair loop (pair_loop.hpp) and a wall loop (wall_loop.hpp)
// over shared pair constants (pair_constants.hpp), the integrators' onset policies in
// onset.hpp. Private to the contact module: it is instantiated by the four translation units
// force_loop_<D>d_<dashpot>.cpp (one dimension and dashpot each, every normal and friction
// law), so a parallel build compiles them side by side.
#pragma once
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "granula/contact/force_loop.hpp"
#include "granula/contact/law_registry.hpp"
#include "granula/core/simd.hpp"
#include "observe_loop.hpp"
#include "pair_loop.hpp"
#include "wall_loop.hpp"

namespace granula::contact {
namespace {

template <int D, class Law>
class ForceLoop final : public ForceKernel<D> {
 public:
  ForceLoop(Law law, simd::Isa isa) : law_(law), isa_(isa) {}

  void prepare_pairs(const ForceInput<D>& in) override { consts_.prepare_pairs(in); }
  void prepare_walls(const ForceInput<D>& in) override { consts_.prepare_walls(in); }

  /// The pair pass, then each owned grain's walls in its wall order; the ghosts' sums zeroed,
  /// and a grain with a term out of range (a blow-up) given NaN forces.
  [[gnu::hot]] ForceStats compute(const ForceInput<D>& in, AlignedVector<Vec<D>>& f,
                                  AlignedVector<Ang<D>>& tq) const override {
    constexpr bool rot = Law::friction::enabled;
    const auto& s = *in.store;
    ForceStats st;
    const Window<D> win = window(in);
    walls_.begin(in, win);
    bad_.clear();
    pairs_.run(law_, isa_, consts_, in, win, f, tq, st, bad_);
    walls_.run(law_, isa_, consts_, in, win, f, tq, st);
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

  void observe(const ForceInput<D>& in, const ContactSink<D>& sink) const override {
    observe_contacts<D, Law>(law_, consts_, in, sink);
  }

  bool rotation() const override { return Law::friction::enabled; }
  std::string describe() const override {
    return std::string(Law::normal_law::name) + (Law::dashpot::enabled ? "+dashpot" : "") + ", friction " +
           Law::friction::name + (law_.total_limit != 0 ? " (limit mu |F_n|, the dashpot's part included)" : "") +
           " (pair block: " + simd::name(isa_) + ")";
  }

 private:
  /// Onset / exit inside the window: only the dashpot jumps at the onset, so only a law with
  /// one resolves it. A gap closes by at most 2 vmax hw over half the window (inflated against
  /// rounding, so the exact test alone decides). With x0 the contacts at either end of the
  /// step count: a grain is within hw vmax0 of its start and 2 hw vmax + hw vmax0 of its end
  /// (x0 + h v = x + h v - hw v0).
  static Window<D> window(const ForceInput<D>& in) {
    Window<D> w;
    w.resolve = Law::dashpot::enabled && in.window > 0;
    w.hw = 0.5 * in.window;
    w.x0 = w.resolve ? in.x0 : nullptr;    // the exact onset impulse (ForceInput::x0)
    w.hat = w.resolve && in.hat && !w.x0;  // ForceInput::hat (Verlet under step matching)
    w.move = w.x0 ? 2 * w.hw * in.vmax + w.hw * in.vmax0 : in.vmax * w.hw;
    w.reach = w.resolve ? 2 * (1 + 1e-6) * w.move : 0;
    return w;
  }

  Law law_;
  simd::Isa isa_;  ///< the instruction set of the block, the wall lanes and the sums' conversion
  PairConstants<D, Law> consts_;
  // Per evaluation (capacity kept between steps: no allocation once the contact count is reached).
  PairLoop<D, Law> pairs_;
  mutable WallLoop<D, Law> walls_;
  mutable std::vector<std::uint32_t> bad_;  ///< owned grains with a term out of range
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
      law.t_damp = o.tangential_damping ? 1 : 0;
      law.total_limit = o.total_limit ? 1 : 0;
      out = std::make_unique<ForceLoop<D, ContactLaw<N, Dp, F>>>(law, simd::supported(o.isa));
    });
  });
  return out;
}

}  // namespace detail
}  // namespace granula::contact
