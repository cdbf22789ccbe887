// The walls' contact geometry (private to the contact module): a grain's contacts with one wall
// candidate, each a unit normal, an overlap and the velocity of the wall's point of contact,
// for every wall kind (moving, rotating, a mesh). The force loop's wall pass (wall_loop.hpp),
// its observation (observe_loop.hpp) and the rolling and cohesion pass (rolling_cohesion.cpp)
// all find their wall contacts here, so they agree on them bit for bit.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "granula/core/types.hpp"
#include "granula/geometry/mesh.hpp"
#include "granula/geometry/motion.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/geometry/wall_centre.hpp"

namespace granula::contact {
namespace {

template <int D>
struct WallGeometry {
  /// A wall's placement at an evaluation's time.
  struct State {
    geometry::Pose<D> pose;
    geometry::Pose<D> pose0, pose1;  ///< ForceInput::x0: the placements at the step's start and end
    geometry::Pose<D> pose_half;     ///< ForceInput::v_half: the placement at t_half (the springs' velocity)
    Real reach;     ///< with onset resolution: how far a grain can close on this wall in half the window
    Vec<D> centre;  ///< the point its load's torque is taken about (wall_centre_at)
  };

  /// One contact of a grain with a wall: the unit normal n from the grain towards the wall, the
  /// overlap, the velocity of the wall's point of contact (v + omega x r), the mesh triangle
  /// (else -1).
  struct Hit {
    Vec<D> n;
    Real delta;
    Vec<D> vw;
    std::int32_t tri;
  };
  static constexpr int kMaxHits = 8;  ///< contacts of one grain with one mesh, at most

  /// The point a wall's load torque is taken about (geometry::wall_centre) at a placement: a
  /// rotating wall's turned with it.
  static Vec<D> wall_centre_at(const geometry::Wall<D>& w, const geometry::Pose<D>& pose) {
    if (!pose.rotating) return geometry::wall_centre(w, pose.off);
    return pose.from_rest(geometry::wall_centre(w, Vec<D>(Vec<D>::Zero())));
  }

  /// A grain's contacts with a wall candidate (grain by grain or in lanes), deepest first: one
  /// for every shape but a mesh (mesh_contacts). None beyond reach (State: the contact
  /// cannot act in this window).
  /// toff, tris, k: the candidate's triangles (NeighborList::wall_tri_offsets, wall_tris), read
  /// for a mesh only.
  [[gnu::always_inline]] static int contacts(const geometry::Wall<D>& wall, const State& ws,
                                             const std::uint32_t* toff, const std::uint32_t* tris, std::uint32_t k,
                                             const Vec<D>& xi, Real ri, Hit* out) {
    if constexpr (D == 3)
      if (wall.kind == geometry::Wall<D>::Kind::Mesh)
        return mesh_contacts(wall, ws, tris + toff[k], tris + toff[k + 1], xi, ri, out);
    out[0].tri = -1;
    return wall_contact(wall, ws, xi, ri, out[0]) ? 1 : 0;
  }

  /// wall_contact of a wall that neither rotates nor is a mesh (WallLoop::general_ false).
  [[gnu::always_inline]] static bool plain_contact(const geometry::Wall<D>& wall, const State& ws, const Vec<D>& xi,
                                                   Real ri, Hit& h) {
    const Real lim = ri + ws.reach;
    const geometry::Pose<D>& P = ws.pose;
    h.vw = P.vel;
    if (wall.kind == geometry::Wall<D>::Kind::Plane) {
      const Real dist = wall.plane_distance_at(xi, P.off);
      if (dist >= lim) return false;
      h.n = -wall.normal;
      h.delta = ri - dist;
      return true;
    }
    const Vec<D> d = wall.closest_point_at(xi, P.off) - xi;
    const Real R2 = d.squaredNorm();
    if (R2 >= lim * lim || R2 == 0) return false;
    const Real R = std::sqrt(R2);
    h.n = d * (1 / R);
    h.delta = ri - R;
    return true;
  }

  /// A grain's contact with a wall that is not a mesh: its normal towards the wall (a plane's
  /// -normal; else towards the closest point) and overlap; a rotating wall's in its rest frame,
  /// turned back.
  [[gnu::always_inline]] static bool wall_contact(const geometry::Wall<D>& wall, const State& ws, const Vec<D>& xi,
                                                  Real ri, Hit& h) {
    const Real lim = ri + ws.reach;
    const geometry::Pose<D>& P = ws.pose;
    if (!P.rotating) {
      h.vw = P.vel;
      if (wall.kind == geometry::Wall<D>::Kind::Plane) {
        const Real dist = wall.plane_distance_at(xi, P.off);
        if (dist >= lim) return false;
        h.n = -wall.normal;
        h.delta = ri - dist;
        return true;
      }
      const Vec<D> d = wall.closest_point_at(xi, P.off) - xi;
      const Real R2 = d.squaredNorm();
      if (R2 >= lim * lim || R2 == 0) return false;
      const Real R = std::sqrt(R2);
      h.n = d * (1 / R);
      h.delta = ri - R;
      return true;
    }
    const Vec<D> xr = P.to_rest(xi);
    if (wall.kind == geometry::Wall<D>::Kind::Plane) {
      const Real dist = (xr - wall.p).dot(wall.normal);
      if (dist >= lim) return false;
      h.n = -P.dir_from_rest(wall.normal);
      h.delta = ri - dist;
      h.vw = P.velocity_at(xi + h.n * dist);
      return true;
    }
    const Vec<D> cp = wall.closest_point_at(xr, Vec<D>::Zero());
    const Vec<D> d = cp - xr;
    const Real R2 = d.squaredNorm();
    if (R2 >= lim * lim || R2 == 0) return false;
    const Real R = std::sqrt(R2);
    h.n = P.dir_from_rest(d * (1 / R));
    h.delta = ri - R;
    h.vw = P.velocity_at(P.from_rest(cp));
    return true;
  }

