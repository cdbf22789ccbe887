// granula::render — the scene and its drawing: the walls of the stored case as seen in the
// view (rebuilt at each frame's wall offsets), and the Cairo drawing of the walls, the grains,
// the colour legend and the header.
#include "render_internal.hpp"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numeric>
#include <utility>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/sim/builder.hpp"

namespace granula::render::detail {

// ---- scene geometry ----------------------------------------------------------------------

Axes axes_for(int dim, const std::string& view) {
  if (dim == 2) return {0, 1, -1};
  if (view == "top") return {0, 2, 1};
  return {0, 1, 2};
}

namespace {

template <int D>
P2 proj(const Vec<D>& x, Axes ax) {
  return {x(ax.a), x(ax.b)};
}

template <int D>
Polyline circle(const Vec<D>& c, const Vec<D>& eu, const Vec<D>& ev, double r, Axes ax) {
  Polyline pl{{}, true};
  for (int k = 0; k < 48; ++k) {
    const double t = 2 * kPi * k / 48;
    pl.pts.push_back(proj<D>(Vec<D>(c + eu * (r * std::cos(t)) + ev * (r * std::sin(t))), ax));
  }
  return pl;
}

template <int D>
Polyline quad(const Vec<D>& c, const Vec<D>& u, const Vec<D>& v, Axes ax) {
  return {{proj<D>(Vec<D>(c - u - v), ax), proj<D>(Vec<D>(c + u - v), ax), proj<D>(Vec<D>(c + u + v), ax),
           proj<D>(Vec<D>(c - u + v), ax)},
          true};
}

/// Floor seen edge-on: the segment along u with the holes as gaps.
template <int D>
void floor_edge(const geometry::Wall<D>& w, const Vec<D>& c, Axes ax, WallPicture& out) {
  const double lu = w.u.norm();
  if (lu == 0) return;
  const Vec<D> eu = w.u / lu;
  std::vector<std::pair<double, double>> gaps;
  for (const auto& h : w.holes) {
    const double s = (h.center - w.p).dot(eu);
    const double half = h.shape == geometry::Hole<D>::Shape::Circle ? h.radius : h.half_u;
    gaps.emplace_back(s - half, s + half);
  }
  std::sort(gaps.begin(), gaps.end());
  double from = -lu;
  for (const auto& [g0, g1] : gaps) {
    if (g0 > from) out.lines.push_back({{proj<D>(Vec<D>(c + eu * from), ax), proj<D>(Vec<D>(c + eu * g0), ax)}});
    from = std::max(from, g1);
  }
  if (from < lu) out.lines.push_back({{proj<D>(Vec<D>(c + eu * from), ax), proj<D>(Vec<D>(c + eu * lu), ax)}});
}

/// Floor seen from above: the sheet filled, its holes cut out and outlined.
template <int D>
void floor_face(const geometry::Wall<D>& w, const Vec<D>& c, Axes ax, WallPicture& out) {
  out.fill.push_back(quad<D>(c, w.u, w.v, ax));
  out.lines.push_back(out.fill.back());
  const Vec<D> eu = w.u.normalized(), ev = w.v.normalized();
  for (const auto& h : w.holes) {
    const Vec<D> hc = h.center + (c - w.p);
    const Polyline pl = h.shape == geometry::Hole<D>::Shape::Circle
                            ? circle<D>(hc, eu, ev, h.radius, ax)
                            : quad<D>(hc, Vec<D>(eu * h.half_u), Vec<D>(ev * h.half_v), ax);
    out.fill.push_back(pl);
    out.lines.push_back(pl);
  }
}

template <int D>
void cone_picture(const geometry::Wall<D>& w, const Vec<D>& c, Axes ax, WallPicture& out) {
  if constexpr (D == 3) {
    const Vec<D> top = c + Vec<D>(0, w.height, 0);
    if (ax.depth == 1) {  // from above: the two rims
      const Vec<D> ex(1, 0, 0), ez(0, 0, 1);
      out.lines.push_back(circle<D>(c, ex, ez, w.ra, ax));
      out.lines.push_back(circle<D>(top, ex, ez, w.rb, ax));
      return;
    }
    Vec<D> e = Vec<D>::Zero();
    e(ax.a) = 1;
    out.lines.push_back({{proj<D>(Vec<D>(c - e * w.ra), ax), proj<D>(Vec<D>(top - e * w.rb), ax),
                          proj<D>(Vec<D>(top + e * w.rb), ax), proj<D>(Vec<D>(c + e * w.ra), ax)},
                         true});
  }
}

/// A mesh as its outline: the edges of one triangle (the boundary) and those whose two
/// triangles meet at more than 10 degrees (its creases), so a tessellated plane draws as its
/// rim and a box as its twelve edges.
template <int D>
void mesh_picture(const geometry::Wall<D>& w, const Vec<D>& off, Axes ax, WallPicture& out) {
  if constexpr (D == 3) {
    if (!w.mesh) return;  // a stored case whose mesh file is not at hand
    const auto& m = *w.mesh;
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::vector<std::uint32_t>> edges;
    for (std::uint32_t t = 0; t < m.size(); ++t)
      for (int e = 0; e < 3; ++e) {
        const std::uint32_t a = m.triangles()[t][e], b = m.triangles()[t][(e + 1) % 3];
        edges[{std::min(a, b), std::max(a, b)}].push_back(t);
      }
    const double crease = std::cos(10 * kPi / 180);
    for (const auto& [e, ts] : edges) {
      if (ts.size() == 2 && std::abs(m.normal(ts[0]).dot(m.normal(ts[1]))) > crease) continue;
      out.lines.push_back(
          {{proj<D>(Vec<D>(m.vertices()[e.first] + off), ax), proj<D>(Vec<D>(m.vertices()[e.second] + off), ax)}});
    }
  }
}

/// The wall at offset off, as seen along the view's depth axis.
template <int D>
WallPicture picture(const geometry::Wall<D>& w, const Vec<D>& off, Axes ax) {
  using K = typename geometry::Wall<D>::Kind;
  WallPicture out;
  const Vec<D> p = w.p + off;
  switch (w.kind) {
    case K::Plane:
      if (ax.depth >= 0 && std::abs(w.normal(ax.depth)) > 1e-9) break;  // faces the camera
      out.plane = true;
      out.pt = proj<D>(p, ax);
      out.dir = {-w.normal(ax.b), w.normal(ax.a)};
      break;
    case K::Segment:
      out.lines.push_back({{proj<D>(p, ax), proj<D>(Vec<D>(w.q + off), ax)}});
      break;
    case K::Rectangle:
      out.lines.push_back(quad<D>(p, w.u, w.v, ax));
      break;
    case K::Triangle:
      out.lines.push_back({{proj<D>(p, ax), proj<D>(Vec<D>(w.q + off), ax), proj<D>(Vec<D>(w.r + off), ax)}, true});
      break;
    case K::Floor: {
      bool edge_on = true;
      if constexpr (D == 3) edge_on = std::abs(w.u.cross(w.v).normalized()(ax.depth)) < 1e-9;
      if (edge_on)
        floor_edge<D>(w, p, ax, out);
      else
        floor_face<D>(w, p, ax, out);
      break;
    }
    case K::Cone:
      cone_picture<D>(w, p, ax, out);
      break;
    case K::Mesh:
      mesh_picture<D>(w, off, ax, out);
      break;
  }
  return out;
}

/// Clips the infinite line pt + s dir to the box (Liang-Barsky); false if it misses.
bool clip_line(P2 pt, P2 dir, const Box& b, P2& from, P2& to) {
  double s0 = -1e300, s1 = 1e300;
  for (int k = 0; k < 2; ++k) {
    if (std::abs(dir[k]) < 1e-15) {
      if (pt[k] < b.lo[k] || pt[k] > b.hi[k]) return false;
      continue;
    }
    double a = (b.lo[k] - pt[k]) / dir[k], c = (b.hi[k] - pt[k]) / dir[k];
    if (a > c) std::swap(a, c);
    s0 = std::max(s0, a), s1 = std::min(s1, c);
  }
  if (s0 > s1) return false;
  from = {pt[0] + s0 * dir[0], pt[1] + s0 * dir[1]};
  to = {pt[0] + s1 * dir[0], pt[1] + s1 * dir[1]};
  return true;
}

}  // namespace

// ---- the walls of a case, moved per frame ------------------------------------------------

template <int D>
WallSet wall_set(const io::CaseConfig& cfg, Axes ax) {
  auto walls = std::make_shared<std::vector<geometry::Wall<D>>>(sim::build_walls<D>(cfg));
  WallSet ws;
  for (const auto& w : *walls) ws.names.push_back(w.name);
  ws.pictures = [walls, ax](const std::vector<double>& offsets) {
    std::vector<WallPicture> out;
    for (std::size_t i = 0; i < walls->size(); ++i) {
      Vec<D> off = Vec<D>::Zero();
      if (offsets.size() >= (i + 1) * D)
        for (int d = 0; d < D; ++d) off(d) = offsets[i * D + d];
      out.push_back(picture<D>((*walls)[i], off, ax));
    }
    return out;
  };
  return ws;
}

template WallSet wall_set<2>(const io::CaseConfig& cfg, Axes ax);
template WallSet wall_set<3>(const io::CaseConfig& cfg, Axes ax);

// ---- drawing -----------------------------------------------------------------------------

void text(cairo_t* cr, double x, double y, const std::string& s, double size, bool right) {
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  if (right) {
    cairo_text_extents_t e;
    cairo_text_extents(cr, s.c_str(), &e);
    x -= e.x_advance;
  }
  cairo_move_to(cr, x, y);
  cairo_show_text(cr, s.c_str());
}

namespace {

void path_of(cairo_t* cr, const Viewport& v, const Polyline& pl) {
  for (std::size_t k = 0; k < pl.pts.size(); ++k) {
    const P2 q = v.to_pixel(pl.pts[k][0], pl.pts[k][1]);
    if (k == 0)
      cairo_move_to(cr, q[0], q[1]);
    else
      cairo_line_to(cr, q[0], q[1]);
  }
  if (pl.closed) cairo_close_path(cr);
}

}  // namespace

void draw_fills(cairo_t* cr, const Viewport& v, const std::vector<WallPicture>& ws) {
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_EVEN_ODD);
  for (const auto& w : ws) {
    if (w.fill.empty()) continue;
    cairo_new_path(cr);
    for (const auto& pl : w.fill) path_of(cr, v, pl);
    set_rgb(cr, {0.82, 0.82, 0.85});
    cairo_fill(cr);
  }
}

