// Simulation's fixed grains (sim/fixed.hpp): their insertion.
#include "granula/core/error.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
Id Simulation<D>::add_fixed_particle(int group, int material, Real radius, const Vec<D>& x) {
  if (initialized_) throw InputError("fixed grains are added before the run starts");
  if (group < 0 || group >= static_cast<int>(fixed_.groups().size())) throw InputError("unknown fixed-grain group");
  const Real mass = materials_.at(material).density * grain_volume(D, radius, opt_.disk_thickness);
  const std::size_t before = store_.n_owned;
  const Id id = insert(material, radius, mass, x, Vec<D>::Zero(), Ang<D>::Zero());
  fixed_.add(id, group, x);  // every rank: the table is global
  if (store_.n_owned > before) {  // owned here: insert put it last
    const std::size_t i = store_.n_owned - 1;
    store_.flags[i] |= particles::Store<D>::kFixed;
    store_.inv_mass[i] = 0;
    store_.inv_inertia[i] = 0;
  }
  return id;
}

template Id Simulation<2>::add_fixed_particle(int, int, Real, const Vec<2>&);
template Id Simulation<3>::add_fixed_particle(int, int, Real, const Vec<3>&);

}  // namespace granula::sim
