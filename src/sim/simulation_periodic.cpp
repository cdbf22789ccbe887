// Simulation's periodic boundaries (parallel/periodic.hpp): the fixed grains' places across
// the boundary, and the skin that the shortest period allows.
#include <cmath>
#include <sstream>

#include "granula/core/error.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
void Simulation<D>::unwrap_fixed() {
  // The law's place p, less m whole periods (m from p alone: a function of the time), on the
  // grid, plus the periods m - image: exact, and a wrap (image + 1) moves it by exactly L,
  // whenever it comes (a law that travels far, a plate moving for long, keeps p - m L within
  // the grid's exact range).
  const auto& b = opt_.periodic;
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    if (!(store_.flags[i] & particles::Store<D>::kFixed)) continue;
    for (int a = 0; a < D; ++a) {
      if (!b.axis[a]) continue;
      const Real L = b.len(a), p = store_.x[i](a);
      const Real m = std::nearbyint((p - b.lo(a)) / L);
      store_.x[i](a) = b.snap(p - m * L) + (m - store_.image[i](a)) * L;
    }
  }
}

template <int D>
void Simulation<D>::fit_skin_to_period() {
  // A grain must never see a partner and that partner's image within the lists' reach
  // (2 r_max + skin): the shortest period must exceed twice the reach.
  const auto& b = opt_.periodic;
  const Real period = b.min_period(), room = period / 2 - 2 * r_max_;  // the widest skin that fits
  const Real fit = 0.9 * room;
  if (!(opt_.skin > 0)) {  // the automatic skin: held below the room
    skin_hi_ = std::min(skin_hi_, fit);
    skin_ = std::min(skin_, fit);
  }
  const Real need = std::max(opt_.skin > 0 ? opt_.skin : skin_lo_, Real(0));
  if (!(skin_ >= need) || !(skin_ < room)) {
    int axis = 0;
    for (int a = 0; a < D; ++a)
      if (b.axis[a] && b.len(a) == period) axis = a;
    std::ostringstream o;
    o << "periodic axis " << b.axis_name(axis) << ": the period " << period
      << " m must exceed twice the neighbour lists' reach, 2 (2 r_max + skin) = " << 2 * (2 * r_max_ + need)
      << " m (largest radius " << r_max_ << " m, skin " << need
      << " m): make the domain box longer along it, or the grains smaller";
    throw InputError(o.str());
  }
}

template void Simulation<2>::unwrap_fixed();
template void Simulation<3>::unwrap_fixed();
template void Simulation<2>::fit_skin_to_period();
template void Simulation<3>::fit_skin_to_period();

}  // namespace granula::sim
