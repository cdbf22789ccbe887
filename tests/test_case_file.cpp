// The case-file schema: the two reference cases (cases/all_options*.toml) parse to what they
// say and build, and every broken case of tests/bad_cases/ is rejected with an InputError that
// names the key and the line its first comment line announces.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"

namespace {

namespace fs = std::filesystem;
using granula::InputError;
using granula::io::CaseConfig;
using granula::io::Vector;

const std::string kSource = GRANULA_SOURCE_DIR;

/// Builds the simulation (walls, grains, set-up checks); returns {grains, walls}.
void expect_vec(const Vector& got, const Vector& want, const char* what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_DOUBLE_EQ(got[i], want[i]) << what << "[" << i << "]";
}

struct Built {
  long long grains;
  std::size_t walls;
  std::size_t bodies;  ///< rigid clumps
  std::vector<double> template_mass;
};

template <int D>
Built build_dim(const CaseConfig& c) {
  auto sim = granula::sim::build_simulation<D>(c);
  Built b{sim->global_count(), sim->walls().size(), 0, {}};
  if (const auto* cl = sim->clumps()) {
    b.bodies = cl->bodies.size();
    for (const auto& t : cl->templates) b.template_mass.push_back(t.mass);
  }
  return b;
}

Built build(const CaseConfig& c) { return c.dimension == 2 ? build_dim<2>(c) : build_dim<3>(c); }

/// The clump part of both references: templates "tri" (members), "dip" (dipole, explicit mass
/// and inertia), "rod" (chain); a random block of dipoles mixed with balls (fraction 0.5, 6
/// sites), a lattice block of 4 "tri", a random block of 3 "rod".
void expect_reference_clumps(const CaseConfig& c, int D, std::size_t first_block) {
  ASSERT_EQ(c.clumps.size(), 3u);
  const auto& tri = c.clumps[0];
  EXPECT_EQ(tri.name, "tri");
  ASSERT_EQ(tri.offsets.size(), 3u);
  expect_vec(tri.offsets[1], D == 3 ? Vector{0.006, 0.0, 0.0} : Vector{0.006, 0.0}, "tri.offsets[1]");
  expect_vec(tri.radii, {0.004, 0.0035, 0.003}, "tri.radii");
  EXPECT_DOUBLE_EQ(tri.tolerance, 1e-4);
  const auto& dip = c.clumps[1];
  EXPECT_EQ(dip.name, "dip");
  expect_vec(dip.radii, {0.004, 0.003}, "dip.radii");
  expect_vec(dip.offsets[0], D == 3 ? Vector{-0.003, 0.0, 0.0} : Vector{-0.003, 0.0}, "dip.offsets[0]");
  EXPECT_DOUBLE_EQ(dip.mass, 0.0004);
  expect_vec(dip.inertia, D == 3 ? Vector{2e-9, 6e-9, 6e-9} : Vector{6e-9}, "dip.inertia");
  const auto& rod = c.clumps[2];
  ASSERT_EQ(rod.radii.size(), 3u);
  expect_vec(rod.offsets[0], D == 3 ? Vector{-0.005, 0.0, 0.0} : Vector{-0.005, 0.0}, "rod.offsets[0]");
  ASSERT_EQ(c.blocks.size(), first_block + 3);
  EXPECT_EQ(c.blocks[first_block].clump, "dip");
  EXPECT_DOUBLE_EQ(c.blocks[first_block].clump_fraction, 0.5);
  EXPECT_EQ(c.blocks[first_block].count, 6);
  EXPECT_EQ(c.blocks[first_block + 1].clump, "tri");
  EXPECT_DOUBLE_EQ(c.blocks[first_block + 1].clump_fraction, 1.0);
  EXPECT_EQ(c.blocks[first_block + 2].clump, "rod");
}

/// Grains of the clump blocks: 4 tri x 3 + 3 rod x 3 members, and the 6 sites of the mixed
/// block, each a dipole (2 members) or a ball: 6 + dipoles.
void expect_reference_clump_counts(const Built& b, long long ball_grains) {
  ASSERT_GE(b.bodies, 7u);
  const long long dipoles = static_cast<long long>(b.bodies) - 7;
  EXPECT_LE(dipoles, 6);
  EXPECT_EQ(b.grains, ball_grains + 12 + 9 + 6 + dipoles);
  ASSERT_EQ(b.template_mass.size(), 3u);
  EXPECT_DOUBLE_EQ(b.template_mass[1], 0.0004);  // given explicitly
}

TEST(AllOptions, MeshAndRotationReferenceParsesToWhatItSays) {
  const CaseConfig c = granula::io::parse_case_file(kSource + "/cases/all_options_mesh.toml");
  ASSERT_EQ(c.walls.size(), 2u);
  const auto& bin = c.walls[0];
  EXPECT_EQ(bin.type, "mesh");
  EXPECT_EQ(bin.file, kSource + "/cases/meshes/unit_cube.stl");
  EXPECT_DOUBLE_EQ(bin.scale, 0.2);
  expect_vec(bin.translate, {-0.1, 0.0, -0.1}, "bin.translate");
  ASSERT_TRUE(bin.mesh);
  EXPECT_EQ(bin.mesh->size(), 12u);
  EXPECT_TRUE(bin.mesh->closed() && bin.mesh->oriented());
  EXPECT_DOUBLE_EQ(bin.mesh->hi()(1), 0.2);  // the unit cube scaled, then moved
  EXPECT_DOUBLE_EQ(bin.mesh->lo()(0), -0.1);
  EXPECT_EQ(bin.motion.type, "static");
  EXPECT_EQ(bin.motion.rotation, "constant");
  expect_vec(bin.motion.center, {0.0, 0.1, 0.0}, "bin.motion.rotation.center");
  expect_vec(bin.motion.rot_axis, {0.0, 0.0, 1.0}, "bin.motion.rotation.axis");
  EXPECT_DOUBLE_EQ(bin.motion.omega, 1.0);
  const auto& lid = c.walls[1];
  EXPECT_EQ(lid.motion.type, "linear");
  EXPECT_EQ(lid.motion.rotation, "harmonic");
  EXPECT_DOUBLE_EQ(lid.motion.rot_amplitude, 0.2);
  EXPECT_DOUBLE_EQ(lid.motion.rot_frequency, 2.0);
  const Built b = build(c);
  EXPECT_EQ(b.grains, 125);
  EXPECT_EQ(b.walls, 2u);  // the mesh is one wall
}

TEST(AllOptions, ThreeDimensionalReferenceParsesToWhatItSays) {
  const CaseConfig c = granula::io::parse_case_file(kSource + "/cases/all_options.toml");
  EXPECT_EQ(c.dimension, 3);
  EXPECT_DOUBLE_EQ(c.dt, 1.5e-6);
  EXPECT_DOUBLE_EQ(c.duration, 0.5);
  EXPECT_EQ(c.integrator, "rk2");
  EXPECT_EQ(c.seed, 7u);
  EXPECT_DOUBLE_EQ(c.skin, 0.001);
  expect_vec(c.gravity, {0.0, -9.81, 0.0}, "gravity");
  expect_vec(c.domain_min, {-0.1, -0.2, -0.1}, "domain_min");
  expect_vec(c.domain_max, {0.3, 0.5, 0.3}, "domain_max");
  EXPECT_DOUBLE_EQ(c.disk_thickness, 0);
  EXPECT_EQ(c.contact.normal, "linear");
  EXPECT_EQ(c.contact.friction, "regularized");
  EXPECT_DOUBLE_EQ(c.contact.v_eps, 1e-4);
  EXPECT_TRUE(c.contact.dashpot);  // damping_ratio > 0
  EXPECT_TRUE(c.contact.match_step);

  ASSERT_EQ(c.materials.size(), 2u);
  EXPECT_EQ(c.materials[0].name, "glass");
  EXPECT_DOUBLE_EQ(c.materials[0].density, 2500.0);
  EXPECT_DOUBLE_EQ(c.materials[0].stiffness, 1.0e5);
  EXPECT_DOUBLE_EQ(c.materials[0].shell, 0.02);
  EXPECT_DOUBLE_EQ(c.materials[0].friction, 0.4);
  EXPECT_DOUBLE_EQ(c.materials[0].viscosity, 0.5);
  EXPECT_DOUBLE_EQ(c.materials[0].damping_ratio, 0.3);
  EXPECT_EQ(c.materials[1].name, "steel");
  EXPECT_DOUBLE_EQ(c.materials[1].density, 7800.0);
  EXPECT_DOUBLE_EQ(c.materials[1].stiffness, 1.0e6);

  ASSERT_EQ(c.walls.size(), 4u);
  const auto& box = c.walls[0];
  EXPECT_EQ(box.type, "box");
  EXPECT_EQ(box.name, "bin");
  EXPECT_EQ(box.material, "steel");
  expect_vec(box.min, {0.0, 0.0, 0.0}, "box.min");
  expect_vec(box.max, {0.2, 0.3, 0.2}, "box.max");
  EXPECT_EQ(box.open, (std::vector<std::string>{"+y", "-y"}));
  EXPECT_EQ(box.motion.type, "static");
  const auto& plane = c.walls[1];
  EXPECT_EQ(plane.type, "plane");
  EXPECT_EQ(plane.name, "catch");
  EXPECT_EQ(plane.material, "");  // the first material
  expect_vec(plane.point, {0.0, -0.1, 0.0}, "plane.point");
  expect_vec(plane.normal, {0.0, 1.0, 0.0}, "plane.normal");
  const auto& lid = c.walls[2];
  EXPECT_EQ(lid.type, "rectangle");
  expect_vec(lid.center, {0.1, 0.36, 0.1}, "lid.center");
  expect_vec(lid.v, {0.0, 0.0, 0.1}, "lid.v");
  EXPECT_EQ(lid.motion.type, "linear");
  expect_vec(lid.motion.velocity, {0.0, 0.01, 0.0}, "lid.motion.velocity");
  const auto& floor = c.walls[3];
  EXPECT_EQ(floor.type, "floor");
  EXPECT_EQ(floor.name, "shaker");
  expect_vec(floor.u, {0.1, 0.0, 0.0}, "floor.u");
  ASSERT_EQ(floor.holes.size(), 2u);
  EXPECT_EQ(floor.holes[0].shape, "slot");
  expect_vec(floor.holes[0].center, {0.05, 0.0, 0.1}, "hole[0].center");
  EXPECT_DOUBLE_EQ(floor.holes[0].width, 0.02);
  EXPECT_DOUBLE_EQ(floor.holes[0].length, 0.05);
  EXPECT_EQ(floor.holes[1].shape, "circle");
  EXPECT_DOUBLE_EQ(floor.holes[1].diameter, 0.03);
  EXPECT_EQ(floor.motion.type, "harmonic");
  expect_vec(floor.motion.axis, {0.0, 1.0, 0.0}, "floor.motion.axis");
  EXPECT_DOUBLE_EQ(floor.motion.amplitude, 0.001);
  EXPECT_DOUBLE_EQ(floor.motion.frequency, 20.0);
  EXPECT_DOUBLE_EQ(floor.motion.phase, 0.0);

  expect_reference_clumps(c, 3, 6);
  const auto& list = c.blocks[0];
  EXPECT_EQ(list.generator, "list");
  EXPECT_EQ(list.material, "glass");
  EXPECT_EQ(list.count, 3);
  expect_vec(list.radii, {0.006, 0.005, 0.004}, "list.radii");
  ASSERT_EQ(list.velocities.size(), 3u);
  expect_vec(list.velocities[1], {0.0, -0.4, 0.0}, "list.velocities[1]");
  ASSERT_EQ(list.angular_velocities.size(), 3u);
  expect_vec(list.angular_velocities[2], {1.0, 0.0, 0.0}, "list.angular_velocities[2]");
  EXPECT_EQ(c.blocks[1].count, 2);
  EXPECT_DOUBLE_EQ(c.blocks[1].size.radius, 0.005);
  expect_vec(c.blocks[1].velocity, {0.0, -0.2, 0.0}, "blocks[1].velocity");
  const auto& lattice = c.blocks[2];
  EXPECT_EQ(lattice.generator, "lattice");
  EXPECT_EQ(lattice.count, 64);
  expect_vec(lattice.region_min, {0.01, 0.01, 0.01}, "lattice.region.min");
  expect_vec(lattice.region_max, {0.19, 0.06, 0.19}, "lattice.region.max");
  EXPECT_DOUBLE_EQ(lattice.spacing, 0.011);
  EXPECT_DOUBLE_EQ(lattice.jitter, 0.2);
  EXPECT_EQ(lattice.size.distribution, "uniform");
  EXPECT_DOUBLE_EQ(lattice.size.min, 0.004);
  EXPECT_DOUBLE_EQ(lattice.size.max, 0.005);
  EXPECT_EQ(c.blocks[3].size.distribution, "mono");
  EXPECT_DOUBLE_EQ(c.blocks[3].size.radius, 0.005);
  const auto& normal = c.blocks[4];
  EXPECT_EQ(normal.generator, "random");
  EXPECT_EQ(normal.count, 50);
  EXPECT_EQ(normal.size.distribution, "normal");
  EXPECT_DOUBLE_EQ(normal.size.mean, 0.004);
  EXPECT_DOUBLE_EQ(normal.size.sigma, 0.0005);
  EXPECT_DOUBLE_EQ(normal.size.min, 0.003);
  EXPECT_DOUBLE_EQ(normal.size.max, 0.005);
  EXPECT_EQ(c.blocks[5].size.distribution, "discrete");
  expect_vec(c.blocks[5].size.radii, {0.003, 0.005}, "discrete.radii");
  expect_vec(c.blocks[5].size.fractions, {0.7, 0.3}, "discrete.fractions");
  EXPECT_DOUBLE_EQ(c.output.every, 0.01);
  EXPECT_TRUE(c.output.progress);
  EXPECT_EQ(c.output.flush, "checkpoint");

  ASSERT_EQ(c.feeders.size(), 1u);
  EXPECT_DOUBLE_EQ(c.feeders[0].size.radius, 0.003);
  EXPECT_TRUE(c.feeders[0].clump.empty());
  EXPECT_DOUBLE_EQ(c.feeders[0].rate, 200.0);
  EXPECT_DOUBLE_EQ(c.feeders[0].stop, 0.5);
  EXPECT_EQ(c.feeders[0].total, 50);
  expect_vec(c.feeders[0].velocity, {0.0, -0.5, 0.0}, "feeder.velocity");
  const Built b = build(c);
  expect_reference_clump_counts(b, 3 + 2 + 64 + 8 + 50 + 31);
  EXPECT_EQ(b.walls, 4u + 1 + 1 + 1);  // the box without +y and -y, plane, rectangle, floor
}

TEST(AllOptions, TwoDimensionalReferenceParsesToWhatItSays) {
  const CaseConfig c = granula::io::parse_case_file(kSource + "/cases/all_options_2d.toml");
  EXPECT_EQ(c.dimension, 2);
  EXPECT_DOUBLE_EQ(c.dt, 1.0e-5);
  EXPECT_EQ(c.integrator, "verlet");
  EXPECT_EQ(c.seed, 3u);
  EXPECT_DOUBLE_EQ(c.skin, 0.0005);
  expect_vec(c.gravity, {0.0, -9.81}, "gravity");
  EXPECT_DOUBLE_EQ(c.disk_thickness, 0.002);
  expect_vec(c.domain_max, {0.3, 0.5}, "domain_max");
  EXPECT_EQ(c.contact.normal, "hertz");
  EXPECT_EQ(c.contact.friction, "exact");
  EXPECT_FALSE(c.contact.resolve_onset);
  EXPECT_FALSE(c.contact.match_step);
  ASSERT_EQ(c.materials.size(), 1u);
  EXPECT_EQ(c.materials[0].name, "disk");
  EXPECT_DOUBLE_EQ(c.materials[0].viscosity, 1.0);

  ASSERT_EQ(c.walls.size(), 5u);
  EXPECT_EQ(c.walls[0].type, "box");
  EXPECT_EQ(c.walls[0].open, (std::vector<std::string>{"+y", "-y"}));
  EXPECT_EQ(c.walls[1].type, "line");
  expect_vec(c.walls[1].point, {0.0, -0.1}, "line.point");
  expect_vec(c.walls[1].normal, {0.0, 1.0}, "line.normal");
  EXPECT_EQ(c.walls[2].type, "segment");
  EXPECT_EQ(c.walls[2].name, "hopper_left");
  expect_vec(c.walls[2].a, {0.0, 0.2}, "segment.a");
  expect_vec(c.walls[2].b, {0.08, 0.15}, "segment.b");
  EXPECT_EQ(c.walls[3].motion.type, "linear");
  expect_vec(c.walls[3].motion.velocity, {0.0, 0.0}, "segment.motion.velocity");
  const auto& floor = c.walls[4];
  EXPECT_EQ(floor.type, "floor");
  expect_vec(floor.u, {0.1, 0.0}, "floor.u");
  EXPECT_TRUE(floor.v.empty());
  ASSERT_EQ(floor.holes.size(), 2u);
  EXPECT_EQ(floor.holes[0].shape, "slot");  // a 2D hole is a gap
  expect_vec(floor.holes[1].center, {0.15, 0.0}, "hole[1].center");
  EXPECT_DOUBLE_EQ(floor.holes[1].width, 0.012);
  EXPECT_EQ(floor.motion.type, "harmonic");
  EXPECT_DOUBLE_EQ(floor.motion.amplitude, 0.0005);
  EXPECT_DOUBLE_EQ(floor.motion.frequency, 15.0);
  EXPECT_DOUBLE_EQ(floor.motion.phase, 1.5707963);

  expect_reference_clumps(c, 2, 3);
  ASSERT_EQ(c.blocks[0].angular_velocities.size(), 2u);
  expect_vec(c.blocks[0].angular_velocities[0], {2.0}, "angular_velocities[0]");
  expect_vec(c.blocks[0].positions[1], {0.06, 0.27}, "positions[1]");
  EXPECT_EQ(c.blocks[1].generator, "lattice");
  EXPECT_EQ(c.blocks[1].count, 40);
  EXPECT_DOUBLE_EQ(c.blocks[1].jitter, 0.3);
  EXPECT_DOUBLE_EQ(c.blocks[1].spacing, 0.012);
  EXPECT_EQ(c.blocks[2].generator, "random");
  EXPECT_EQ(c.blocks[2].count, 46);
  expect_vec(c.blocks[2].size.fractions, {0.5, 0.5}, "fractions");
  EXPECT_DOUBLE_EQ(c.output.every, 0.02);
  EXPECT_FALSE(c.output.progress);

  ASSERT_EQ(c.feeders.size(), 1u);
  EXPECT_EQ(c.feeders[0].clump, "dip");
  EXPECT_EQ(c.clump_index(c.feeders[0].clump), 1);
  EXPECT_DOUBLE_EQ(c.feeders[0].interval, 0.02);
  EXPECT_DOUBLE_EQ(c.feeders[0].start, 0.05);
  EXPECT_EQ(c.feeders[0].total, 10);
  const Built b = build(c);
  expect_reference_clump_counts(b, 2 + 40 + 46);
  EXPECT_EQ(b.walls, 2u + 1 + 2 + 1);  // the box's two side lines, line, two segments, floor
}

TEST(AllOptions, BuiltInDefaultCaseIsSeedTray) {
  // The default is cases/seed_tray.toml, compiled in: the same text, and it builds.
  std::ifstream in(std::string(GRANULA_SOURCE_DIR) + "/cases/seed_tray.toml");
  std::stringstream file;
  file << in.rdbuf();
  EXPECT_EQ(granula::io::default_case_text(), file.str());
  const CaseConfig c = granula::io::parse_case_string(granula::io::default_case_text(), "<built-in>");
  EXPECT_EQ(c.dimension, 2);
  const Built b = build(c);
  EXPECT_EQ(b.grains, 2400 + 100);
  EXPECT_EQ(b.walls, 3u + 2u);  // tray floor and two side walls, the hopper's two walls
}

TEST(CaseFile, UnreadableFilesAreInputErrors) {
  try {
    granula::io::parse_case_file(kSource + "/cases/no_such_case.toml");
    FAIL() << "no error for a missing file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_case.toml"), std::string::npos) << e.what();
    EXPECT_EQ(e.line(), 0);
  }
  try {
    granula::io::parse_case_file(kSource + "/cases");
    FAIL() << "no error for a directory";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("directory"), std::string::npos) << e.what();
  }
}

