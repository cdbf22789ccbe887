// granula::render — PNG frames, the movie and the counter plot of an output directory.
// Reading: serial HDF5 of DIR/granula.h5. Walls: rebuilt from the stored case text and moved
// by each frame's wall_offset. Drawing: Cairo, one image surface per frame.
#include "granula/render/render.hpp"

#include <cairo.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <numeric>
#include <sstream>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/core/types.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/h5_reader.hpp"
#include "granula/sim/builder.hpp"

namespace granula::render {
namespace {

using io::H5In;

namespace fs = std::filesystem;
using P2 = std::array<double, 2>;
constexpr double kPi = 3.14159265358979323846;

// One number in a printf format (every caller passes a literal with one double conversion).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}
#pragma GCC diagnostic pop

/// The output directory: its file, its case and its frames.
struct Output {
  std::string dir;
  std::unique_ptr<H5In> h5;
  int dim = 2;
  io::CaseConfig cfg;
  std::vector<std::string> frames;  ///< group paths "/frames/NNNNNN"
};

Output open_output(const std::string& arg) {
  Output o;
  o.dir = fs::is_regular_file(arg) ? fs::path(arg).parent_path().string() : arg;
  if (o.dir.empty()) o.dir = ".";
  if (!fs::exists(arg)) throw InputError("no such output directory '" + arg + "'");
  const std::string h5 = (fs::path(o.dir) / "granula.h5").string();
  o.h5 = std::make_unique<H5In>(h5, "no output file '" + h5 + "' (write one with: granula run CASE --out DIR)");
  o.dim = o.h5->dimension();
  try {
    o.cfg = io::parse_case_string(o.h5->case_text(), o.dir + "/granula.h5:/case", /*grains=*/false);
  } catch (const InputError& e) {
    throw InputError(std::string("the case stored in the output does not parse: ") + e.what());
  }
  for (const auto& f : o.h5->frames()) o.frames.push_back("/frames/" + f);
  if (o.frames.empty()) throw InputError("HDF5 file '" + o.dir + "/granula.h5' holds no frames");
  return o;
}

/// One frame as read: D components per row.
struct FrameData {
  double time = 0;
  std::vector<double> radius, pos, vel, field, wall_offset, hole_counts;
};

std::vector<double> optional(const H5In& h, const std::string& p) {
  return h.exists(p) ? h.doubles(p) : std::vector<double>{};
}

/// Values of the colour field per grain.
std::vector<double> field_of(const H5In& h, const std::string& g, const std::string& name, int dim,
                             const FrameData& f) {
  if (name == "radius") return f.radius;
  if (name == "speed") {
    std::vector<double> s(f.radius.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      double q = 0;
      for (int d = 0; d < dim; ++d) q += f.vel[i * dim + d] * f.vel[i * dim + d];
      s[i] = std::sqrt(q);
    }
    return s;
  }
  if (!h.exists(g + "/" + name))
    throw InputError("--color-by " + name + ": frame '" + g + "' has no '" + name +
                     "' dataset (this output does not store it)");
  return h.doubles(g + "/" + name);
}

FrameData read_frame(const H5In& h, const std::string& g, int dim, const std::string& color_by) {
  FrameData f;
  f.time = h.attr(g, "time");
  f.radius = h.doubles(g + "/radius");
  f.pos = h.doubles(g + "/position");
  f.vel = h.doubles(g + "/velocity");
  if (f.pos.size() != f.radius.size() * dim || f.vel.size() != f.pos.size())
    h.bad("frame '" + g + "': position/velocity do not match radius");
  f.wall_offset = optional(h, g + "/wall_offset");
  f.hole_counts = optional(h, g + "/hole_counts");
  if (!color_by.empty()) f.field = field_of(h, g, color_by, dim, f);
  return f;
}

// ---- colours -----------------------------------------------------------------------------

Rgb mix(Rgb a, Rgb b, double t) { return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t}; }
const Rgb kWhite{1, 1, 1}, kBlack{0, 0, 0}, kWall{0.25, 0.25, 0.3};

bool categorical(const std::string& f) { return f == "clump" || f == "rank"; }

/// The grain colour for value v of the field.
Rgb color_of(const std::string& field, double v, double lo, double hi) {
  if (categorical(field)) return category(std::llround(v));
  return viridis(hi > lo ? (v - lo) / (hi - lo) : 0.5);
}

void set_rgb(cairo_t* cr, Rgb c, double alpha = 1) { cairo_set_source_rgba(cr, c.r, c.g, c.b, alpha); }

// ---- scene geometry ----------------------------------------------------------------------

/// Which world axes are drawn (a to the right, b up or down) and which one is depth.
struct Axes {
  int a = 0, b = 1, depth = -1;
};

Axes axes_for(int dim, const std::string& view) {
  if (dim == 2) return {0, 1, -1};
  if (view == "top") return {0, 2, 1};
  return {0, 1, 2};
}

struct Polyline {
  std::vector<P2> pts;
  bool closed = false;
};

/// What a wall looks like in the view: lines to stroke, and (top view floor) a region to fill.
struct WallPicture {
  std::vector<Polyline> lines;
  std::vector<Polyline> fill;  ///< even-odd filled (the floor with its holes)
  bool plane = false;          ///< infinite line through pt along dir (clipped to the view)
  P2 pt{}, dir{};
};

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
    const Polyline pl = h.shape == geometry::Hole<D>::Shape::Circle ? circle<D>(hc, eu, ev, h.radius, ax)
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
    case K::Segment: out.lines.push_back({{proj<D>(p, ax), proj<D>(Vec<D>(w.q + off), ax)}}); break;
    case K::Rectangle: out.lines.push_back(quad<D>(p, w.u, w.v, ax)); break;
    case K::Triangle:
      out.lines.push_back({{proj<D>(p, ax), proj<D>(Vec<D>(w.q + off), ax), proj<D>(Vec<D>(w.r + off), ax)}, true});
      break;
    case K::Floor: {
      bool edge_on = true;
      if constexpr (D == 3) edge_on = std::abs(w.u.cross(w.v).normalized()(ax.depth)) < 1e-9;
      if (edge_on) floor_edge<D>(w, p, ax, out);
      else floor_face<D>(w, p, ax, out);
      break;
    }
    case K::Cone: cone_picture<D>(w, p, ax, out); break;
  }
  return out;
}

