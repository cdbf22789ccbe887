#include "granula/io/case_file.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "case_clumps.hpp"
#include "case_output.hpp"
#include "case_tray.hpp"
#include "granula/contact/law_registry.hpp"
#include "granula/contact/rolling_cohesion.hpp"
#include "granula/core/error.hpp"
#include "granula/integrate/integrators.hpp"
#include "toml_reader.hpp"

namespace granula::io {
namespace {

using detail::indexed;
using detail::line_of;
using detail::read_motion;
using detail::read_size;
using detail::Reader;

/// The optional 'material' key: a name defined in [[material]] (default: the first).
std::string read_material(Reader& r, const CaseConfig& c) {
  const std::string name = r.string("material", "");
  if (name.empty()) return name;
  for (const auto& m : c.materials)
    if (m.name == name) return name;
  r.fail("material", "no material named '" + name + "'");
}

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

int CaseConfig::material_index(const std::string& name, const Origin& where, const std::string& key) const {
  if (name.empty()) return 0;
  for (std::size_t i = 0; i < materials.size(); ++i)
    if (materials[i].name == name) return static_cast<int>(i);
  throw InputError(where.file, where.line, where.key + "." + key, "no material named '" + name + "'");
}

namespace {
/// [simulation]: the dimension, the step and the integrator, the seed, gravity, the limits.
void read_simulation(Reader& top, CaseConfig& c) {
  // [simulation]
  const toml::table* st = top.table("simulation");
  if (!st) top.missing("simulation");
  Reader sim(*st, "simulation", c.file);
  c.dimension = static_cast<int>(sim.integer("dimension", 0, true));
  if (c.dimension != 2 && c.dimension != 3) sim.fail("dimension", "must be 2 or 3");
  const int D = c.dimension;
  c.dt = sim.positive("dt");
  c.dt_line = sim.line_of_key("dt");
  c.duration = sim.positive("duration");
  std::vector<std::string> schemes;  // (the integrate module's registry)
  for (const integrate::Scheme sc : integrate::schemes()) schemes.emplace_back(integrate::scheme_name(sc));
  c.integrator = sim.choice("integrator", "rk2", schemes);
  const bool adaptive = integrate::integrator(integrate::parse_scheme(c.integrator)).adaptive();
  c.decomposition = sim.choice("decomposition", "slabs", {"slabs", "metis"});
  // A fixed step longer than the run would make it run no step at all (duration / dt rounds to 0).
  if (!adaptive && c.dt > c.duration)
    sim.fail("dt", "is " + format_number(c.dt) + " s, longer than the duration (" + format_number(c.duration) +
                       " s): the run would take no step");
  // A run of more steps than kMaxSteps would not end (a mistyped dt): 1e15 steps are 32 years
  // at 10^6 steps/s.
  if (!adaptive && !(c.duration / c.dt <= kMaxSteps))
    sim.fail("dt", "gives duration / dt = " + format_number(c.duration / c.dt) + " steps, " +
                       format_number(c.duration / c.dt / 1e6 / 86400) + " days at 10^6 steps/s; at most " +
                       format_number(kMaxSteps));
  if (adaptive) {  // dt is then the first step
    c.tolerance = sim.positive("tolerance", 1e-4);
    c.dt_min = sim.nonneg("dt_min", 0);
    c.dt_max = sim.nonneg("dt_max", 0);
    if (c.dt_max > 0 && c.dt_min > c.dt_max) sim.fail("dt_min", "must not exceed dt_max");
  } else {
    for (const char* k : {"tolerance", "dt_min", "dt_max"})
      if (sim.has(k)) sim.fail(k, "only applies to integrator = \"rk2_adaptive\"");
  }
  const long long seed = sim.integer("seed", 1);
  if (seed < 0) sim.fail("seed", "must be >= 0");
  c.seed = static_cast<std::uint64_t>(seed);
  c.skin = sim.has("skin") ? sim.positive("skin") : -1;
  c.gravity = sim.vec("gravity", D);
  if (c.gravity.empty()) {
    c.gravity.assign(D, 0.0);
    c.gravity[1] = -9.81;
  }
  c.disk_thickness = sim.nonneg("disk_thickness", 0);
  c.max_overlap = sim.positive("max_overlap", 0.5);
  if (c.max_overlap > 2) sim.fail("max_overlap", "is a fraction of the radius and must be <= 2");
  c.max_speed = sim.nonneg("max_speed", 0);
  if (D == 3 && sim.has("disk_thickness")) sim.fail("disk_thickness", "only applies to 2D cases");
  c.domain_min = sim.vec("domain_min", D);
  c.domain_max = sim.vec("domain_max", D);
  if (c.domain_min.empty() != c.domain_max.empty())
    sim.fail(c.domain_min.empty() ? "domain_max" : "domain_min", "give both domain_min and domain_max");
  for (std::size_t d = 0; d < c.domain_min.size(); ++d) {
    if (c.domain_max[d] <= c.domain_min[d]) sim.fail("domain_max", "must exceed domain_min in every component");
    // The box's size must survive rounding at its position (a box at 1e300 has none).
    if (!std::isfinite(c.domain_max[d] - c.domain_min[d]))
      sim.fail("domain_max", "the box's extent is not a finite number");
  }
  // Periodic boundaries along the named axes of the domain box (parallel/periodic.hpp).
  for (const std::string& a : sim.strings("periodic")) {
    const std::string axes = D == 2 ? "xy" : "xyz";
    const std::size_t k = a.size() == 1 ? axes.find(a[0]) : std::string::npos;
    if (k == std::string::npos)
      sim.fail("periodic", "'" + a + "' is not an axis: give some of " + (D == 2 ? "\"x\", \"y\"" : "\"x\", \"y\", \"z\""));
    if (std::find(c.periodic.begin(), c.periodic.end(), static_cast<int>(k)) != c.periodic.end())
      sim.fail("periodic", "names the axis '" + a + "' twice");
    c.periodic.push_back(static_cast<int>(k));
  }
  std::sort(c.periodic.begin(), c.periodic.end());
  if (!c.periodic.empty() && c.domain_min.empty())
    sim.fail("periodic", "needs the domain box: give domain_min and domain_max (the period is its extent)");
  c.periodic_line = sim.line_of_key("periodic");
  if (!c.periodic.empty() && adaptive)
    sim.fail("periodic", "does not take integrator = \"rk2_adaptive\": its error norm scales with the positions, "
                         "so a grain's step would change when it is wrapped (take rk2, verlet or rk4)");
  sim.finish();
}

/// [contact]: the laws (contact/law_registry.hpp), the onset, step matching, the history.
void read_contact(Reader& top, CaseConfig& c) {
  [[maybe_unused]] const int D = c.dimension;
  // [contact]
  if (const toml::table* ct = top.table("contact")) {
    Reader r(*ct, "contact", c.file);
    c.contact.normal = r.choice("normal", "linear", contact::law_names<contact::NormalLaws>());
    c.contact.friction = r.choice("friction", "capped", contact::law_names<contact::FrictionLaws>());
    c.contact.v_eps = r.positive("friction_v_eps", 1e-4);
    c.contact.resolve_onset = r.choice("onset", "resolve", {"resolve", "sample"}) == "resolve";
    c.contact.match_step = r.boolean("match_step", false);
    c.contact.history = r.choice("history", "none", {"none", "impulse"});
    c.contact.rolling = r.choice("rolling", "constant", {"constant", "epsd"});
    c.contact.total_limit = r.choice("friction_limit", "elastic", {"elastic", "total"}) == "total";
    if (c.contact.rolling == "epsd" && c.contact.history != "none")
      r.fail("history", "rolling = \"epsd\" keeps its rolling spring in the contact history; it takes no other");
    if (c.contact.friction == "spring") {
      // The tangential spring keeps its displacement in the contact history.
      if (c.contact.history != "none")
        r.fail("history", "friction = \"spring\" keeps the spring's state; it takes no other history");
      c.contact.history = "spring";
      if (r.has("tangential_stiffness_ratio")) c.contact.kt_ratio = r.positive("tangential_stiffness_ratio");
      c.contact.tangential_damping = r.boolean("tangential_damping", false);
    } else if (r.has("tangential_damping")) {
      r.fail("tangential_damping", "is the tangential spring's dashpot: it needs friction = \"spring\"");
    }
    if (c.contact.match_step && !contact::normal_law(c.contact.normal).constant_stiffness)
      r.fail("match_step", "needs a normal law of constant stiffness, normal = \"linear\" (a '" + c.contact.normal +
                               "' contact has no fixed frequency)");
    if (c.contact.match_step && c.contact.friction == "spring")
      r.fail("match_step", "is for the memoryless friction laws, not friction = \"spring\"");
    if (c.contact.match_step &&
        integrate::integrator(integrate::parse_scheme(c.integrator)).matched_onset() == integrate::MatchedOnset::None)
      r.fail("match_step", "needs integrator = \"rk2\" or \"verlet\" (a fixed step the contact is matched to)");
    r.finish();
  } else {
    c.contact.v_eps = 1e-4;
  }
}

/// A material's rolling resistance and cohesion (contact/rolling_cohesion.hpp), with the
/// combinations the models cannot do refused at the key.
void read_surface(Reader& r, const CaseConfig& c, particles::Material& m) {
  m.rolling_friction = r.nonneg("rolling_friction", 0);
  m.rolling_damping = r.nonneg("rolling_damping", 0);
  if (m.rolling_damping > 1) r.fail("rolling_damping", "is a fraction of the critical damping, at most 1");
  if (m.rolling_damping > 0 && c.contact.rolling != "epsd")
    r.fail("rolling_damping", "is the EPSD rolling dashpot: it needs [contact] rolling = \"epsd\"");
  if (m.rolling_friction > 0 && c.contact.friction == "none")
    r.fail("rolling_friction", "needs a friction law ([contact] friction): without one the grains do not turn");
  m.cohesion_energy_density = r.nonneg("cohesion_energy_density", 0);
  m.surface_energy = r.nonneg("surface_energy", 0);
  if (m.surface_energy > 0) {
    if (c.dimension != 3) r.fail("surface_energy", "JKR cohesion is a 3D model; in 2D give cohesion_energy_density");
    if (c.contact.normal != "hertz")
      r.fail("surface_energy", "JKR cohesion extends Hertz: it needs [contact] normal = \"hertz\"");
    if (c.contact.history == "impulse")
      r.fail("surface_energy", "JKR keeps in the contact history whether each contact has formed: no other history");
  }
  // One cohesion model a run (contact::surface_models).
  const bool sjkr = m.cohesion_energy_density > 0, jkr = m.surface_energy > 0;
  bool other_sjkr = false, other_jkr = false;
  for (const particles::Material& o : c.materials) {
    other_sjkr |= o.cohesion_energy_density > 0;
    other_jkr |= o.surface_energy > 0;
  }
  if ((sjkr && (jkr || other_jkr)) || (jkr && other_sjkr))
    r.fail(jkr ? "surface_energy" : "cohesion_energy_density",
           "one cohesion model a run: cohesion_energy_density (simplified JKR) or surface_energy (JKR), not both");
}

/// [[material]]: at least one.
void read_materials(Reader& top, CaseConfig& c) {
  [[maybe_unused]] const int D = c.dimension;
  // [[material]]
  auto mats = top.tables("material");
  if (mats.empty()) top.missing("material");
  for (std::size_t i = 0; i < mats.size(); ++i) {
    Reader r(*mats[i], indexed("material", i), c.file);
    particles::Material m;
    m.name = r.string("name", "material" + std::to_string(i));
    for (std::size_t j = 0; j < c.materials.size(); ++j)
      if (c.materials[j].name == m.name) r.fail("name", "material '" + m.name + "' is defined twice");
    m.density = r.positive("density");
    // The stiffness k, or Hertz from material constants (E, nu: PairTable's kr, each contact's
    // k = (4/3) E* sqrt(R*)); every material one way or the other.
    const bool moduli = r.has("youngs_modulus");
    if (moduli && r.has("stiffness")) r.fail("youngs_modulus", "give stiffness or youngs_modulus, not both");
    if (i > 0 && moduli != (c.materials[0].youngs_modulus > 0))
      r.fail(moduli ? "youngs_modulus" : "stiffness",
             "material '" + m.name + "' and material '" + c.materials[0].name +
                 "' differ: every material gives youngs_modulus (Hertz from E and nu), or every one a stiffness");
    if (moduli) {
      if (c.contact.normal != "hertz")
        r.fail("youngs_modulus",
               "needs [contact] normal = \"hertz\" (the force (4/3) E* sqrt(R*) delta^1.5); the case "
               "has normal = \"" +
                   c.contact.normal + "\"");
      m.youngs_modulus = r.positive("youngs_modulus");
      if (!r.has("poisson_ratio")) r.missing("poisson_ratio");
      m.poisson_ratio = r.number("poisson_ratio");
      if (!(m.poisson_ratio > -1 && m.poisson_ratio < 0.5)) r.fail("poisson_ratio", "must be in (-1, 0.5)");
      m.stiffness = 0;  // (each contact's: PairTable)
    } else {
      m.stiffness = r.positive("stiffness");
    }
    m.shell = r.positive("shell", 0.01);
    if (m.shell >= 1) r.fail("shell", "is a fraction of the radius and must be < 1");
    m.friction = r.nonneg("friction", 0.5);
    m.viscosity = r.nonneg("viscosity", 0);
    read_surface(r, c, m);
    if (r.has("restitution")) {
      // The normal restitution instead of zeta: the normal law's damping ratio for it
      // (contact::zeta_for_restitution: closed form for the linear law, solved for Hertz).
      if (r.has("damping_ratio")) r.fail("restitution", "give restitution or damping_ratio, not both");
      const Real e = r.positive("restitution");
      if (e > 1) r.fail("restitution", "must be in (0, 1]");
      m.damping_ratio = contact::zeta_for_restitution(contact::normal_law(c.contact.normal), e);
    } else {
      m.damping_ratio = r.nonneg("damping_ratio", 0);
      if (m.damping_ratio >= 1) r.fail("damping_ratio", "must be < 1 (underdamped contact)");
    }
    r.finish();
    c.materials.push_back(m);
    c.material_origin.push_back(r.origin());
    c.material_lines.push_back({r.line_of_key("density"), r.line_of_key(moduli ? "youngs_modulus" : "stiffness")});
    if (m.damping_ratio > 0) c.contact.dashpot = true;
  }
}

/// [[pair]]: one pair of materials' own friction and restitution (or damping ratio), in place
/// of the means of the two materials' (LIGGGHTS' peratomtypepair coefficientFriction and
/// coefficientRestitution).
void read_pairs(Reader& top, CaseConfig& c) {
  auto pairs = top.tables("pair");
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    Reader r(*pairs[i], indexed("pair", i), c.file);
    CaseConfig::PairCfg p;
    p.origin = r.origin();
    if (!r.has("materials")) r.missing("materials");
    const std::vector<std::string> names = r.strings("materials");
    if (names.size() != 2) r.fail("materials", "names two materials (the same one twice for its own pairs)");
    int idx[2] = {0, 0};
    for (int k = 0; k < 2; ++k) {
      idx[k] = -1;
      for (std::size_t m = 0; m < c.materials.size(); ++m)
        if (c.materials[m].name == names[static_cast<std::size_t>(k)]) idx[k] = static_cast<int>(m);
      if (idx[k] < 0) r.fail("materials", "no material named '" + names[static_cast<std::size_t>(k)] + "'");
    }
    p.a = idx[0];
    p.b = idx[1];
    for (const CaseConfig::PairCfg& q : c.pairs)
      if ((q.a == p.a && q.b == p.b) || (q.a == p.b && q.b == p.a))
        r.fail("materials", "the pair '" + names[0] + "', '" + names[1] + "' is given twice");
    if (r.has("friction")) p.friction = r.nonneg("friction", 0);
    if (r.has("restitution")) {
      if (r.has("damping_ratio")) r.fail("restitution", "give restitution or damping_ratio, not both");
      const Real e = r.positive("restitution");
      if (e > 1) r.fail("restitution", "must be in (0, 1]");
      p.damping_ratio = contact::zeta_for_restitution(contact::normal_law(c.contact.normal), e);
    } else if (r.has("damping_ratio")) {
      p.damping_ratio = r.nonneg("damping_ratio", 0);
      if (p.damping_ratio >= 1) r.fail("damping_ratio", "must be < 1 (underdamped contact)");
    }
    if (p.friction < 0 && p.damping_ratio < 0)
      r.fail("materials", "a [[pair]] gives friction, restitution or damping_ratio (else it changes nothing)");
    r.finish();
    if (p.damping_ratio > 0) c.contact.dashpot = true;
    c.pairs.push_back(p);
  }
}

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
      if (w.count && w.holes.empty()) r.fail("count", "a floor counts grains through its holes: give it [[wall.hole]]s");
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

/// A block's fixed grains: `fixed = true` (held in place) or [particles.motion] (moved by a
/// law, the walls' grammar); their velocity is the law's, so no velocity key goes with them.
void read_fixed(Reader& r, BlockCfg& b, const CaseConfig& c) {
  const bool held = r.boolean("fixed", false);
  const bool moved = r.has("motion");
  if (held && moved)
    r.fail("motion", "a block is held (fixed = true) or moved by [particles.motion], not both: drop 'fixed'");
  if (moved)
    b.motion = read_motion(r, "motion", c.dimension, c.file, detail::domain_extent(c), "the domain box", true,
                           detail::motion_step(c));
  b.fixed = held || moved;
  if (!b.fixed) return;
  const std::string what = held ? "fixed = true" : "[particles.motion]";
  for (const char* k : {"velocity", "velocities", "angular_velocities"})
    if (r.has(k))
      r.fail(k, std::string("cannot go with ") + what + ": a fixed grain's velocity is its law's (drop '" + k + "')");
}

/// [[particles]]: the blocks of grains (generators, lists, grain files).
void read_particles(Reader& top, CaseConfig& c, bool grains) {
  [[maybe_unused]] const int D = c.dimension;
  // [[particles]]
  auto blocks = top.tables("particles");
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    Reader r(*blocks[i], indexed("particles", i), c.file);
    BlockCfg b;
    b.origin = r.origin();
    b.generator = r.choice("generator", "list", {"list", "lattice", "random", "file"});
    b.material = read_material(r, c);
    read_size(r, b.size, c.file);
    b.velocity = r.vec("velocity", D);
    b.clump = r.string("clump", "");
    if (!b.clump.empty()) {
      bool known = false;
      for (const auto& cl : c.clumps) known = known || cl.name == b.clump;
      if (!known) r.fail("clump", "no [[clump]] named '" + b.clump + "'");
      if (b.generator == "list" || b.generator == "file")
        r.fail("clump", "clumps are placed by the lattice and random generators");
      b.clump_fraction = r.nonneg("clump_fraction", 1);
      if (b.clump_fraction > 1) r.fail("clump_fraction", "is a fraction and must be <= 1");
    } else if (r.has("clump_fraction")) {
      r.fail("clump_fraction", "only applies with 'clump'");
    }
    read_fixed(r, b, c);
    if (b.generator == "list") {
      b.positions = r.vec_list("positions", D);
      if (b.positions.empty()) {
        if (r.has("positions"))
          r.fail("positions",
                 "is empty: a list block needs at least one grain (a case whose [[feeder]] fills it needs no "
                 "[[particles]] block at all)");
        r.missing("positions");
      }
      b.velocities = r.vec_list("velocities", D);
      if (!b.velocities.empty() && b.velocities.size() != b.positions.size())
        r.fail("velocities", "needs one velocity per position (" + std::to_string(b.positions.size()) + ")");
      b.angular_velocities = r.vec_list("angular_velocities", D == 2 ? 1 : 3);
      if (!b.angular_velocities.empty() && b.angular_velocities.size() != b.positions.size())
        r.fail("angular_velocities", "needs one angular velocity per position");
      b.radii = r.numbers("radii");
      if (!b.radii.empty() && b.radii.size() != b.positions.size())
        r.fail("radii", "needs one radius per position (" + std::to_string(b.positions.size()) + ")");
      for (double x : b.radii)
        if (x <= 0) r.fail("radii", "every radius must be > 0");
      if (b.size.distribution != "mono") r.fail("size", "an explicit list takes 'radius' or 'radii'");
      if (b.radii.empty() && b.size.radius <= 0) r.missing("radius");
      b.count = static_cast<long long>(b.positions.size());
    } else if (b.generator == "file") {
      const std::string f = r.string("file", "", true);
      if (f.empty()) r.fail("file", "must name a grain file (.csv, or .h5 / .hdf5)");
      b.frame = r.integer("frame", -1);
      b.frame_line = r.line_of_key("frame");
      const std::filesystem::path fp(f);
      b.file = fp.is_absolute() ? f : (std::filesystem::path(c.file).parent_path() / fp).lexically_normal().string();
      if (b.size.distribution != "mono") r.fail("size", "a grain file takes 'radius' (for a file without radii)");
      if (grains) read_grain_file(b.file, D, b.frame, b);
      b.count = static_cast<long long>(b.file_x.size()) / D;
    } else {
      b.count = r.integer("count", 0, true);
      if (b.count <= 0) r.fail("count", "must be > 0");
      const bool balls = b.clump.empty() || b.clump_fraction < 1;
      if (balls && b.size.distribution == "mono" && b.size.radius <= 0) r.missing("radius");
      const toml::table* reg = r.table("region");
      if (!reg) r.missing("region");
      Reader rr(*reg, r.key("region"), c.file);
      b.region_origin = rr.origin();
      b.region_min = rr.vec("min", D, true);
      b.region_max = rr.vec("max", D, true);
      for (int d = 0; d < D; ++d)
        if (b.region_max[d] <= b.region_min[d]) rr.fail("max", "must exceed 'min' in every component");
      rr.finish();
      r.inside_walls(D, b.inside, b.inside_origin);
      if (b.generator == "random" && r.has("jitter")) r.fail("jitter", "only applies to the lattice generator");
      b.jitter = r.nonneg("jitter", 0);
      if (b.jitter > 1) r.fail("jitter", "is a fraction of the lattice gap and must be <= 1");
      if (b.generator == "random" && r.has("spacing")) r.fail("spacing", "only applies to the lattice generator");
      if (r.has("spacing") && r.node("spacing")->is_array()) {  // one per axis
        b.spacings = r.vec("spacing", D);
        for (double x : b.spacings)
          if (!(x > 0)) r.fail("spacing", "every component must be > 0");
      } else {
        b.spacing = r.has("spacing") ? r.positive("spacing") : 0;
      }
    }
    r.finish();
    c.blocks.push_back(b);
  }
}

/// The case text is held once (CaseConfig::text) while TOML parses it: a large listed bed's
/// text is a good part of the set-up's peak memory.
CaseConfig parse_case_text(std::string&& text, const std::string& file, bool grains) {
  CaseConfig c;
  c.file = file;
  c.text = std::move(text);
  toml::table root;
  try {
    root = toml::parse(c.text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(file, static_cast<int>(e.source().begin.line), "",
                     std::string("TOML syntax error: ") + std::string(e.description()));
  }
  Reader top(root, "", c.file);

  read_simulation(top, c);
  read_contact(top, c);
  read_materials(top, c);
  read_pairs(top, c);
  if (c.contact.tangential_damping) {  // (its coefficient is the normal dashpot's: none, no dashpot)
    bool any = false;
    for (const particles::Material& m : c.materials) any = any || m.damping_ratio > 0;
    for (const CaseConfig::PairCfg& p : c.pairs) any = any || p.damping_ratio > 0;
    if (!any)
      Reader(*top.table("contact"), "contact", c.file)
          .fail("tangential_damping",
                "is the tangential dashpot with the normal dashpot's coefficient, but no material has a normal "
                "dashpot (damping_ratio or restitution): it would do nothing");
  }
  // EPSD rolling keeps its spring in the contact history (with the tangential spring's).
  c.contact.history = contact::history_kind(c.contact, c.materials);
  read_walls(top, c, grains);
  detail::read_clumps(top, c);

  read_particles(top, c, grains);
  detail::read_setup_sections(top, c);
  if (!c.periodic.empty() && !c.clumps.empty())
    throw InputError(c.file, c.periodic_line, "simulation.periodic",
                     "periodic boundaries do not take rigid clumps ([[clump]]) yet: a body across the boundary "
                     "would need its members' images");
  if (c.blocks.empty() && c.feeders.empty()) top.missing("particles");

  detail::read_output(top, c);
  detail::read_departures(top, c);
  top.finish();
  return c;
}
}  // namespace

CaseConfig parse_case_string(const std::string& text, const std::string& file, bool grains) {
  return parse_case_text(std::string(text), file, grains);
}

CaseConfig parse_case_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "", "cannot open the case file");
  if (std::filesystem::is_directory(path)) throw InputError(path, 0, "", "is a directory, not a case file");
  std::string text;  // read straight into one string (no stream buffer and copy beside it)
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  if (size >= 0) {
    text.resize(static_cast<std::size_t>(size));
    in.read(text.data(), size);
    if (!in) throw InputError(path, 0, "", "cannot read the case file");
  } else {  // not seekable (a pipe, <(...)): through a stream
    in.clear();
    std::ostringstream ss;
    ss << in.rdbuf();
    text = std::move(ss).str();
  }
  return parse_case_text(std::move(text), path, true);
}

}  // namespace granula::io
