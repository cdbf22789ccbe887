#include "granula/io/case_file.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#define TOML_EXCEPTIONS 1
#include <toml++/toml.h>

#include "granula/core/error.hpp"

namespace granula::io {
namespace {

int line_of(const toml::node& n) { return static_cast<int>(n.source().begin.line); }

const char* type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table: return "a table";
    case toml::node_type::array: return "an array";
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    case toml::node_type::boolean: return "a boolean";
    default: return "a date/time";
  }
}

/// A strict view of one table: every key read is remembered; finish() rejects the others.
class Reader {
 public:
  Reader(const toml::table& t, std::string path, const std::string& file)
      : t_(t), path_(std::move(path)), file_(file) {}

  std::string key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }
  int line() const { return line_of(t_); }
  Origin origin() const { return Origin{file_, line(), path_}; }
  bool has(const std::string& k) const { return t_.contains(k); }

  [[noreturn]] void fail(const std::string& k, const std::string& what) const {
    const toml::node* n = t_.get(k);
    throw InputError(file_, n ? line_of(*n) : line(), key(k), what);
  }

  const toml::node* node(const std::string& k) {
    used_.insert(k);
    return t_.get(k);
  }

  double number(const std::string& k, double def) { return number_impl(k, &def); }
  double number(const std::string& k) { return number_impl(k, nullptr); }
  double positive(const std::string& k, double def) { return check(k, number(k, def), 0, false); }
  double positive(const std::string& k) { return check(k, number(k), 0, false); }
  double nonneg(const std::string& k, double def) { return check(k, number(k, def), 0, true); }

  long long integer(const std::string& k, long long def, bool required = false) {
    const toml::node* n = node(k);
    if (!n) {
      if (required) missing(k);
      return def;
    }
    if (auto v = n->as_integer()) return v->get();
    if (auto v = n->as_floating_point()) {
      const double d = v->get();
      if (std::floor(d) == d && std::abs(d) < 9e15) return static_cast<long long>(d);
    }
    fail(k, std::string("expected an integer, got ") + type_name(*n));
  }

  std::string string(const std::string& k, const std::string& def, bool required = false) {
    const toml::node* n = node(k);
    if (!n) {
      if (required) missing(k);
      return def;
    }
    if (auto v = n->as_string()) return v->get();
    fail(k, std::string("expected a string, got ") + type_name(*n));
  }

  std::string choice(const std::string& k, const std::string& def, std::initializer_list<const char*> ok) {
    const std::string v = string(k, def);
    std::string list;
    for (const char* o : ok) {
      if (v == o) return v;
      list += (list.empty() ? "" : " | ") + std::string(o);
    }
    fail(k, "'" + v + "' is not one of: " + list);
  }

  bool boolean(const std::string& k, bool def) {
    const toml::node* n = node(k);
    if (!n) return def;
    if (auto v = n->as_boolean()) return v->get();
    fail(k, std::string("expected true or false, got ") + type_name(*n));
  }

  Vector vec(const std::string& k, int dim, bool required = false) {
    const toml::node* n = node(k);
    if (!n) {
      if (required) missing(k);
      return {};
    }
    return to_vec(*n, k, dim);
  }

  Vector numbers(const std::string& k) {
    const toml::node* n = node(k);
    if (!n) return {};
    return to_vec(*n, k, -1);
  }

  std::vector<Vector> vec_list(const std::string& k, int dim) {
    const toml::node* n = node(k);
    if (!n) return {};
    const toml::array* a = n->as_array();
    if (!a) fail(k, std::string("expected an array of ") + std::to_string(dim) + "-vectors, got " + type_name(*n));
    std::vector<Vector> out;
    for (const toml::node& e : *a) out.push_back(to_vec(e, k, dim));
    return out;
  }

  std::vector<std::string> strings(const std::string& k) {
    const toml::node* n = node(k);
    if (!n) return {};
    const toml::array* a = n->as_array();
    if (!a) fail(k, std::string("expected an array of strings, got ") + type_name(*n));
    std::vector<std::string> out;
    for (const toml::node& e : *a) {
      auto s = e.as_string();
      if (!s) throw InputError(file_, line_of(e), key(k), std::string("expected a string, got ") + type_name(e));
      out.push_back(s->get());
    }
    return out;
  }

  const toml::table* table(const std::string& k) {
    const toml::node* n = node(k);
    if (!n) return nullptr;
    if (auto t = n->as_table()) return t;
    fail(k, std::string("expected a table, got ") + type_name(*n));
  }

  /// An array of tables ([[name]]); a single table is accepted as a one-element array.
  std::vector<const toml::table*> tables(const std::string& k) {
    const toml::node* n = node(k);
    std::vector<const toml::table*> out;
    if (!n) return out;
    if (auto t = n->as_table()) {
      out.push_back(t);
      return out;
    }
    const toml::array* a = n->as_array();
    if (!a) fail(k, std::string("expected an array of tables [[") + k + "]], got " + type_name(*n));
    for (const toml::node& e : *a) {
      auto t = e.as_table();
      if (!t) throw InputError(file_, line_of(e), key(k), std::string("expected a table, got ") + type_name(e));
      out.push_back(t);
    }
    return out;
  }

  void finish() const {
    for (auto&& [k, v] : t_) {
      const std::string name(k.str());
      if (!used_.count(name))
        throw InputError(file_, line_of(v), key(name), "unknown key (see cases/all_options.toml for every key)");
    }
  }

  [[noreturn]] void missing(const std::string& k) const {
    throw InputError(file_, line(), key(k), "required key is missing" + (path_.empty() ? std::string() : " in [" + path_ + "]"));
  }

 private:
  double number_impl(const std::string& k, const double* def) {
    const toml::node* n = node(k);
    if (!n) {
      if (!def) missing(k);
      return *def;
    }
    if (auto v = n->as_floating_point()) {
      if (!std::isfinite(v->get())) fail(k, "must be a finite number");
      return v->get();
    }
    if (auto v = n->as_integer()) return static_cast<double>(v->get());
    fail(k, std::string("expected a number, got ") + type_name(*n));
  }
  double check(const std::string& k, double v, double lo, bool inclusive) {
    if (inclusive ? v < lo : v <= lo)
      fail(k, "must be " + std::string(inclusive ? ">= " : "> ") + fmt(lo) + " (got " + fmt(v) + ")");
    return v;
  }
  static std::string fmt(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
  }
  Vector to_vec(const toml::node& n, const std::string& k, int dim) {
    const toml::array* a = n.as_array();
    if (!a) throw InputError(file_, line_of(n), key(k), std::string("expected an array of numbers, got ") + type_name(n));
    Vector out;
    for (const toml::node& e : *a) {
      if (auto f = e.as_floating_point()) out.push_back(f->get());
      else if (auto i = e.as_integer()) out.push_back(static_cast<double>(i->get()));
      else throw InputError(file_, line_of(e), key(k), std::string("expected a number, got ") + type_name(e));
      if (!std::isfinite(out.back())) throw InputError(file_, line_of(e), key(k), "must be finite");
    }
    if (dim > 0 && static_cast<int>(out.size()) != dim)
      throw InputError(file_, line_of(n), key(k),
                       "expected " + std::to_string(dim) + (dim == 1 ? " component" : " components") + ", got " +
                           std::to_string(out.size()));
    return out;
  }

  const toml::table& t_;
  std::string path_;
  const std::string& file_;
  std::set<std::string> used_;
};

