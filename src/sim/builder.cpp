#include "granula/sim/builder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <utility>

#include "builder_checks.hpp"
#include "granula/core/error.hpp"
#include "granula/sim/generators.hpp"

namespace granula::sim {

using detail::allowed_overlap;
using detail::check_grain_masses;
using detail::check_grain_overlaps;
using detail::position;
using detail::require_memory;

namespace {

template <int D>
class Placement {
 public:
  /// Why a point or box of centres is misplaced (empty: it is not), the axis and the side
  /// ("min" or "max") of the box that reaches out.
  struct Fault {
    std::string why;
    int axis = 1;
    const char* side = "min";
  };

  Placement(const io::CaseConfig& c, const std::vector<geometry::Wall<D>>& walls) : c_(c) {
    Vec<D> g = to_vec<D>(c.gravity);
    for (const auto& w : walls) {
      const Vec<D> off = w.motion.offset(0);
      if (w.kind == geometry::Wall<D>::Kind::Plane) {
        planes_.push_back({w.name, w.p + off, w.normal, Vec<D>::Zero(), Vec<D>::Zero(), 0, 0});
      } else if (w.kind == geometry::Wall<D>::Kind::Floor) {
        Flat f{w.name, w.p + off, Vec<D>::Zero(), w.u, Vec<D>::Zero(), w.u.norm(), 0};
        if constexpr (D == 2) {
          f.n = Vec<D>(-w.u(1), w.u(0)) / f.lu;
        } else {
          f.v = w.v;
          f.lv = w.v.norm();
          f.n = w.u.cross(w.v).normalized();
        }
        // "Above" is against gravity (without gravity: towards +y); a floor along it has none.
        const Real up = g.squaredNorm() > 0 ? -f.n.dot(g) / g.norm() : f.n(1);
        if (std::abs(up) < 1e-9) continue;
        if (up < 0) f.n = -f.n;
        floors_.push_back(f);
      }
    }
    if (!c.trays.empty()) {
      const io::TrayCfg& t = c.trays.front();
      tray_lo_ = to_vec<D>(t.origin) + to_motion<D>(t.motion).offset(0);
      tray_size_ = Vec<D>::Zero();
      tray_size_(0) = t.length;
      tray_size_(1) = t.height;
      if constexpr (D == 3) tray_size_(2) = t.depth;
    }
  }

  /// A grain of radius r at x.
  Fault grain(const Vec<D>& x, Real r) const {
    for (int d = 0; d < D; ++d) {
      if (!std::isfinite(x(d)) || !std::isfinite(r)) return {"has a position or radius that is not finite", d};
      if (x(d) + r == x(d) || x(d) - r == x(d))
        return {"is so far out (" + format_number(x(d)) + " m) that its radius (" + format_number(r) +
                    " m) is lost in floating point",
                d};
    }
    return box(x, x);
  }

