// granula::io — case files: TOML, SI units, one schema (cases/all_options.toml lists every
// key with its default and unit). Parsing is strict: an unknown key, a wrong type, a missing
// required key or an impossible value is an InputError naming the key, the file and the line.
// The result is dimension-agnostic; sim/builder turns it into a run. Depends on: core, particles.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "granula/contact/force_loop.hpp"
#include "granula/geometry/mesh.hpp"
#include "granula/particles/material.hpp"

namespace granula::io {

using Vector = std::vector<double>;  ///< a D-vector from the case file

/// The most steps a fixed-step run may take (duration / dt, or --until / dt): 1e12 steps are
/// 11.6 days at 10^6 steps/s, beyond any DEM run of one case; more is a mistyped dt.
inline constexpr double kMaxSteps = 1e12;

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
  /// [motion.rotation] (walls): none | constant | harmonic, about `axis` (3D) through `center`
  /// (which moves with the translation above), composed with it.
  std::string rotation = "none";
  Vector center;
  Vector rot_axis;           ///< 3D: the axis (2D: z)
  double omega = 0;          ///< constant: rad/s
  double rot_amplitude = 0;  ///< harmonic: rad
  double rot_frequency = 0;  ///< harmonic: Hz
  double rot_phase = 0;      ///< rad (constant: the angle at t = 0)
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
  std::string type;  ///< plane | line | segment | rectangle | box | floor | mesh
  std::string name;
  Vector point, normal;                           ///< plane / line
  Vector a, b;                                    ///< segment
  Vector center, u, v;                            ///< rectangle / floor: centre and half-edge vectors
  Vector min, max;                                ///< box
  std::vector<std::string> open;                  ///< box: faces left open, e.g. "+y"
  std::vector<HoleCfg> holes;                     ///< floor
  bool count = false;                             ///< floor: its holes count (and remove) the grains, as the tray's
  std::string file;                               ///< mesh: the STL / OBJ file (resolved against the case's directory)
  double scale = 1;                               ///< mesh: placement at load (geometry::MeshPlacement)
  Vector translate, rotate;                       ///< mesh: m; degrees about x, then y, then z
  std::shared_ptr<const geometry::TriMesh> mesh;  ///< mesh: loaded and checked while parsing
  std::string material;                           ///< default: the first material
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
  std::string generator = "list";  ///< list | lattice | random | file
  std::string material;
  long long count = 0;
  Vector region_min, region_max;
  SizeCfg size;
  double jitter = 0;             ///< lattice: random displacement as a fraction of the gap
  double spacing = 0;            ///< lattice: centre distance (default: largest diameter * 1.025)
  std::vector<double> spacings;  ///< lattice: one centre distance per axis instead (or empty)
  /// lattice: the centre distance along axis d (spacings, else spacing; 0: the default).
  double spacing_along(int d) const { return d < static_cast<int>(spacings.size()) ? spacings[d] : spacing; }
  std::vector<Vector> positions, velocities, angular_velocities;  ///< list
  /// file: the grain file (resolved against the case file's directory) and its grains, flat:
  /// D (positions, velocities) and 1 or 3 (spins) numbers a grain, velocities and spins
  /// empty where the file has none (8 bytes a number, not a vector each).
  std::string file;
  std::vector<double> file_x, file_v, file_w;
  long long frame = -1;       ///< file: the frame of a granula output (-1: the last)
  int frame_line = 0;         ///< its line (the block's where it is not given)
  Vector radii;               ///< list: one per position (or size.radius for all)
  Vector velocity;            ///< initial velocity for all (default zero)
  std::string clump;          ///< lattice / random: place clumps of this [[clump]] template
  double clump_fraction = 1;  ///< share of the sites that get a clump (the rest: single balls)
  /// Fixed grains (sim/fixed.hpp): `fixed = true` (held: motion static) or a
  /// [particles.motion] table (the walls' grammar); the block's grains follow `motion` rigidly.
  bool fixed = false;
  MotionCfg motion;
  Origin origin;
  Origin region_origin;  ///< lattice / random: the 'region' table (placement errors name its line)
  /// lattice / random: the grains only inside these walls (closed meshes; 3D), at a radius or
  /// more from their surfaces: `inside = "bin"` or a list (inside every one).
  std::vector<std::string> inside;
  Origin inside_origin;  ///< the 'inside' key's line
};

/// A rigid clump template ([[clump]], clumps/clumps.hpp): members as offsets and radii
/// (from 'members', or the shortcuts 'dipole' and 'chain'), in the clump's own frame.
struct ClumpCfg {
  std::string name;
  std::string material;
  std::vector<Vector> offsets;
  Vector radii;
  double mass = 0;          ///< explicit mass, kg (0: from the volume and the density)
  Vector inertia;           ///< explicit principal moments, kg m^2 (2D: one, 3D: three)
  double tolerance = 1e-4;  ///< relative tolerance of the volume integral (overlapping members)
  Origin origin;
};

