// Internal to the render module: what the frames and the movie (render.cpp), the scene and
// its drawing (draw.cpp) and the counter plot (plot.cpp) share.
#pragma once
#include <cairo.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"
#include "granula/io/h5_reader.hpp"
#include "granula/render/render.hpp"

namespace granula::render::detail {

using io::H5In;

namespace fs = std::filesystem;
using P2 = std::array<double, 2>;
constexpr double kPi = 3.14159265358979323846;

// One number in a printf format (every caller passes a literal with one double conversion).
std::string fmt(const char* f, double v);

// ---- reading (render.cpp) ----------------------------------------------------------------

/// The output directory: its file, its case and its frames.
struct Output {
  std::string dir;
  std::unique_ptr<H5In> h5;
  int dim = 2;
  io::CaseConfig cfg;
  std::vector<std::string> frames;  ///< group paths "/frames/NNNNNN"
};

Output open_output(const std::string& arg);

/// One frame as read: D components per row.
struct FrameData {
  double time = 0;
  std::vector<double> radius, pos, vel, field, wall_offset, hole_counts;
  std::vector<double> contact_ends, normal_force;  ///< Options::contacts: 2 ends a contact, |F_n|
};

std::vector<double> optional(const H5In& h, const std::string& p);
FrameData read_frame(const H5In& h, const std::string& g, int dim, const std::string& color_by,
                     bool contacts = false);

// ---- colours (render.cpp) ----------------------------------------------------------------

Rgb mix(Rgb a, Rgb b, double t);
const Rgb kWhite{1, 1, 1}, kBlack{0, 0, 0}, kWall{0.25, 0.25, 0.3};

bool categorical(const std::string& f);
void set_rgb(cairo_t* cr, Rgb c, double alpha = 1);

// ---- scene geometry (draw.cpp) -----------------------------------------------------------

/// Which world axes are drawn (a to the right, b up or down) and which one is depth.
struct Axes {
  int a = 0, b = 1, depth = -1;
};

Axes axes_for(int dim, const std::string& view);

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

// ---- the walls of a case, moved per frame (draw.cpp) -------------------------------------

/// Dimension-free access to the case's walls: their pictures at a frame's offsets.
struct WallSet {
  std::vector<std::string> names;
  std::function<std::vector<WallPicture>(const std::vector<double>&)> pictures;
};

/// Instantiated for D = 2 and 3.
template <int D>
WallSet wall_set(const io::CaseConfig& cfg, Axes ax);

// ---- layout ------------------------------------------------------------------------------

constexpr int kHeader = 52, kLegend = 120, kPad = 12;

// ---- drawing (draw.cpp) ------------------------------------------------------------------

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

void text(cairo_t* cr, double x, double y, const std::string& s, double size = 14, bool right = false);
void draw_fills(cairo_t* cr, const Viewport& v, const std::vector<WallPicture>& ws);
void draw_walls(cairo_t* cr, const Viewport& v, const std::vector<WallPicture>& ws, double alpha);
void draw_disks(cairo_t* cr, const Viewport& v, const FrameData& f, const std::vector<Rgb>& col);
void draw_balls(cairo_t* cr, const Viewport& v, const FrameData& f, const std::vector<Rgb>& col, Axes ax);
/// The frame's contacts (FrameData::contact_ends) as lines over the grains.
void draw_contacts(cairo_t* cr, const Viewport& v, const FrameData& f, int dim, Axes ax);
void draw_legend(cairo_t* cr, int width, const std::string& field, double lo, double hi);
void draw_header(cairo_t* cr, const FrameData& f, int index, const std::vector<double>& tray_off);

}  // namespace granula::render::detail