/// Axis-aligned box in view coordinates.
struct Box {
  double lo[2] = {std::numeric_limits<double>::max(), std::numeric_limits<double>::max()};
  double hi[2] = {std::numeric_limits<double>::lowest(), std::numeric_limits<double>::lowest()};
  void add(double a, double b, double r = 0) {
    lo[0] = std::min(lo[0], a - r), hi[0] = std::max(hi[0], a + r);
    lo[1] = std::min(lo[1], b - r), hi[1] = std::max(hi[1], b + r);
  }
  bool empty() const { return lo[0] > hi[0]; }
};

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

// ---- the walls of a case, moved per frame ------------------------------------------------

/// Dimension-free access to the case's walls: their pictures at a frame's offsets.
struct WallSet {
  std::vector<std::string> names;
  std::function<std::vector<WallPicture>(const std::vector<double>&)> pictures;
};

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

// ---- layout ------------------------------------------------------------------------------

constexpr int kHeader = 52, kLegend = 120, kPad = 12;

int even(double v) {
  const int n = std::max(2, static_cast<int>(std::ceil(v)));
  return n + (n % 2);
}

/// The image size and the viewport that fits the world box into it.
Viewport fit(const Box& box, int& width, int& height, bool flip) {
  const double wa = box.hi[0] - box.lo[0], wb = box.hi[1] - box.lo[1];
  if (width <= 0 || height <= 0) {
    const double s = 760 / std::max(wa, wb);
    width = even(2 * kPad + wa * s + kLegend);
    height = even(std::max(kHeader + wb * s + kPad, kHeader + 240.0));
  } else {
    width = even(width), height = even(height);
  }
  const double aw = width - 2 * kPad - kLegend, ah = height - kHeader - kPad;
  if (aw < 16 || ah < 16)
    throw InputError("--size " + std::to_string(width) + "x" + std::to_string(height) +
                     ": too small for the header, legend and margins; at least " + std::to_string(2 * kPad + kLegend + 16) +
                     "x" + std::to_string(kHeader + kPad + 16));
  Viewport v;
  v.x0 = box.lo[0], v.x1 = box.hi[0], v.y0 = box.lo[1], v.y1 = box.hi[1];
  v.scale = std::min(aw / wa, ah / wb);
  v.left = kPad + (aw - wa * v.scale) / 2;
  v.top = kHeader + (ah - wb * v.scale) / 2;
  v.flip = flip;
  return v;
}

