// granula::geometry — walls: infinite-mass bodies of known shape and motion. Each shape
// answers one question: the point of the wall closest to a grain centre (and, for one-sided
// walls, the signed distance). Depends on: core.
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/geometry/mesh.hpp"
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
    Floor,      ///< a two-sided finite floor with holes (2D: along u; 3D: u and v)
    Triangle,   ///< 3D triangle p, q, r, two-sided
    Cone,       ///< 3D frustum about the vertical (y) axis through p: radius ra at y = p.y,
                ///< rb at y = p.y + height, two-sided (a conical hopper)
    Mesh        ///< 3D triangle mesh (geometry/mesh.hpp), two-sided; one wall however many
                ///< triangles (its contacts: the contact loop's mesh_contacts)
  };
  Kind kind = Kind::Plane;
  std::string name;
  Vec<D> p = Vec<D>::Zero();            ///< plane point / segment start / rectangle centre
  Vec<D> q = Vec<D>::Zero();            ///< segment end
  Vec<D> normal = Vec<D>::Zero();       ///< plane normal (unit)
  Vec<D> u = Vec<D>::Zero();            ///< rectangle/floor half-edge vector along tangent 1
  Vec<D> v = Vec<D>::Zero();            ///< rectangle/floor half-edge vector along tangent 2 (3D)
  Vec<D> r = Vec<D>::Zero();            ///< triangle third vertex
  Real ra = 0, rb = 0, height = 0;      ///< cone radii (bottom, top) and height
  std::vector<Hole<D>> holes;           ///< Floor only
  std::shared_ptr<const TriMesh> mesh;  ///< Mesh only (shared: copies of a wall share it)
  int material = 0;
  Motion<D> motion;

  /// Closest wall point to centre x at time t (for Plane: the projection).
  Vec<D> closest_point(const Vec<D>& x, Real t) const { return closest_point_pose(x, motion.pose(t)); }

  /// The same at a placement (Motion::pose): a rotating wall's question is asked in its rest
  /// frame, x_rest = R^T (x - c - off) + c, and the answer moved back.
  Vec<D> closest_point_pose(const Vec<D>& x, const Pose<D>& pose) const {
    if (!pose.rotating) return closest_point_at(x, pose.off);
    return pose.from_rest(closest_point_at(pose.to_rest(x), Vec<D>::Zero()));
  }

  /// The same, with the wall displaced by `off` from its rest position (the contact loop
  /// evaluates the motion law once per evaluation, not once per contact).
  Vec<D> closest_point_at(const Vec<D>& x, const Vec<D>& off) const {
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
      case Kind::Triangle:
        if constexpr (D == 3) return triangle_closest(x - off, p, q, r) + off;
        return x;
      case Kind::Cone:
        if constexpr (D == 3) return cone_closest(x - off) + off;
        return x;
      case Kind::Mesh:
        if constexpr (D == 3) return mesh->closest_point(x - off) + off;
        return x;
    }
    return x;
  }

  /// Signed distance of x from a one-sided Plane (positive on the grains' side).
  Real plane_distance(const Vec<D>& x, Real t) const { return plane_distance_pose(x, motion.pose(t)); }
  Real plane_distance_pose(const Vec<D>& x, const Pose<D>& pose) const {
    if (!pose.rotating) return plane_distance_at(x, pose.off);
    return (pose.to_rest(x) - p).dot(normal);
  }
  Real plane_distance_at(const Vec<D>& x, const Vec<D>& off) const { return (x - (p + off)).dot(normal); }

  /// Distance from x to the wall's surface: a grain of radius r touches it if gap < r.
  /// Signed for planes (negative behind them), |x - closest point| for the other shapes.
  Real gap(const Vec<D>& x, Real t) const { return gap_pose(x, motion.pose(t)); }
  Real gap_pose(const Vec<D>& x, const Pose<D>& pose) const {
    if (!pose.rotating) return gap_at(x, pose.off);
    const Vec<D> xr = pose.to_rest(x);
    return gap_at(xr, Vec<D>::Zero());
  }
  /// gap() with the wall displaced by off (= motion.offset(t), computed once for many grains).
  Real gap_at(const Vec<D>& x, const Vec<D>& off) const {
    if (kind == Kind::Plane) return plane_distance_at(x, off);
    return (closest_point_at(x, off) - x).norm();
  }

 private:
  static Vec<D> clamp_on(const Vec<D>& half, const Vec<D>& d) {
    const Real l2 = half.squaredNorm();
    if (l2 == 0) return Vec<D>::Zero();
    const Real s = std::clamp(d.dot(half) / l2, Real(-1), Real(1));
    return s * half;
  }

  /// Closest point of triangle abc to x (Ericson, Real-Time Collision Detection, 5.1.5).
  static Vec<D> triangle_closest(const Vec<D>& x, const Vec<D>& a, const Vec<D>& b, const Vec<D>& c) {
    const Vec<D> ab = b - a, ac = c - a, ax = x - a;
    const Real d1 = ab.dot(ax), d2 = ac.dot(ax);
    if (d1 <= 0 && d2 <= 0) return a;
    const Vec<D> bx = x - b;
    const Real d3 = ab.dot(bx), d4 = ac.dot(bx);
    if (d3 >= 0 && d4 <= d3) return b;
    const Real vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
    const Vec<D> cx = x - c;
    const Real d5 = ab.dot(cx), d6 = ac.dot(cx);
    if (d6 >= 0 && d5 <= d6) return c;
    const Real vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
    const Real va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    const Real den = 1 / (va + vb + vc);
    return a + ab * (vb * den) + ac * (vc * den);
  }

  /// Closest point of the frustum: in the meridian half-plane (rho, y) of x, the closest point
  /// of the segment (ra, 0) - (rb, height), mapped back.
  Vec<D> cone_closest(const Vec<D>& x) const {
    Vec<D> d = x - p;
    const Real y = d(1);
    d(1) = 0;
    const Real rho = d.norm();
    Vec<D> e = Vec<D>::Zero();
    if (rho > 0)
      e = d / rho;
    else
      e(0) = 1;
    const Real sx = rb - ra, sy = height;
    Real s = ((rho - ra) * sx + y * sy) / (sx * sx + sy * sy);
    s = std::clamp(s, Real(0), Real(1));
    Vec<D> out = p + e * (ra + s * sx);
    out(1) += s * sy;
    return out;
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
