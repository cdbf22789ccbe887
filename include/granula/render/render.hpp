// granula::render — pictures of an output directory: PNG frames of DIR/granula.h5 (2D disks,
// 3D shaded balls seen from the side or from above, walls rebuilt from the stored case text),
// an optional MP4 movie through ffmpeg, and the plot of the hole counters. Serial; reads the
// file with the default (non-MPI) HDF5 driver. Bad input (missing or unreadable file, no
// frames, unknown colour field) throws InputError. Depends on: io, sim (and Cairo, HDF5).
#pragma once
#include <array>
#include <ostream>
#include <string>
#include <utility>

namespace granula::render {

struct Options {
  int every = 1;                   ///< render every K-th frame
  std::string color_by = "speed";  ///< speed | radius | clump | rank
  int width = 0, height = 0;       ///< image size in pixels (0: automatic); rounded up to even
  std::string view = "side";       ///< 3D: side (x-y) | top (x-z); 2D: ignored
  bool movie = false;              ///< also run ffmpeg to make DIR/granula.mp4
  /// Draw each frame's contacts (a case with [output] contacts) over the grains: a line between
  /// the centres (a wall contact: to the contact point), its width and darkness growing with
  /// the normal force (the largest of the frame: 0.8 of the mean grain diameter).
  bool contacts = false;
};

/// Maps the world box [x0, x1] x [y0, y1] (the two drawn axes) onto pixels, y up (side)
/// or the second axis down (top view).
struct Viewport {
  double x0 = 0, y0 = 0, x1 = 1, y1 = 1;  ///< world box
  double scale = 1;                       ///< pixels per metre
  double left = 0, top = 0;               ///< pixel position of the box's upper-left corner
  bool flip = true;                       ///< second axis points up on the screen
  std::array<double, 2> to_pixel(double a, double b) const {
    return {left + (a - x0) * scale, flip ? top + (y1 - b) * scale : top + (b - y0) * scale};
  }
};

struct RenderSummary {
  int frames_in_file = 0;
  int frames_written = 0;
  int width = 0, height = 0;
  Viewport view;
  double field_min = 0, field_max = 0;  ///< the colour legend's range
  std::string movie;                    ///< path of the movie ("" when none was made)
  bool ffmpeg_missing = false;          ///< --movie asked for but no ffmpeg on PATH
};

struct Rgb {
  double r = 0, g = 0, b = 0;
};

/// Viridis at t in [0, 1] (clamped).
Rgb viridis(double t);
/// The categorical palette (tab10), cycling.
Rgb category(long long k);

/// "WIDTHxHEIGHT" (pixels) for --size; InputError when malformed.
std::pair<int, int> parse_size(const std::string& s);

/// Renders DIR/granula.h5 into DIR/frames/frame_NNNNNN.png (NNNNNN: the frame's index in
/// the file); with o.movie also DIR/granula.mp4. Progress and notes go to log.
RenderSummary render_dir(const std::string& dir, const Options& o, std::ostream& log);

/// Writes DIR/counters.png: grains counted per hole against time and the total outflow
/// rate; a case without holes gets the kinetic energy per frame instead. Returns the path.
std::string plot_dir(const std::string& dir, std::ostream& log);

}  // namespace granula::render