  /// The box [lo, hi] of centres (a point: lo = hi).
  Fault box(const Vec<D>& lo, const Vec<D>& hi) const {
    for (int d = 0; d < D && !c_.domain_min.empty(); ++d) {
      if (lo(d) < c_.domain_min[d]) return {"reaches outside the domain (simulation.domain_min)", d, "min"};
      if (hi(d) > c_.domain_max[d]) return {"reaches outside the domain (simulation.domain_max)", d, "max"};
    }
    for (const auto& p : planes_) {
      Real worst = std::numeric_limits<Real>::infinity();
      for (int k = 0; k < (1 << D); ++k) worst = std::min(worst, (corner(lo, hi, k) - p.p).dot(p.n));
      if (worst < 0)
        return {
            "reaches " + format_number(-worst) + " m behind wall '" + p.name + "' (grains live on its normal's side)",
            main_axis(p.n), p.n(main_axis(p.n)) > 0 ? "min" : "max"};
    }
    for (const auto& f : floors_) {
      Real su_lo = std::numeric_limits<Real>::infinity(), su_hi = -su_lo, sv_lo = su_lo, sv_hi = -su_lo, s = su_lo;
      for (int k = 0; k < (1 << D); ++k) {
        const Vec<D> d = corner(lo, hi, k) - f.p;
        su_lo = std::min(su_lo, d.dot(f.u) / f.lu);
        su_hi = std::max(su_hi, d.dot(f.u) / f.lu);
        if constexpr (D == 3) {
          sv_lo = std::min(sv_lo, d.dot(f.v) / f.lv);
          sv_hi = std::max(sv_hi, d.dot(f.v) / f.lv);
        }
        s = std::min(s, d.dot(f.n));
      }
      const bool over = su_hi >= -f.lu && su_lo <= f.lu && (D == 2 || (sv_hi >= -f.lv && sv_lo <= f.lv));
      if (over && s < 0)
        return {"reaches " + format_number(-s) + " m below floor '" + f.name + "'", main_axis(f.n),
                f.n(main_axis(f.n)) > 0 ? "min" : "max"};
    }
    if (!c_.trays.empty()) {
      const char* axes = "xyz";
      for (int d = 0; d < D; ++d) {
        if (d == 1) continue;  // (the tray is open upwards; below it: its floor)
        const std::string range = "[" + format_number(tray_lo_(d)) + ", " + format_number(tray_lo_(d) + tray_size_(d)) +
                                  "] m along " + axes[d];
        if (lo(d) < tray_lo_(d)) return {"lies outside the tray " + range, d, "min"};
        if (hi(d) > tray_lo_(d) + tray_size_(d)) return {"lies outside the tray " + range, d, "max"};
      }
      if (lo(1) < tray_lo_(1)) return {"lies below the tray's floor (y = " + format_number(tray_lo_(1)) + " m)", 1};
    }
    return {};
  }