struct Expectation {
  std::string key;
  int line = -1;
};

/// Reads the first line of a bad case: "# expect: key=<key> line=<N>" (the key may be empty).
Expectation read_expectation(const fs::path& p) {
  std::ifstream in(p);
  std::string first;
  std::getline(in, first);
  static const std::regex re(R"(^# expect: key=(\S*) line=(\d+)\s*$)");
  std::smatch m;
  Expectation e;
  if (std::regex_match(first, m, re)) {
    e.key = m[1];
    e.line = std::stoi(m[2]);
  }
  return e;
}

TEST(BadCases, EveryBrokenCaseIsAnInputErrorAtItsKeyAndLine) {
  const fs::path dir = fs::path(kSource) / "tests" / "bad_cases";
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.path().extension() == ".toml") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 40u) << "the corpus of broken cases has shrunk";

  for (const fs::path& f : files) {
    SCOPED_TRACE(f.filename().string());
    const Expectation want = read_expectation(f);
    ASSERT_GT(want.line, 0) << "the first line must be '# expect: key=<key> line=<N>'";
    try {
      const CaseConfig c = granula::io::parse_case_file(f.string());
      build(c);
      ADD_FAILURE() << "accepted a broken case";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(e.file(), f.string()) << what;
      EXPECT_EQ(e.line(), want.line) << what;
      if (want.key.empty()) {
        EXPECT_EQ(e.key(), "") << what;  // TOML syntax errors name no key
        EXPECT_NE(what.find("TOML syntax error"), std::string::npos) << what;
      } else {
        EXPECT_NE(e.key().find(want.key), std::string::npos) << "key '" << e.key() << "': " << what;
        EXPECT_NE(what.find("key '" + e.key() + "'"), std::string::npos) << what;
      }
      // The message starts with file:line, as the command line prints it.
      EXPECT_EQ(what.rfind(f.string() + ":" + std::to_string(want.line) + ": ", 0), 0u) << what;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "not an InputError: " << e.what();
    }
  }
}