// ---- drawing -----------------------------------------------------------------------------

struct Surface {
  cairo_surface_t* s;
  cairo_t* cr;
  Surface(int w, int h) : s(cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h)), cr(cairo_create(s)) {}
  ~Surface() {
    cairo_destroy(cr);
    cairo_surface_destroy(s);
  }
  void save(const std::string& path) const {
    cairo_surface_flush(s);
    if (cairo_surface_write_to_png(s, path.c_str()) != CAIRO_STATUS_SUCCESS)
      throw RunError("cannot write '" + path + "'");
  }
};

void text(cairo_t* cr, double x, double y, const std::string& s, double size = 14, bool right = false) {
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

void path_of(cairo_t* cr, const Viewport& v, const Polyline& pl) {
  for (std::size_t k = 0; k < pl.pts.size(); ++k) {
    const P2 q = v.to_pixel(pl.pts[k][0], pl.pts[k][1]);
    if (k == 0) cairo_move_to(cr, q[0], q[1]);
    else cairo_line_to(cr, q[0], q[1]);
  }
  if (pl.closed) cairo_close_path(cr);
}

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

std::string field_label(const std::string& f) {
  if (f == "speed") return "speed (m/s)";
  if (f == "radius") return "radius (mm)";
  return f;
}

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
  for (int s = 0; s <= 2; ++s)
    text(cr, x + 24, y + h - s * h / 2 + 4, fmt("%.3g", k * (lo + (hi - lo) * s / 2)), 12);
}

/// The text above the scene: time, grains, tray offset; the hole counts.
void draw_header(cairo_t* cr, const FrameData& f, int index, const std::vector<double>& tray_off) {
  set_rgb(cr, kBlack);
  std::string l1 = "t = " + fmt("%.3f", f.time) + " s    frame " + std::to_string(index) + "    " +
                   std::to_string(f.radius.size()) + " grains";
  if (!tray_off.empty()) {
    l1 += "    tray offset (";
    for (std::size_t d = 0; d < tray_off.size(); ++d) l1 += (d ? ", " : "") + fmt("%+.1f", std::abs(tray_off[d]) < 5e-5 ? 0.0 : 1e3 * tray_off[d]);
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

// ---- the frames --------------------------------------------------------------------------

/// Everything fixed for the whole movie.
struct Plan {
  Axes ax;
  WallSet walls;
  int tray = -1;  ///< index of the tray's floor among the walls
  std::vector<std::size_t> frames;  ///< indices into Output::frames
  double lo = 0, hi = 1;            ///< the colour range
  Box box;
};

Plan make_plan(const Output& out, const Options& o) {
  Plan p;
  p.ax = axes_for(out.dim, o.view);
  p.walls = out.dim == 2 ? wall_set<2>(out.cfg, p.ax) : wall_set<3>(out.cfg, p.ax);
  for (std::size_t i = 0; i < p.walls.names.size(); ++i)
    if (p.walls.names[i] == "tray.floor") p.tray = static_cast<int>(i);
  for (std::size_t i = 0; i < out.frames.size(); i += o.every) p.frames.push_back(i);
  double lo = 1e300, hi = -1e300;
  for (std::size_t k = 0; k < p.frames.size(); ++k) {
    const FrameData f = read_frame(*out.h5, out.frames[p.frames[k]], out.dim, o.color_by);
    for (double v : f.field) lo = std::min(lo, v), hi = std::max(hi, v);
    for (const auto& w : p.walls.pictures(f.wall_offset))
      for (const auto& pl : w.lines)
        for (const auto& q : pl.pts) p.box.add(q[0], q[1]);
    if (k == 0)
      for (std::size_t i = 0; i < f.radius.size(); ++i)
        p.box.add(f.pos[i * out.dim + p.ax.a], f.pos[i * out.dim + p.ax.b], f.radius[i]);
  }
  if (lo > hi) lo = 0, hi = 1;
  if (hi - lo < 1e-12 * std::max(1.0, std::abs(hi))) lo -= 0.5 * std::max(std::abs(lo), 1e-9), hi += 0.5 * std::max(std::abs(hi), 1e-9);
  if (categorical(o.color_by)) lo = std::floor(lo + 0.5), hi = std::floor(hi + 0.5);
  p.lo = lo, p.hi = hi;
  if (p.box.empty()) p.box.add(0.5, 0.5, 0.5);
  const double m = 0.04 * std::max({p.box.hi[0] - p.box.lo[0], p.box.hi[1] - p.box.lo[1], 1e-6});
  p.box.add(p.box.lo[0], p.box.lo[1], m);
  p.box.add(p.box.hi[0], p.box.hi[1], m);
  return p;
}

std::string frame_file(const std::string& dir, std::size_t index) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "frame_%06zu.png", index);
  return (fs::path(dir) / "frames" / buf).string();
}