std::string indexed(const std::string& name, std::size_t i) { return name + "[" + std::to_string(i) + "]"; }

/// Reads an optional material reference; an unknown name is an error at the key's own line.
std::string read_material(Reader& r, const CaseConfig& c) {
  const std::string name = r.string("material", "");
  if (name.empty()) return name;
  for (const particles::Material& m : c.materials)
    if (m.name == name) return name;
  r.fail("material", "no material named '" + name + "'");
}

/// Reads the half-edge vectors of a rectangle or a 3D floor: non-zero and perpendicular.
void read_half_edges(Reader& r, WallCfg& w, int dim) {
  auto nonzero = [&](const char* k, const Vector& x) {
    double n2 = 0;
    for (double a : x) n2 += a * a;
    if (n2 == 0) r.fail(k, "must not be the zero vector");
    return std::sqrt(n2);
  };
  w.u = r.vec("u", dim, true);
  const double lu = nonzero("u", w.u);
  if (dim != 3) return;
  w.v = r.vec("v", dim, true);
  const double lv = nonzero("v", w.v);
  double dot = 0;
  for (int d = 0; d < dim; ++d) dot += w.u[d] * w.v[d];
  if (std::abs(dot) > 1e-9 * lu * lv) r.fail("v", "must be perpendicular to u");
}

MotionCfg read_motion(Reader& parent, const std::string& key, int dim, const std::string& file) {
  MotionCfg m;
  const toml::table* t = parent.table(key);
  if (!t) return m;
  Reader r(*t, parent.key(key), file);
  m.type = r.choice("type", "static", {"static", "harmonic", "linear"});
  if (m.type == "harmonic") {
    m.axis = r.vec("axis", dim, true);
    double n2 = 0;
    for (double a : m.axis) n2 += a * a;
    if (n2 == 0) r.fail("axis", "must not be the zero vector");
    m.amplitude = r.nonneg("amplitude", 0);
    if (!r.has("amplitude")) r.missing("amplitude");
    m.frequency = r.positive("frequency");
    m.phase = r.number("phase", 0);
  } else if (m.type == "linear") {
    m.velocity = r.vec("velocity", dim, true);
  }
  r.finish();
  return m;
}

