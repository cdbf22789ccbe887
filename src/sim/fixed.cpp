#include "granula/sim/fixed.hpp"

#include <algorithm>
#include <cmath>

#include "granula/core/error.hpp"

namespace granula::sim {

template <int D>
int FixedGrains<D>::add_group(const geometry::Motion<D>& m) {
  groups_.push_back(m);
  groups_.back().radius = 0;
  return static_cast<int>(groups_.size()) - 1;
}

template <int D>
void FixedGrains<D>::add(Id id, int group, const Vec<D>& x) {
  if (!ids_.empty() && id <= ids_.back()) throw RunError("fixed grains: ids must be added in ascending order");
  if (group < 0 || group >= static_cast<int>(groups_.size())) throw RunError("fixed grains: unknown group");
  ids_.push_back(id);
  group_.push_back(group);
  rest_.push_back(x);
  auto& m = groups_[static_cast<std::size_t>(group)];
  if (m.rotating()) m.radius = std::max(m.radius, (x - m.rot_center).norm());
}

template <int D>
std::size_t FixedGrains<D>::find(Id id) const {
  const auto it = std::lower_bound(ids_.begin(), ids_.end(), id);
  return it != ids_.end() && *it == id ? static_cast<std::size_t>(it - ids_.begin()) : kNone;
}

template <int D>
template <class F>
void FixedGrains<D>::each_owned(const particles::Store<D>& s, Real t, F&& f) const {
  if (ids_.empty()) return;
  std::vector<geometry::Pose<D>> pose(groups_.size());
  for (std::size_t g = 0; g < groups_.size(); ++g) pose[g] = groups_[g].pose(t);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (!(s.flags[i] & particles::Store<D>::kFixed)) continue;
    const std::size_t k = find(s.id[i]);
    if (k == kNone) throw RunError("fixed grain " + std::to_string(s.id[i]) + " has no motion law");
    const std::size_t g = static_cast<std::size_t>(group_[k]);
    f(i, k, g, pose[g]);
  }
}

template <int D>
void FixedGrains<D>::apply(particles::Store<D>& s, Real t) const {
  each_owned(s, t, [&](std::size_t i, std::size_t k, std::size_t g, const geometry::Pose<D>& p) {
    if (!groups_[g].moving()) {  // held: the rest position itself (not x + 0, which turns -0 into +0)
      s.x[i] = rest_[k];
      s.v[i] = Vec<D>::Zero();
      s.w[i] = Ang<D>::Zero();
      return;
    }
    s.x[i] = p.from_rest(rest_[k]);
    s.v[i] = p.velocity_at(s.x[i]);
    s.w[i] = p.omega;
  });
}

template <int D>
void FixedGrains<D>::half_velocities(particles::Store<D>& s, Real t) const {
  each_owned(s, t, [&](std::size_t i, std::size_t k, std::size_t, const geometry::Pose<D>& p) {
    s.v0[i] = p.velocity_at(p.from_rest(rest_[k]));
    s.w0[i] = p.omega;
  });
}

template <int D>
Real FixedGrains<D>::max_speed() const {
  Real v = 0;
  if (ids_.empty()) return v;
  for (const auto& m : groups_) v = std::max(v, m.max_speed());
  return v;
}

template class FixedGrains<2>;
template class FixedGrains<3>;

}  // namespace granula::sim
