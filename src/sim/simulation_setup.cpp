// Simulation's set-up: the constructor, walls, grains, clump templates and bodies, and the
// insertion of a grain (also between steps: feeders). initialize() and the stepping are in
// simulation.cpp.
#include <memory>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
Simulation<D>::Simulation(SimOptions<D> opt, std::vector<particles::Material> materials,
                          std::unique_ptr<parallel::Domain<D>> domain)
    : opt_(std::move(opt)), materials_(std::move(materials)), domain_(std::move(domain)) {
  if (!domain_) domain_ = std::make_unique<parallel::SerialDomain<D>>();
  if (materials_.empty()) throw InputError("a simulation needs at least one material");
  if (!(opt_.dt > 0)) throw InputError("the time step must be > 0");
  if (opt_.periodic.any()) domain_->set_periodic(opt_.periodic);
  // The clump ids from the first clump template on, the image counters with periodic axes.
  store_.use_optional(false, opt_.periodic.any());
}

template <int D>
int Simulation<D>::add_wall(const geometry::Wall<D>& w) {
  if (walls_.size() >= 65535) throw InputError("too many walls (at most 65535)");
  if (w.material < 0 || w.material >= static_cast<int>(materials_.size()))
    throw InputError("wall '" + w.name + "' names a material that does not exist");
  walls_.push_back(w);
  return static_cast<int>(walls_.size()) - 1;
}

template <int D>
Id Simulation<D>::add_particle(int material, Real radius, const Vec<D>& x, const Vec<D>& v, const Ang<D>& w) {
  const Real mass = materials_.at(material).density * grain_volume(D, radius, opt_.disk_thickness);
  return add_particle_with_mass(material, radius, mass, x, v, w);
}

template <int D>
Id Simulation<D>::add_particle_with_mass(int material, Real radius, Real mass, const Vec<D>& x, const Vec<D>& v,
                                         const Ang<D>& w) {
  const Id id = insert(material, radius, mass, x, v, w);
  if (initialized_) rebuild();  // ghosts and lists must see the newcomer
  return id;
}

template <int D>
void Simulation<D>::add_particles(const NewGrainList& grains) {
  for (const NewGrain& g : grains) {
    const Real mass = materials_.at(g.material).density * grain_volume(D, g.radius, opt_.disk_thickness);
    insert(g.material, g.radius, mass, g.x, g.v, Ang<D>::Zero());
  }
  if (initialized_ && !grains.empty()) rebuild();
}

template <int D>
int Simulation<D>::add_clump_template(clumps::Template<D> t) {
  if (t.material < 0 || t.material >= static_cast<int>(materials_.size()))
    throw InputError("clump '" + t.name + "' names a material that does not exist");
  if (opt_.periodic.any()) throw InputError("clump '" + t.name + "': periodic boundaries do not take rigid clumps yet");
  if (!clumps_) clumps_ = std::make_unique<clumps::System<D>>();
  store_.use_optional(true, store_.with_images);  // (every rank adds the same templates)
  if (initialized_) body_.bodies = clumps_.get();
  return clumps_->add_template(std::move(t));
}

template <int D>
Id Simulation<D>::add_clump(int tmpl, const Vec<D>& x, const clumps::Ori<D>& q, const Vec<D>& v, const Ang<D>& w) {
  if (!clumps_ || tmpl < 0 || tmpl >= static_cast<int>(clumps_->templates.size()))
    throw InputError("unknown clump template " + std::to_string(tmpl));
  const auto& t = clumps_->templates[tmpl];
  maxima_.valid = false;
  const Id id = next_id_;
  next_id_ += static_cast<Id>(t.size());
  if (domain_->owns(x)) {  // the body and all its members live where the centre of mass is
    store_.truncate_to_owned();
    clumps_->add(store_, id, tmpl, x, q, v, w);
    store_.n_owned = store_.size();
  }
  if (initialized_) {
    for (Real r : t.radius) r_max_ = std::max(r_max_, r);  // the template is on every rank
    rebuild();
  }
  return id;
}

template <int D>
Id Simulation<D>::insert(int material, Real radius, Real mass, const Vec<D>& x, const Vec<D>& v, const Ang<D>& w) {
  if (!(radius > 0)) throw InputError("a particle radius must be > 0");
  if (!(mass > 0)) throw InputError("a particle mass must be > 0");
  if (material < 0 || material >= static_cast<int>(materials_.size())) throw InputError("unknown material index");
  const Id id = next_id_++;
  maxima_.valid = false;
  // A newcomer may be larger than any grain so far: the ghost width and skin follow. Every
  // rank inserts the same grains, so this needs no reduction (a max_all here, on the owner
  // only, mismatched the collectives of the ranks: feeders hung at several ranks).
  if (initialized_) r_max_ = std::max(r_max_, radius);
  if (!domain_->owns(x)) return id;
  // Keep owned particles first: insertion only happens between steps, when ghosts can go.
  store_.truncate_to_owned();
  const Real J = inertia_factor(D) * mass * radius * radius;
  store_.push_back(id, material, radius, 1 / mass, 1 / J, x, v, w);
  store_.n_owned = store_.size();
  return id;
}

template Simulation<2>::Simulation(SimOptions<2>, std::vector<particles::Material>,
                                   std::unique_ptr<parallel::Domain<2>>);
template Simulation<3>::Simulation(SimOptions<3>, std::vector<particles::Material>,
                                   std::unique_ptr<parallel::Domain<3>>);
template int Simulation<2>::add_wall(const geometry::Wall<2>&);
template int Simulation<3>::add_wall(const geometry::Wall<3>&);
template Id Simulation<2>::add_particle(int, Real, const Vec<2>&, const Vec<2>&, const Ang<2>&);
template Id Simulation<3>::add_particle(int, Real, const Vec<3>&, const Vec<3>&, const Ang<3>&);
template Id Simulation<2>::add_particle_with_mass(int, Real, Real, const Vec<2>&, const Vec<2>&, const Ang<2>&);
template Id Simulation<3>::add_particle_with_mass(int, Real, Real, const Vec<3>&, const Vec<3>&, const Ang<3>&);
template void Simulation<2>::add_particles(const NewGrainList&);
template void Simulation<3>::add_particles(const NewGrainList&);
template int Simulation<2>::add_clump_template(clumps::Template<2>);
template int Simulation<3>::add_clump_template(clumps::Template<3>);
template Id Simulation<2>::add_clump(int, const Vec<2>&, const clumps::Ori<2>&, const Vec<2>&, const Ang<2>&);
template Id Simulation<3>::add_clump(int, const Vec<3>&, const clumps::Ori<3>&, const Vec<3>&, const Ang<3>&);
template Id Simulation<2>::insert(int, Real, Real, const Vec<2>&, const Vec<2>&, const Ang<2>&);
template Id Simulation<3>::insert(int, Real, Real, const Vec<3>&, const Vec<3>&, const Ang<3>&);

}  // namespace granula::sim