// The placement checks and the small input faults say what is wrong, not only where: each
// broken case of tests/bad_cases/ below is refused with these words in its message.
TEST(BadCases, PlacementAndSmallFaultsSayWhatIsWrong) {
  const fs::path dir = fs::path(kSource) / "tests" / "bad_cases";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"geom_lattice_below_floor.toml", "the region (its grain centres) reaches 0.045 m below floor 'wall[0]'"},
      {"geom_grain_below_floor.toml", "grain 1 at (0.15, -0.3) reaches 0.3 m below floor 'wall[0]'"},
      {"geom_csv_outside_tray.toml", "grain 1 at (40, 0.01) lies outside the tray [0, 0.5] m along x"},
      {"geom_tray_origin_shifted.toml", "lies outside the tray [1, 1.5] m along x"},
      {"geom_feeder_outside_tray.toml", "the feeder's region (its grain centres) lies outside the tray [0, 0.5] m"},
      {"geom_hopper_outside_tray.toml", "the hopper lies outside the tray [0, 0.5] m along x"},
      {"geom_region_outside_domain.toml", "reaches outside the domain (simulation.domain_max)"},
      {"geom_region_behind_line.toml", "reaches 0.195 m behind wall 'wall[0]'"},
      {"geom_tray_origin_huge.toml", "is lost in floating point"},
      {"value_tray_amplitude_huge.toml", "is 1e+10 m, larger than the tray (its largest side) (0.5 m)"},
      {"value_wall_amplitude_domain.toml", "is 5 m, larger than the domain box (2 m)"},
      {"value_wall_amplitude_tray.toml", "is 1e+10 m, larger than the tray (its largest side) (0.8 m)"},
      {"value_dt_above_duration.toml", "longer than the duration (0.1 s): the run would take no step"},
      {"sim_steps_absurd.toml", "gives duration / dt = 1e+15 steps, 11574.1 days at 10^6 steps/s; at most 1e+12"},
      {"value_normal_sigma_huge.toml", "is 1e+300 m, not below the mean (0.005 m)"},
      {"grainfile_directory.toml", "is a directory, not a grain file"},
      {"output_flush_value.toml", "'always' is not one of: checkpoint | frame"},
      {"output_fields_unknown.toml", "unknown field 'velocity_gradient' (force, torque, contact_count, stress)"},
      {"output_stress_region_order.toml", "the second corner must exceed the first on every axis"},
      {"output_contacts_zero.toml", "expected true, false or a whole number of frames >= 1"},
      {"fixed_with_velocity.toml", "cannot go with fixed = true: a fixed grain's velocity is its law's"},
      {"fixed_and_motion.toml", "moved by [particles.motion], not both"},
      {"fixed_angular_velocities.toml", "cannot go with [particles.motion]: a fixed grain's velocity is its law's"},
      {"departures_dashpot_without_one.toml", "declares a dashpot, but no material or [[pair]] has one"},
      {"departures_empty_evidence.toml", "expected the evidence for this departure"},
      {"memory_too_many_grains.toml", "grains need about"},
      {"fixed_motion_phase_overlap.toml", "overlaps grain 0 of particles[0] at (0, 0.00285, 0) by 0.00115 m"},
      {"material_lammps_kn.toml", "(line 10 has 'kn', another code's name: granula's is 'stiffness'"},
      {"material_lammps_xmu.toml", "unknown key: another code's name? granula's is 'friction'"},
  };
  for (const auto& [name, says] : cases) {
    SCOPED_TRACE(name);
    try {
      build(granula::io::parse_case_file((dir / name).string()));
      ADD_FAILURE() << "accepted a broken case";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  }
}

}  // namespace