void read_size(Reader& b, BlockCfg& blk, const std::string& file) {
  SizeCfg& s = blk.size;
  if (b.has("radius")) {
    s.distribution = "mono";
    s.radius = b.positive("radius");
  }
  const toml::table* t = b.table("size");
  if (!t) return;
  if (b.has("radius")) b.fail("size", "give either 'radius' or a [size] table, not both");
  Reader r(*t, b.key("size"), file);
  s.distribution = r.choice("distribution", "mono", {"mono", "uniform", "normal", "discrete"});
  if (s.distribution == "mono") {
    s.radius = r.positive("radius");
  } else if (s.distribution == "uniform") {
    s.min = r.positive("min");
    s.max = r.positive("max");
    if (s.max < s.min) r.fail("max", "must be >= min");
  } else if (s.distribution == "normal") {
    s.mean = r.positive("mean");
    s.sigma = r.nonneg("sigma", 0);
    if (!r.has("sigma")) r.missing("sigma");
    s.min = r.positive("min", std::max(1e-12, s.mean - 3 * s.sigma));
    s.max = r.positive("max", s.mean + 3 * s.sigma);
    if (s.max < s.min) r.fail("max", "must be >= min");
    if (s.mean < s.min || s.mean > s.max) r.fail("mean", "must lie within [min, max]");
  } else {
    s.radii = r.numbers("radii");
    s.fractions = r.numbers("fractions");
    if (s.radii.empty()) r.missing("radii");
    if (s.fractions.size() != s.radii.size())
      r.fail("fractions", "needs one fraction per radius (" + std::to_string(s.radii.size()) + ")");
    double sum = 0;
    for (double x : s.radii)
      if (x <= 0) r.fail("radii", "every radius must be > 0");
    for (double f : s.fractions) {
      if (f < 0) r.fail("fractions", "fractions must be >= 0");
      sum += f;
    }
    if (std::abs(sum - 1) > 1e-9) r.fail("fractions", "fractions must add up to 1 (got " + std::to_string(sum) + ")");
  }
  r.finish();
}

}  // namespace

int CaseConfig::material_index(const std::string& name, const Origin& where, const std::string& key) const {
  if (name.empty()) return 0;
  for (std::size_t i = 0; i < materials.size(); ++i)
    if (materials[i].name == name) return static_cast<int>(i);
  throw InputError(where.file, where.line, where.key + "." + key, "no material named '" + name + "'");
}