 private:
  struct Flat {
    std::string name;
    Vec<D> p, n, u, v;
    Real lu, lv;
  };
  static Vec<D> corner(const Vec<D>& lo, const Vec<D>& hi, int k) {
    Vec<D> x;
    for (int d = 0; d < D; ++d) x(d) = (k >> d) & 1 ? hi(d) : lo(d);
    return x;
  }
  static int main_axis(const Vec<D>& n) {
    int a = 0;
    for (int d = 1; d < D; ++d)
      if (std::abs(n(d)) > std::abs(n(a))) a = d;
    return a;
  }
  const io::CaseConfig& c_;
  std::vector<Flat> planes_, floors_;  // (planes: p and n only)
  Vec<D> tray_lo_ = Vec<D>::Zero(), tray_size_ = Vec<D>::Zero();
};

/// The box of centres a region [min, max] holds for grains of radius up to r (its midpoint
/// where it is narrower than 2 r: the generators' own checks say so).
template <int D>
std::pair<Vec<D>, Vec<D>> centres(const io::Vector& min, const io::Vector& max, Real r) {
  Vec<D> lo = to_vec<D>(min), hi = to_vec<D>(max);
  for (int d = 0; d < D; ++d) {
    const Real a = lo(d) + r, b = hi(d) - r;
    lo(d) = a <= b ? a : 0.5 * (lo(d) + hi(d));
    hi(d) = a <= b ? b : lo(d);
  }
  return {lo, hi};
}

/// Regions (lattice and random blocks, feeders) and hoppers where grains may be.

/// A block's `inside` walls at t = 0 as generate_block's `outside`.
template <int D>
Blocked outside_of(const io::BlockCfg& blk, const std::vector<geometry::Wall<D>>& walls) {
  InsideWalls<D> in = inside_walls<D>(blk.inside, blk.inside_origin, walls);
  if (!in) return nullptr;
  return [in](const Coords& xs, double r) { return !in(to_vec<D>(xs), r, 0); };
}

template <int D>
void check_regions(const io::CaseConfig& c, const Placement<D>& place) {
  auto fail = [](const io::Origin& o, const std::string& key, const std::string& what) {
    throw InputError(o.file, o.line, o.key + (key.empty() ? "" : "." + key), what);
  };
  for (std::size_t b = 0; b < c.blocks.size(); ++b) {
    const io::BlockCfg& blk = c.blocks[b];
    if (blk.generator != "lattice" && blk.generator != "random") continue;
    const Real rmax = max_radius(clump_sites(c, blk).size);
    auto [lo, hi] = centres<D>(blk.region_min, blk.region_max, rmax);
    if (blk.generator == "lattice") {
      // The sites the lattice fills (generators.cpp: region_min + r_max + index x spacing, as
      // many per axis as fit, y layers as the count needs), each moved by at most its jitter:
      // a region may end past a wall where no site is (a bed pressed against its walls).
      long long n[3] = {1, 1, 1};
      Real sp[3] = {0, 0, 0};
      bool any = true;
      for (int d = 0; d < D; ++d) {
        sp[d] = blk.spacing_along(d) > 0 ? blk.spacing_along(d) : 2.05 * rmax;
        const Real span = blk.region_max[d] - blk.region_min[d] - 2 * rmax;
        n[d] = span < 0 ? 0 : static_cast<long long>(std::floor(span / sp[d] + 1e-9)) + 1;
        any = any && n[d] > 0;
      }
      if (any && blk.count > 0) {
        const long long per_layer = n[0] * (D == 3 ? n[2] : 1);
        n[1] = std::min(n[1], (blk.count + per_layer - 1) / per_layer);
        for (int d = 0; d < D; ++d) {
          const Real play = blk.jitter * std::max<Real>(0, 0.5 * sp[d]);
          lo(d) = blk.region_min[d] + rmax - play;
          hi(d) = blk.region_min[d] + rmax + static_cast<Real>(n[d] - 1) * sp[d] + play;
        }
      }
    }
    if (const auto f = place.box(lo, hi); !f.why.empty())
      fail(blk.region_origin, f.side, "the region (its grain centres) " + f.why);
  }
  for (const auto& fd : c.feeders) {
    const auto [lo, hi] = centres<D>(fd.region_min, fd.region_max, max_radius(fd.size));
    if (const auto f = place.box(lo, hi); !f.why.empty())
      fail(fd.region_origin, f.side, "the feeder's region (its grain centres) " + f.why);
  }
  for (const auto& h : c.hoppers) {
    Vec<D> lo = Vec<D>::Zero(), hi = Vec<D>::Zero();
    lo(1) = h.outlet_y;
    hi(1) = h.top_y;
    if constexpr (D == 2) {
      lo(0) = h.top_min;
      hi(0) = h.top_max;
    } else {
      const Real ex = h.shape == "cone" ? h.top_radius : h.top_half[0];
      const Real ez = h.shape == "cone" ? h.top_radius : h.top_half[1];
      lo(0) = h.center[0] - ex;
      hi(0) = h.center[0] + ex;
      lo(2) = h.center[1] - ez;
      hi(2) = h.center[1] + ez;
    }
    if (const auto f = place.box(lo, hi); !f.why.empty()) {
      const std::string key = f.axis == 1 ? (f.side[1] == 'i' ? "outlet_y" : "top_y") : (D == 2 ? "top" : "center");
      io::Origin at = h.origin;
      at.line = h.line_of(key);
      fail(at, key, "the hopper " + f.why);
    }
  }
}

/// Periodic axes: each period longer than twice the neighbour lists' reach (as
/// Simulation::fit_skin_to_period's rule), with the case's line.
template <int D>
void check_periodic_reach(const io::CaseConfig& c, const std::vector<BlockGrains>& blocks) {
  if (c.periodic.empty()) return;
  Real rmax = 0, rmin = std::numeric_limits<Real>::max();
  for (const auto& blk : blocks)
    for (const auto& g : blk.grains) {
      rmax = std::max(rmax, g.radius);
      rmin = std::min(rmin, g.radius);
    }
  for (const auto& f : c.feeders) {
    rmax = std::max(rmax, max_radius(f.size));
    rmin = std::min(rmin, min_radius(f.size));
  }
  const bool fixed_skin = c.skin > 0;
  const Real skin = fixed_skin ? c.skin : Simulation<D>::kSkinMin * rmin;
  const Real need = 2 * (2 * rmax + (fixed_skin ? skin : skin / 0.9));
  for (const int a : c.periodic) {
    const Real L = c.domain_max[static_cast<std::size_t>(a)] - c.domain_min[static_cast<std::size_t>(a)];
    if (rmax > 0 && !(L > need))
      throw InputError(c.file, c.periodic_line, "simulation.periodic",
                       "the period along " + parallel::PeriodicBox<D>::axis_name(a) + ", " + format_number(L) +
                           " m, must exceed twice the neighbour lists' reach, 2 (2 r_max + skin) = " +
                           format_number(need) + " m (largest radius " + format_number(rmax) + " m, skin " +
                           format_number(skin) + " m): make the domain box longer along it");
  }
}

/// A block's grains into sim, each checked against the domain box, the placement rules and the
/// walls (a fixed block: one group of fixed grains, which meet no wall).
template <int D>
void add_block_grains(const io::CaseConfig& c, const io::BlockCfg& blk, int mat, const BlockGrains& bg,
                      const Placement<D>& place, const std::vector<geometry::Wall<D>>& walls, Simulation<D>& sim) {
  const auto& grains = bg.grains;
  const Real shell = allowed_overlap(c, blk);
  // A fixed block (held or moved by its law): one group; its grains meet no wall.
  const int group = blk.fixed ? sim.add_fixed_group(to_motion<D>(blk.motion)) : -1;
  for (std::size_t k = 0; k < grains.size(); ++k) {
    const GrainSpec& g = grains[k];
    const Vec<D> x = to_vec<D>(g.x);
    const std::string grain = "grain " + std::to_string(k) + " at " + position(g.x);
    for (int d = 0; d < D && !c.domain_min.empty(); ++d)
      if (g.x[d] < c.domain_min[d] || g.x[d] > c.domain_max[d])
        throw InputError(blk.origin.file, blk.origin.line, blk.origin.key,
                         grain + " lies outside the domain (simulation.domain_min .. domain_max)");
    if (const auto f = place.grain(x, g.radius); !f.why.empty())
      throw InputError(blk.origin.file, blk.origin.line, blk.origin.key + (blk.generator == "file" ? ".file" : ""),
                       grain + " " + f.why);
    for (const auto& w : walls) {
      if (blk.fixed) break;
      const Real delta = g.radius - w.gap(x, 0);
      if (delta > shell * g.radius * (1 + 1e-9))
        throw InputError(blk.origin.file, blk.origin.line, blk.origin.key,
                         grain + " overlaps wall '" + w.name + "' by " + format_number(delta) +
                             " m, more than its shell (" + format_number(shell * g.radius) + " m)");
    }
    const Coords& spin = bg.spin(k);
    Ang<D> w0 = Ang<D>::Zero();
    for (int a = 0; a < kAngDim<D> && a < static_cast<int>(spin.size()); ++a) w0(a) = spin[a];
    if (blk.fixed)
      sim.add_fixed_particle(group, mat, g.radius, x);
    else
      sim.add_particle(mat, g.radius, x, to_vec<D>(bg.velocity(k)), w0);
  }
}

}  // namespace

template <int D>
std::vector<geometry::Wall<D>> build_walls(const io::CaseConfig& c) {
  using W = geometry::Wall<D>;
  std::vector<W> out;
  for (const io::WallCfg& wc : c.walls) {
    W w;
    w.name = wc.name;
    w.material = c.material_index(wc.material, wc.origin, "material");
    w.motion = to_motion<D>(wc.motion);
    if (wc.type == "plane" || wc.type == "line") {
      w.kind = W::Kind::Plane;
      w.p = to_vec<D>(wc.point);
      w.normal = to_vec<D>(wc.normal).normalized();
      out.push_back(w);
    } else if (wc.type == "segment") {
      w.kind = W::Kind::Segment;
      w.p = to_vec<D>(wc.a);
      w.q = to_vec<D>(wc.b);
      out.push_back(w);
    } else if (wc.type == "rectangle") {
      w.kind = W::Kind::Rectangle;
      w.p = to_vec<D>(wc.center);
      w.u = to_vec<D>(wc.u);
      w.v = to_vec<D>(wc.v);
      out.push_back(w);
    } else if (wc.type == "box") {
      // One inward-facing plane per closed face.
      const char* axes = "xyz";
      for (int d = 0; d < D; ++d)
        for (int side = 0; side < 2; ++side) {
          const std::string face = std::string(side == 0 ? "-" : "+") + axes[d];
          bool open = false;
          for (const auto& f : wc.open) open = open || f == face;
          if (open) continue;
          W p = w;
          p.kind = W::Kind::Plane;
          p.name = wc.name + face;
          p.p = to_vec<D>(side == 0 ? wc.min : wc.max);
          p.normal = Vec<D>::Zero();
          p.normal(d) = side == 0 ? 1 : -1;
          out.push_back(p);
        }
    } else if (wc.type == "mesh") {
      w.kind = W::Kind::Mesh;
      w.mesh = wc.mesh;
      out.push_back(w);
    } else if (wc.type == "floor") {
      w.kind = W::Kind::Floor;
      w.p = to_vec<D>(wc.center);
      w.u = to_vec<D>(wc.u);
      if constexpr (D == 3) w.v = to_vec<D>(wc.v);
      const Real lu = w.u.norm();
      if (lu == 0)
        throw InputError(wc.origin.file, wc.origin.line, wc.origin.key + ".u", "must not be the zero vector");
      Real lv = 0;
      if constexpr (D == 3) {
        lv = w.v.norm();
        if (lv == 0)
          throw InputError(wc.origin.file, wc.origin.line, wc.origin.key + ".v", "must not be the zero vector");
        if (std::abs(w.u.dot(w.v)) > 1e-9 * lu * lv)
          throw InputError(wc.origin.file, wc.origin.line, wc.origin.key + ".v", "must be perpendicular to u");
      }
      for (std::size_t h = 0; h < wc.holes.size(); ++h) {
        const io::HoleCfg& hc = wc.holes[h];
        geometry::Hole<D> hole;
        hole.name = "hole_" + std::to_string(h + 1);
        hole.center = to_vec<D>(hc.center);
        hole.shape = hc.shape == "circle" ? geometry::Hole<D>::Shape::Circle : geometry::Hole<D>::Shape::Slot;
        hole.half_u = 0.5 * hc.width;
        hole.half_v = 0.5 * hc.length;
        hole.radius = 0.5 * hc.diameter;
        // The hole must lie in the floor and inside it.
        const Vec<D> d = hole.center - w.p;
        Vec<D> nrm = Vec<D>::Zero();
        Real su = d.dot(w.u) / lu, sv = 0;
        Real off_plane = 0;
        if constexpr (D == 2) {
          off_plane = std::abs(d.dot(Vec<D>(-w.u(1), w.u(0)) / lu));
        } else {
          nrm = w.u.cross(w.v).normalized();
          off_plane = std::abs(d.dot(nrm));
          sv = d.dot(w.v) / lv;
        }
        const auto here = [&](const std::string& k, const std::string& what) {
          throw InputError(hc.origin.file, hc.origin.line, hc.origin.key + "." + k, what);
        };
        if (off_plane > 1e-9 * lu) here("center", "does not lie in the floor's plane");
        const Real eu = hole.shape == geometry::Hole<D>::Shape::Circle ? hole.radius : hole.half_u;
        const Real ev = hole.shape == geometry::Hole<D>::Shape::Circle ? hole.radius : hole.half_v;
        if (std::abs(su) + eu > lu || (D == 3 && std::abs(sv) + ev > lv))
          here("center", "the hole reaches outside the floor");
        for (std::size_t o = 0; o < w.holes.size(); ++o) {
          const auto& g = w.holes[o];
          const Vec<D> dd = hole.center - g.center;
          const Real gu = g.shape == geometry::Hole<D>::Shape::Circle ? g.radius : g.half_u;
          const Real gv = g.shape == geometry::Hole<D>::Shape::Circle ? g.radius : g.half_v;
          const bool sep_u = std::abs(dd.dot(w.u) / lu) >= eu + gu;
          bool sep_v = false;  // 2D: gaps are intervals along u only
          if constexpr (D == 3) sep_v = std::abs(dd.dot(w.v) / lv) >= ev + gv;
          if (!sep_u && !sep_v) here("center", "overlaps hole " + std::to_string(o + 1));
        }
        w.holes.push_back(hole);
      }
      out.push_back(w);
    }
  }
  append_setup_walls<D>(c, out);
  return out;
}

template <int D>
std::unique_ptr<Simulation<D>> build_simulation(const io::CaseConfig& c, std::unique_ptr<parallel::Domain<D>> domain) {
  SimOptions<D> o;
  o.dt = c.dt;
  o.scheme = integrate::parse_scheme(c.integrator);
  o.error.atol = o.error.rtol = c.tolerance;  // rk2_adaptive only
  o.dt_min = c.dt_min;
  o.dt_max = c.dt_max;
  o.gravity = to_vec<D>(c.gravity);
  o.skin = c.skin;
  o.disk_thickness = c.disk_thickness;
  o.contact = c.contact;
  for (const auto& p : c.pairs) o.pair_values.push_back({p.a, p.b, p.friction, p.damping_ratio});
  if (!c.periodic.empty()) {
    std::array<bool, D> axes{};
    for (const int a : c.periodic)
      if (a < D) axes[static_cast<std::size_t>(a)] = true;
    o.periodic = parallel::PeriodicBox<D>::make(axes, to_vec<D>(c.domain_min), to_vec<D>(c.domain_max));
  }
  auto sim = std::make_unique<Simulation<D>>(o, c.materials, std::move(domain));
  add_clump_templates<D>(c, *sim);
  const auto walls = build_walls<D>(c);
  for (const auto& w : walls) sim->add_wall(w);
  const Placement<D> place(c, walls);
  check_regions<D>(c, place);
  for (const auto& fd : c.feeders) (void)inside_walls<D>(fd.inside, fd.inside_origin, walls);  // (its names, now)

  require_memory<D>(c, sim->domain());
  std::array<double, 3> period{};  // (random insertion sees the images through periodic faces)
  for (int a = 0; a < D; ++a) period[static_cast<std::size_t>(a)] = o.periodic.len(a);
  // Every rank generates every grain (counter-based random numbers), then keeps its own.
  std::vector<GrainSpec> placed;
  std::vector<BlockGrains> blocks;
  for (std::size_t b = 0; b < c.blocks.size(); ++b) {
    const io::BlockCfg& blk = c.blocks[b];
    const Real shell = c.materials[c.material_index(blk.material, blk.origin, "material")].shell;
    for (int d = 0; d < D && blk.generator == "lattice"; ++d)
      if (const double s = blk.spacing_along(d); s > 0 && s < 2 * max_radius(blk.size) * (1 - shell))
        throw InputError(blk.origin.file, blk.origin.line, blk.origin.key + ".spacing",
                         "is smaller than the largest diameter by more than the shell: neighbours would overlap by " +
                             format_number(2 * max_radius(blk.size) - s) + " m");
    // A clump block places the clumps' bounding spheres (builder_clumps.cpp).
    blocks.push_back(generate_block(clump_sites(c, c.blocks[b]), D, c.seed, static_cast<int>(b), placed,
                                    wall_blocker<D>(walls, &c), period, outside_of<D>(blk, walls)));
  }
  // placed holds every grain a second time (the random insertion's view of the grains so
  // far): no longer needed. The set-up's peak memory on large beds is here.
  std::vector<GrainSpec>().swap(placed);
  std::size_t mine = 0;
  {
    AlignedVector<Vec<D>> all;
    std::size_t n = 0;
    for (const auto& blk : blocks) n += blk.size();
    all.reserve(n);
    for (const auto& blk : blocks)
      for (const auto& g : blk.grains) all.push_back(to_vec<D>(g.x));
    sim->domain().decompose(all);
    for (const auto& x : all) mine += sim->domain().owns(x) ? 1 : 0;
  }
  // Validate the placement first: its hash grid is freed before the particles are added. A
  // moving fixed block's grains start where its law puts them at t = 0 (FixedGrains::apply, a
  // harmonic law's phase): the check sees them there.
  std::vector<BlockGrains> at_start;
  for (std::size_t b = 0; b < c.blocks.size(); ++b) {
    const geometry::Motion<D> law = to_motion<D>(c.blocks[b].motion);
    if (!c.blocks[b].fixed || !law.moving()) continue;
    if (at_start.empty()) at_start = blocks;
    const geometry::Pose<D> pose = law.pose(0);
    for (GrainSpec& g : at_start[b].grains) {
      const Vec<D> x = pose.from_rest(to_vec<D>(g.x));
      for (int d = 0; d < D; ++d) g.x[static_cast<std::size_t>(d)] = x(d);
    }
  }
  check_grain_masses(c, blocks);
  check_grain_overlaps(c, at_start.empty() ? blocks : at_start);
  std::vector<BlockGrains>().swap(at_start);
  check_periodic_reach<D>(c, blocks);
  sim->store().reserve(mine);

  // The materials grains can have (the fixed-point unit comes from their pairs, not a wall's).
  std::vector<char> grain_mat(c.materials.size(), 0);
  for (const auto& blk : c.blocks) grain_mat[c.material_index(blk.material, blk.origin, "material")] = 1;
  for (const auto& f : c.feeders) grain_mat[c.material_index(f.material, f.origin, "material")] = 1;
  for (const auto& k : c.clumps) grain_mat[c.material_index(k.material, k.origin, "material")] = 1;
  sim->set_grain_materials(grain_mat);

  for (std::size_t b = 0; b < c.blocks.size(); ++b) {
    const io::BlockCfg& blk = c.blocks[b];
    const int mat = c.material_index(blk.material, blk.origin, "material");
    if (!blk.clump.empty()) {
      place_clump_block<D>(c, b, blocks[b], walls, *sim);
      blocks[b] = {};
      continue;
    }
    add_block_grains<D>(c, blk, mat, blocks[b], place, walls, *sim);
    blocks[b] = {};  // (placed: its specs are freed before the next block's grains are added)
  }
  configure_exits<D>(c, *sim);
  return sim;
}

template std::vector<geometry::Wall<2>> build_walls<2>(const io::CaseConfig&);
template std::vector<geometry::Wall<3>> build_walls<3>(const io::CaseConfig&);
template std::unique_ptr<Simulation<2>> build_simulation<2>(const io::CaseConfig&,
                                                            std::unique_ptr<parallel::Domain<2>>);
template std::unique_ptr<Simulation<3>> build_simulation<3>(const io::CaseConfig&,
                                                            std::unique_ptr<parallel::Domain<3>>);

}  // namespace granula::sim