// A lattice with one spacing per axis: the sites fill the region bottom-up (y, then z, then
// x) at region_min + r_max + index * spacing[axis] (the generator's rule), as many per axis as fit.
// [output] flush: "frame" is read as given (the default, "checkpoint", is checked above and a
// bad value in tests/bad_cases/output_flush_value.toml).
TEST(CaseFile, OutputFlushEveryFrame) {
  const CaseConfig c = granula::io::parse_case_string(R"(
[simulation]
dimension = 3
dt = 1e-5
duration = 0.1
[[material]]
density = 1000.0
stiffness = 1e4
[[particles]]
radius = 0.01
positions = [[0.05, 0.05, 0.05]]
[output]
flush = "frame"
)",
                                                      "flush.toml");
  EXPECT_EQ(c.output.flush, "frame");
}

TEST(CaseFile, LatticeSpacingPerAxis) {
  const CaseConfig c = granula::io::parse_case_string(R"(
[simulation]
dimension = 3
dt = 1e-5
duration = 0.1
[[material]]
name = "glass"
density = 1000.0
stiffness = 1e4
[[particles]]
generator = "lattice"
count = 24
radius = 0.01
spacing = [0.03, 0.0199, 0.025]
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.08, 0.046] }
)",
                                                      "lattice_axes");
  ASSERT_EQ(c.blocks.size(), 1u);
  expect_vec(c.blocks[0].spacings, {0.03, 0.0199, 0.025}, "spacings");
  EXPECT_EQ(c.contact.friction, "capped") << "the friction law when [contact] names none";
  auto sim = granula::sim::build_simulation<3>(c);
  const auto& s = sim->store();
  // 3 sites along x (a span of 0.08 / 0.03), 4 along y (0.06 / 0.0199; a spacing just below
  // the diameter: touching layers), 2 along z (0.026 / 0.025): 24, all filled.
  ASSERT_EQ(s.n_owned, 24u);
  std::set<std::tuple<long, long, long>> sites;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    const double ix = (s.x[i](0) - 0.01) / 0.03, iy = (s.x[i](1) - 0.01) / 0.0199, iz = (s.x[i](2) - 0.01) / 0.025;
    EXPECT_NEAR(ix, std::round(ix), 1e-9);
    EXPECT_NEAR(iy, std::round(iy), 1e-9);
    EXPECT_NEAR(iz, std::round(iz), 1e-9);
    sites.insert({std::lround(ix), std::lround(iy), std::lround(iz)});
    EXPECT_LE(std::lround(ix), 2);
    EXPECT_LE(std::lround(iz), 1);
    EXPECT_LE(std::lround(iy), 3);
  }
  EXPECT_EQ(sites.size(), 24u);
}

