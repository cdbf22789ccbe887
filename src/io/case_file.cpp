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
#include "case_walls.hpp"
#include "granula/contact/law_registry.hpp"
#include "granula/contact/rolling_cohesion.hpp"
#include "granula/core/error.hpp"
#include "granula/integrate/integrators.hpp"
#include "toml_reader.hpp"

namespace granula::io {
namespace {

using detail::indexed;
using detail::line_of;
using detail::read_material;
using detail::read_motion;
using detail::read_size;
using detail::Reader;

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
  detail::read_walls(top, c, grains);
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
