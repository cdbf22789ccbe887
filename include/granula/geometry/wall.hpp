// granula::geometry — walls: infinite-mass bodies of known shape and motion. Each shape
// answers one question: the point of the wall closest to a grain centre (and, for one-sided
// walls, the signed distance). Depends on: core.
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/geometry/motion.hpp"

namespace granula::geometry {

/// A hole in a floor: 2D a gap [c - w/2, c + w/2] along the floor's tangent; 3D a
/// rectangular slot (half extents along the floor's two tangents) or a circular hole.
template <int D>
struct Hole {
  enum class Shape { Slot, Circle };
  Shape shape = Shape::Slot;
  Vec<D> center = Vec<D>::Zero();  ///< on the floor plane, rest position
  Real half_u = 0;                 ///< half width along tangent u (2D: the gap half width)
  Real half_v = 0;                 ///< half width along tangent v (3D slots)
  Real radius = 0;                 ///< circular holes
  std::string name;
};

template <int D>
struct Wall {
  enum class Kind {
    Plane,      ///< 2D line / 3D plane, one-sided: grains live on the +normal side
    Segment,    ///< 2D segment a-b, two-sided, rounded ends
    Rectangle,  ///< 3D rectangle centre +- u +- v, two-sided
    Floor       ///< a two-sided finite floor with holes (2D: along u; 3D: u and v)
  };
  Kind kind = Kind::Plane;
  std::string name;
  Vec<D> p = Vec<D>::Zero();       ///< plane point / segment start / rectangle centre
  Vec<D> q = Vec<D>::Zero();       ///< segment end
  Vec<D> normal = Vec<D>::Zero();  ///< plane normal (unit)
  Vec<D> u = Vec<D>::Zero();       ///< rectangle/floor half-edge vector along tangent 1
  Vec<D> v = Vec<D>::Zero();       ///< rectangle/floor half-edge vector along tangent 2 (3D)
  std::vector<Hole<D>> holes;      ///< Floor only
  int material = 0;
  Motion<D> motion;

  /// Closest wall point to centre x at time t, for the two-sided shapes. For Plane it is
  /// the projection. Returns false if the wall has no point (never for these shapes).
  Vec<D> closest_point(const Vec<D>& x, Real t) const {
    const Vec<D> off = motion.offset(t);
    switch (kind) {
      case Kind::Plane: {
        const Vec<D> pp = p + off;
        return x - normal * (x - pp).dot(normal);
      }
      case Kind::Segment: {
        const Vec<D> a = p + off, b = q + off;
        const Vec<D> ab = b - a;
        const Real l2 = ab.squaredNorm();
        Real s = l2 > 0 ? (x - a).dot(ab) / l2 : 0;
        s = std::clamp(s, Real(0), Real(1));
        return a + s * ab;
      }
      case Kind::Rectangle: {
        const Vec<D> c = p + off;
        return c + clamp_on(u, x - c) + clamp_on(v, x - c);
      }
      case Kind::Floor:
        return floor_closest(x, p + off);
    }
    return x;
  }

  /// Signed distance of x from a one-sided Plane (positive on the grains' side).
  Real plane_distance(const Vec<D>& x, Real t) const {
    return (x - (p + motion.offset(t))).dot(normal);
  }

  /// Rough distance bound for candidate search: |x - closest|.
  Real distance(const Vec<D>& x, Real t) const {
    if (kind == Kind::Plane) return std::abs(plane_distance(x, t));
    return (closest_point(x, t) - x).norm();
  }

 private:
  static Vec<D> clamp_on(const Vec<D>& half, const Vec<D>& d) {
    const Real l2 = half.squaredNorm();
    if (l2 == 0) return Vec<D>::Zero();
    const Real s = std::clamp(d.dot(half) / l2, Real(-1), Real(1));
    return s * half;
  }

  /// Floor: a finite sheet (centre c, half-edges u[, v]) with holes cut out. The closest
  /// point of the sheet is the projection unless it falls into a hole or off the sheet; then
  /// it is the nearest point of the hole's rim (the nearest rim point of the solid part).
  Vec<D> floor_closest(const Vec<D>& x, const Vec<D>& c) const {
    const Vec<D> proj = c + clamp_on(u, x - c) + clamp_on(v, x - c);
    for (const Hole<D>& h : holes) {
      const Vec<D> hc = h.center + (c - p);  // the hole moves with the floor
      const Vec<D> dl = proj - hc;
      const Real lu = u.norm();
      const Vec<D> eu = u / lu;
      const Real su = dl.dot(eu);
      if constexpr (D == 2) {
        if (std::abs(su) < h.half_u) {
          // Inside the gap: nearest rim is the gap edge on the side of x.
          return hc + eu * (su >= 0 ? h.half_u : -h.half_u);
        }
      } else {
        const Real lv = v.norm();
        const Vec<D> ev = v / lv;
        const Real sv = dl.dot(ev);
        if (h.shape == Hole<D>::Shape::Circle) {
          const Real rr = std::hypot(su, sv);
          if (rr < h.radius) {
            if (rr == 0) return hc + eu * h.radius;
            return hc + (eu * su + ev * sv) * (h.radius / rr);
          }
        } else if (std::abs(su) < h.half_u && std::abs(sv) < h.half_v) {
          // Inside the slot: nearest point on the slot's border.
          const Real du = h.half_u - std::abs(su), dv = h.half_v - std::abs(sv);
          if (du < dv) return hc + eu * (su >= 0 ? h.half_u : -h.half_u) + ev * sv;
          return hc + eu * su + ev * (sv >= 0 ? h.half_v : -h.half_v);
        }
      }
    }
    return proj;
  }
};

}  // namespace granula::geometry