void draw_walls(cairo_t* cr, const Viewport& v, const std::vector<WallPicture>& ws, double alpha) {
  Box view;
  view.add(v.x0, v.y0), view.add(v.x1, v.y1);
  cairo_set_line_width(cr, 3);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  set_rgb(cr, kWall, alpha);
  for (const auto& w : ws) {
    cairo_new_path(cr);
    for (const auto& pl : w.lines) path_of(cr, v, pl);
    P2 a, b;
    if (w.plane && clip_line(w.pt, w.dir, view, a, b)) path_of(cr, v, {{a, b}});
    cairo_stroke(cr);
  }
}

void draw_disks(cairo_t* cr, const Viewport& v, const FrameData& f, const std::vector<Rgb>& col) {
  for (std::size_t i = 0; i < f.radius.size(); ++i) {
    const P2 c = v.to_pixel(f.pos[2 * i], f.pos[2 * i + 1]);
    const double r = std::max(0.5, f.radius[i] * v.scale);
    cairo_new_path(cr);
    cairo_arc(cr, c[0], c[1], r, 0, 2 * kPi);
    set_rgb(cr, col[i]);
    if (r < 3) {
      cairo_fill(cr);
      continue;
    }
    cairo_fill_preserve(cr);
    cairo_set_line_width(cr, 0.8);
    set_rgb(cr, mix(col[i], kBlack, 0.45));
    cairo_stroke(cr);
  }
}