void render_frame(const Output& out, const Plan& p, const Options& o, const Viewport& v, int w, int h, std::size_t index) {
  const FrameData f = read_frame(*out.h5, out.frames[index], out.dim, o.color_by);
  std::vector<Rgb> col(f.field.size());
  for (std::size_t i = 0; i < col.size(); ++i) col[i] = color_of(o.color_by, f.field[i], p.lo, p.hi);
  const auto walls = p.walls.pictures(f.wall_offset);
  Surface s(w, h);
  cairo_t* cr = s.cr;
  set_rgb(cr, kWhite);
  cairo_paint(cr);
  cairo_save(cr);
  cairo_rectangle(cr, v.left, v.top, (v.x1 - v.x0) * v.scale, (v.y1 - v.y0) * v.scale);
  cairo_clip(cr);
  draw_fills(cr, v, walls);
  if (out.dim == 2) draw_disks(cr, v, f, col);
  else draw_balls(cr, v, f, col, p.ax);
  draw_walls(cr, v, walls, out.dim == 2 ? 1.0 : 0.7);
  cairo_restore(cr);
  std::vector<double> tray_off;
  if (p.tray >= 0 && f.wall_offset.size() >= static_cast<std::size_t>((p.tray + 1) * out.dim))
    tray_off.assign(f.wall_offset.begin() + p.tray * out.dim, f.wall_offset.begin() + (p.tray + 1) * out.dim);
  draw_header(cr, f, static_cast<int>(index), tray_off);
  draw_legend(cr, w, o.color_by, p.lo, p.hi);
  s.save(frame_file(out.dir, index));
}

void clear_old_frames(const fs::path& frames) {
  std::error_code ec;
  fs::create_directories(frames, ec);
  if (ec) throw RunError("cannot create '" + frames.string() + "': " + ec.message());
  for (const auto& e : fs::directory_iterator(frames)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("frame_", 0) == 0 && e.path().extension() == ".png") fs::remove(e.path(), ec);
  }
}

// ---- the movie ---------------------------------------------------------------------------

bool on_path(const std::string& exe) {
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "");
  std::string d;
  while (std::getline(ss, d, ':'))
    if (!d.empty() && access((fs::path(d) / exe).c_str(), X_OK) == 0) return true;
  return false;
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

/// DIR/granula.mp4 from the frames, at the simulated speed (1..60 frames per second).
std::string make_movie(const Output& out, const Plan& p, std::ostream& log) {
  double fps = 25;
  if (p.frames.size() > 1) {
    const double t0 = out.h5->attr(out.frames[p.frames[0]], "time");
    const double t1 = out.h5->attr(out.frames[p.frames[1]], "time");
    if (t1 > t0) fps = std::clamp(1 / (t1 - t0), 1.0, 60.0);
  }
  const std::string mp4 = (fs::path(out.dir) / "granula.mp4").string();
  const std::string cmd = "ffmpeg -y -loglevel error -framerate " + fmt("%.3f", fps) + " -pattern_type glob -i " +
                          shell_quote((fs::path(out.dir) / "frames" / "frame_*.png").string()) +
                          " -c:v libx264 -pix_fmt yuv420p -vf 'pad=ceil(iw/2)*2:ceil(ih/2)*2' " + shell_quote(mp4);
  log << "movie: " << cmd << "\n";
  if (std::system(cmd.c_str()) != 0) throw RunError("ffmpeg failed to write '" + mp4 + "'");
  return mp4;
}