  /// A grain's contacts with a mesh, over the candidate's triangles [t0, t1) (NeighborList::
  /// wall_tris), in the mesh's rest frame. Each triangle within reach gives its closest point;
  /// one that lies on an edge or a vertex is a contact only if every listed triangle sharing
  /// that edge or vertex has its closest point there too (else a neighbour holds a nearer point
  /// of the surface: on a flat or convex patch, the contact is that neighbour's); points that
  /// coincide (within 1e-9 r: the two triangles of a ridge, the fan of a vertex) are one
  /// contact. So a grain on a tessellated plane has the plane's one contact wherever it is,
  /// and one in a concave corner a contact with each face it touches. A face contact's normal
  /// and distance are formed as a plane wall's ((x - a).n with the triangle's unit normal), so
  /// a mesh plane gives the plane wall's bits. Deepest first (ties: the lower triangle).
  static int mesh_contacts(const geometry::Wall<D>& wall, const State& ws, const std::uint32_t* t0,
                           const std::uint32_t* t1, const Vec<D>& xi, Real ri, Hit* out) {
    if constexpr (D != 3) {
      return 0;
    } else {
      using geometry::Feature;
      const geometry::TriMesh& m = *wall.mesh;
      const geometry::Pose<D>& P = ws.pose;
      const Real lim = ri + ws.reach, lim2 = lim * lim;
      const Vec<D> xr = P.to_rest(xi);
      struct Near {
        Vec<D> p;
        Real d2;
        std::uint32_t tri;
        Feature f;
      };
      constexpr int kMax = 64;
      Near c[kMax];
      int nc = 0;
      const auto& tv = m.triangles();
      const auto& vv = m.vertices();
      for (const std::uint32_t* t = t0; t != t1; ++t) {
        // Beyond reach of the triangle's plane, beyond reach of the triangle (one dot product
        // spares the closest point of most triangles near an edge or a corner).
        const Real sd = (xr - vv[tv[*t][0]]).dot(m.normal(*t));
        if (sd >= lim || sd <= -lim) continue;
        Feature f;
        const Vec<D> p = m.closest(*t, xr, f);
        const Real d2 = (p - xr).squaredNorm();
        if (d2 >= lim2 || d2 == 0) continue;
        if (nc == kMax) break;  // beyond 64 triangles within reach of one grain: the first 64
        c[nc++] = {p, d2, *t, f};
      }
      if (nc == 0) return 0;
      const Real eps2 = (1e-9 * ri) * (1e-9 * ri);
      bool keep[kMax];
      for (int a = 0; a < nc; ++a) {
        keep[a] = true;
        if (c[a].f.kind == Feature::Kind::Face) continue;
        const std::uint32_t va = tv[c[a].tri][c[a].f.a], vb = tv[c[a].tri][c[a].f.b];
        for (int b = 0; b < nc && keep[a]; ++b) {
          if (b == a) continue;
          const auto& T = tv[c[b].tri];
          const bool has_a = T[0] == va || T[1] == va || T[2] == va;
          const bool has_b = T[0] == vb || T[1] == vb || T[2] == vb;
          if (has_a && has_b && (c[b].p - c[a].p).squaredNorm() > eps2) keep[a] = false;
        }
      }
      // Deepest first; of coincident points the first.
      int order[kMax], no = 0;
      for (int a = 0; a < nc; ++a)
        if (keep[a]) order[no++] = a;
      std::sort(order, order + no,
                [&](int a, int b) { return c[a].d2 < c[b].d2 || (c[a].d2 == c[b].d2 && c[a].tri < c[b].tri); });
      int nh = 0;
      for (int q = 0; q < no && nh < kMaxHits; ++q) {
        const Near& h = c[order[q]];
        bool dup = false;
        for (int e = 0; e < q && !dup; ++e) dup = keep[order[e]] && (c[order[e]].p - h.p).squaredNorm() <= eps2;
        if (dup) {
          keep[order[q]] = false;
          continue;
        }
        Hit& o = out[nh];
        Vec<D> nr;
        if (h.f.kind == Feature::Kind::Face) {
          const Vec<D>& nt = m.normal(h.tri);
          const Real sd = (xr - m.vertices()[tv[h.tri][0]]).dot(nt);
          if (sd == 0 || std::abs(sd) >= lim) continue;
          nr = sd > 0 ? Vec<D>(-nt) : nt;
          o.delta = ri - std::abs(sd);
        } else {
          const Real R = std::sqrt(h.d2);
          nr = (h.p - xr) * (1 / R);
          o.delta = ri - R;
        }
        o.n = P.dir_from_rest(nr);
        o.vw = P.velocity_at(P.from_rest(h.p));
        o.tri = static_cast<std::int32_t>(h.tri);
        ++nh;
      }
      return nh;
    }
  }

  /// Distance from x to the wall at a placement (its gap); a mesh contact's, to its triangle.
  static Real wall_gap(const geometry::Wall<D>& w, std::int32_t tri, const Vec<D>& x, const geometry::Pose<D>& pose) {
    if constexpr (D == 3)
      if (tri >= 0) {
        const Vec<D> xr = pose.to_rest(x);
        geometry::Feature f;
        return (w.mesh->closest(static_cast<std::uint32_t>(tri), xr, f) - xr).norm();
      }
    if (w.kind == geometry::Wall<D>::Kind::Plane) return w.plane_distance_pose(x, pose);
    return w.gap_pose(x, pose);
  }
};

}  // namespace
}  // namespace granula::contact
