// RunMeasures' state between its rows, as a checkpoint carries it (measure_run.hpp): the walls'
// impulses since the last walls.csv row and that row's time, the energy balance's integrals,
// first terms and initial energy, reduced over the ranks; a restart hands the sums to rank 0.
#include <algorithm>
#include <bit>
#include <vector>

#include "granula/core/exact_sum.hpp"
#include "measure_run.hpp"

namespace granula::sim::detail {

namespace {

/// checkpoint_state's layout: version, wall sums, energy sums, flags (1 started_, 2 have_e0_),
/// row_t_, e0_ (their bits), then the sums' slots.
constexpr long long kStateVersion = 1;
constexpr std::size_t kStateHead = 6;
constexpr long long kEnergySums = 6;

}  // namespace

template <int D>
std::vector<long long> RunMeasures<D>::checkpoint_state(Simulation<D>& sim) const {
  std::vector<long long> sums;
  const long long nw = walls_csv_ ? static_cast<long long>(sim.wall_impulses().size()) : 0;
  if (walls_csv_)
    for (const auto& e : sim.wall_impulses()) e.append_to(sums);
  if (energy_)
    for (const ExactSum* e : {&d_sum_, &d_first_, &d_last_, &w_sum_, &w_first_, &w_last_}) e->append_to(sums);
  sim.domain().sum_all(sums);  // (the same size on every rank)
  // The ranks' sums normalised again (each bin below 2^32 but the top one): the same slots
  // whatever the rank count (a sum of normalised bins is not, its carries unpropagated).
  for (std::size_t at = 0; at + ExactSum::kSlots <= sums.size(); at += ExactSum::kSlots) {
    std::vector<long long> one;
    ExactSum::from(sums.data() + at).append_to(one);
    std::copy(one.begin(), one.end(), sums.begin() + static_cast<long>(at));
  }
  std::vector<long long> out{kStateVersion,
                             nw,
                             energy_ ? kEnergySums : 0,
                             (started_ ? 1 : 0) | (have_e0_ ? 2 : 0),
                             std::bit_cast<long long>(row_t_),
                             std::bit_cast<long long>(e0_)};
  out.insert(out.end(), sums.begin(), sums.end());
  return out;
}

template <int D>
bool RunMeasures<D>::restore(const std::vector<long long>& st, Simulation<D>& sim) {
  if (st.size() < kStateHead || st[0] != kStateVersion) return false;
  const long long nw = walls_csv_ ? static_cast<long long>(sim.wall_impulses().size()) : 0;
  const long long ne = energy_ ? kEnergySums : 0;
  if (st[1] != nw || st[2] != ne || st.size() != kStateHead + static_cast<std::size_t>(nw + ne) * ExactSum::kSlots)
    return false;
  const long long* p = st.data() + kStateHead;
  auto next = [&] {
    const ExactSum e = rank0_ ? ExactSum::from(p) : ExactSum();
    p += ExactSum::kSlots;
    return e;
  };
  for (long long k = 0; k < nw; ++k) sim.wall_impulses()[static_cast<std::size_t>(k)] = next();
  if (energy_)
    for (ExactSum* e : {&d_sum_, &d_first_, &d_last_, &w_sum_, &w_first_, &w_last_}) *e = next();
  started_ = (st[3] & 1) != 0;
  have_e0_ = (st[3] & 2) != 0;
  row_t_ = std::bit_cast<double>(st[4]);
  e0_ = std::bit_cast<double>(st[5]);
  return true;
}

template std::vector<long long> RunMeasures<2>::checkpoint_state(Simulation<2>&) const;
template std::vector<long long> RunMeasures<3>::checkpoint_state(Simulation<3>&) const;
template bool RunMeasures<2>::restore(const std::vector<long long>&, Simulation<2>&);
template bool RunMeasures<3>::restore(const std::vector<long long>&, Simulation<3>&);

}  // namespace granula::sim::detail