CaseConfig parse_case_string(const std::string& text, const std::string& file) {
  CaseConfig c;
  c.file = file;
  c.text = text;
  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(file, static_cast<int>(e.source().begin.line), "", std::string("TOML syntax error: ") + std::string(e.description()));
  }
  Reader top(root, "", c.file);

  // [simulation]
  const toml::table* st = top.table("simulation");
  if (!st) top.missing("simulation");
  Reader sim(*st, "simulation", c.file);
  c.dimension = static_cast<int>(sim.integer("dimension", 0, true));
  if (c.dimension != 2 && c.dimension != 3) sim.fail("dimension", "must be 2 or 3");
  const int D = c.dimension;
  c.dt = sim.positive("dt");
  c.duration = sim.positive("duration");
  c.integrator = sim.choice("integrator", "rk2", {"rk2", "verlet", "rk4"});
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
  if (D == 3 && sim.has("disk_thickness")) sim.fail("disk_thickness", "only applies to 2D cases");
  c.domain_min = sim.vec("domain_min", D);
  c.domain_max = sim.vec("domain_max", D);
  if (c.domain_min.empty() != c.domain_max.empty()) sim.fail(c.domain_min.empty() ? "domain_max" : "domain_min", "give both domain_min and domain_max");
  for (std::size_t d = 0; d < c.domain_min.size(); ++d)
    if (c.domain_max[d] <= c.domain_min[d]) sim.fail("domain_max", "must exceed domain_min in every component");
  sim.finish();

  // [contact]
  if (const toml::table* ct = top.table("contact")) {
    Reader r(*ct, "contact", c.file);
    c.contact.normal = r.choice("normal", "linear", {"linear", "hertz"});
    c.contact.friction = r.choice("friction", "regularized", {"none", "exact", "regularized"});
    c.contact.v_eps = r.positive("friction_v_eps", 1e-4);
    r.finish();
  } else {
    c.contact.v_eps = 1e-4;
  }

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
    m.stiffness = r.positive("stiffness");
    m.shell = r.positive("shell", 0.01);
    if (m.shell >= 1) r.fail("shell", "is a fraction of the radius and must be < 1");
    m.friction = r.nonneg("friction", 0.5);
    m.viscosity = r.nonneg("viscosity", 0);
    m.damping_ratio = r.nonneg("damping_ratio", 0);
    if (m.damping_ratio >= 1) r.fail("damping_ratio", "must be < 1 (underdamped contact)");
    r.finish();
    c.materials.push_back(m);
    c.material_origin.push_back(r.origin());
    if (m.damping_ratio > 0) c.contact.dashpot = true;
  }

  // [[wall]]
  auto walls = top.tables("wall");
  for (std::size_t i = 0; i < walls.size(); ++i) {
    Reader r(*walls[i], indexed("wall", i), c.file);
    WallCfg w;
    w.origin = r.origin();
    if (!r.has("type")) r.missing("type");
    w.type = r.choice("type", "", {"plane", "line", "segment", "rectangle", "box", "floor"});
    w.name = r.string("name", indexed("wall", i));
    w.material = read_material(r, c);
    if (w.type == "plane" || w.type == "line") {
      if ((w.type == "plane") != (D == 3)) r.fail("type", w.type == "plane" ? "a plane is a 3D wall (use 'line' in 2D)" : "a line is a 2D wall (use 'plane' in 3D)");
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
        const bool ok = (f.size() == 2 && (f[0] == '+' || f[0] == '-') && (f[1] == 'x' || f[1] == 'y' || (f[1] == 'z' && D == 3)));
        if (!ok) r.fail("open", "faces are named +x, -x, +y, -y" + std::string(D == 3 ? ", +z, -z" : "") + " (got '" + f + "')");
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
    }
    w.motion = read_motion(r, "motion", D, c.file);
    r.finish();
    c.walls.push_back(w);
  }

  // [[particles]]
  auto blocks = top.tables("particles");
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    Reader r(*blocks[i], indexed("particles", i), c.file);
    BlockCfg b;
    b.origin = r.origin();
    b.generator = r.choice("generator", "list", {"list", "lattice", "random"});
    b.material = read_material(r, c);
    read_size(r, b, c.file);
    b.velocity = r.vec("velocity", D);
    if (b.generator == "list") {
      b.positions = r.vec_list("positions", D);
      if (b.positions.empty()) r.missing("positions");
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
    } else {
      b.count = r.integer("count", 0, true);
      if (b.count <= 0) r.fail("count", "must be > 0");
      if (b.size.distribution == "mono" && b.size.radius <= 0) r.missing("radius");
      const toml::table* reg = r.table("region");
      if (!reg) r.missing("region");
      Reader rr(*reg, r.key("region"), c.file);
      b.region_min = rr.vec("min", D, true);
      b.region_max = rr.vec("max", D, true);
      for (int d = 0; d < D; ++d)
        if (b.region_max[d] <= b.region_min[d]) rr.fail("max", "must exceed 'min' in every component");
      rr.finish();
      if (b.generator == "random" && r.has("jitter")) r.fail("jitter", "only applies to the lattice generator");
      b.jitter = r.nonneg("jitter", 0);
      if (b.jitter > 1) r.fail("jitter", "is a fraction of the lattice gap and must be <= 1");
      b.spacing = r.has("spacing") ? r.positive("spacing") : 0;
      if (b.generator == "random" && r.has("spacing")) r.fail("spacing", "only applies to the lattice generator");
    }
    r.finish();
    c.blocks.push_back(b);
  }
  if (c.blocks.empty()) top.missing("particles");

  // [output]
  if (const toml::table* ot = top.table("output")) {
    Reader r(*ot, "output", c.file);
    c.output.every = r.nonneg("every", 0.01);
    c.output.progress = r.boolean("progress", true);
    r.finish();
  }
  top.finish();
  return c;
}

CaseConfig parse_case_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, 0, "", "cannot open the case file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_case_string(ss.str(), path);
}

const std::string& default_case_text() {
  static const std::string text = R"(# Built-in default: a small 3D bed of balls settling in a box.
[simulation]
dimension = 3
dt = 2e-5
duration = 0.5
integrator = "rk2"
seed = 1

[contact]
friction = "regularized"

[[material]]
name = "grain"
density = 1200.0
stiffness = 2.0e4
friction = 0.5
viscosity = 1.0
damping_ratio = 0.3

[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.3, 0.1]
open = ["+y"]

[[particles]]
generator = "lattice"
count = 2000
radius = 0.004
jitter = 0.2
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.3, 0.1] }

[output]
every = 0.01
)";
  return text;
}

}  // namespace granula::io