// ---- the counter plot --------------------------------------------------------------------

struct Series {
  std::string name;
  Rgb color;
  std::vector<double> x, y;
  double width = 2;
};

/// About five round tick values covering [lo, hi].
std::vector<double> ticks(double lo, double hi) {
  const double raw = (hi - lo) / 5, mag = std::pow(10, std::floor(std::log10(raw))), f = raw / mag;
  const double step = (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * mag;
  std::vector<double> out;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step) out.push_back(std::abs(v) < 1e-12 * step ? 0 : v);
  return out;
}

void range_of(const std::vector<Series>& ss, int axis, double& lo, double& hi) {
  lo = 1e300, hi = -1e300;
  for (const auto& s : ss)
    for (double v : axis == 0 ? s.x : s.y) lo = std::min(lo, v), hi = std::max(hi, v);
  if (lo > hi) lo = 0, hi = 1;
  if (axis == 1) lo = std::min(lo, 0.0), hi = hi + 0.05 * (hi - lo);
  if (hi <= lo) hi = lo + 1;
}

/// One framed panel with axes, ticks, labels, the series and their legend.
void panel(cairo_t* cr, double x, double y, double w, double h, const std::string& title, const std::string& xlabel,
           const std::vector<Series>& ss) {
  double x0, x1, y0, y1;
  range_of(ss, 0, x0, x1);
  range_of(ss, 1, y0, y1);
  auto px = [&](double v) { return x + (v - x0) / (x1 - x0) * w; };
  auto py = [&](double v) { return y + h - (v - y0) / (y1 - y0) * h; };
  set_rgb(cr, kBlack);
  text(cr, x, y - 8, title, 14);
  cairo_set_line_width(cr, 1);
  for (double t : ticks(x0, x1)) {
    set_rgb(cr, {0.9, 0.9, 0.9});
    cairo_move_to(cr, px(t), y), cairo_line_to(cr, px(t), y + h), cairo_stroke(cr);
    set_rgb(cr, kBlack);
    text(cr, px(t) - 10, y + h + 16, fmt("%g", t), 11);
  }
  for (double t : ticks(y0, y1)) {
    set_rgb(cr, {0.9, 0.9, 0.9});
    cairo_move_to(cr, x, py(t)), cairo_line_to(cr, x + w, py(t)), cairo_stroke(cr);
    set_rgb(cr, kBlack);
    text(cr, x - 6, py(t) + 4, fmt("%g", t), 11, true);
  }
  set_rgb(cr, kBlack);
  cairo_rectangle(cr, x, y, w, h), cairo_stroke(cr);
  text(cr, x + w, y + h + 34, xlabel, 12, true);
  cairo_save(cr);
  cairo_rectangle(cr, x, y, w, h), cairo_clip(cr);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  for (const auto& s : ss) {
    cairo_new_path(cr);
    for (std::size_t k = 0; k < s.x.size(); ++k) cairo_line_to(cr, px(s.x[k]), py(s.y[k]));
    set_rgb(cr, s.color);
    cairo_set_line_width(cr, s.width);
    cairo_stroke(cr);
  }
  cairo_restore(cr);
  for (std::size_t k = 0; k < ss.size(); ++k) {  // legend, upper left
    const double ly = y + 16 + 18 * k;
    set_rgb(cr, ss[k].color);
    cairo_set_line_width(cr, ss[k].width);
    cairo_move_to(cr, x + 10, ly - 4), cairo_line_to(cr, x + 34, ly - 4), cairo_stroke(cr);
    set_rgb(cr, kBlack);
    text(cr, x + 40, ly, ss[k].name, 12);
  }
}

