// granula::geometry — the point a wall's load torque is taken about (the contact loop's wall
// impulses and diagnostics::measure use the same one). Depends on: geometry/wall.hpp.
#pragma once
#include "granula/geometry/wall.hpp"

namespace granula::geometry {

/// With the wall displaced by off: a plane's (line's) point, a segment's midpoint, a
/// rectangle's or a floor's centre, a triangle's centroid, a cone's axis point at its bottom.
template <int D>
Vec<D> wall_centre(const Wall<D>& w, const Vec<D>& off) {
  using K = typename Wall<D>::Kind;
  if (w.kind == K::Segment) return 0.5 * (w.p + w.q) + off;
  if (w.kind == K::Triangle) return (w.p + w.q + w.r) / 3 + off;
  return w.p + off;
}

}  // namespace granula::geometry
