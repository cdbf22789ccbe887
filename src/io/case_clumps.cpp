// [[clump]]: rigid clump templates. Members in the clump's own frame, as an explicit list
//   members = [{offset = [x, y(, z)], radius = r}, ...]
// or one of the shortcuts (along the frame's x axis, centred on the origin)
//   dipole = {radii = [r1, r2], distance = L}
//   chain = {n = 4, radius = r, spacing = s}
// Optional: material, mass, inertia (principal moments), tolerance (volume integral).
#include "case_clumps.hpp"

#include <string>

namespace granula::io::detail {

void read_clumps(Reader& top, CaseConfig& c) {
  const int D = c.dimension;
  auto list = top.tables("clump");
  for (std::size_t i = 0; i < list.size(); ++i) {
    Reader r(*list[i], indexed("clump", i), c.file);
    ClumpCfg k;
    k.origin = r.origin();
    if (!r.has("name")) r.missing("name");
    k.name = r.string("name", "");
    if (k.name.empty()) r.fail("name", "must not be empty");
    for (const auto& o : c.clumps)
      if (o.name == k.name) r.fail("name", "clump '" + k.name + "' is defined twice");
    k.material = r.string("material", "");
    if (!k.material.empty()) {
      bool ok = false;
      for (const auto& m : c.materials) ok = ok || m.name == k.material;
      if (!ok) r.fail("material", "no material named '" + k.material + "'");
    }
    const int shapes = (r.has("members") ? 1 : 0) + (r.has("dipole") ? 1 : 0) + (r.has("chain") ? 1 : 0);
    if (shapes == 0) r.missing("members");
    if (shapes > 1) r.fail(r.has("members") ? "members" : "dipole", "give one of 'members', 'dipole' or 'chain'");
    auto on_x = [&](double x) {
      Vector v(D, 0.0);
      v[0] = x;
      return v;
    };
    if (r.has("members")) {
      auto ms = r.tables("members");
      if (ms.empty()) r.fail("members", "needs at least one member");
      for (std::size_t m = 0; m < ms.size(); ++m) {
        Reader mr(*ms[m], r.key(indexed("members", m)), c.file);
        k.offsets.push_back(mr.vec("offset", D, true));
        k.radii.push_back(mr.positive("radius"));
        mr.finish();
      }
    } else if (r.has("dipole")) {
      Reader dr(*r.table("dipole"), r.key("dipole"), c.file);
      const Vector radii = dr.numbers("radii");
      if (radii.size() != 2) dr.fail("radii", "a dipole has two radii");
      for (double x : radii)
        if (!(x > 0)) dr.fail("radii", "every radius must be > 0");
      const double L = dr.positive("distance");
      dr.finish();
      k.offsets = {on_x(-L / 2), on_x(L / 2)};
      k.radii = radii;
    } else {
      Reader cr(*r.table("chain"), r.key("chain"), c.file);
      const long long n = cr.integer("n", 0, true);
      if (n < 1 || n > 64) cr.fail("n", "must be 1 .. 64");
      const double rad = cr.positive("radius");
      const double s = cr.positive("spacing");
      cr.finish();
      for (long long m = 0; m < n; ++m) {
        k.offsets.push_back(on_x((static_cast<double>(m) - 0.5 * static_cast<double>(n - 1)) * s));
        k.radii.push_back(rad);
      }
    }
    k.mass = r.has("mass") ? r.positive("mass") : 0;
    k.inertia = r.numbers("inertia");
    if (!k.inertia.empty() && static_cast<int>(k.inertia.size()) != (D == 2 ? 1 : 3))
      r.fail("inertia", D == 2 ? "takes one principal moment in 2D" : "takes three principal moments in 3D");
    for (double x : k.inertia)
      if (!(x > 0)) r.fail("inertia", "every principal moment must be > 0");
    k.tolerance = r.positive("tolerance", 1e-4);
    r.finish();
    c.clumps.push_back(k);
  }
}

}  // namespace granula::io::detail
