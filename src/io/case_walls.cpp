// [[wall]] tables (case_walls.hpp).
#include "case_walls.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "granula/core/error.hpp"
#include "granula/geometry/mesh.hpp"

namespace granula::io::detail {
namespace {

/// Half-edge vectors of a rectangle or floor: u (and v in 3D), non-zero, v perpendicular to u.
void read_half_edges(Reader& r, WallCfg& w, int dim) {
  w.u = r.vec("u", dim, true);
  auto norm2 = [](const Vector& a) {
    double n = 0;
    for (double x : a) n += x * x;
    return n;
  };
  if (norm2(w.u) == 0) r.fail("u", "must not be the zero vector");
  if (dim == 3) {
    w.v = r.vec("v", dim, true);
    if (norm2(w.v) == 0) r.fail("v", "must not be the zero vector");
    double dot = 0;
    for (int d = 0; d < dim; ++d) dot += w.u[d] * w.v[d];
    if (std::abs(dot) > 1e-9 * std::sqrt(norm2(w.u) * norm2(w.v))) r.fail("v", "must be perpendicular to u");
  }
}

}  // namespace

/// [[wall]]: planes, lines, segments, rectangles, boxes, floors with holes, meshes.
void read_walls(Reader& top, CaseConfig& c, bool files) {
  [[maybe_unused]] const int D = c.dimension;
  // A wall shakes by less than the domain: the domain box, or without one a [tray]'s largest
  // side (as the tray's own motion; read here from the table, which is parsed later).
  double extent = detail::domain_extent(c);
  std::string extent_what = "the domain box";
  if (!(extent > 0) && top.has("tray")) {
    if (const toml::table* t = top.table("tray"))
      for (const char* k : {"length", "height", "depth"})
        if (auto v = (*t)[k].value<double>()) extent = std::max(extent, *v);
    extent_what = "the tray (its largest side)";
  }
  // [[wall]]
  auto walls = top.tables("wall");
  for (std::size_t i = 0; i < walls.size(); ++i) {
    Reader r(*walls[i], indexed("wall", i), c.file);
    WallCfg w;
    w.origin = r.origin();
    if (!r.has("type")) r.missing("type");
    w.type = r.choice("type", "", {"plane", "line", "segment", "rectangle", "box", "floor", "mesh"});
    w.name = r.string("name", indexed("wall", i));
    w.material = read_material(r, c);
    if (w.type == "plane" || w.type == "line") {
      if ((w.type == "plane") != (D == 3))
        r.fail("type", w.type == "plane" ? "a plane is a 3D wall (use 'line' in 2D)"
                                         : "a line is a 2D wall (use 'plane' in 3D)");
      w.point = r.vec("point", D, true);
      w.normal = r.vec("normal", D, true);
      double n2 = 0;
      for (double a : w.normal) n2 += a * a;
      if (n2 == 0) r.fail("normal", "must not be the zero vector");
    } else if (w.type == "segment") {
      if (D != 2) r.fail("type", "a segment is a 2D wall (use 'rectangle' in 3D)");
      w.a = r.vec("a", D, true);
      w.b = r.vec("b", D, true);
      if (w.a == w.b) r.fail("b", "segment end points coincide");
    } else if (w.type == "rectangle") {
      if (D != 3) r.fail("type", "a rectangle is a 3D wall (use 'segment' in 2D)");
      w.center = r.vec("center", D, true);
      read_half_edges(r, w, D);
    } else if (w.type == "box") {
      w.min = r.vec("min", D, true);
      w.max = r.vec("max", D, true);
      for (int d = 0; d < D; ++d)
        if (w.max[d] <= w.min[d]) r.fail("max", "must exceed 'min' in every component");
      w.open = r.strings("open");
      for (const std::string& f : w.open) {
        const bool ok =
            (f.size() == 2 && (f[0] == '+' || f[0] == '-') && (f[1] == 'x' || f[1] == 'y' || (f[1] == 'z' && D == 3)));
        if (!ok)
          r.fail("open",
                 "faces are named +x, -x, +y, -y" + std::string(D == 3 ? ", +z, -z" : "") + " (got '" + f + "')");
        if (std::count(w.open.begin(), w.open.end(), f) > 1) r.fail("open", "names the face '" + f + "' twice");
      }
    } else if (w.type == "floor") {
      w.center = r.vec("center", D, true);
      read_half_edges(r, w, D);
      auto holes = r.tables("hole");
      for (std::size_t h = 0; h < holes.size(); ++h) {
        Reader hr(*holes[h], r.key(indexed("hole", h)), c.file);
        HoleCfg hc;
        hc.origin = hr.origin();
        hc.shape = D == 2 ? "slot" : hr.choice("shape", "slot", {"slot", "circle"});
        hc.center = hr.vec("center", D, true);
        if (hc.shape == "circle") {
          hc.diameter = hr.positive("diameter");
        } else {
          hc.width = hr.positive("width");
          if (D == 3) hc.length = hr.positive("length");
        }
        hr.finish();
        w.holes.push_back(hc);
      }
      w.count = r.boolean("count", false);
      if (w.count && w.holes.empty())
        r.fail("count", "a floor counts grains through its holes: give it [[wall.hole]]s");
    } else if (w.type == "mesh") {
      if (D != 3) r.fail("type", "a mesh is a 3D wall (use segments in 2D)");
      if (!r.has("file")) r.missing("file");
      const std::string f = r.string("file", "");
      const std::filesystem::path fp(f);
      w.file = fp.is_absolute() ? f : (std::filesystem::path(c.file).parent_path() / fp).lexically_normal().string();
      w.scale = r.positive("scale", 1);
      w.translate = r.vec("translate", 3);
      w.rotate = r.vec("rotate", 3);
      geometry::MeshPlacement place;
      place.scale = w.scale;
      for (int d = 0; d < 3; ++d) {
        if (!w.translate.empty()) place.translate(d) = w.translate[d];
        if (!w.rotate.empty()) place.rotate_deg(d) = w.rotate[d];
      }
      try {
        w.mesh = geometry::load_mesh(w.file, place);
      } catch (const InputError& e) {
        // A stored case read back without its files (render: grains = false) keeps the wall
        // without its triangles where the file is not beside the output.
        if (files) {
          // A mesh that is sound as given but not once placed (a scale of 1e-300 makes every
          // triangle degenerate): the placement's key is at fault, not the file.
          const bool placed = w.scale != 1 || !w.translate.empty() || !w.rotate.empty();
          bool sound = false;
          if (placed) try {
              sound = geometry::load_mesh(w.file, {}) != nullptr;
            } catch (const InputError&) {
            }
          if (sound)
            r.fail(w.scale != 1        ? "scale"
                   : !w.rotate.empty() ? "rotate"
                                       : "translate",
                   "the mesh '" + w.file + "' is sound as given, but not once placed: " + e.what());
          r.fail("file", e.what());
        }
      }
    }
    // An unbounded wall across a periodic axis: its grains' images, one period away, would meet
    // them through it (a box whose faces lay on the periodic boundaries ran, each grain seeing
    // the wall and its neighbours' images behind it). Finite walls may cross the boundary.
    for (int k : c.periodic) {
      const char axis = static_cast<char>('x' + k);
      if (w.type == "box") {
        for (const char* sign : {"-", "+"}) {
          const std::string face = sign + std::string(1, axis);
          if (std::find(w.open.begin(), w.open.end(), face) == w.open.end())
            r.fail(w.open.empty() ? "type" : "open",
                   "the box closes its face '" + face + "' across the periodic axis " + std::string(1, axis) +
                       " (simulation.periodic): open both (open = [\"-" + std::string(1, axis) + "\", \"+" +
                       std::string(1, axis) + "\"]) or drop the axis from periodic");
        }
      } else if (w.type == "plane" || w.type == "line") {
        double n2 = 0;
        for (double a : w.normal) n2 += a * a;
        if (std::abs(w.normal[static_cast<std::size_t>(k)]) > 1e-12 * std::sqrt(n2))
          r.fail("normal", "has a component along the periodic axis " + std::string(1, axis) + ": an unbounded " +
                               w.type +
                               " across a periodic axis would part each grain from its "
                               "own images; give it a normal across the periodic axes, or use a finite wall");
      }
    }
    w.motion = read_motion(r, "motion", D, c.file, extent, extent_what, true, detail::motion_step(c));
    if (w.type == "floor" && !w.holes.empty() && w.motion.rotation != "none")
      r.fail("motion", "a floor with holes cannot rotate (its holes are counted in its rest position)");
    r.finish();
    c.walls.push_back(w);
  }
}

}  // namespace granula::io::detail
