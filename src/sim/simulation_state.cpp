// Simulation's checkpoint and restart state: the run state beyond the grains, its restore
// before initialize(), and the contact history as id-keyed records (io/checkpoint writes them).
#include <stdexcept>

#include "granula/core/error.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
typename Simulation<D>::RunState Simulation<D>::run_state() const {
  RunState s;
  s.t = t_;
  s.dt = opt_.dt;
  s.last_dt = last_dt_;
  s.max_overlap_shell = max_overlap_over_shell();
  s.skin = skin_;
  s.r_max = r_max_;
  s.step = step_;
  s.rejected = rejected_;
  s.removed = removed();
  s.next_id = next_id_;
  s.hole_counts = hole_counts();
  return s;
}

template <int D>
void Simulation<D>::restore(const RunState& s, particles::Store<D> owned, clumps::Bodies<D>* bodies) {
  if (initialized_) throw std::logic_error("Simulation::restore after initialize()");
  if (static_cast<bool>(bodies) != static_cast<bool>(clumps_))
    throw std::logic_error("Simulation::restore: clump bodies given for a case without clumps, or missing");
  if (bodies) clumps_->bodies = std::move(*bodies);
  auto& counts = exits_.local_counts();
  if (s.hole_counts.size() != counts.size())
    throw InputError("the checkpoint has " + std::to_string(s.hole_counts.size()) + " hole counters, the case " +
                     std::to_string(counts.size()));
  owned.use_optional(store_.with_clumps, store_.with_images);  // (a checkpoint holds both)
  store_ = std::move(owned);
  store_.n_owned = store_.size();
  maxima_.valid = false;
  // The fixed grains' laws come from the case: its fixed blocks must be the checkpoint's
  // (collective: every rank throws or none).
  long long mismatched = 0;
  Id first = -1;
  for (std::size_t i = 0; i < store_.n_owned; ++i)
    if (((store_.flags[i] & particles::Store<D>::kFixed) != 0) != fixed_.contains(store_.id[i])) {
      if (mismatched++ == 0) first = store_.id[i];
    }
  if (domain_->sum_all(mismatched) > 0)
    throw InputError("the checkpoint's fixed grains are not the case's (grain " +
                     std::to_string(static_cast<long long>(domain_->max_all(static_cast<Real>(first)))) +
                     " is fixed in one and free in the other): restart with the case that wrote it");
  t_ = s.t;
  opt_.dt = s.dt;
  last_dt_ = s.last_dt;
  max_overlap_shell_ = s.max_overlap_shell;
  skin_ = s.skin;
  r_max_ = s.r_max;
  step_ = s.step;
  rejected_ = s.rejected;
  next_id_ = s.next_id;
  // Global counters: rank 0 holds them, the sums are the same.
  const bool root = domain_->rank() == 0;
  removed_local_ = root ? s.removed : 0;
  for (std::size_t h = 0; h < counts.size(); ++h) counts[h] = root ? s.hole_counts[h] : 0;
  restored_ = true;
}

template <int D>
particles::ContactRecords Simulation<D>::contact_records() const {
  particles::ContactRecords r;
  if (history_) history_->detach(r);
  if (wall_history_) wall_history_->detach(r);
  return r;
}

template typename Simulation<2>::RunState Simulation<2>::run_state() const;
template typename Simulation<3>::RunState Simulation<3>::run_state() const;
template void Simulation<2>::restore(const RunState&, particles::Store<2>, clumps::Bodies<2>*);
template void Simulation<3>::restore(const RunState&, particles::Store<3>, clumps::Bodies<3>*);
template particles::ContactRecords Simulation<2>::contact_records() const;
template particles::ContactRecords Simulation<3>::contact_records() const;

}  // namespace granula::sim
