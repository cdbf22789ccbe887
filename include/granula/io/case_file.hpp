// granula::io — case files: TOML, SI units, one schema (cases/all_options.toml lists every
// key with its default and unit). Parsing is strict: an unknown key, a wrong type, a missing
// required key or an impossible value is an InputError naming the key, the file and the line.
// The result is dimension-agnostic; sim/builder turns it into a run. Depends on: core, particles.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "granula/contact/force_loop.hpp"
#include "granula/particles/material.hpp"

namespace granula::io {

using Vector = std::vector<double>;  ///< a D-vector from the case file

/// Where a table came from, for errors raised after parsing (geometry checks).
struct Origin {
  std::string file;
  int line = 0;
  std::string key;  ///< e.g. "particles[2]"
};

struct MotionCfg {
  std::string type = "static";  ///< static | harmonic | linear
  Vector axis;                  ///< harmonic: direction
  double amplitude = 0;         ///< m
  double frequency = 0;         ///< Hz
  double phase = 0;             ///< rad
  Vector velocity;              ///< linear: m/s
};

struct HoleCfg {
  std::string shape = "slot";  ///< 2D: gap; 3D: slot | circle
  Vector center;               ///< position on the floor (full D-vector)
  double width = 0;            ///< gap / slot width along the floor's first axis, m
  double length = 0;           ///< slot length along the second axis (3D), m
  double diameter = 0;         ///< circle
  Origin origin;
};

struct WallCfg {
  std::string type;    ///< plane | line | segment | rectangle | box | floor
  std::string name;
  Vector point, normal;     ///< plane / line
  Vector a, b;              ///< segment
  Vector center, u, v;      ///< rectangle / floor: centre and half-edge vectors
  Vector min, max;          ///< box
  std::vector<std::string> open;  ///< box: faces left open, e.g. "+y"
  std::vector<HoleCfg> holes;     ///< floor
  std::string material;           ///< default: the first material
  MotionCfg motion;
  Origin origin;
};

struct SizeCfg {
  std::string distribution = "mono";  ///< mono | uniform | normal | discrete
  double radius = 0;                  ///< mono
  double min = 0, max = 0;            ///< uniform; truncation of normal
  double mean = 0, sigma = 0;         ///< normal
  Vector radii, fractions;            ///< discrete
};

struct BlockCfg {
  std::string generator = "list";  ///< list | lattice | random
  std::string material;
  long long count = 0;
  Vector region_min, region_max;
  SizeCfg size;
  double jitter = 0;     ///< lattice: random displacement as a fraction of the gap
  double spacing = 0;    ///< lattice: centre distance (default: largest diameter * 1.05)
  std::vector<Vector> positions, velocities, angular_velocities;  ///< list
  Vector radii;          ///< list: one per position (or size.radius for all)
  Vector velocity;       ///< initial velocity for all (default zero)
  Origin origin;
};

struct OutputCfg {
  double every = 0.01;  ///< s of simulated time between frames (0: first and last only)
  bool progress = true;
};

struct CaseConfig {
  std::string file;  ///< path (or "<built-in>")
  std::string text;  ///< the TOML text as read
  int dimension = 3;
  double dt = 0;
  double duration = 0;
  std::string integrator = "rk2";
  std::uint64_t seed = 1;
  double skin = -1;       ///< m; <0: automatic
  Vector gravity;         ///< default (0, -9.81[, 0])
  double disk_thickness = 0;  ///< 2D: thickness of a disk for its mass; 0: as thick as wide
  Vector domain_min, domain_max;  ///< a grain outside this box is an error (default: none)
  contact::ContactOptions contact;
  std::vector<particles::Material> materials;
  std::vector<Origin> material_origin;
  std::vector<WallCfg> walls;
  std::vector<BlockCfg> blocks;
  OutputCfg output;

  int material_index(const std::string& name, const Origin& where, const std::string& key) const;
};

CaseConfig parse_case_file(const std::string& path);
CaseConfig parse_case_string(const std::string& text, const std::string& name);

/// The built-in default case (what `granula run` runs without a case file).
const std::string& default_case_text();

}  // namespace granula::io