/// The paper's tray: a floor with holes and side walls (3D: also front and back), all moving
/// with one motion law. Grains that fall through a hole are counted for it.
struct TrayHoleCfg {
  std::string shape = "slot";  ///< 2D: a gap; 3D: slot | circle
  double x = 0;                ///< centre along the tray from its left end, m
  double z = -1;               ///< 3D: centre across the tray from its front (default: middle)
  double width = 0;            ///< along x, m
  double length = 0;           ///< 3D slot: along z, m (default: 3/4 of the depth)
  double diameter = 0;         ///< 3D circle, m
  Origin origin;
};

struct TrayCfg {
  Vector origin;      ///< the floor's left (-x, -z) corner at rest
  double length = 0;  ///< inner length along x, m
  double height = 0;  ///< side wall height, m
  double depth = 0;   ///< 3D: inner depth along z, m
  std::vector<TrayHoleCfg> holes;
  MotionCfg motion;
  std::string material;
  bool keep_counted = false;  ///< keep counted grains below the floor instead of removing them
  Origin origin_of;
  int origin_line = 0;  ///< the line of the 'origin' key (or of [tray] without one)
};

/// A hopper above the tray: 2D two inclined walls and one or more outlets (dividers between
/// outlets); 3D a pyramid (rectangular outlet) or a cone (round outlet).
struct HopperOutletCfg {
  double x = 0;      ///< 2D: outlet centre, m
  double width = 0;  ///< 2D: outlet width, m
  Origin origin;
};

struct HopperCfg {
  std::string shape;                         ///< wedge (2D) | pyramid | cone (3D)
  double outlet_y = 0;                       ///< height of the outlet, m
  double top_y = 0;                          ///< height of the top rim, m
  double top_min = 0, top_max = 0;           ///< 2D: x extent of the top rim
  std::vector<HopperOutletCfg> outlets;      ///< 2D
  double divider_y = -1;                     ///< 2D: apex height of the dividers between outlets (default top_y)
  Vector center;                             ///< 3D: (x, z) of the axis
  Vector top_half, outlet_half;              ///< 3D pyramid: half sizes (x, z) at the top and at the outlet
  double top_radius = 0, outlet_radius = 0;  ///< 3D cone
  bool moves_with_tray = false;
  std::string material;
  Origin origin;
  /// The lines of the keys that place it (outlet_y, top_y, top, center), for messages; a key
  /// not listed: the table's line.
  std::vector<std::pair<std::string, int>> key_lines;
  int line_of(const std::string& key) const {
    for (const auto& [k, l] : key_lines)
      if (k == key) return l;
    return origin.line;
  }
};

/// Inserts grains at a rate into a region, without overlaps, deterministically from the seed.
struct FeederCfg {
  Vector region_min, region_max;
  double rate = 0;                 ///< grains per second
  double interval = 0.01;          ///< s between insertion batches
  double start = 0, stop = 1e300;  ///< s
  long long total = -1;            ///< at most this many grains (-1: no limit)
  std::string material;
  SizeCfg size;
  std::string clump;  ///< a [[clump]] name: the feeder inserts these clumps (random orientations)
  Vector velocity;
  Origin origin;
  Origin region_origin;  ///< the 'region' table (placement errors name its line)
  std::vector<std::string> inside;  ///< grains only inside these closed meshes (3D; see BlockCfg)
  Origin inside_origin;
};

/// [departures]: where a case departs from the paper's model by choice, each with its evidence
/// (a reference, printed in the run's summary and by `check`). Empty: not declared.
struct DeparturesCfg {
  std::string dashpot;        ///< a normal dashpot (damping_ratio > 0), which the paper's contacts lack
  std::string soft_contacts;  ///< overlaps beyond the shell accepted: the soft-contact regime
};

