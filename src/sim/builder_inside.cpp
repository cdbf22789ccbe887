// The `inside` key of [[particles]] blocks and feeders (builder.hpp): grains only inside closed
// mesh walls, a radius or more from their faces (geometry::InsideTest).
#include <memory>

#include "granula/core/error.hpp"
#include "granula/sim/builder.hpp"

namespace granula::sim {

template <int D>
InsideWalls<D> inside_walls(const std::vector<std::string>& names, const io::Origin& o,
                            const std::vector<geometry::Wall<D>>& walls) {
  if (names.empty()) return nullptr;
  std::vector<std::shared_ptr<const geometry::InsideTest>> tests;
  std::vector<geometry::Wall<D>> used;  // (copies: the walls' motion laws, for their pose at t)
  for (const std::string& name : names) {
    const geometry::Wall<D>* w = nullptr;
    std::string all;
    for (const auto& wl : walls) {
      if (wl.name == name && !w) w = &wl;
      if (!wl.name.empty()) all += (all.empty() ? "" : ", ") + wl.name;
    }
    if (!w)
      throw InputError(o.file, o.line, o.key,
                       "no wall is named '" + name + "' (the walls: " + (all.empty() ? "none named" : all) + ")");
    if constexpr (D == 3) {
      if (w->kind == geometry::Wall<D>::Kind::Mesh) {
        if (!w->mesh->closed())
          throw InputError(o.file, o.line, o.key,
                           "wall '" + name + "' is an open mesh (" + w->mesh->source() +
                               "): it has no inside (`granula check` says which meshes are closed)");
        tests.push_back(std::make_shared<geometry::InsideTest>(w->mesh));
      }
    }
    if (tests.size() == used.size())
      throw InputError(o.file, o.line, o.key, "wall '" + name + "' has no inside: `inside` takes closed meshes");
    used.push_back(*w);
  }
  return [tests, used](const Vec<D>& x, Real r, Real t) {
    if constexpr (D == 3) {
      for (std::size_t k = 0; k < tests.size(); ++k) {
        const geometry::Pose<D> pose = used[k].motion.pose(t);
        if (!tests[k]->contains(pose.to_rest(x)) || used[k].gap_pose(x, pose) < r) return false;
      }
    }
    return true;
  };
}

template InsideWalls<2> inside_walls<2>(const std::vector<std::string>&, const io::Origin&,
                                        const std::vector<geometry::Wall<2>>&);
template InsideWalls<3> inside_walls<3>(const std::vector<std::string>&, const io::Origin&,
                                        const std::vector<geometry::Wall<3>>&);

}  // namespace granula::sim
