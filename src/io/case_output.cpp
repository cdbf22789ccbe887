// The case file's [output], [checkpoint] and [departures] sections (src/io/case_file.cpp reads
// the others).
#include "case_output.hpp"

#include <algorithm>
#include <iomanip>
#include <sstream>

#include "granula/core/error.hpp"

namespace granula::io::detail {

/// [output] and [checkpoint].
void read_output(Reader& top, CaseConfig& c) {
  [[maybe_unused]] const int D = c.dimension;
  // [output]
  if (const toml::table* ot = top.table("output")) {
    Reader r(*ot, "output", c.file);
    c.output.every = r.nonneg("every", 0.01);
    c.output.progress = r.boolean("progress", true);
    for (const std::string& f : r.strings("fields")) {
      if (f != "force" && f != "torque" && f != "contact_count" && f != "stress")
        r.fail("fields", "unknown field '" + f + "' (force, torque, contact_count, stress)");
      if (std::find(c.output.fields.begin(), c.output.fields.end(), f) == c.output.fields.end())
        c.output.fields.push_back(f);
    }
    if (const toml::node* n = r.node("contacts")) {
      if (auto b = n->as_boolean())
        c.output.contacts_every = b->get() ? 1 : 0;
      else if (n->as_integer() && n->as_integer()->get() >= 1)
        c.output.contacts_every = n->as_integer()->get();
      else
        r.fail("contacts", "expected true, false or a whole number of frames >= 1");
    }
    if (r.has("series_every")) c.output.series_every = r.nonneg("series_every", 0);
    c.output.walls = r.boolean("walls", true);
    c.output.energy = r.boolean("energy", false);
    // The balance's dissipation and stored energy are the contact law's (ForceKernel::observe):
    // rolling resistance and cohesion (contact/rolling_cohesion.hpp) are not counted yet.
    if (c.output.energy)
      for (const particles::Material& m : c.materials)
        if (m.rolling_friction > 0 || m.cohesion_energy_density > 0 || m.surface_energy > 0)
          r.fail("energy", "the energy balance does not count rolling resistance or cohesion yet (material '" +
                               m.name + "' has them)");
    {
      const long long cells = r.integer("floor_cells", 40);
      if (cells < 0 || cells > 4096) r.fail("floor_cells", "expected 0 (none) to 4096 cells");
      c.output.floor_cells = static_cast<int>(cells);
    }
    c.output.meshes = r.boolean("meshes", true);
    if (r.has("stress_region")) {
      const auto box = r.vec_list("stress_region", D);
      if (box.size() != 2) r.fail("stress_region", "expected two corners [[lo...], [hi...]]");
      for (int k = 0; k < D; ++k)
        if (!(box[1][k] > box[0][k])) r.fail("stress_region", "the second corner must exceed the first on every axis");
      c.output.stress_region = true;
      c.output.region_lo.assign(box[0].begin(), box[0].end());
      c.output.region_hi.assign(box[1].begin(), box[1].end());
    }
    c.output.flush = r.choice("flush", "checkpoint", {"checkpoint", "frame"});
    r.finish();
  }
  // [checkpoint]
  if (const toml::table* kt = top.table("checkpoint")) {
    Reader r(*kt, "checkpoint", c.file);
    c.checkpoint.every = r.nonneg("every", 0);
    c.checkpoint.wall_every = r.nonneg("wall_every", 0);
    r.finish();
  }
}

/// [departures]: the departures from the paper's model a case declares, each with its evidence.
void read_departures(Reader& top, CaseConfig& c) {
  const toml::table* dt = top.table("departures");
  if (!dt) return;
  Reader r(*dt, "departures", c.file);
  auto evidence = [&](const char* k) {
    if (!r.has(k)) return std::string();
    std::string e = r.string(k, "");
    if (e.find_first_not_of(" \t") == std::string::npos)
      r.fail(k, "expected the evidence for this departure (a reference such as a document's section), not an empty "
                "string");
    return e;
  };
  c.departures.dashpot = evidence("dashpot");
  c.departures.soft_contacts = evidence("soft_contacts");
  if (!c.departures.dashpot.empty()) {
    bool any = false;
    for (const particles::Material& m : c.materials) any = any || m.damping_ratio > 0;
    for (const CaseConfig::PairCfg& p : c.pairs) any = any || p.damping_ratio > 0;
    if (!any)
      r.fail("dashpot", "declares a dashpot, but no material or [[pair]] has one (damping_ratio or restitution)");
  }
  r.finish();
}

}  // namespace granula::io::detail

namespace granula::io {

std::string resolved_output_toml(const CaseConfig& c) {
  const OutputCfg& o = c.output;
  std::ostringstream t;
  t << std::setprecision(17);
  auto quoted = [](const std::string& x) { return "\"" + x + "\""; };
  t << "[output]\nevery = " << o.every << "\nprogress = " << (o.progress ? "true" : "false") << "\nfields = [";
  for (std::size_t k = 0; k < o.fields.size(); ++k) t << (k ? ", " : "") << quoted(o.fields[k]);
  t << "]\ncontacts = " << o.contacts_every << "\nseries_every = ";
  // (by default a row at every frame: every, or, with every = 0, the first and the last: "frames")
  if (o.series_every < 0 && !(o.every > 0))
    t << "\"frames\"";
  else
    t << (o.series_every < 0 ? o.every : o.series_every);
  t << "\nwalls = " << (o.walls ? "true" : "false") << "\nenergy = " << (o.energy ? "true" : "false")
    << "\nfloor_cells = " << o.floor_cells << "\nmeshes = " << (o.meshes ? "true" : "false");
  if (o.stress_region) {
    t << "\nstress_region = [[";
    for (std::size_t k = 0; k < o.region_lo.size(); ++k) t << (k ? ", " : "") << o.region_lo[k];
    t << "], [";
    for (std::size_t k = 0; k < o.region_hi.size(); ++k) t << (k ? ", " : "") << o.region_hi[k];
    t << "]]";
  }
  t << "\nflush = " << quoted(o.flush) << "\n";
  return t.str();
}

}  // namespace granula::io
