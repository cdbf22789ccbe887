// Mesh walls and rotating walls. A tessellated plane against the plane wall (forces at faces,
// edges and vertices; trajectories of a ball rolling and sliding across them, with the
// tangential spring too); a concave corner (one contact a face) and a convex edge (one contact);
// STL ASCII against binary; the errors of degenerate and non-manifold meshes; a rotating
// plate's friction against a translating plate moving at the contact point's velocity; a ball in
// a rotating drum picking up the drum's speed.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/geometry/mesh.hpp"
#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/feeder.hpp"
#include "helpers.hpp"

namespace granula {
namespace {

using V3 = Vec<3>;
struct Tri3 {
  V3 a, b, c;
};

std::string tmp_path(const std::string& name) {
  // One directory a process, removed at its exit: ctest runs each test case as a process of
  // its own, two at a time, and two cases write files of the same name (cube_fill.stl once
  // raced).
  struct Dir {
    std::filesystem::path path =
        std::filesystem::temp_directory_path() / ("granula_test_mesh_" + std::to_string(::getpid()));
    Dir() { std::filesystem::create_directories(path); }
    ~Dir() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  };
  static const Dir dir;
  return (dir.path / name).string();
}

void write_ascii(const std::string& path, const std::vector<Tri3>& t) {
  std::ofstream f(path);
  f.precision(17);
  f << "solid test\n";
  for (const Tri3& q : t) {
    f << "  facet normal 0 0 0\n    outer loop\n";
    for (const V3* p : {&q.a, &q.b, &q.c}) f << "      vertex " << (*p)(0) << " " << (*p)(1) << " " << (*p)(2) << "\n";
    f << "    endloop\n  endfacet\n";
  }
  f << "endsolid test\n";
}

void write_binary(const std::string& path, const std::vector<Tri3>& t) {
  std::ofstream f(path, std::ios::binary);
  char header[80] = {};
  std::memcpy(header, "binary test", 11);
  f.write(header, 80);
  const auto n = static_cast<std::uint32_t>(t.size());
  f.write(reinterpret_cast<const char*>(&n), 4);
  for (const Tri3& q : t) {
    float rec[12] = {};
    int k = 3;
    for (const V3* p : {&q.a, &q.b, &q.c})
      for (int d = 0; d < 3; ++d) rec[k++] = static_cast<float>((*p)(d));
    f.write(reinterpret_cast<const char*>(rec), sizeof rec);
    const std::uint16_t attr = 0;
    f.write(reinterpret_cast<const char*>(&attr), 2);
  }
}

/// The plane y = 0 over [-L, L]^2 (x, z) in n x n squares, each cut into two triangles along
/// alternating diagonals (vertices where 4 and where 8 triangles meet).
std::vector<Tri3> tessellated_plane(Real L, int n) {
  std::vector<Tri3> out;
  const Real h = 2 * L / n;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const V3 p00(-L + i * h, 0, -L + j * h), p10(-L + (i + 1) * h, 0, -L + j * h);
      const V3 p01(-L + i * h, 0, -L + (j + 1) * h), p11(-L + (i + 1) * h, 0, -L + (j + 1) * h);
      if ((i + j) % 2 == 0) {
        out.push_back({p00, p10, p11});
        out.push_back({p00, p11, p01});
      } else {
        out.push_back({p00, p10, p01});
        out.push_back({p10, p11, p01});
      }
    }
  return out;
}

/// The box [lo, hi] as 12 triangles, outward normals.
std::vector<Tri3> box_tris(const V3& lo, const V3& hi) {
  std::vector<Tri3> out;
  auto corner = [&](int i) { return V3(i & 1 ? hi(0) : lo(0), i & 2 ? hi(1) : lo(1), i & 4 ? hi(2) : lo(2)); };
  const int q[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  for (const auto& f : q) {
    out.push_back({corner(f[0]), corner(f[1]), corner(f[2])});
    out.push_back({corner(f[0]), corner(f[2]), corner(f[3])});
  }
  return out;
}

geometry::Wall<3> mesh_wall(const std::string& path) {
  geometry::Wall<3> w;
  w.kind = geometry::Wall<3>::Kind::Mesh;
  w.name = "mesh";
  w.mesh = geometry::load_mesh(path, {});
  return w;
}

constexpr Real kRho = 2500, kK = 1e5, kR = 0.004;

std::unique_ptr<sim::Simulation<3>> one_ball(const geometry::Wall<3>& w, const V3& x, const V3& v, const V3& spin,
                                             const std::string& friction = "regularized", Real g = 9.81, Real mu = 0.5,
                                             Real zeta = 0.3) {
  auto sim = test::make_sim<3>(test::material(kRho, kK, mu, 0, zeta), 2e-5, integrate::Scheme::Verlet, friction, g);
  sim->add_wall(w);
  sim->add_particle(0, kR, x, v, spin);
  sim->initialize();
  return sim;
}

Real rel_diff(const V3& a, const V3& b) { return (a - b).norm() / std::max(b.norm(), Real(1e-300)); }

TEST(MeshFile, AsciiAndBinaryStlGiveTheSameMesh) {
  // Coordinates in eighths: exact in single precision, so the binary file holds the same values.
  const auto tris = tessellated_plane(0.5, 4);
  write_ascii(tmp_path("plane_a.stl"), tris);
  write_binary(tmp_path("plane_b.stl"), tris);
  const auto a = geometry::load_mesh(tmp_path("plane_a.stl"), {});
  const auto b = geometry::load_mesh(tmp_path("plane_b.stl"), {});
  ASSERT_EQ(a->size(), 32u);
  ASSERT_EQ(a->size(), b->size());
  ASSERT_EQ(a->vertices().size(), 25u);  // welded: a 5 x 5 grid of corners
  ASSERT_EQ(a->vertices().size(), b->vertices().size());
  for (std::size_t k = 0; k < a->vertices().size(); ++k) EXPECT_EQ(a->vertices()[k], b->vertices()[k]);
  for (std::size_t t = 0; t < a->size(); ++t) EXPECT_EQ(a->triangles()[t], b->triangles()[t]);
  EXPECT_FALSE(a->closed());
  write_binary(tmp_path("box.stl"), box_tris(V3(0, 0, 0), V3(1, 2, 3)));
  const auto box = geometry::load_mesh(tmp_path("box.stl"), {});
  EXPECT_TRUE(box->closed());
  EXPECT_TRUE(box->oriented());
  EXPECT_EQ(box->vertices().size(), 8u);
}

TEST(MeshFile, PlacementScalesRotatesAndTranslates) {
  write_ascii(tmp_path("one.stl"), {{V3(1, 0, 0), V3(0, 1, 0), V3(0, 0, 1)}});
  geometry::MeshPlacement p;
  p.scale = 2;
  p.rotate_deg = V3(0, 0, 90);  // about z: x -> y
  p.translate = V3(10, 0, 0);
  const auto m = geometry::load_mesh(tmp_path("one.stl"), p);
  const V3 expect[3] = {V3(10, 2, 0), V3(8, 0, 0), V3(10, 0, 2)};
  for (int k = 0; k < 3; ++k) EXPECT_LT((m->vertices()[m->triangles()[0][k]] - expect[k]).norm(), 1e-14);
}

TEST(MeshFile, ObjGivesTheStlMesh) {
  std::ofstream f(tmp_path("quad.obj"));
  f << "# a unit square as one quad\nv 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nf 1 2 3 4\n";
  f.close();
  write_ascii(tmp_path("quad.stl"), {{V3(0, 0, 0), V3(1, 0, 0), V3(1, 0, 1)}, {V3(0, 0, 0), V3(1, 0, 1), V3(0, 0, 1)}});
  const auto a = geometry::load_mesh(tmp_path("quad.obj"), {});
  const auto b = geometry::load_mesh(tmp_path("quad.stl"), {});
  ASSERT_EQ(a->size(), 2u);
  for (std::size_t t = 0; t < 2; ++t)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(a->vertices()[a->triangles()[t][k]], b->vertices()[b->triangles()[t][k]]);
}

TEST(MeshFile, ClosestPointIsTheBruteForceOne) {
  // A box of 12 triangles and a fine plane: the grid's ring search against every triangle.
  write_ascii(tmp_path("fine.stl"), tessellated_plane(0.05, 40));
  write_ascii(tmp_path("box2.stl"), box_tris(V3(-0.1, 0, -0.05), V3(0.2, 0.3, 0.1)));
  for (const char* name : {"fine.stl", "box2.stl"}) {
    const auto m = geometry::load_mesh(tmp_path(name), {});
    std::uint64_t state = 12345;
    auto uni = [&] {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      return static_cast<Real>(state >> 11) * 0x1.0p-53;
    };
    for (int k = 0; k < 400; ++k) {
      const V3 x(0.6 * uni() - 0.25, 0.6 * uni() - 0.2, 0.6 * uni() - 0.25);
      Real best = 1e300;
      for (std::uint32_t t = 0; t < m->size(); ++t) {
        geometry::Feature f;
        best = std::min(best, (m->closest(t, x, f) - x).norm());
      }
      EXPECT_EQ((m->closest_point(x) - x).norm(), best) << name << " at " << x.transpose();
    }
  }
}

std::string error_of(const std::string& path) {
  try {
    geometry::load_mesh(path, {});
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(MeshFile, DegenerateAndNonManifoldTrianglesAreNamed) {
  auto tris = tessellated_plane(0.5, 2);
  tris.push_back({V3(0, 1, 0), V3(0.5, 1, 0), V3(1, 1, 0)});  // collinear: triangle 9
  write_ascii(tmp_path("sliver.stl"), tris);
  std::string e = error_of(tmp_path("sliver.stl"));
  EXPECT_NE(e.find("sliver.stl"), std::string::npos) << e;
  EXPECT_NE(e.find("triangle 9 is degenerate"), std::string::npos) << e;
  tris.pop_back();
  tris.push_back({V3(0, 1, 0), V3(0, 1, 0), V3(1, 1, 0)});  // two corners coincide
  write_ascii(tmp_path("pinched.stl"), tris);
  e = error_of(tmp_path("pinched.stl"));
  EXPECT_NE(e.find("triangle 9 is degenerate"), std::string::npos) << e;
  tris.pop_back();
  // A fin on the edge (0,0,-0.5)-(0,0,0) of the plane's first triangles: three at one edge.
  tris.push_back({V3(0, 0, -0.5), V3(0, 0, 0), V3(0, 1, 0)});
  write_ascii(tmp_path("fin.stl"), tris);
  e = error_of(tmp_path("fin.stl"));
  EXPECT_NE(e.find("triangle 9 makes the edge"), std::string::npos) << e;
  EXPECT_NE(e.find("non-manifold"), std::string::npos) << e;
  // The case reader names the key and line.
  const std::string text =
      "[simulation]\ndimension = 3\ndt = 1e-5\nduration = 0.1\n"
      "[[material]]\nname = \"m\"\ndensity = 2500\nstiffness = 1e5\n"
      "[[wall]]\ntype = \"mesh\"\nfile = \"" +
      tmp_path("fin.stl") + "\"\n";
  try {
    io::parse_case_string(text, "case.toml");
    ADD_FAILURE() << "no error";
  } catch (const InputError& err) {
    const std::string w = err.what();
    EXPECT_NE(w.find("case.toml:11: key 'wall[0].file'"), std::string::npos) << w;
    EXPECT_NE(w.find("non-manifold"), std::string::npos) << w;
  }
}

/// A ball on the tessellated plane at (x, z), overlap 0.1 r, moving and spinning: its first
/// force and torque against the plane wall's.
TEST(MeshWall, BallOnFacesEdgesAndVerticesFeelsThePlanesForce) {
  write_ascii(tmp_path("plane.stl"), tessellated_plane(0.05, 10));  // 10 mm squares
  const auto mw = mesh_wall(tmp_path("plane.stl"));
  const geometry::Wall<3> pw = test::floor_plane<3>(0);
  const V3 v(0.3, -0.05, 0.2), spin(10, -20, 5);
  struct Spot {
    const char* what;
    Real x, z;
  };
  const Spot spots[] = {{"a face", 0.0031, 0.0012},       {"an edge along x", 0.0043, 0.0},
                        {"an edge along z", 0.0, 0.0047}, {"a diagonal edge", 0.0033, 0.0033},
                        {"a vertex of 8", 0.0, 0.0},      {"a vertex of 4", 0.01, 0.0}};
  for (const Spot& s : spots) {
    const V3 x(s.x, 0.9 * kR, s.z);
    auto a = one_ball(mw, x, v, spin), b = one_ball(pw, x, v, spin);
    const V3 fa = a->store().f[0], fb = b->store().f[0];
    const V3 ta = a->store().tq[0], tb = b->store().tq[0];
    EXPECT_LE(rel_diff(fa, fb), 1e-12) << s.what << ": force " << fa.transpose() << " vs " << fb.transpose();
    EXPECT_LE(rel_diff(ta, tb), 1e-12) << s.what << ": torque " << ta.transpose() << " vs " << tb.transpose();
    EXPECT_GT(fb(1), 0.05 * kK * kR) << s.what;  // the scene has a contact
  }
}

/// A ball rolling and sliding across edges and vertices (diagonally over the squares): its
/// trajectory on the mesh against the plane's, with the memoryless friction and the spring.
TEST(MeshWall, TrajectoryAcrossEdgesAndVerticesIsThePlanes) {
  write_ascii(tmp_path("plane_fine.stl"), tessellated_plane(0.05, 25));  // 4 mm squares
  const auto mw = mesh_wall(tmp_path("plane_fine.stl"));
  const geometry::Wall<3> pw = test::floor_plane<3>(0);
  for (const char* fr : {"regularized", "spring"}) {
    const V3 x0(-0.02, 0.999 * kR, -0.0195), v0(0.5, 0, 0.45), w0(0, 0, 0);
    auto a = one_ball(mw, x0, v0, w0, fr), b = one_ball(pw, x0, v0, w0, fr);
    for (int k = 0; k < 4000; ++k) {  // 0.08 s: about 40 mm, over ten edges and vertices
      a->step();
      b->step();
    }
    const auto &sa = a->store(), &sb = b->store();
    EXPECT_GT((sa.x[0] - x0).norm(), 0.02) << fr;
    EXPECT_LE((sa.x[0] - sb.x[0]).norm(), 1e-12 * 0.05)
        << fr << ": x " << sa.x[0].transpose() << " vs " << sb.x[0].transpose();
    EXPECT_LE(rel_diff(sa.v[0], sb.v[0]), 1e-10) << fr;
    EXPECT_LE(rel_diff(sa.w[0], sb.w[0]), 1e-10)
        << fr << ": w " << sa.w[0].transpose() << " vs " << sb.w[0].transpose();
    EXPECT_GT(sb.w[0].norm(), 10) << fr << ": the friction spun the ball up";
  }
}

/// Inside a box's corner a ball touches three faces: three contacts, the three planes' force.
/// Outside, near an edge, it touches the edge: one contact, k delta along the edge's normal.
TEST(MeshWall, ConcaveCornerTouchesEachFaceConvexEdgeOnce) {
  write_ascii(tmp_path("cube.stl"), box_tris(V3(0, 0, 0), V3(0.1, 0.1, 0.1)));
  const auto mw = mesh_wall(tmp_path("cube.stl"));
  const V3 x(0.9 * kR, 0.8 * kR, 0.95 * kR);
  auto a = one_ball(mw, x, V3::Zero(), V3::Zero(), "none", 0, 0, 0);
  const V3 expect(kK * 0.1 * kR, kK * 0.2 * kR, kK * 0.05 * kR);
  EXPECT_LE(rel_diff(a->store().f[0], expect), 1e-12) << a->store().f[0].transpose();
  // Outside, beyond the edge x = 0.1, y = 0.1 (along z), at 45 degrees.
  const Real d = 0.9 * kR;
  const V3 xo(0.1 + d / std::sqrt(2.0), 0.1 + d / std::sqrt(2.0), 0.05);
  auto b = one_ball(mw, xo, V3::Zero(), V3::Zero(), "none", 0, 0, 0);
  const V3 n = (xo - V3(0.1, 0.1, 0.05)).normalized();
  const V3 expect_o = kK * (kR - (xo - V3(0.1, 0.1, 0.05)).norm()) * n;
  EXPECT_LE(rel_diff(b->store().f[0], expect_o), 1e-12) << b->store().f[0].transpose();
}

/// A ball at rest on a plate spinning about the vertical axis (a plane wall and a mesh): its
/// friction is that of a plate translating at the contact point's velocity, omega x r.
TEST(RotatingWall, FrictionSeesTheContactPointsVelocity) {
  write_ascii(tmp_path("plate.stl"), tessellated_plane(0.05, 5));
  const Real omega = 3, r0 = 0.03;
  const V3 x(r0, 0.9 * kR, 0.0);
  const V3 vc = V3(0, omega, 0).cross(V3(r0, 0, 0));  // the plate's velocity under the ball
  geometry::Wall<3> moving = test::floor_plane<3>(0);
  moving.motion = geometry::Motion<3>::linear(vc);
  auto ref = one_ball(moving, x, V3::Zero(), V3::Zero(), "regularized", 0);
  for (const bool mesh : {false, true}) {
    geometry::Wall<3> w = mesh ? mesh_wall(tmp_path("plate.stl")) : test::floor_plane<3>(0);
    w.motion.rotate(V3::Zero(), V3(0, 1, 0), omega);
    auto a = one_ball(w, x, V3::Zero(), V3::Zero(), "regularized", 0);
    EXPECT_LE(rel_diff(a->store().f[0], ref->store().f[0]), 1e-12)
        << (mesh ? "mesh" : "plane") << ": " << a->store().f[0].transpose() << " vs " << ref->store().f[0].transpose();
    EXPECT_LE(rel_diff(a->store().tq[0], ref->store().tq[0]), 1e-12) << (mesh ? "mesh" : "plane");
    EXPECT_GT(std::abs(a->store().f[0](2)), 0.1 * a->store().f[0](1)) << "a friction force along omega x r";
  }
}

/// A tessellated cylinder about z (radius Rd, open ends), its normals inward.
std::vector<Tri3> cylinder(Real Rd, Real len, int n) {
  std::vector<Tri3> out;
  for (int k = 0; k < n; ++k) {
    const Real a0 = 2 * kPi * k / n, a1 = 2 * kPi * (k + 1) / n;
    const V3 p0(Rd * std::cos(a0), Rd * std::sin(a0), -len / 2), p1(Rd * std::cos(a1), Rd * std::sin(a1), -len / 2);
    const V3 q0 = p0 + V3(0, 0, len), q1 = p1 + V3(0, 0, len);
    out.push_back({p0, q0, p1});
    out.push_back({p1, q0, q1});
  }
  return out;
}

/// A ball resting in a drum that starts to turn: friction spins it up until it rolls on the
/// drum without slipping, its surface at the contact moving at the drum's omega x r; near
/// the bottom (no rolling resistance: the ball rolls in place, a little up the rising side).
TEST(RotatingWall, BallInADrumPicksUpTheWallsVelocity) {
  const Real Rd = 0.05, omega = 2;
  write_binary(tmp_path("drum.stl"), cylinder(Rd, 0.02, 96));
  geometry::Wall<3> w = mesh_wall(tmp_path("drum.stl"));
  w.motion.rotate(V3::Zero(), V3(0, 0, 1), omega);
  auto sim = one_ball(w, V3(0, -Rd + 0.99 * kR, 0), V3::Zero(), V3::Zero(), "regularized", 9.81, 0.5, 0.3);
  for (int k = 0; k < 25000; ++k) sim->step();  // 0.5 s
  const auto& s = sim->store();
  const V3 c = V3(s.x[0](0), s.x[0](1), 0);
  const V3 n = c.normalized();                 // from the axis through the ball to the wall
  const V3 p = n * Rd;                         // the contact point on the drum
  const V3 wall_v = V3(0, 0, omega).cross(p);  // the drum's velocity there
  const V3 ball_v = s.v[0] + s.w[0].cross(p - s.x[0]);
  V3 slip = ball_v - wall_v;
  slip -= n * n.dot(slip);  // the tangential slip (the radial part is the ball's bounce on the facets)
  EXPECT_LT(slip.norm(), 0.01 * wall_v.norm()) << "slip " << slip.transpose() << " against " << wall_v.transpose();
  EXPECT_GT(wall_v.norm(), 0.09);
}

}  // namespace
}  // namespace granula

namespace granula {
namespace {

/// The box [0, 1]^3 with each face cut into n x n squares of two triangles (alternating
/// diagonals): vertices where 4, 6 and 8 triangles meet, on edges and corners too.
std::vector<Tri3> tessellated_cube(int n) {
  std::vector<Tri3> out;
  const Real h = 1.0 / n;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, v = (axis + 2) % 3;
      auto at = [&](int i, int j) {
        V3 p;
        p(axis) = side;
        p(u) = i * h;
        p(v) = j * h;
        return p;
      };
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
          if ((i + j) % 2 == 0) {
            out.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
            out.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
          } else {
            out.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
            out.push_back({at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
          }
        }
    }
  return out;
}

// `inside` fills (geometry::InsideTest): a point is inside the tessellated cube exactly when
// 0 < x, y, z < 1, also where the ray along +x runs through the triangles' shared edges and
// vertices (y and z on the tessellation's grid lines: the top-left rule counts each crossing
// once), on 9^3 points of the grid, their midpoints and points outside.
TEST(InsideTest, TessellatedCubeIsTheBoxAtItsEdgesAndVertices) {
  const std::string path = tmp_path("tessellated_cube.stl");
  write_ascii(path, tessellated_cube(4));
  const auto mesh = geometry::load_mesh(path, {});
  ASSERT_TRUE(mesh->closed());
  const geometry::InsideTest in(mesh);
  int n_in = 0, checked = 0;
  for (int i = -1; i <= 17; ++i)
    for (int j = -1; j <= 17; ++j)
      for (int k = -1; k <= 17; ++k) {
        const V3 x(i / 16.0 + 0.01, j / 16.0, k / 16.0);  // (x off the faces; y, z on grid lines)
        const bool want = x(0) > 0 && x(0) < 1 && x(1) > 0 && x(1) < 1 && x(2) > 0 && x(2) < 1;
        if (x(1) == 0 || x(1) == 1 || x(2) == 0 || x(2) == 1) continue;  // (on the surface)
        ASSERT_EQ(in.contains(x), want) << x.transpose();
        n_in += want ? 1 : 0;
        ++checked;
      }
  EXPECT_EQ(n_in, 16 * 15 * 15);
  EXPECT_GT(checked, 5000);
}

// The unit cube turned 45 degrees about y and 30 about x (its faces no longer along the axes):
// inside exactly where the point, turned back, is in [0, 1]^3, on 20 000 random points.
TEST(InsideTest, RotatedCubeIsTheRotatedBox) {
  const std::string path = tmp_path("cube12.stl");
  write_ascii(path, box_tris(V3(0, 0, 0), V3(1, 1, 1)));
  geometry::MeshPlacement place;
  place.rotate_deg = V3(30, 45, 0);
  const auto mesh = geometry::load_mesh(path, place);
  const geometry::InsideTest in(mesh);
  const auto R = [](int axis, Real deg) {
    const Real a = deg * kPi / 180, c = std::cos(a), s = std::sin(a);
    Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    m(u, u) = c;
    m(u, v) = -s;
    m(v, u) = s;
    m(v, v) = c;
    return m;
  };
  const Eigen::Matrix3d Rt = (R(1, 45) * R(0, 30)).transpose();  // (about x, then y)
  std::uint64_t state = 12345;
  auto uniform = [&]() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<Real>(state >> 11) * (1.0 / 9007199254740992.0);
  };
  int n_in = 0;
  for (int k = 0; k < 20000; ++k) {
    const V3 x(-1.8 + 3.6 * uniform(), -1.8 + 3.6 * uniform(), -1.8 + 3.6 * uniform());
    const V3 r = Rt * x;
    const Real margin = std::min({r(0), r(1), r(2), 1 - r(0), 1 - r(1), 1 - r(2)});
    if (std::abs(margin) < 1e-9) continue;
    ASSERT_EQ(in.contains(x), margin > 0) << x.transpose();
    n_in += margin > 0 ? 1 : 0;
  }
  EXPECT_NEAR(n_in / 20000.0, 1.0 / (3.6 * 3.6 * 3.6), 0.01);
}

/// The unit cube scaled to 0.1 m and turned 45 degrees about y as a mesh bin, and a block of
/// KIND filling the region around it, with or without `inside = "bin"`.
std::string bin_fill(const std::string& kind, bool inside, long long count) {
  const std::string path = tmp_path("cube_fill.stl");
  write_ascii(path, box_tris(V3(0, 0, 0), V3(1, 1, 1)));
  return R"([simulation]
dimension = 3
dt = 1e-5
duration = 0.001

[[material]]
density = 1000.0
stiffness = 1e4

[[wall]]
type = "mesh"
name = "bin"
file = ")" +
         path + R"("
scale = 0.1
rotate = [0.0, 45.0, 0.0]

[[particles]]
generator = ")" +
         kind + R"("
count = )" +
         std::to_string(count) + R"(
radius = 0.005
region = { min = [-0.075, 0.0, -0.005], max = [0.075, 0.1, 0.145] }
)" + (inside ? "inside = \"bin\"\n" : "");
}

