// Case-file sections of the paper's set-up: [tray], [[hopper]], [[feeder]].
#include "case_tray.hpp"

#include <algorithm>
#include <cmath>

#include "granula/integrate/integrators.hpp"

namespace granula::io::detail {

namespace {

void read_tray(Reader& top, CaseConfig& c) {
  const toml::table* t = top.table("tray");
  if (!t) return;
  const int D = c.dimension;
  Reader r(*t, "tray", c.file);
  TrayCfg tr;
  tr.origin_of = r.origin();
  tr.origin = r.vec("origin", D);
  tr.origin_line = r.has("origin") ? line_of(*r.node("origin")) : r.line();
  if (tr.origin.empty()) tr.origin.assign(D, 0.0);
  tr.length = r.positive("length");
  tr.height = r.positive("height");
  if (D == 3)
    tr.depth = r.positive("depth");
  else if (r.has("depth"))
    r.fail("depth", "only applies to 3D trays");
  // The tray's sizes must survive rounding at its origin: at 1e300 a length of 0.5 m is lost
  // (origin + length == origin), and every grain in it would sit on one point.
  {
    const double size[3] = {tr.length, tr.height, tr.depth};
    for (int d = 0; d < D; ++d) {
      const double far = tr.origin[d] + size[d];
      if (!std::isfinite(far) || std::abs((far - tr.origin[d]) - size[d]) > 1e-9 * size[d])
        r.fail("origin", "component " + std::to_string(d) + " (" + format_number(tr.origin[d]) +
                             " m) is so large that the tray's size along it (" + format_number(size[d]) +
                             " m) is lost in floating point");
    }
  }
  tr.material = r.string("material", "");
  c.material_index(tr.material, tr.origin_of, "material");
  tr.keep_counted = r.boolean("keep_counted", false);
  // The tray shakes by less than the domain: the domain box, or without one the tray itself.
  const double extent = domain_extent(c) > 0 ? domain_extent(c) : std::max({tr.length, tr.height, tr.depth});
  tr.motion =
      read_motion(r, "motion", D, c.file, extent,
                  domain_extent(c) > 0 ? "the domain box" : "the tray (its largest side)", false, motion_step(c));
  auto holes = r.tables("hole");
  for (std::size_t h = 0; h < holes.size(); ++h) {
    Reader hr(*holes[h], r.key(indexed("hole", h)), c.file);
    TrayHoleCfg hc;
    hc.origin = hr.origin();
    hc.shape = D == 2 ? "slot" : hr.choice("shape", "slot", {"slot", "circle"});
    hc.x = hr.number("x");
    if (hc.shape == "circle") {
      hc.diameter = hr.positive("diameter");
    } else {
      hc.width = hr.positive("width");
    }
    if (D == 3) {
      hc.z = hr.has("z") ? hr.number("z") : 0.5 * tr.depth;
      if (hc.shape == "slot") hc.length = hr.has("length") ? hr.positive("length") : 0.75 * tr.depth;
    } else {
      if (hr.has("z")) hr.fail("z", "only applies to 3D trays");
      if (hr.has("length")) hr.fail("length", "only applies to 3D trays");
    }
    const double half_x = hc.shape == "circle" ? 0.5 * hc.diameter : 0.5 * hc.width;
    if (hc.x - half_x < 0 || hc.x + half_x > tr.length)
      hr.fail("x", "the hole reaches outside the tray floor [0, " + std::to_string(tr.length) + "] m");
    if (D == 3) {
      const double half_z = hc.shape == "circle" ? 0.5 * hc.diameter : 0.5 * hc.length;
      if (hc.z - half_z < 0 || hc.z + half_z > tr.depth)
        hr.fail(hr.has("z") ? "z" : (hc.shape == "circle" ? "diameter" : "length"),
                "the hole reaches outside the tray floor across its depth [0, " + std::to_string(tr.depth) + "] m");
    }
    hr.finish();
    tr.holes.push_back(hc);
  }
  r.finish();
  c.trays.push_back(tr);
}

void read_hoppers(Reader& top, CaseConfig& c) {
  const int D = c.dimension;
  auto hs = top.tables("hopper");
  for (std::size_t i = 0; i < hs.size(); ++i) {
    Reader r(*hs[i], indexed("hopper", i), c.file);
    HopperCfg h;
    h.origin = r.origin();
    for (const char* k : {"outlet_y", "top_y", "top", "center"})
      if (r.has(k)) h.key_lines.emplace_back(k, r.line_of_key(k));
    h.shape = D == 2 ? r.choice("shape", "wedge", {"wedge"}) : r.choice("shape", "pyramid", {"pyramid", "cone"});
    h.outlet_y = r.number("outlet_y");
    h.top_y = r.number("top_y");
    if (h.top_y <= h.outlet_y) r.fail("top_y", "must be above outlet_y");
    h.material = r.string("material", "");
    c.material_index(h.material, h.origin, "material");
    h.moves_with_tray = r.boolean("moves_with_tray", false);
    if (h.moves_with_tray && c.trays.empty()) r.fail("moves_with_tray", "there is no [tray] to move with");
    if (D == 2) {
      const Vector rim = r.vec("top", 2, true);
      h.top_min = rim[0];
      h.top_max = rim[1];
      if (h.top_max <= h.top_min) r.fail("top", "is the x range [left, right] of the top rim: right must exceed left");
      auto outs = r.tables("outlet");
      if (outs.empty()) r.missing("outlet");
      for (std::size_t k = 0; k < outs.size(); ++k) {
        Reader o(*outs[k], r.key(indexed("outlet", k)), c.file);
        HopperOutletCfg oc;
        oc.origin = o.origin();
        oc.x = o.number("x");
        oc.width = o.positive("width");
        if (oc.x - oc.width / 2 < h.top_min || oc.x + oc.width / 2 > h.top_max)
          o.fail("x", "the outlet lies outside the hopper's top range");
        if (!h.outlets.empty() && oc.x - oc.width / 2 <= h.outlets.back().x + h.outlets.back().width / 2)
          o.fail("x", "outlets must be listed left to right without overlapping");
        o.finish();
        h.outlets.push_back(oc);
      }
      h.divider_y = r.has("divider_y") ? r.number("divider_y") : h.top_y;
      if (h.divider_y <= h.outlet_y || h.divider_y > h.top_y)
        r.fail("divider_y", "must lie between outlet_y and top_y");
    } else {
      h.center = r.vec("center", 2, true);
      if (h.shape == "pyramid") {
        h.top_half = r.vec("top_half", 2, true);
        h.outlet_half = r.vec("outlet_half", 2, true);
        for (int k = 0; k < 2; ++k) {
          if (h.outlet_half[k] <= 0) r.fail("outlet_half", "must be > 0");
          if (h.top_half[k] <= h.outlet_half[k])
            r.fail("top_half", "must exceed outlet_half (a hopper widens upwards)");
        }
      } else {
        h.top_radius = r.positive("top_radius");
        h.outlet_radius = r.positive("outlet_radius");
        if (h.top_radius <= h.outlet_radius)
          r.fail("top_radius", "must exceed outlet_radius (a hopper widens upwards)");
      }
    }
    r.finish();
    c.hoppers.push_back(h);
  }
}

void read_feeders(Reader& top, CaseConfig& c) {
  const int D = c.dimension;
  auto fs = top.tables("feeder");
  for (std::size_t i = 0; i < fs.size(); ++i) {
    Reader r(*fs[i], indexed("feeder", i), c.file);
    FeederCfg f;
    f.origin = r.origin();
    f.material = r.string("material", "");
    c.material_index(f.material, f.origin, "material");
    f.clump = r.string("clump", "");
    double clump_extent = 0;  // the clump's bounding radius
    if (!f.clump.empty()) {
      const ClumpCfg* k = nullptr;
      for (const auto& cl : c.clumps)
        if (cl.name == f.clump) k = &cl;
      if (!k) r.fail("clump", "no [[clump]] named '" + f.clump + "'");
      if (r.has("radius") || r.has("size"))
        r.fail(r.has("radius") ? "radius" : "size", "a feeder of clumps takes no size");
      for (std::size_t m = 0; m < k->radii.size(); ++m) {
        double o2 = 0;
        for (double x : k->offsets[m]) o2 += x * x;  // offsets about the template's origin: a bound
        clump_extent = std::max(clump_extent, std::sqrt(o2) + k->radii[m]);
      }
      f.size.distribution = "mono";
      f.size.radius = clump_extent;  // (only bounds the region check; the feeder uses the template)
    } else {
      read_size(r, f.size, c.file);
      if (f.size.distribution == "mono" && f.size.radius <= 0) r.missing("radius");
    }
    f.rate = r.positive("rate");
    f.interval = r.positive("interval", 0.01);
    // One batch a step at most: batches due faster than the step would fall behind the time
    // (the grains fed at rate x dt / interval of the rate asked for).
    if (!integrate::integrator(integrate::parse_scheme(c.integrator)).adaptive() && f.interval < c.dt)
      r.fail("interval", "is " + format_number(f.interval) + " s" + (r.has("interval") ? "" : " (the default)") +
                             ", shorter than the step dt = " + format_number(c.dt) +
                             " s: the feeder inserts one batch a step at most (give interval >= dt)");
    f.start = r.nonneg("start", 0);
    f.stop = r.has("stop") ? r.positive("stop") : 1e300;
    if (f.stop <= f.start) r.fail("stop", "must be after start");
    f.total = r.integer("total", -1);
    if (r.has("total") && f.total <= 0) r.fail("total", "must be > 0");
    f.velocity = r.vec("velocity", D);
    r.inside_walls(D, f.inside, f.inside_origin);
    const toml::table* reg = r.table("region");
    if (!reg) r.missing("region");
    Reader rr(*reg, r.key("region"), c.file);
    f.region_origin = rr.origin();
    f.region_min = rr.vec("min", D, true);
    f.region_max = rr.vec("max", D, true);
    for (int d = 0; d < D; ++d) {
      if (f.region_max[d] <= f.region_min[d]) rr.fail("max", "must exceed 'min' in every component");
      const double rmax = f.size.distribution == "mono" ? f.size.radius
                          : f.size.distribution == "discrete"
                              ? *std::max_element(f.size.radii.begin(), f.size.radii.end())
                              : f.size.max;
      if (f.region_max[d] - f.region_min[d] < 2 * rmax)
        rr.fail("max", "the region is narrower than the largest grain it must hold");
    }
    rr.finish();
    r.finish();
    c.feeders.push_back(f);
  }
}

}  // namespace

void read_setup_sections(Reader& top, CaseConfig& c) {
  read_tray(top, c);
  read_hoppers(top, c);
  read_feeders(top, c);
}

}  // namespace granula::io::detail