void draw_contacts(cairo_t* cr, const Viewport& v, const FrameData& f, int dim, Axes ax) {
  const std::size_t m = f.normal_force.size();
  if (m == 0) return;
  double fmax = 0, rmean = 0;
  for (double x : f.normal_force) fmax = std::max(fmax, x);
  for (double r : f.radius) rmean += r;
  rmean = f.radius.empty() ? 0 : rmean / static_cast<double>(f.radius.size());
  if (!(fmax > 0)) return;
  const double wmax = std::max(1.0, 1.6 * rmean * v.scale);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  for (std::size_t k = 0; k < m; ++k) {
    const double s = f.normal_force[k] / fmax;
    const double* a = &f.contact_ends[2 * dim * k];
    const double* b = a + dim;
    P2 pa, pb;
    if (dim == 2) {
      pa = v.to_pixel(a[0], a[1]);
      pb = v.to_pixel(b[0], b[1]);
    } else {
      pa = v.to_pixel(a[ax.a], a[ax.b]);
      pb = v.to_pixel(b[ax.a], b[ax.b]);
    }
    cairo_new_path(cr);
    cairo_move_to(cr, pa[0], pa[1]);
    cairo_line_to(cr, pb[0], pb[1]);
    cairo_set_line_width(cr, std::max(0.5, wmax * s));
    set_rgb(cr, mix(Rgb{0.95, 0.75, 0.2}, Rgb{0.55, 0.0, 0.0}, s), 0.9);
    cairo_stroke(cr);
  }
}