/// How many of the grains lie inside the turned cube at their radius or more from its faces.
int inside_the_bin(const sim::Simulation<3>& s) {
  const Real c = std::cos(kPi / 4), sn = std::sin(kPi / 4);
  int n = 0;
  for (std::size_t i = 0; i < s.store().n_owned; ++i) {
    const V3& x = s.store().x[i];
    const Real r = s.store().radius[i];
    const V3 q(c * x(0) - sn * x(2), x(1), sn * x(0) + c * x(2));  // (turned back)
    n += q.minCoeff() >= r - 1e-12 && q.maxCoeff() <= 0.1 - r + 1e-12 ? 1 : 0;
  }
  return n;
}

// `inside`: the lattice fills only the sites inside the bin (at a radius from its faces) and
// random insertion draws only there; without it the same lattice runs through the bin's faces
// (refused: a grain overlaps the wall). A count the
// bin cannot hold is an input error naming the sites it has.
TEST(InsideFill, LatticeAndRandomFillOnlyTheInsideOfAClosedMesh) {
  for (const char* kind : {"lattice", "random"}) {
    SCOPED_TRACE(kind);
    const auto with = sim::build_simulation<3>(io::parse_case_string(bin_fill(kind, true, 40), "<inside>"));
    ASSERT_EQ(with->store().n_owned, 40u);
    EXPECT_EQ(inside_the_bin(*with), 40);
    if (std::string(kind) == "lattice") {  // (the plain lattice's sites run through the bin's faces)
      try {
        sim::build_simulation<3>(io::parse_case_string(bin_fill(kind, false, 40), "<no inside>"));
        ADD_FAILURE() << "the plain lattice fitted the bin";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("overlaps wall 'bin'"), std::string::npos) << e.what();
      }
    }
  }
  try {
    sim::build_simulation<3>(io::parse_case_string(bin_fill("lattice", true, 1000), "<too many>"));
    ADD_FAILURE() << "1000 grains fitted in the bin";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("lattice sites inside bin"), std::string::npos) << e.what();
    EXPECT_EQ(e.key(), "particles[0].count");
  }
}

