// granula::geometry — triangle meshes for mesh walls: read from STL (ASCII or binary) or OBJ,
// placed by scale, rotation and translation at load, checked (no degenerate triangle, no edge
// of more than two triangles), with a cell grid over the triangles built once per mesh in the
// mesh's rest frame. A moving mesh is met by moving the grains into that frame (Pose), never
// by rebuilding the grid. A mesh is a two-sided surface: the contact normal points from the
// grain's centre to the closest point, whichever side the grain is on, closed or not.
// Depends on: core.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "granula/core/types.hpp"

namespace granula::geometry {

/// The part of a triangle its closest point lies in: its face, one of its edges (the two
/// vertex slots), or one of its vertices.
struct Feature {
  enum class Kind : std::uint8_t { Face, Edge, Vertex };
  Kind kind = Kind::Face;
  std::uint8_t a = 0, b = 0;  ///< vertex slots (0..2) of the edge; a for the vertex
};

class TriMesh {
 public:
  using V3 = Vec<3>;
  using Tri = std::array<std::uint32_t, 3>;

  /// Welds equal vertices (exact coordinates), checks the triangles and builds the grid.
  /// Throws InputError naming the triangle (1-based, in the file's order) and `source`.
  TriMesh(std::vector<V3> vertices, std::vector<Tri> tris, std::string source);

  const std::vector<V3>& vertices() const { return v_; }
  const std::vector<Tri>& triangles() const { return t_; }
  const V3& normal(std::uint32_t t) const { return n_[t]; }  ///< unit, (b - a) x (c - a)
  std::size_t size() const { return t_.size(); }
  /// Every edge shared by exactly two triangles (a closed surface); and those two traverse it
  /// in opposite directions (a consistently oriented one).
  bool closed() const { return closed_; }
  bool oriented() const { return oriented_; }
  const std::string& source() const { return source_; }
  const V3& lo() const { return lo_; }
  const V3& hi() const { return hi_; }

  /// Closest point of triangle t to x (rest frame) and the feature it lies in.
  V3 closest(std::uint32_t t, const V3& x, Feature& f) const;
  /// Triangles whose bounding boxes come within rq of x, sorted, each once (appended to out
  /// after clearing it).
  void near(const V3& x, Real rq, std::vector<std::uint32_t>& out) const;
  /// The closest point of the whole mesh to x.
  V3 closest_point(const V3& x) const;

 private:
  void check_and_connect();
  void build_grid();
  std::vector<V3> v_;
  std::vector<Tri> t_;
  std::vector<V3> n_;
  std::string source_;
  bool closed_ = false, oriented_ = false;
  V3 lo_ = V3::Zero(), hi_ = V3::Zero();
  // The grid: cells of edge h_ over [lo_, hi_], each listing the triangles whose boxes meet it.
  Real h_ = 1;
  std::array<std::int64_t, 3> dims_{1, 1, 1};
  std::vector<std::uint32_t> start_, items_;
};

/// Whether points lie inside a closed mesh (the set-up's `inside` fills): the parity of a ray
/// along +x crossing the triangles, in the triangles' projections on the y-z plane with a
/// top-left rule (a point on a projected edge or vertex belongs to exactly one of the
/// triangles that share it, the shared edge evaluated the same way from both), so the count is
/// exact for closed meshes whatever their alignment. The triangles are binned by their
/// projections in a y-z grid built here, so a query tests one cell's triangles.
class InsideTest {
 public:
  explicit InsideTest(std::shared_ptr<const TriMesh> mesh);
  bool contains(const Vec<3>& x) const;  ///< x in the mesh's frame

 private:
  std::shared_ptr<const TriMesh> mesh_;
  Real y0_ = 0, z0_ = 0, hy_ = 1, hz_ = 1;
  std::int64_t ny_ = 1, nz_ = 1;
  std::vector<std::uint32_t> start_, items_;
};

/// How a mesh file is placed at load: x = R (scale x_file) + translate, R the rotation by
/// rotate[0] degrees about x, then rotate[1] about y, then rotate[2] about z.
struct MeshPlacement {
  Real scale = 1;
  Vec<3> translate = Vec<3>::Zero();
  Vec<3> rotate_deg = Vec<3>::Zero();
};

/// Reads an STL (ASCII or binary, told apart by the size a binary file of its triangle count
/// has) or an OBJ file (by the extension .obj: vertices and faces, polygons fanned into
/// triangles). Throws InputError naming the file, the line (ASCII) and what is wrong.
std::shared_ptr<const TriMesh> load_mesh(const std::string& path, const MeshPlacement& place);

/// Closest point of triangle abc to x (Ericson, Real-Time Collision Detection, 5.1.5) and the
/// feature it lies in.
Vec<3> triangle_closest(const Vec<3>& x, const Vec<3>& a, const Vec<3>& b, const Vec<3>& c, Feature& f);

}  // namespace granula::geometry
