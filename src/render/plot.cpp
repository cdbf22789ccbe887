// granula::render — the counter plot (DIR/counters.png): grains counted per hole and the
// total outflow rate against time, or the kinetic energy per frame for a case without holes.
#include "granula/render/render.hpp"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/core/types.hpp"
#include "render_internal.hpp"

namespace granula::render {

using namespace detail;  // the module's internals (render_internal.hpp)

namespace {

// ---- the counter plot --------------------------------------------------------------------

struct Series {
  std::string name;
  Rgb color;
  std::vector<double> x, y;
  double width = 2;
  std::vector<double> dash = {};  ///< cairo's dash pattern (empty: solid)
};

/// Series k's dash pattern: solid, dashed, dotted, dash-dot, ... (lines that coincide, such as
/// two holes' equal counts, stay both visible).
std::vector<double> dash_of(std::size_t k) {
  switch (k % 4) {
    case 1:
      return {9, 5};
    case 2:
      return {2, 4};
    case 3:
      return {9, 4, 2, 4};
    default:
      return {};
  }
}

/// About five round tick values covering [lo, hi].
std::vector<double> ticks(double lo, double hi) {
  const double raw = (hi - lo) / 5, mag = std::pow(10, std::floor(std::log10(raw))), f = raw / mag;
  const double step = (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * mag;
  std::vector<double> out;
  for (double v = std::ceil(lo / step) * step; v <= hi + 1e-9 * step; v += step)
    out.push_back(std::abs(v) < 1e-12 * step ? 0 : v);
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
    cairo_set_dash(cr, s.dash.data(), static_cast<int>(s.dash.size()), 0);
    cairo_stroke(cr);
  }
  cairo_set_dash(cr, nullptr, 0, 0);
  cairo_restore(cr);
  for (std::size_t k = 0; k < ss.size(); ++k) {  // legend, upper left
    const double ly = y + 16 + 18 * k;
    set_rgb(cr, ss[k].color);
    cairo_set_line_width(cr, ss[k].width);
    cairo_set_dash(cr, ss[k].dash.data(), static_cast<int>(ss[k].dash.size()), 0);
    cairo_move_to(cr, x + 10, ly - 4), cairo_line_to(cr, x + 34, ly - 4), cairo_stroke(cr);
    cairo_set_dash(cr, nullptr, 0, 0);
    set_rgb(cr, kBlack);
    text(cr, x + 40, ly, ss[k].name, 12);
  }
}

/// Times and counts per hole: /counters (end of run) or else the frames' hole_counts.
void read_counters(const Output& out, std::vector<double>& t, std::vector<std::vector<double>>& counts,
                   std::size_t holes) {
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
  for (std::size_t k = 0; k < holes; ++k)
    per_hole.push_back({"hole " + std::to_string(k + 1), category(k), t, counts[k], 2, dash_of(k)});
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
      for (std::size_t d = 0; d < wc && w_ang.size() == f.radius.size() * wc; ++d)
        w2 += w_ang[i * wc + d] * w_ang[i * wc + d];
      et += 0.5 * m * v2;
      er += 0.5 * j * m * f.radius[i] * f.radius[i] * w2;
    }
    trans.x.push_back(f.time), trans.y.push_back(et);
    total.x.push_back(f.time), total.y.push_back(et + er);
  }
  panel(cr, 80, 40, w - 110, h - 100, "kinetic energy (J) — the case has no holes", "time (s)", {trans, total});
}

}  // namespace

// ---- plot --------------------------------------------------------------------------------

std::string plot_dir(const std::string& dir, std::ostream& log) {
  const Output out = open_output(dir);
  std::size_t holes = 0;
  if (!out.cfg.trays.empty()) holes = out.cfg.trays.front().holes.size();
  const int w = 900, h = holes ? 700 : 500;
  Surface s(w, h);
  set_rgb(s.cr, kWhite);
  cairo_paint(s.cr);
  if (holes)
    plot_counters(s.cr, out, holes, w, h);
  else
    plot_energy(s.cr, out, w, h, log);
  const std::string png = (fs::path(out.dir) / "counters.png").string();
  s.save(png);
  log << "plot: " << png << (holes ? " (hole counters and outflow rate)" : " (kinetic energy: no holes in the case)")
      << "\n";
  return png;
}

}  // namespace granula::render