// The fixed-point unit's reference force comes from the grains' materials, not from a much
// stiffer wall material (which would coarsen every grain-grain sum): k_glass * r_max.
TEST(CaseFile, ForceReferenceFromGrainMaterials) {
  const CaseConfig c = granula::io::parse_case_string(R"(
[simulation]
dimension = 3
dt = 1e-6
duration = 0.1
[[material]]
name = "glass"
density = 2500.0
stiffness = 1e4
[[material]]
name = "steel"
density = 7800.0
stiffness = 1e10
[[wall]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "steel"
[[particles]]
generator = "lattice"
count = 8
radius = 0.002
material = "glass"
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }
)",
                                                      "force_ref");
  auto sim = granula::sim::build_simulation<3>(c);
  sim->initialize();
  EXPECT_DOUBLE_EQ(sim->force_reference(), 1e4 * 0.002);
}

// ---- generator = "file": grains from a CSV table or an HDF5 file ----

namespace {

struct TmpDir {
  fs::path dir;
  explicit TmpDir(const std::string& name)
      : dir(fs::temp_directory_path() / ("granula_test_grainfile_" + std::to_string(::getpid()) + "_" + name)) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~TmpDir() { fs::remove_all(dir); }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(dir / name) << text;
    return dir / name;
  }
};

