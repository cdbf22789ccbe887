// Internal to the io module: a strict, line-aware reader of one TOML table. Every key read
// is remembered and finish() rejects the rest; every error is an InputError naming the key,
// the file and the line.
#pragma once
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#define TOML_EXCEPTIONS 1
#include <toml++/toml.h>

#include "granula/core/error.hpp"
#include "granula/integrate/integrators.hpp"
#include "granula/io/case_file.hpp"

namespace granula::io::detail {

inline int line_of(const toml::node& n) { return static_cast<int>(n.source().begin.line); }

inline const char* type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date/time";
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
  /// The line of key k (the table's where it is absent).
  int line_of_key(const std::string& k) const {
    const toml::node* n = t_.get(k);
    return n ? line_of(*n) : line();
  }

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
    return choice(k, def, std::vector<std::string>(ok.begin(), ok.end()));
  }
  std::string choice(const std::string& k, const std::string& def, const std::vector<std::string>& ok) {
    const std::string v = string(k, def);
    std::string list;
    for (const std::string& o : ok) {
      if (v == o) return v;
      list += (list.empty() ? "" : " | ") + o;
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

  /// A block's or a feeder's `inside`: one wall's name or a list of names (closed meshes, so
  /// 3D only), with the key's origin; nothing when the key is absent.
  void inside_walls(int dim, std::vector<std::string>& names, Origin& origin) {
    const toml::node* n = node("inside");
    if (!n) return;
    origin = Origin{file_, line_of(*n), key("inside")};
    if (auto s = n->as_string())
      names.push_back(s->get());
    else
      names = strings("inside");
    if (names.empty()) fail("inside", "names no wall (a wall's name, or a list of them)");
    if (dim != 3) fail("inside", "needs a 3D case (its walls: closed meshes)");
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
      if (!used_.count(name)) {
        const std::string ours = peer_name(name);
        throw InputError(file_, line_of(v), key(name),
                         ours.empty() ? "unknown key (see cases/all_options.toml for every key)"
                                      : "unknown key: another code's name? granula's is '" + ours +
                                            "' (docs/from_lammps.md maps a LAMMPS or LIGGGHTS deck's keys)");
      }
    }
  }

  /// A key of LAMMPS, LIGGGHTS or Yade decks that a user may write for one of granula's (its
  /// granula name: docs/from_lammps.md), or "".
  static std::string peer_name(const std::string& name) {
    static const std::pair<const char*, const char*> kNames[] = {
        {"kn", "stiffness"},
        {"k_n", "stiffness"},
        {"Kn", "stiffness"},
        {"kt", "tangential_stiffness_ratio (k_t / k_n, in [contact])"},
        {"Kt", "tangential_stiffness_ratio (k_t / k_n, in [contact])"},
        {"xmu", "friction"},
        {"mu", "friction"},
        {"coefficientFriction", "friction"},
        {"frictionAngle", "friction (mu = tan of the angle)"},
        {"gamma_n", "damping_ratio (or restitution)"},
        {"gamman", "damping_ratio (or restitution)"},
        {"coefficientRestitution", "restitution"},
        {"youngsModulus", "youngs_modulus"},
        {"young", "youngs_modulus"},
        {"E", "youngs_modulus"},
        {"poissonsRatio", "poisson_ratio"},
        {"poisson", "poisson_ratio"},
        {"nu", "poisson_ratio"},
        {"rho", "density"},
        {"coefficientRollingFriction", "rolling_friction"},
        {"cohesionEnergyDensity", "cohesion_energy_density"},
        {"timestep", "dt"},
        {"diameter", "radius (half the diameter)"},
    };
    for (const auto& [peer, ours] : kNames)
      if (name == peer) return ours;
    return {};
  }

  /// A required key absent; a key of the table not read yet within two edits of it (a typo:
  /// `stifness`) is named with its line.
  [[noreturn]] void missing(const std::string& k) const {
    std::string hint;
    for (auto&& [kk, v] : t_) {
      const std::string name(kk.str());
      if (hint.empty() && !used_.count(name) && name != k && near_miss(name, k))
        hint = " (line " + std::to_string(line_of(v)) + " has '" + name + "': a typo of '" + k + "'?)";
      // (another code's name for it: `kn = ` for stiffness)
      if (hint.empty() && !used_.count(name) && peer_name(name).rfind(k, 0) == 0)
        hint = " (line " + std::to_string(line_of(v)) + " has '" + name + "', another code's name: granula's is '" + k +
               "', docs/from_lammps.md)";
    }
    throw InputError(file_, line(), key(k),
                     "required key is missing" + (path_.empty() ? std::string() : " in [" + path_ + "]") + hint);
  }
  /// Within two single-character edits (insert, delete, substitute, or swap two neighbours).
  static bool near_miss(const std::string& a, const std::string& b) {
    const std::size_t n = a.size(), m = b.size();
    if ((n > m ? n - m : m - n) > 2) return false;
    std::vector<std::vector<std::size_t>> d(n + 1, std::vector<std::size_t>(m + 1));
    for (std::size_t i = 0; i <= n; ++i) d[i][0] = i;
    for (std::size_t j = 0; j <= m; ++j) d[0][j] = j;
    for (std::size_t i = 1; i <= n; ++i)
      for (std::size_t j = 1; j <= m; ++j) {
        d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] != b[j - 1] ? 1u : 0u)});
        if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
          d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
      }
    return d[n][m] <= 2;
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
    if (!a)
      throw InputError(file_, line_of(n), key(k), std::string("expected an array of numbers, got ") + type_name(n));
    Vector out;
    for (const toml::node& e : *a) {
      if (auto f = e.as_floating_point())
        out.push_back(f->get());
      else if (auto i = e.as_integer())
        out.push_back(static_cast<double>(i->get()));
      else
        throw InputError(file_, line_of(e), key(k), std::string("expected a number, got ") + type_name(e));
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

inline std::string indexed(const std::string& name, std::size_t i) { return name + "[" + std::to_string(i) + "]"; }

/// A size: 'radius = R' in the parent table, or a [size] table with a distribution.
inline void read_size(Reader& b, SizeCfg& s, const std::string& file) {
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
    // Without bounds, sigma sets them (mean +- 3 sigma): a sigma of the mean or more makes
    // radii of any size up to 3 sigma (and 1e300 ones that fit no region).
    if (!r.has("max") && !(s.sigma < s.mean))
      r.fail("sigma", "is " + format_number(s.sigma) + " m, not below the mean (" + format_number(s.mean) +
                          " m): the default bound mean + 3 sigma would allow radii of " + format_number(s.max) +
                          " m; give a smaller sigma or 'max'");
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

/// The largest side of the domain box ([simulation] domain_min .. domain_max; 0 without one).
inline double domain_extent(const CaseConfig& c) {
  double e = 0;
  for (std::size_t d = 0; d < c.domain_min.size() && d < c.domain_max.size(); ++d)
    e = std::max(e, c.domain_max[d] - c.domain_min[d]);
  return e;
}

/// The optional 'material' key: a name defined in [[material]] (default: the first).
inline std::string read_material(Reader& r, const CaseConfig& c) {
  const std::string name = r.string("material", "");
  if (name.empty()) return name;
  for (const auto& m : c.materials)
    if (m.name == name) return name;
  r.fail("material", "no material named '" + name + "'");
}

/// A [motion] sub-table: static (default), harmonic or linear.
/// A harmonic amplitude above max_amplitude (> 0: the extent of the domain, described by
/// limit_what) is an input error: the wall would leave the set-up (and far enough out, its
/// positions would lose the grains' size in rounding).
/// dt > 0 (the case's step): a period shorter than kMinStepsPerPeriod steps is an input error
/// (the step would sample the motion between its nodes: a wall at 1e9 Hz and 5e-6 s sat still at
/// its nodes while its velocity, 6e8 m/s, entered the contacts and turned the blow-up guard off).
inline constexpr double kMinStepsPerPeriod = 10;
/// The largest step a case takes, against which a motion's period is judged: dt, or with an
/// adaptive integrator its dt_max (0: none given, nothing judged; dt is only its first step).
inline double motion_step(const CaseConfig& c) {
  return integrate::integrator(integrate::parse_scheme(c.integrator)).adaptive() ? c.dt_max : c.dt;
}
inline MotionCfg read_motion(Reader& parent, const std::string& key, int dim, const std::string& file,
                             double max_amplitude = 0, const std::string& limit_what = "", bool rotation = false,
                             double dt = 0) {
  auto sampled = [dt](Reader& rd, const char* k, double period) {
    if (dt > 0 && period < kMinStepsPerPeriod * dt)
      rd.fail(k, "gives a period of " + format_number(period) + " s, fewer than " + format_number(kMinStepsPerPeriod) +
                     " steps of dt = " + format_number(dt) +
                     " s: the step cannot follow the motion (lower it, or dt to at most " +
                     format_number(period / kMinStepsPerPeriod) + " s)");
  };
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
    if (!r.has("amplitude")) r.missing("amplitude");
    m.amplitude = r.nonneg("amplitude", 0);
    if (max_amplitude > 0 && m.amplitude > max_amplitude)
      r.fail("amplitude", "is " + format_number(m.amplitude) + " m, larger than " + limit_what + " (" +
                              format_number(max_amplitude) + " m)");
    m.frequency = r.positive("frequency");
    sampled(r, "frequency", 1 / m.frequency);
    m.phase = r.number("phase", 0);
  } else if (m.type == "linear") {
    m.velocity = r.vec("velocity", dim, true);
  }
  if (rotation) {
    if (const toml::table* rt = r.table("rotation")) {
      Reader rr(*rt, r.key("rotation"), file);
      m.rotation = rr.choice("type", "constant", {"constant", "harmonic"});
      m.center = rr.vec("center", dim, true);
      if (dim == 3) {
        m.rot_axis = rr.vec("axis", 3, true);
        double n2 = 0;
        for (double a : m.rot_axis) n2 += a * a;
        if (n2 == 0) rr.fail("axis", "must not be the zero vector");
      }
      if (m.rotation == "constant") {
        if (!rr.has("omega")) rr.missing("omega");
        m.omega = rr.number("omega");
        if (m.omega != 0) sampled(rr, "omega", 2 * 3.14159265358979323846 / std::abs(m.omega));
      } else {
        if (!rr.has("amplitude")) rr.missing("amplitude");
        m.rot_amplitude = rr.nonneg("amplitude", 0);
        m.rot_frequency = rr.positive("frequency");
        sampled(rr, "frequency", 1 / m.rot_frequency);
      }
      m.rot_phase = rr.number("phase", 0);
      rr.finish();
    }
  }
  r.finish();
  return m;
}

}  // namespace granula::io::detail