/// 3D: balls sorted far to near, each shaded by a radial gradient lit from the upper left.
void draw_balls(cairo_t* cr, const Viewport& v, const FrameData& f, const std::vector<Rgb>& col, Axes ax) {
  std::vector<std::size_t> order(f.radius.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t i, std::size_t j) { return f.pos[3 * i + ax.depth] < f.pos[3 * j + ax.depth]; });
  for (std::size_t i : order) {
    const P2 c = v.to_pixel(f.pos[3 * i + ax.a], f.pos[3 * i + ax.b]);
    const double r = std::max(0.5, f.radius[i] * v.scale);
    cairo_pattern_t* g = cairo_pattern_create_radial(c[0] - 0.35 * r, c[1] - 0.35 * r, 0.05 * r, c[0], c[1], r);
    const Rgb lit = mix(col[i], kWhite, 0.6), dark = mix(col[i], kBlack, 0.55);
    cairo_pattern_add_color_stop_rgb(g, 0, lit.r, lit.g, lit.b);
    cairo_pattern_add_color_stop_rgb(g, 0.7, col[i].r, col[i].g, col[i].b);
    cairo_pattern_add_color_stop_rgb(g, 1, dark.r, dark.g, dark.b);
    cairo_new_path(cr);
    cairo_arc(cr, c[0], c[1], r, 0, 2 * kPi);
    cairo_set_source(cr, g);
    cairo_fill(cr);
    cairo_pattern_destroy(g);
  }
}

namespace {

std::string field_label(const std::string& f) {
  if (f == "speed") return "speed (m/s)";
  if (f == "radius") return "radius (mm)";
  return f;
}

}  // namespace

/// The colour legend at the right: a bar with the range, or swatches for categories.
void draw_legend(cairo_t* cr, int width, const std::string& field, double lo, double hi) {
  const double x = width - kLegend + 10, y = kHeader + 24;
  set_rgb(cr, kBlack);
  text(cr, x, y - 8, field_label(field), 13);
  const double k = field == "radius" ? 1e3 : 1;  // radius in mm
  if (categorical(field)) {
    const long long a = std::llround(lo), n = std::min<long long>(std::llround(hi) - a + 1, 10);
    for (long long i = 0; i < n; ++i) {
      set_rgb(cr, category(a + i));
      cairo_rectangle(cr, x, y + 20 * i, 16, 16);
      cairo_fill(cr);
      set_rgb(cr, kBlack);
      text(cr, x + 22, y + 20 * i + 13, std::to_string(a + i), 12);
    }
    if (std::llround(hi) - a + 1 > 10) text(cr, x, y + 20 * n + 13, "(colours repeat)", 11);
    return;
  }
  const double h = 180;
  cairo_pattern_t* g = cairo_pattern_create_linear(0, y + h, 0, y);
  for (int s = 0; s <= 16; ++s) {
    const Rgb c = viridis(s / 16.0);
    cairo_pattern_add_color_stop_rgb(g, s / 16.0, c.r, c.g, c.b);
  }
  cairo_rectangle(cr, x, y, 18, h);
  cairo_set_source(cr, g);
  cairo_fill(cr);
  cairo_pattern_destroy(g);
  set_rgb(cr, kBlack);
  for (int s = 0; s <= 2; ++s) text(cr, x + 24, y + h - s * h / 2 + 4, fmt("%.3g", k * (lo + (hi - lo) * s / 2)), 12);
}

/// The text above the scene: time, grains, tray offset; the hole counts.
void draw_header(cairo_t* cr, const FrameData& f, int index, const std::vector<double>& tray_off) {
  set_rgb(cr, kBlack);
  std::string l1 = "t = " + fmt("%.3f", f.time) + " s    frame " + std::to_string(index) + "    " +
                   std::to_string(f.radius.size()) + " grains";
  if (!tray_off.empty()) {
    l1 += "    tray offset (";
    for (std::size_t d = 0; d < tray_off.size(); ++d)
      l1 += (d ? ", " : "") + fmt("%+.1f", std::abs(tray_off[d]) < 5e-5 ? 0.0 : 1e3 * tray_off[d]);
    l1 += ") mm";
  }
  text(cr, kPad, 20, l1);
  if (f.hole_counts.empty()) return;
  std::string l2;
  double total = 0;
  for (std::size_t h = 0; h < f.hole_counts.size(); ++h) {
    l2 += "hole " + std::to_string(h + 1) + ": " + fmt("%.0f", f.hole_counts[h]) + "    ";
    total += f.hole_counts[h];
  }
  text(cr, kPad, 40, l2 + "total: " + fmt("%.0f", total));
}

}  // namespace granula::render::detail