const char* kGrainFileCase2d = R"([simulation]
dimension = 2
dt = 1e-5
duration = 0.1
[[material]]
name = "glass"
density = 1000.0
stiffness = 1e4
[[wall]]
type = "line"
point = [0.0, 0.0]
normal = [0.0, 1.0]
[[particles]]
generator = "file"
file = "bed.csv"
)";

}  // namespace

// The columns in any order (and 'r' for radius), comments and blank lines skipped; the path
// relative to the case file; the numbers exactly as written; the block builds.
TEST(CaseFile, GrainFileCsv) {
  const TmpDir t("csv");
  t.write("bed.csv",
          "# three disks\n\ny, vx, r, x, w, vy\n0.011, 0.5, 0.01, 0.1, -3, 0\n"
          "0.0105,0,0.0105,0.3,0,-1e-3\n  0.05 , 1.25e-1 , 0.008 , 0.2 , 7.5 , +2 \n");
  const fs::path cf = t.write("case.toml", kGrainFileCase2d);
  const CaseConfig c = granula::io::parse_case_file(cf.string());
  ASSERT_EQ(c.blocks.size(), 1u);
  const auto& b = c.blocks[0];
  EXPECT_EQ(b.generator, "file");
  EXPECT_EQ(b.file, (t.dir / "bed.csv").lexically_normal().string());
  EXPECT_EQ(b.count, 3);
  expect_vec(b.file_x, {0.1, 0.011, 0.3, 0.0105, 0.2, 0.05}, "positions");
  expect_vec(b.radii, {0.01, 0.0105, 0.008}, "radii");
  expect_vec(b.file_v, {0.5, 0, 0, -1e-3, 0.125, 2}, "velocities");
  expect_vec(b.file_w, {-3, 0, 7.5}, "spins");
  EXPECT_EQ(build(c).grains, 3);
  // The built grains move as the table says (in its order: ids 0, 1, 2).
  {
    const auto sim = granula::sim::build_simulation<2>(c);
    const auto& s = sim->store();
    ASSERT_EQ(s.n_owned, 3u);
    const double vx[3] = {0.5, 0, 0.125}, vy[3] = {0, -1e-3, 2}, w[3] = {-3, 0, 7.5};
    for (std::size_t i = 0; i < 3; ++i) {
      const auto k = static_cast<std::size_t>(s.id[i]);
      EXPECT_EQ(s.v[i](0), vx[k]) << "grain " << k;
      EXPECT_EQ(s.v[i](1), vy[k]) << "grain " << k;
      EXPECT_EQ(s.w[i](0), w[k]) << "grain " << k;
    }
  }
  // Without radius and velocity columns: the block's radius and velocity for all.
  t.write("bed.csv", "x,y\n0.1,0.02\n0.2,0.02\n");
  const fs::path cf2 = t.write("case2.toml", std::string(kGrainFileCase2d) + "radius = 0.015\nvelocity = [1.0, 0.0]\n");
  const CaseConfig c2 = granula::io::parse_case_file(cf2.string());
  EXPECT_TRUE(c2.blocks[0].radii.empty());
  EXPECT_TRUE(c2.blocks[0].file_v.empty());
  EXPECT_EQ(build(c2).grains, 2);
  {
    const auto sim = granula::sim::build_simulation<2>(c2);
    const auto& s = sim->store();
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      EXPECT_EQ(s.v[i](0), 1.0);
      EXPECT_EQ(s.v[i](1), 0.0);
      EXPECT_EQ(s.w[i](0), 0.0);
    }
  }
  // Blank-separated (no comma in the header), CRLF line ends and a byte order mark.
  t.write("bed.csv", "\xEF\xBB\xBFx   y\tradius\r\n0.1 0.02\t0.01\r\n\r\n  0.2  0.02 0.01\r\n");
  const CaseConfig c3 = granula::io::parse_case_file(cf.string());
  expect_vec(c3.blocks[0].file_x, {0.1, 0.02, 0.2, 0.02}, "blank-separated positions");
  expect_vec(c3.blocks[0].radii, {0.01, 0.01}, "blank-separated radii");
}

