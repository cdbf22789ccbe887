// Simulation's measurement hooks (diagnostics::measure, RunMeasures): the contacts of the
// current state, the walls' impulses as the steps apply them, and the state's energies and
// overlaps.
#include "granula/contact/fixed_sum.hpp"
#include "granula/sim/simulation.hpp"

#include "granula/diagnostics/energy.hpp"

namespace granula::sim {

/// The elastic force of material a's stiffest pair at an overlap of r_max (the scale of the
/// order-free force sums' units), and its maximum over the materials.
template <int D>
Real Simulation<D>::force_reference() const {
  Real f = 0;
  for (int a = 0; a < pairs_.size(); ++a) f = std::max(f, force_reference(a));
  return f;
}

template <int D>
Real Simulation<D>::force_reference(int a) const {
  auto grain = [&](int m) { return grain_mat_.empty() || (m < static_cast<int>(grain_mat_.size()) && grain_mat_[m]); };
  if (!grain(a)) return 0;
  Real kmax = 0;
  for (int b = 0; b < pairs_.size(); ++b)
    if (grain(b)) kmax = std::max(kmax, pairs_(a, b).k);
  return normal_law().force(kmax, r_max_);
}

template <int D>
void Simulation<D>::observe_contacts(const contact::ContactSink<D>& sink, Real window) {
  if (!initialized_) initialize();
  domain_->update_ghosts(store_);
  contact::ForceInput<D> in{&store_, &list_, &walls_, &pairs_, t_};
  in.window = window;
  in.step = scheme().friction_window(opt_.dt);
  in.history_read = history_.get();
  in.wall_history_read = wall_history_.get();
  in.surface = surface_.get();  // (rolling resistance and cohesion in each contact)
  in.surface_history = history_.get();
  in.surface_wall_history = wall_history_.get();
  kernel_->observe(law_input(in), sink);
}

template <int D>
void Simulation<D>::observe_contacts(std::vector<contact::ObservedContact<D>>& out, Real window) {
  observe_contacts([&](std::span<const contact::ObservedContact<D>> b) { out.insert(out.end(), b.begin(), b.end()); },
                   window);
}

template <int D>
void Simulation<D>::enable_wall_loads() {
  if (!initialized_) initialize();
  wall_loads_ = true;
  // One unit for the run: a term is weight x force <= dt x 16 reference forces (FixedSum).
  wall_unit_ = contact::FixedSum::unit_for(force_reference() * opt_.dt);
  const std::size_t n = walls_.size() * (D + kAngDim<D>);
  wall_pending_.assign(n, 0);
  wall_impulse_.assign(n, ExactSum());
}

template <int D>
void Simulation<D>::commit_wall_loads() {
  // Each step's sums are integers times a power of two (exact doubles): their ExactSum over
  // the steps and the ranks is exact, whatever the split.
  if (wall_pending_.size() != walls_.size() * (D + kAngDim<D>)) enable_wall_loads();  // (walls added)
  for (std::size_t k = 0; k < wall_pending_.size(); ++k) {
    if (wall_pending_[k] != 0) wall_impulse_[k].add(contact::FixedSum::value(wall_pending_[k], wall_unit_));
    wall_pending_[k] = 0;
  }
}

template <int D>
Real Simulation<D>::max_overlap_ratio() const {
  return domain_->max_all(last_overlap_ratio_);
}

template <int D>
Real Simulation<D>::max_overlap_over_shell() const {
  return domain_->max_all(max_overlap_shell_);
}

template <int D>
Real Simulation<D>::kinetic_energy() const {
  return diagnostics::kinetic_energy(store_, clumps_.get());
}

template <int D>
Real Simulation<D>::elastic_energy() const {
  return diagnostics::elastic_energy(mode_input());
}

template Real Simulation<2>::force_reference() const;
template Real Simulation<3>::force_reference() const;
template Real Simulation<2>::force_reference(int) const;
template Real Simulation<3>::force_reference(int) const;
template void Simulation<2>::observe_contacts(std::vector<contact::ObservedContact<2>>&, Real);
template void Simulation<3>::observe_contacts(std::vector<contact::ObservedContact<3>>&, Real);
template void Simulation<2>::observe_contacts(const contact::ContactSink<2>&, Real);
template void Simulation<3>::observe_contacts(const contact::ContactSink<3>&, Real);
template void Simulation<2>::enable_wall_loads();
template void Simulation<3>::enable_wall_loads();
template void Simulation<2>::commit_wall_loads();
template void Simulation<3>::commit_wall_loads();

template Real Simulation<2>::max_overlap_ratio() const;
template Real Simulation<2>::max_overlap_over_shell() const;
template Real Simulation<2>::kinetic_energy() const;
template Real Simulation<2>::elastic_energy() const;
template Real Simulation<3>::max_overlap_ratio() const;
template Real Simulation<3>::max_overlap_over_shell() const;
template Real Simulation<3>::kinetic_energy() const;
template Real Simulation<3>::elastic_energy() const;

}  // namespace granula::sim