// A pour into a mesh: a feeder whose region is the turned bin's bounding box and `inside =
// "bin"` inserts its grains only inside the bin, where they stay (it is closed): after 0.05 s
// every grain is inside, a radius or more from its faces; without the key some start outside.
TEST(InsideFill, AFeederPoursOnlyIntoTheMesh) {
  for (const bool inside : {true, false}) {
    SCOPED_TRACE(inside ? "inside" : "the region alone");
    std::string text = bin_fill("random", true, 1);  // (one grain in the bin to start)
    text += R"(
[[feeder]]
radius = 0.004
rate = 4000.0
interval = 0.005
total = 60
region = { min = [-0.075, 0.0, -0.005], max = [0.075, 0.1, 0.145] }
)";
    if (inside) text += "inside = \"bin\"\n";
    const io::CaseConfig cfg = io::parse_case_string(text, "<pour>");
    auto sim = sim::build_simulation<3>(cfg);
    sim->initialize();
    sim::Feeder<3> feeder(cfg.feeders[0], 0, cfg.seed, 0);
    feeder.set_inside(sim::inside_walls<3>(cfg.feeders[0].inside, cfg.feeders[0].inside_origin, sim->walls()));
    for (int k = 0; k < 5000; ++k) {
      sim->run_steps(1);
      feeder.after_step(*sim);
    }
    ASSERT_EQ(feeder.inserted(), 60);
    const int in = inside_the_bin(*sim);
    if (inside)
      EXPECT_EQ(in, 61);
    else
      EXPECT_LT(in, 61);
  }
}

}  // namespace
}  // namespace granula