// A broken table: the data file, its line and the block's key 'file'.
TEST(CaseFile, GrainFileCsvErrorsNameTheDataFileAndLine) {
  const TmpDir t("csv_bad");
  const fs::path cf = t.write("case.toml", kGrainFileCase2d);
  const struct {
    const char* table;
    int line;
    const char* says;
  } bad[] = {
      {"x,y,radius\n0.1,0.02,0.01\n0.1,0.02\n", 3, "2 values where the header names 3"},
      {"x,y,radius\n0.1,0.02,abc\n", 2, "'abc' is not a number"},
      {"# c\nx,y,radius\n0.1,0.02,0.01\n0.1,0.02,-0.01\n", 4, "must be > 0"},
      {"x,y,radius\n0.1,inf,0.01\n", 2, "not finite"},
      {"x,y,rad\n", 1, "unknown column 'rad'"},
      {"x,radius\n0.1,0.01\n", 1, "no column 'y'"},
      {"x,y,radius,vx\n0.1,0.02,0.01,1\n", 1, "velocity needs all of its columns"},
      {"x,y\n0.1,0.02\n", 1, "no column 'radius'"},
      {"x,y,radius,x\n", 1, "named twice"},
      {"x,y,radius\n", 1, "header only"},
      {"# nothing\n\n", 0, "no header line"},
  };
  for (const auto& c : bad) {
    SCOPED_TRACE(c.table);
    const fs::path csv = t.write("bed.csv", c.table);
    try {
      granula::io::parse_case_file(cf.string());
      ADD_FAILURE() << "accepted a broken grain file";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), csv.lexically_normal().string()) << e.what();
      EXPECT_EQ(e.line(), c.line) << e.what();
      EXPECT_EQ(e.key(), "particles[0].file") << e.what();
      EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
    }
  }
  // No such file: the case file's line of the block and its key.
  fs::remove(t.dir / "bed.csv");
  try {
    granula::io::parse_case_file(cf.string());
    ADD_FAILURE() << "accepted a missing grain file";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), cf.string()) << e.what();
    EXPECT_EQ(e.line(), 13) << e.what();  // [[particles]]
    EXPECT_EQ(e.key(), "particles[0].file") << e.what();
  }
  // A checkpoint's or an output's case is parsed without its grain files (grains = false).
  const CaseConfig c = granula::io::parse_case_string(kGrainFileCase2d, cf.string(), false);
  EXPECT_TRUE(c.blocks[0].file_x.empty());
}