/// Times and counts per hole: /counters (end of run) or else the frames' hole_counts.
void read_counters(const Output& out, std::vector<double>& t, std::vector<std::vector<double>>& counts, std::size_t holes) {
  counts.assign(holes, {});
  if (out.h5->exists("/counters/time") && out.h5->exists("/counters/counts")) {
    t = out.h5->doubles("/counters/time");
    int cols = 1;
    const auto c = out.h5->doubles("/counters/counts", &cols);
    if (static_cast<std::size_t>(cols) == holes && c.size() == t.size() * holes) {
      for (std::size_t i = 0; i < t.size(); ++i)
        for (std::size_t h = 0; h < holes; ++h) counts[h].push_back(c[i * holes + h]);
      return;
    }
  }
  t.clear();
  for (const auto& g : out.frames) {
    const auto c = optional(*out.h5, g + "/hole_counts");
    if (c.size() != holes) continue;
    t.push_back(out.h5->attr(g, "time"));
    for (std::size_t h = 0; h < holes; ++h) counts[h].push_back(c[h]);
  }
}

/// Total outflow rate, grains/s, by differences over a window of samples.
Series outflow(const std::vector<double>& t, const std::vector<std::vector<double>>& counts) {
  Series s{"all holes", kBlack, {}, {}, 2};
  const std::size_t n = t.size(), k = std::max<std::size_t>(1, n / 25);
  std::vector<double> total(n, 0);
  for (const auto& c : counts)
    for (std::size_t i = 0; i < n; ++i) total[i] += c[i];
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i >= k ? i - k : 0, b = std::min(n - 1, i + k);
    if (t[b] <= t[a]) continue;
    s.x.push_back(t[i]);
    s.y.push_back((total[b] - total[a]) / (t[b] - t[a]));
  }
  return s;
}

void plot_counters(cairo_t* cr, const Output& out, std::size_t holes, int w, int h) {
  std::vector<double> t;
  std::vector<std::vector<double>> counts;
  read_counters(out, t, counts, holes);
  if (t.empty()) throw InputError("'" + out.dir + "/granula.h5' holds no hole counters");
  std::vector<Series> per_hole;
  for (std::size_t k = 0; k < holes; ++k) per_hole.push_back({"hole " + std::to_string(k + 1), category(k), t, counts[k]});
  const double pw = w - 110, ph = (h - 150) / 2.0;
  panel(cr, 80, 40, pw, ph, "grains counted per hole", "time (s)", per_hole);
  panel(cr, 80, 40 + ph + 70, pw, ph, "outflow rate (grains/s)", "time (s)", {outflow(t, counts)});
}

/// Kinetic energy per frame from the velocities and the case's density.
void plot_energy(cairo_t* cr, const Output& out, int w, int h, std::ostream& log) {
  const auto& mats = out.cfg.materials;
  const double rho = mats.empty() ? 1000 : mats.front().density;
  if (mats.size() > 1) log << "plot: the masses use the first material's density (" << rho << " kg/m^3)\n";
  const double j = out.dim == 2 ? 0.5 : 0.4;  // moment of inertia factor: disk, ball
  Series trans{"translational", category(0), {}, {}}, total{"translational + rotational", kBlack, {}, {}};
  for (const auto& g : out.frames) {
    const FrameData f = read_frame(*out.h5, g, out.dim, "");
    const auto w_ang = out.h5->doubles(g + "/angular_velocity");
    const std::size_t wc = out.dim == 2 ? 1 : 3;
    double et = 0, er = 0;
    for (std::size_t i = 0; i < f.radius.size(); ++i) {
      const double m = rho * grain_volume(out.dim, f.radius[i], out.cfg.disk_thickness);
      double v2 = 0, w2 = 0;
      for (int d = 0; d < out.dim; ++d) v2 += f.vel[i * out.dim + d] * f.vel[i * out.dim + d];
      for (std::size_t d = 0; d < wc && w_ang.size() == f.radius.size() * wc; ++d) w2 += w_ang[i * wc + d] * w_ang[i * wc + d];
      et += 0.5 * m * v2;
      er += 0.5 * j * m * f.radius[i] * f.radius[i] * w2;
    }
    trans.x.push_back(f.time), trans.y.push_back(et);
    total.x.push_back(f.time), total.y.push_back(et + er);
  }
  panel(cr, 80, 40, w - 110, h - 100, "kinetic energy (J) — the case has no holes", "time (s)", {trans, total});
}

}  // namespace

// ---- colour maps -------------------------------------------------------------------------

