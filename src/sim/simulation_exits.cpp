// Simulation's exits and holes (sim/exits.hpp): the rules, the counters, and the removal of the
// grains counted (moved out of simulation.cpp, unchanged).
#include "granula/core/error.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::sim {

template <int D>
void Simulation<D>::remove_owned(const std::vector<char>& keep) {
  store_.compact_owned(keep);
  rebuild();
}

template <int D>
void Simulation<D>::set_exit_rules(const ExitRules<D>& r) {
  exits_.set_rules(r, walls_);
}

template <int D>
std::vector<long long> Simulation<D>::hole_counts() const {
  std::vector<long long> c = exits_.local_counts();
  domain_->sum_all(c);
  return c;
}

template <int D>
void Simulation<D>::process_exits() {
  auto scan = exits_.scan(store_, walls_, clumps_.get(), t_, step_);
  // One reduction: the removals, and whether some rank found a grain out of place.
  const long long flags = domain_->sum_all(scan.removed + (scan.error.empty() ? 0 : (1LL << 40)));
  if (flags >= (1LL << 40)) throw RunError(domain_->first_message(scan.error));
  removed_local_ += scan.removed;
  if (flags > 0) {
    if (scan.keep.empty()) scan.keep.assign(store_.n_owned, 1);
    remove_owned(scan.keep);
  }
}

template void Simulation<2>::remove_owned(const std::vector<char>&);
template void Simulation<3>::remove_owned(const std::vector<char>&);
template void Simulation<2>::set_exit_rules(const ExitRules<2>&);
template void Simulation<3>::set_exit_rules(const ExitRules<3>&);
template std::vector<long long> Simulation<2>::hole_counts() const;
template std::vector<long long> Simulation<3>::hole_counts() const;
template void Simulation<2>::process_exits();
template void Simulation<3>::process_exits();

}  // namespace granula::sim