// HDF5: the datasets position, radius, velocity, angular_velocity at the root, read as they are.
TEST(CaseFile, GrainFileHdf5) {
  const TmpDir t("h5");
  const fs::path h5 = t.dir / "bed.h5";
  const double x[4][3] = {{0.02, 0.02, 0.02}, {0.05, 0.02, 0.02}, {0.08, 0.0201, 0.02}, {0.02, 0.05, 0.07}};
  const double r[4] = {0.01, 0.011, 0.0099, 0.012};
  const double v[4][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5, -0.5, 0.25}};
  {
    const hid_t f = H5Fcreate(h5.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    auto put = [&](const char* name, const double* data, int rank, hsize_t cols) {
      const hsize_t dims[2] = {4, cols};
      const hid_t sp = H5Screate_simple(rank, dims, nullptr);
      const hid_t d = H5Dcreate2(f, name, H5T_NATIVE_DOUBLE, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
      H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
      H5Dclose(d);
      H5Sclose(sp);
    };
    put("position", &x[0][0], 2, 3);
    put("radius", r, 1, 1);
    put("velocity", &v[0][0], 2, 3);
    H5Fclose(f);
  }
  const std::string text = R"([simulation]
dimension = 3
dt = 1e-5
duration = 0.1
[[material]]
density = 1000.0
stiffness = 1e4
[[particles]]
generator = "file"
file = "bed.h5"
)";
  const fs::path cf = t.write("case.toml", text);
  const CaseConfig c = granula::io::parse_case_file(cf.string());
  const auto& b = c.blocks[0];
  ASSERT_EQ(b.count, 4);
  expect_vec(b.file_x, std::vector<double>(&x[0][0], &x[0][0] + 12), "positions");
  expect_vec(b.file_v, std::vector<double>(&v[0][0], &v[0][0] + 12), "velocities");
  expect_vec(b.radii, std::vector<double>(r, r + 4), "radii");
  EXPECT_TRUE(b.file_w.empty());
  EXPECT_EQ(build(c).grains, 4);
  // 'frame' only for a granula output; a 2D case refuses 3D positions.
  const fs::path cf2 = t.write("case2.toml", text + "frame = 0\n");
  EXPECT_THROW(granula::io::parse_case_file(cf2.string()), InputError);
  std::string two = text;
  two.replace(two.find("dimension = 3"), 13, "dimension = 2");
  const fs::path cf3 = t.write("case3.toml", two);
  try {
    granula::io::parse_case_file(cf3.string());
    ADD_FAILURE() << "accepted 3D positions in a 2D case";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), cf3.string()) << e.what();
    EXPECT_EQ(e.key(), "particles[0].file") << e.what();
    EXPECT_NE(std::string(e.what()).find("3 columns, not 2"), std::string::npos) << e.what();
  }
}

// Random damage to a valid table (bytes replaced, inserted, deleted; lines cut): every parse
// either succeeds or is an InputError naming the table and a line within it (or the block's
// key at the case file's line), never a crash or another exception.
TEST(CaseFile, GrainFileCsvSurvivesDamage) {
  const TmpDir t("csv_fuzz");
  const fs::path cf = t.write("case.toml", kGrainFileCase2d);
  const std::string good =
      "# bed\nx,y,radius,vx,vy,w\n0.1,0.02,0.01,0,0,0\n0.13,0.02,0.01,1e-3,-2.5,7\n0.16,0.03,0.012,0,0,0\n";
  const std::string alphabet = "0123456789.,-+eE \t\n#xyrwvadiusnf";
  std::mt19937 rng(12345);
  int accepted = 0, refused = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::string s = good;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t at = rng() % (s.size() + 1);
      const char ch = alphabet[rng() % alphabet.size()];
      switch (rng() % 3) {
        case 0:
          if (at < s.size()) s[at] = ch;
          break;
        case 1:
          s.insert(s.begin() + static_cast<long>(at), ch);
          break;
        default:
          if (at < s.size()) s.erase(at, 1 + rng() % 3);
          break;
      }
    }
    const fs::path csv = t.write("bed.csv", s);
    const long lines = std::count(s.begin(), s.end(), '\n') + 1;
    try {
      const CaseConfig c = granula::io::parse_case_file(cf.string());
      ++accepted;
      EXPECT_EQ(c.blocks[0].file_x.size(), 2 * static_cast<std::size_t>(c.blocks[0].count)) << s;
    } catch (const InputError& e) {
      ++refused;
      const bool in_table = e.file() == csv.lexically_normal().string() && e.line() >= 0 && e.line() <= lines;
      const bool in_case = e.file() == cf.string() && e.line() == 13;
      EXPECT_TRUE(in_table || in_case) << e.what() << "\n" << s;
      EXPECT_EQ(e.key().rfind("particles[0]", 0), 0u) << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "not an InputError: " << e.what() << "\n" << s;
    }
  }
  EXPECT_GT(accepted, 10);
  EXPECT_GT(refused, 100);
}