struct OutputCfg {
  double every = 0.01;  ///< s of simulated time between frames (0: first and last only)
  bool progress = true;
  /// Extra per-grain datasets of each frame: "force", "torque", "contact_count", "stress"
  /// (the contact force and torque, the number of contacts, the contact virial over the
  /// grain's volume).
  std::vector<std::string> fields;
  long long contacts_every = 0;  ///< the contact table in every K-th frame (contacts = true: 1; 0: none)
  double series_every = -1;      ///< s between DIR/series.csv rows (< 0: every frame; 0: none)
  bool walls = true;             ///< DIR/walls.csv: each wall's force and torque at each frame
  bool energy = false;           ///< the energy balance in series.csv (an observation every step)
  bool stress_region = false;    ///< series.csv: the bulk stress of the box [region_lo, region_hi]
  std::vector<double> region_lo, region_hi;
  int floor_cells = 40;  ///< each floor's pressure map in the frames: cells along u (3D: u and v); 0: none
  /// 3D mesh walls in each frame (/frames/NNNNNN/mesh_K: triangles, per-triangle pressure;
  /// mesh_K_vertices: the vertices where the wall is then) and DIR/meshes.xdmf for ParaView.
  bool meshes = true;
  /// When granula.h5 is flushed and granula.xdmf brought up to date: "checkpoint" (at each
  /// checkpoint, after the first frame and at the end) or "frame" (after every frame).
  std::string flush = "checkpoint";
};

struct CheckpointCfg {
  double every = 0;       ///< s of simulated time between checkpoints (0: none on schedule)
  double wall_every = 0;  ///< s of wall-clock time between checkpoints (0: none)
  bool enabled() const { return every > 0 || wall_every > 0; }
};

struct CaseConfig {
  std::string file;  ///< path (or "<built-in>")
  std::string text;  ///< the TOML text as read
  int dimension = 3;
  double dt = 0;
  int dt_line = 0;  ///< the line of [simulation] dt (granula check's messages)
  double duration = 0;
  std::string integrator = "rk2";
  std::string decomposition = "slabs";  ///< on several MPI ranks: slabs | metis
  double tolerance = 1e-4;              ///< rk2_adaptive: atol = rtol of the error estimate
  double dt_min = 0, dt_max = 0;        ///< rk2_adaptive: step bounds, s (0: none)
  std::uint64_t seed = 1;
  double skin = -1;               ///< m; <0: automatic
  Vector gravity;                 ///< default (0, -9.81[, 0])
  double disk_thickness = 0;      ///< 2D: thickness of a disk for its mass; 0: as thick as wide
  Vector domain_min, domain_max;  ///< a grain outside this box is an error (default: none)
  std::vector<int> periodic;      ///< periodic axes of the domain box (0 x, 1 y, 2 z), ascending
  int periodic_line = 0;          ///< the line of [simulation] periodic (messages)
  contact::ContactOptions contact;
  std::vector<particles::Material> materials;
  std::vector<Origin> material_origin;
  /// [[pair]]: a pair of materials' own friction and damping ratio (negative: the materials'
  /// means), by material index.
  struct PairCfg {
    int a = 0, b = 0;
    double friction = -1, damping_ratio = -1;
    Origin origin;
  };
  std::vector<PairCfg> pairs;
  /// Each material's lines of density and of stiffness (or youngs_modulus): messages on them.
  struct MaterialLines {
    int density = 0, stiffness = 0;
  };
  std::vector<MaterialLines> material_lines;
  std::vector<WallCfg> walls;
  std::vector<ClumpCfg> clumps;
  std::vector<BlockCfg> blocks;
  std::vector<TrayCfg> trays;  ///< at most one
  std::vector<HopperCfg> hoppers;
  std::vector<FeederCfg> feeders;
  OutputCfg output;
  DeparturesCfg departures;
  CheckpointCfg checkpoint;
  double max_overlap = 0.5;  ///< blow-up guard: overlap / smaller radius that stops the run
  double max_speed = 0;      ///< blow-up guard: m/s (0: derived from the case)

  int material_index(const std::string& name, const Origin& where, const std::string& key) const;
  /// Index of the [[clump]] named `name` (= its template index in the run), -1 for "".
  int clump_index(const std::string& name) const {
    for (std::size_t k = 0; k < clumps.size(); ++k)
      if (clumps[k].name == name) return static_cast<int>(k);
    return -1;
  }
};

CaseConfig parse_case_file(const std::string& path);
/// grains = false: the blocks' grain files are not read (their blocks hold no grains): the
/// case of a checkpoint, whose grains come from the checkpoint, or of an output being drawn.
CaseConfig parse_case_string(const std::string& text, const std::string& name, bool grains = true);

/// A [[particles]] block's grain file (generator = "file", src/grain_file.cpp): CSV or HDF5
/// into b.positions, radii, velocities, angular_velocities. Errors name the data file and its
/// line, or the block's key and the case file's line.
void read_grain_file(const std::string& path, int dim, long long frame, BlockCfg& b);

/// The case's [output] as TOML with every key resolved (the defaults filled in), for the
/// attribute "resolved_output" of granula.h5's /case (src/io/case_output.cpp).
std::string resolved_output_toml(const CaseConfig& c);

/// The built-in default case (what `granula run` runs without a case file).
const std::string& default_case_text();

}  // namespace granula::io