Rgb viridis(double t) {
  // Viridis sampled at 11 points (matplotlib), interpolated linearly.
  static const Rgb k[] = {{0.267, 0.005, 0.329}, {0.283, 0.141, 0.458}, {0.254, 0.265, 0.530},
                          {0.207, 0.372, 0.553}, {0.164, 0.471, 0.558}, {0.128, 0.567, 0.551},
                          {0.135, 0.659, 0.518}, {0.267, 0.749, 0.441}, {0.478, 0.821, 0.318},
                          {0.741, 0.873, 0.150}, {0.993, 0.906, 0.144}};
  constexpr int n = sizeof k / sizeof k[0] - 1;
  if (!(t > 0)) t = 0;  // NaN too
  t = std::min(t, 1.0) * n;
  const int i = std::min(static_cast<int>(t), n - 1);
  return mix(k[i], k[i + 1], t - i);
}

Rgb category(long long k) {
  static const Rgb c[] = {{0.122, 0.467, 0.706}, {1.000, 0.498, 0.055}, {0.173, 0.627, 0.173},
                          {0.839, 0.153, 0.157}, {0.580, 0.404, 0.741}, {0.549, 0.337, 0.294},
                          {0.890, 0.467, 0.761}, {0.498, 0.498, 0.498}, {0.737, 0.741, 0.133},
                          {0.090, 0.745, 0.812}};
  return c[((k % 10) + 10) % 10];
}

std::pair<int, int> parse_size(const std::string& s) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X') || w < 64 || h < 64 ||
      w > 16384 || h > 16384)
    throw InputError("--size '" + s + "': expected WIDTHxHEIGHT in pixels, e.g. 1280x720 (64 to 16384 each)");
  return {w, h};
}

// ---- render ------------------------------------------------------------------------------

RenderSummary render_dir(const std::string& dir, const Options& o, std::ostream& log) {
  if (o.color_by != "speed" && o.color_by != "radius" && o.color_by != "clump" && o.color_by != "rank")
    throw InputError("--color-by '" + o.color_by + "': unknown colour field (choose speed, radius, clump or rank)");
  if (o.view != "side" && o.view != "top") throw InputError("--view '" + o.view + "': choose side or top");
  if (o.every < 1) throw InputError("--every must be at least 1");
  const Output out = open_output(dir);
  const Plan p = make_plan(out, o);
  RenderSummary sum;
  sum.frames_in_file = static_cast<int>(out.frames.size());
  sum.width = o.width, sum.height = o.height;
  sum.view = fit(p.box, sum.width, sum.height, p.ax.b != 2);
  sum.field_min = p.lo, sum.field_max = p.hi;
  clear_old_frames(fs::path(out.dir) / "frames");
  for (std::size_t index : p.frames) {
    render_frame(out, p, o, sum.view, sum.width, sum.height, index);
    ++sum.frames_written;
  }
  log << "render: " << sum.frames_written << " of " << sum.frames_in_file << " frames (" << sum.width << "x"
      << sum.height << ") in " << (fs::path(out.dir) / "frames").string() << "/\n";
  if (!o.movie) return sum;
  if (!on_path("ffmpeg")) {
    sum.ffmpeg_missing = true;
    log << "render: --movie: ffmpeg is not on PATH, no movie made (the frames are written; install ffmpeg, e.g. "
           "apt-get install ffmpeg, and run again)\n";
    return sum;
  }
  sum.movie = make_movie(out, p, log);
  log << "render: movie " << sum.movie << "\n";
  return sum;
}

// ---- plot --------------------------------------------------------------------------------

std::string plot_dir(const std::string& dir, std::ostream& log) {
  const Output out = open_output(dir);
  std::size_t holes = 0;
  if (!out.cfg.trays.empty()) holes = out.cfg.trays.front().holes.size();
  const int w = 900, h = holes ? 700 : 500;
  Surface s(w, h);
  set_rgb(s.cr, kWhite);
  cairo_paint(s.cr);
  if (holes) plot_counters(s.cr, out, holes, w, h);
  else plot_energy(s.cr, out, w, h, log);
  const std::string png = (fs::path(out.dir) / "counters.png").string();
  s.save(png);
  log << "plot: " << png << (holes ? " (hole counters and outflow rate)" : " (kinetic energy: no holes in the case)") << "\n";
  return png;
}

}  // namespace granula::render
