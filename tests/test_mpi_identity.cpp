// The slab domain reproduces the serial run bit for bit. Rank 0 runs each scene alone with
// SerialDomain; the world runs it with SlabDomain; the id-sorted states (id, x, v, w, f, tq)
// gathered on rank 0 must be equal under memcmp. Scenes: a vibrated 2D bed with friction
// (migration, rebuilds, rebalancing), a settling 3D bed (Verlet), grains flying across
// several thin slabs between rebuilds, empty ranks, and contacts straddling a boundary.
// The same scenes also run with MetisDomain (a METIS partition of a cell grid), with
// frequent repartitions. Runs under mpiexec (main in mpi_main.cpp) at 2, 3 and 4 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/parallel/metis_domain.hpp"
#include "granula/parallel/slab_domain.hpp"
#include "granula/sim/builder.hpp"
#include "mpi_test_util.hpp"

namespace {

using granula::Real;
using granula::parallel::MetisDomain;
using granula::parallel::MetisOptions;
using granula::parallel::MpiDomain;
using granula::parallel::SlabDomain;
using granula::parallel::SlabOptions;

using granula_test::world_rank;
using granula_test::world_size;

using Row = granula_test::StateRow;
using granula_test::state_rows;

void sort_by_id(std::vector<Row>& rows) {
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
}

long long sum_ll(long long v) {
  long long out = 0;
  MPI_Allreduce(&v, &out, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  return out;
}

long long min_ll(long long v) {
  long long out = 0;
  MPI_Allreduce(&v, &out, 1, MPI_LONG_LONG, MPI_MIN, MPI_COMM_WORLD);
  return out;
}

/// The reference: the scene alone on this rank with SerialDomain, after `steps` steps.
template <int D>
std::vector<Row> run_serial(const std::string& text, long long steps) {
  const auto cfg = granula::io::parse_case_string(text, "<serial>");
  auto sim = granula::sim::build_simulation<D>(cfg);
  sim->initialize();
  sim->run_steps(steps);
  auto rows = state_rows(sim->store());
  sort_by_id(rows);
  return rows;
}

/// What the parallel run leaves behind: rows on rank 0 and the world-wide counters.
struct SlabResult {
  std::vector<Row> rows;
  long long global_count = 0;
  long long migrated = 0, far_migrated = 0, balances = 0, rebuilds = 0;
  long long min_owned_seen = 0;  ///< smallest owned count of any rank at any step
  Real max_imbalance = 0;
};

/// The scene on the world with this domain (slabs or METIS).
template <int D>
SlabResult run_domain(const std::string& text, long long steps, std::unique_ptr<MpiDomain<D>> dom) {
  const auto cfg = granula::io::parse_case_string(text, "<parallel>");
  const MpiDomain<D>* d = dom.get();
  auto sim = granula::sim::build_simulation<D>(cfg, std::move(dom));
  sim->initialize();
  long long min_owned = static_cast<long long>(sim->store().n_owned);
  for (long long k = 0; k < steps; ++k) {
    sim->step();
    min_owned = std::min(min_owned, static_cast<long long>(sim->store().n_owned));
  }
  SlabResult r;
  r.rows = granula_test::gather_by_id(state_rows(sim->store()));
  r.global_count = sim->global_count();
  r.migrated = sum_ll(d->stats().migrated);
  r.far_migrated = sum_ll(d->far_migrations());
  r.balances = d->stats().balances;
  r.rebuilds = sim->rebuilds();
  r.min_owned_seen = min_ll(min_owned);
  r.max_imbalance = d->max_imbalance();
  const Real overlap = sim->max_overlap_over_shell();  // collective
  if (std::getenv("GRANULA_TEST_VERBOSE") && world_rank() == 0)
    std::cout << "  " << r.global_count << " grains, " << r.rebuilds << " rebuilds, " << r.migrated << " migrated ("
              << r.far_migrated << " past a neighbour), " << r.balances << " balances, max imbalance "
              << r.max_imbalance << ", min owned " << r.min_owned_seen << ", ghosts on rank 0 " << d->ghost_count()
              << ", max overlap/shell " << overlap << "\n";
  return r;
}

template <int D>
SlabResult run_slab(const std::string& text, long long steps, SlabOptions opt = {}) {
  return run_domain<D>(text, steps, std::make_unique<SlabDomain<D>>(MPI_COMM_WORLD, opt));
}

template <int D>
SlabResult run_metis(const std::string& text, long long steps, MetisOptions opt = {}) {
  return run_domain<D>(text, steps, std::make_unique<MetisDomain<D>>(MPI_COMM_WORLD, opt));
}

/// Rank 0: same ids (each exactly once, 0..N-1) and bit-identical states.
void expect_identical(const std::vector<Row>& serial, const SlabResult& par) {
  if (world_rank() != 0) return;
  EXPECT_EQ(par.global_count, static_cast<long long>(serial.size()));
  ASSERT_EQ(par.rows.size(), serial.size());
  for (std::size_t k = 0; k < par.rows.size(); ++k) ASSERT_EQ(par.rows[k].id, static_cast<std::int64_t>(k));
  std::size_t bad = 0;
  for (std::size_t k = 0; k < serial.size(); ++k) {
    if (std::memcmp(&serial[k], &par.rows[k], sizeof(Row)) == 0) continue;
    if (bad++ == 0)
      ADD_FAILURE() << "grain " << serial[k].id << " differs: x0 " << serial[k].x[0] << " vs " << par.rows[k].x[0]
                    << ", v0 " << serial[k].v[0] << " vs " << par.rows[k].v[0] << ", f0 " << serial[k].f[0] << " vs "
                    << par.rows[k].f[0];
  }
  EXPECT_EQ(bad, 0u) << "of " << serial.size() << " grains differ from the serial run";
}

/// Runs the reference on rank 0 (the others wait at the first collective of the slab run).
/// A failure there is reported, never thrown: the other ranks must still meet rank 0.
template <int D>
std::vector<Row> reference(const std::string& text, long long steps) {
  if (world_rank() != 0) return {};
  try {
    return run_serial<D>(text, steps);
  } catch (const std::exception& e) {
    ADD_FAILURE() << "the serial reference failed: " << e.what();
    return {};
  }
}

// ---- scenes ----

const char* kMaterial = R"(
[contact]
friction = "regularized"

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.5
viscosity = 1.0
damping_ratio = 0.3
)";

/// ~600 disks on a floor shaken along x (9 Hz, 1 cm), side walls at x = 0 and 0.2.
std::string vibrated_bed_2d() {
  return std::string(R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = "rk2"
seed = 3
)") + kMaterial +
         R"(
[[wall]]
type = "box"
min = [0.0, -1.0]
max = [0.2, 0.3]
open = ["+y", "-y"]

[[wall]]
type = "line"
name = "floor"
point = [0.0, 0.0]
normal = [0.0, 1.0]
motion = { type = "harmonic", axis = [1.0, 0.0], amplitude = 0.01, frequency = 9.0 }

[[particles]]
generator = "lattice"
count = 600
size = { distribution = "uniform", min = 0.0017, max = 0.002 }
jitter = 0.5
velocity = [0.0, -0.2]
region = { min = [0.0001, 0.0001], max = [0.2, 0.1] }
)";
}

/// ~1500 balls of mixed sizes thrown down and sideways into a box (velocity Verlet).
std::string settling_bed_3d() {
  return std::string(R"(
[simulation]
dimension = 3
dt = 2e-5
duration = 1.0
integrator = "verlet"
seed = 5
)") + kMaterial +
         R"(
[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.3, 0.1]
open = ["+y"]

[[particles]]
generator = "lattice"
count = 1500
size = { distribution = "uniform", min = 0.0035, max = 0.004 }
jitter = 0.5
velocity = [1.0, -0.5, 0.0]
region = { min = [0.0001, 0.0001, 0.0001], max = [0.1, 0.3, 0.1] }
)";
}

/// 120 disks in 5 columns 2.5 mm apart around x = 0.05; rows fly along +x and -x at
/// 4-10 m/s (trailing grains faster, so they collide), no gravity, a 20 mm skin: between
/// rebuilds a grain crosses several of the thin slabs.
std::string flying_grains_2d() {
  std::ostringstream pos, vel, ang;
  for (int row = 0; row < 24; ++row)
    for (int c = 0; c < 5; ++c) {
      const bool right = row % 2 == 0;
      const double speed = right ? 10 - c : 4 + c;
      pos << (pos.tellp() > 0 ? ", " : "") << "[" << 0.045 + 0.0025 * c << ", " << 0.005 + 0.004 * row << "]";
      vel << (vel.tellp() > 0 ? ", " : "") << "[" << (right ? speed : -speed) << ", " << 0.1 * (c - 2) << "]";
      ang << (ang.tellp() > 0 ? ", " : "") << "[" << 50.0 * (row % 3 - 1) << "]";
    }
  return std::string(R"(
[simulation]
dimension = 2
dt = 1e-6
duration = 1.0
integrator = "rk2"
gravity = [0.0, 0.0]
skin = 0.02
)") + kMaterial +
         R"(
[[wall]]
type = "box"
min = [0.0, 0.0]
max = [0.1, 0.1]

[[particles]]
generator = "list"
radius = 0.001
positions = [)" +
         pos.str() + "]\nvelocities = [" + vel.str() + "]\nangular_velocities = [" + ang.str() + "]\n";
}

/// 200 disks settling in the left half (x < 0.05) of a 0.1 m wide box.
std::string half_box_2d() {
  return std::string(R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = "rk2"
seed = 11
)") + kMaterial +
         R"(
[[wall]]
type = "box"
min = [0.0, 0.0]
max = [0.1, 0.3]
open = ["+y"]

[[particles]]
generator = "lattice"
count = 200
radius = 0.002
jitter = 0.5
velocity = [0.3, -0.3]
region = { min = [0.0001, 0.0001], max = [0.05, 0.3] }
)";
}

/// Three overlapping pairs (D = 2 or 3), each straddling x = 0.05, sliding and spinning.
std::string straddling_pairs(int D) {
  std::ostringstream pos, vel, ang;
  auto vec = [&](std::ostringstream& o, double a, double b, double c) {
    o << (o.tellp() > 0 ? ", " : "") << "[" << a << ", " << b << (D == 3 ? ", " + std::to_string(c) : "") << "]";
  };
  for (int k = 0; k < 3; ++k) {
    const double y = 0.01 + 0.01 * k, gap = 0.001 - 1e-6 * (2 + k);  // overlaps 4, 6, 8 um (< shell)
    vec(pos, 0.05 - gap, y, 0.02);
    vec(pos, 0.05 + gap, y + 0.00005 * k, 0.02);
    vec(vel, 0.1, 0.3 * (k + 1), -0.2);
    vec(vel, -0.2, -0.1, 0.1 * k);
    if (D == 3) {
      vec(ang, 10.0 * k, -5.0, 3.0);
      vec(ang, 2.0, 7.0 * k, -1.0);
    } else {
      ang << (ang.tellp() > 0 ? ", " : "") << "[" << 10.0 * k - 5 << "], [" << 7.0 - k << "]";
    }
  }
  return std::string("[simulation]\ndimension = ") + std::to_string(D) +
         "\ndt = 1e-6\nduration = 1.0\nintegrator = \"verlet\"\ngravity = [0.0, 0.0" + (D == 3 ? ", 0.0" : "") + "]\n" +
         kMaterial + "\n[[particles]]\ngenerator = \"list\"\nradius = 0.001\npositions = [" + pos.str() +
         "]\nvelocities = [" + vel.str() + "]\nangular_velocities = [" + ang.str() + "]\n";
}

/// P-1 fixed boundaries, balancing off.
SlabOptions fixed(std::vector<Real> b) {
  SlabOptions o;
  o.boundaries = std::move(b);
  o.balance_every = 0;
  o.imbalance_threshold = 1e300;
  return o;
}

// ---- tests ----

TEST(MpiIdentity, VibratedBed2dMigratesAndRebalances) {
  const std::string text = vibrated_bed_2d();
  const long long steps = 2000;
  const auto serial = reference<2>(text, steps);
  SlabOptions opt;
  opt.balance_every = 4;  // several rebalances within the run
  const SlabResult par = run_slab<2>(text, steps, opt);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0) << "no grain crossed a slab boundary: the scene tests too little";
  EXPECT_GE(par.rebuilds, 8);
  EXPECT_GE(par.balances, 2);
  EXPECT_GE(par.max_imbalance, 1.0);
}

TEST(MpiIdentity, SettlingBed3dVerlet) {
  const std::string text = settling_bed_3d();
  const long long steps = 400;
  const auto serial = reference<3>(text, steps);
  const SlabResult par = run_slab<3>(text, steps);
  expect_identical(serial, par);
  EXPECT_GE(par.rebuilds, 2);
  EXPECT_GT(par.migrated, 0);
}

/// The scene with [contact] friction = "capped" (each contact's h / m_t from both grains'
/// masses and inertias, ghosts' included), 1 rank against the slabs.
template <int D>
void capped_identity(std::string text, long long steps) {
  const std::string key = "friction = \"regularized\"";
  text.replace(text.find(key), key.size(), "friction = \"capped\"");
  const auto serial = reference<D>(text, steps);
  const SlabResult par = run_slab<D>(text, steps);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}
/// The scene with Hertz from E and nu (each contact's k = (4/3) E* sqrt(R*) from both grains'
/// radii, ghosts' included) and a restitution for the dashpot, 1 rank against the slabs.
template <int D>
void moduli_identity(std::string text, long long steps) {
  const std::string key = "[contact]\n", k = "stiffness = 1.0e4\n", z = "damping_ratio = 0.3\n";
  text.replace(text.find(key), key.size(), key + "normal = \"hertz\"\n");
  text.replace(text.find(k), k.size(), "youngs_modulus = 1.0e7\npoisson_ratio = 0.3\n");
  text.replace(text.find(z), z.size(), "restitution = 0.6\n");
  const auto serial = reference<D>(text, steps);
  const SlabResult par = run_slab<D>(text, steps);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}
TEST(MpiIdentity, HertzFromModuliSettlingBed3dVerlet) { moduli_identity<3>(settling_bed_3d(), 400); }

/// `after` (a scene with rolling resistance or cohesion) against `before` (the same without
/// them): it must change the trajectory, and the slabs must reproduce its 1-rank run bit for bit.
template <int D>
void changed_and_identical(const std::string& before, const std::string& after, long long steps) {
  const auto plain = reference<D>(before, steps);
  const auto serial = reference<D>(after, steps);
  if (world_rank() == 0) {
    ASSERT_EQ(serial.size(), plain.size());
    EXPECT_NE(std::memcmp(serial.data(), plain.data(), serial.size() * sizeof(Row)), 0);
  }
  const SlabResult par = run_slab<D>(after, steps);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}

/// The scene with rolling resistance and cohesion (contact/rolling_cohesion.hpp: a pass of its
/// own after the contact loop, order-free sums of its own), 1 rank against the slabs. jkr: Hertz
/// from E and nu with JKR's adhesion (contacts beyond touching, down to the neck, formed ones
/// kept in the history), else the simplified JKR on the scene's linear law.
template <int D>
void surface_identity(std::string text, long long steps, bool jkr) {
  const std::string z = "damping_ratio = 0.3\n";
  if (jkr) {
    const std::string key = "[contact]\n", k = "stiffness = 1.0e4\n";
    text.replace(text.find(key), key.size(), key + "normal = \"hertz\"\n");
    text.replace(text.find(k), k.size(), "youngs_modulus = 1.0e7\npoisson_ratio = 0.3\n");
  }
  std::string after = text;
  after.replace(after.find(z), z.size(),
                z + (jkr ? "rolling_friction = 0.05\nsurface_energy = 0.05\n"
                         : "rolling_friction = 0.1\ncohesion_energy_density = 1.0e5\n"));
  changed_and_identical<D>(text, after, steps);
}
TEST(MpiIdentity, RollingAndSimplifiedJkrVibratedBed2d) { surface_identity<2>(vibrated_bed_2d(), 2000, false); }
TEST(MpiIdentity, RollingAndSimplifiedJkrSettlingBed3dVerlet) { surface_identity<3>(settling_bed_3d(), 400, false); }
TEST(MpiIdentity, RollingAndJkrSettlingBed3dVerlet) { surface_identity<3>(settling_bed_3d(), 400, true); }
/// The scene with EPSD rolling resistance (its spring in the contact history, migrating with the
/// grains), with the regularized friction or with the tangential spring (in both runs).
template <int D>
void epsd_identity(std::string text, long long steps, bool spring) {
  const std::string z = "damping_ratio = 0.3\n", key = "[contact]\n";
  if (spring) {
    const std::string f = "friction = \"regularized\"";
    text.replace(text.find(f), f.size(), "friction = \"spring\"");
  }
  std::string after = text;
  after.replace(after.find(z), z.size(), z + "rolling_friction = 0.1\nrolling_damping = 0.3\n");
  after.replace(after.find(key), key.size(), key + "rolling = \"epsd\"\n");
  changed_and_identical<D>(text, after, steps);
}
TEST(MpiIdentity, EpsdRollingVibratedBed2d) { epsd_identity<2>(vibrated_bed_2d(), 2000, false); }
TEST(MpiIdentity, EpsdRollingAndSpringVibratedBed2d) { epsd_identity<2>(vibrated_bed_2d(), 2000, true); }
TEST(MpiIdentity, EpsdRollingSettlingBed3dVerlet) { epsd_identity<3>(settling_bed_3d(), 400, false); }

TEST(MpiIdentity, CappedFrictionVibratedBed2d) { capped_identity<2>(vibrated_bed_2d(), 2000); }
/// The scene with friction = "spring" (tangential springs kept in the pairs' and the walls'
/// contact history, migrating with their grains), 1 rank against the slabs.
template <int D>
void spring_identity(std::string text, long long steps) {
  const std::string key = "friction = \"regularized\"";
  text.replace(text.find(key), key.size(), "friction = \"spring\"");
  const auto serial = reference<D>(text, steps);
  const SlabResult par = run_slab<D>(text, steps);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}
/// settling_bed_3d with its open box as a mesh (10 triangles of an STL: the box without its
/// top), turning slowly about the vertical axis through its centre (0.5 rad/s).
std::string mesh_bin_3d() {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("granula_mpi_identity_bin_np" + std::to_string(world_size()) + ".stl"))
          .string();
  if (world_rank() == 0) {
    std::ofstream f(path);
    auto c = [](int i) {
      return std::to_string(i & 1 ? 0.1 : 0.0) + " " + std::to_string(i & 2 ? 0.3 : 0.0) + " " +
             std::to_string(i & 4 ? 0.1 : 0.0);
    };
    const int q[5][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1}, {0, 1, 3, 2}, {4, 6, 7, 5}};
    f << "solid bin\n";
    for (const auto& fc : q) {
      const int tris[2][3] = {{fc[0], fc[1], fc[2]}, {fc[0], fc[2], fc[3]}};
      for (const auto& t : tris) {
        f << "facet normal 0 0 0\nouter loop\n";
        for (int k : t) f << "vertex " << c(k) << "\n";
        f << "endloop\nendfacet\n";
      }
    }
    f << "endsolid bin\n";
  }
  MPI_Barrier(MPI_COMM_WORLD);
  std::string text = settling_bed_3d();
  const std::string box = "type = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.3, 0.1]\nopen = [\"+y\"]\n";
  text.replace(text.find(box), box.size(),
               "type = \"mesh\"\nfile = \"" + path +
                   "\"\nmotion = { rotation = { center = [0.05, 0.0, 0.05], axis = [0.0, 1.0, 0.0], omega = 0.5 } }\n");
  return text;
}
TEST(MpiIdentity, MeshBinTurningSettlingBed3dVerlet) {
  const std::string text = mesh_bin_3d();
  const auto serial = reference<3>(text, 400);
  const SlabResult par = run_slab<3>(text, 400);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}
TEST(MpiIdentity, MeshBinTangentialSpring3dVerlet) { spring_identity<3>(mesh_bin_3d(), 400); }
TEST(MpiIdentity, EpsdRollingAndSpringMeshBin3dVerlet) { epsd_identity<3>(mesh_bin_3d(), 400, true); }
TEST(MpiIdentity, TangentialSpringVibratedBed2d) { spring_identity<2>(vibrated_bed_2d(), 2000); }
TEST(MpiIdentity, TangentialSpringSettlingBed3dVerlet) { spring_identity<3>(settling_bed_3d(), 400); }
TEST(MpiIdentity, CappedFrictionSettlingBed3dVerlet) { capped_identity<3>(settling_bed_3d(), 400); }
/// The tangential spring with its dashpot ([contact] tangential_damping): it changes the run,
/// and the slabs reproduce its 1-rank run bit for bit.
template <int D>
void damped_spring_identity(std::string text, long long steps) {
  const std::string key = "friction = \"regularized\"";
  text.replace(text.find(key), key.size(), "friction = \"spring\"");
  std::string damped = text;
  const std::string spring = "friction = \"spring\"";
  damped.replace(damped.find(spring), spring.size(), spring + "\ntangential_damping = true");
  changed_and_identical<D>(text, damped, steps);
}
TEST(MpiIdentity, DampedTangentialSpringSettlingBed3dVerlet) { damped_spring_identity<3>(settling_bed_3d(), 400); }
TEST(MpiIdentity, DampedTangentialSpringVibratedBed2d) { damped_spring_identity<2>(vibrated_bed_2d(), 2000); }

/// The scene with [contact] match_step = true, 1 rank against the slabs.
template <int D>
void step_matched_identity(std::string text, long long steps) {
  const std::string key = "[contact]\n";
  text.replace(text.find(key), key.size(), key + "match_step = true\n");
  const auto serial = reference<D>(text, steps);
  const SlabResult par = run_slab<D>(text, steps);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}

// Two materials 10 apart in stiffness (hard disks dropped onto the shaken bed; their units
// 2^2 apart): each grain's fixed-point sums are in its own material's unit, a pair's two
// grains rounded apart (contact/fixed_sum.hpp); still the same bits on any rank count.
TEST(MpiIdentity, VibratedBed2dTwoUnits) {
  std::string text = vibrated_bed_2d() + R"(
[[material]]
name = "hard"
density = 2500.0
stiffness = 1.0e5
friction = 0.3
damping_ratio = 0.2

[[particles]]
generator = "lattice"
count = 40
radius = 0.002
material = "hard"
velocity = [0.0, -0.5]
region = { min = [0.01, 0.057], max = [0.19, 0.066] }
)";
  const long long steps = 2000;
  const auto serial = reference<2>(text, steps);
  const SlabResult par = run_slab<2>(text, steps);
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0);
}

// [contact] match_step: the matched stiffness and dashpot of every pair and wall contact are
// resolved from the pair's masses at each list build, on whichever rank holds it (Verlet);
// with RK2 the contacts that start or end inside a step also read the grains' positions at
// the step's start, ghosts included (rk2 keeps the ghosts' stage-1 positions).
/// The scene with rk2_adaptive: one global step for all ranks by a max-reduction of the error
/// norm (exact), the same bits on any rank count.
template <int D>
void adaptive_identity(std::string text, long long steps, int min_migrated = 1) {
  const std::size_t at = text.find("integrator = \"");
  text.replace(at, text.find('\n', at) - at, "integrator = \"rk2_adaptive\"\ntolerance = 1e-4");
  const auto serial = reference<D>(text, steps);
  const SlabResult par = run_slab<D>(text, steps);
  expect_identical(serial, par);
  EXPECT_GE(par.migrated, min_migrated);
}
// (The beds' sticking contacts hold the step at ~1e-7 s: no grain crosses a slab boundary in
// these steps, but many contacts straddle one. The flying grains migrate.)
TEST(MpiIdentity, VibratedBed2dAdaptive) { adaptive_identity<2>(vibrated_bed_2d(), 1500, 0); }
TEST(MpiIdentity, SettlingBed3dAdaptive) { adaptive_identity<3>(settling_bed_3d(), 300, 0); }
TEST(MpiIdentity, FlyingGrains2dAdaptive) { adaptive_identity<2>(flying_grains_2d(), 1500); }

TEST(MpiIdentity, SettlingBed3dStepMatched) { step_matched_identity<3>(settling_bed_3d(), 400); }
TEST(MpiIdentity, VibratedBed2dStepMatchedRk2) { step_matched_identity<2>(vibrated_bed_2d(), 600); }
// Verlet's hat-weighted onset (ForceInput::hat) reads the ghosts' inverse masses and clump ids.
TEST(MpiIdentity, VibratedBed2dStepMatchedVerlet) {
  std::string text = vibrated_bed_2d();
  const std::size_t at = text.find("integrator = \"");
  text.replace(at, text.find('\n', at) - at, "integrator = \"verlet\"");
  step_matched_identity<2>(text, 600);
}

TEST(MpiIdentity, GrainsFlyAcrossSeveralSlabsBetweenRebuilds) {
  const std::string text = flying_grains_2d();
  const long long steps = 3000;
  const auto serial = reference<2>(text, steps);
  const SlabResult par = run_slab<2>(text, steps, fixed({}));
  expect_identical(serial, par);  // includes: every id 0..119 exactly once
  EXPECT_EQ(par.global_count, 120);
  EXPECT_GT(par.migrated, 0);
  if (world_size() >= 3) {
    EXPECT_GT(par.far_migrated, 0) << "no grain skipped a slab";
  }
}

TEST(MpiIdentity, EmptyRanksStillWork) {
  // 2 ranks: rank 0's slab is x < 0, left of every grain; 3: rank 1's slab has zero width;
  // 4: and rank 3 gets the empty right half.
  const int P = world_size();
  std::vector<Real> b = P == 2 ? std::vector<Real>{0.0} : std::vector<Real>{0.025, 0.025};
  for (int r = 3; r < P; ++r) b.push_back(0.06 + 0.01 * (r - 3));
  const std::string text = half_box_2d();
  const long long steps = 1000;
  const auto serial = reference<2>(text, steps);
  const SlabResult par = run_slab<2>(text, steps, fixed(b));
  expect_identical(serial, par);
  EXPECT_EQ(par.min_owned_seen, 0) << "no rank was empty";
  if (P >= 3) {
    EXPECT_GT(par.migrated, 0);
  }
}

template <int D>
void straddling_contact() {
  // Boundaries 0.05, 0.0501, ...: the left grains on rank 0, the right ones on rank P-1.
  std::vector<Real> b;
  for (int r = 1; r < world_size(); ++r) b.push_back(0.05 + 1e-4 * (r - 1));
  const std::string text = straddling_pairs(D);
  // Zero steps: the forces of the first evaluation (Verlet primes them at initialize).
  const auto serial = reference<D>(text, 0);
  const SlabResult par = run_slab<D>(text, 0, fixed(b));
  expect_identical(serial, par);
  if (world_rank() == 0) {
    for (const Row& r : serial) EXPECT_NE(r.f[0], 0.0) << "grain " << r.id << " is not in contact";
  }
  // One more: a whole step, force evaluation at the new positions included.
  const auto serial1 = reference<D>(text, 1);
  expect_identical(serial1, run_slab<D>(text, 1, fixed(b)));
}

TEST(MpiIdentity, ContactStraddlingABoundary2d) { straddling_contact<2>(); }
TEST(MpiIdentity, ContactStraddlingABoundary3d) { straddling_contact<3>(); }

// ---- the contact history (contact::ContactHistory): a law's memory, rank-invariant ----

MetisOptions often();

/// One contact record (owner, partner, the impulse), for memcmp.
struct HRow {
  std::int64_t id;  ///< the owner grain (gather_by_id's key)
  std::int64_t partner;
  double impulse;
};

std::vector<HRow> history_rows(const granula::particles::ContactRecords& r) {
  std::vector<HRow> rows(r.size());
  for (std::size_t k = 0; k < r.size(); ++k) rows[k] = HRow{r.owner[k], r.partner[k], r.state_of(k)[0]};
  return rows;
}

void sort_rows(std::vector<HRow>& rows) {
  std::sort(rows.begin(), rows.end(),
            [](const HRow& a, const HRow& b) { return a.id != b.id ? a.id < b.id : a.partner < b.partner; });
}

/// The scene with [contact] history = "impulse" after `steps` steps: the states and every
/// contact record, alone on rank 0 (serial) or on the world (dom), gathered on rank 0.
template <int D>
std::pair<std::vector<Row>, std::vector<HRow>> run_history(const std::string& text, long long steps,
                                                           std::unique_ptr<MpiDomain<D>> dom) {
  const auto cfg = granula::io::parse_case_string(text, "<history>");
  std::unique_ptr<granula::sim::Simulation<D>> sim;
  if (dom)
    sim = granula::sim::build_simulation<D>(cfg, std::move(dom));
  else
    sim = granula::sim::build_simulation<D>(cfg);
  sim->initialize();
  sim->run_steps(steps);
  EXPECT_NE(sim->history(), nullptr);
  auto rows = state_rows(sim->store());
  auto hist = history_rows(sim->contact_records());
  if (sim->domain().size() > 1) {
    rows = granula_test::gather_by_id(rows);
    hist = granula_test::gather_by_id(hist);
  }
  sort_by_id(rows);
  sort_rows(hist);
  return {rows, hist};
}

/// Records in pairs: every contact with a state twice (under each grain), equal copies.
void expect_paired(const std::vector<HRow>& h) {
  std::size_t unpaired = 0;
  for (const HRow& r : h) {
    const auto it = std::lower_bound(h.begin(), h.end(), HRow{r.partner, r.id, 0}, [](const HRow& a, const HRow& b) {
      return a.id != b.id ? a.id < b.id : a.partner < b.partner;
    });
    if (it == h.end() || it->id != r.partner || it->partner != r.id || std::memcmp(&it->impulse, &r.impulse, 8) != 0)
      ++unpaired;
  }
  EXPECT_EQ(unpaired, 0u) << "records without their equal copy under the partner";
}

template <int D>
void history_identity(std::string text, long long steps, bool metis) {
  const std::string key = "friction = \"regularized\"\n";
  text.replace(text.find(key), key.size(), key + "history = \"impulse\"\n");
  std::pair<std::vector<Row>, std::vector<HRow>> serial;
  if (world_rank() == 0) serial = run_history<D>(text, steps, nullptr);
  std::unique_ptr<MpiDomain<D>> dom;
  if (metis)
    dom = std::make_unique<MetisDomain<D>>(MPI_COMM_WORLD, often());
  else
    dom = std::make_unique<SlabDomain<D>>(MPI_COMM_WORLD, SlabOptions{});
  const auto par = run_history<D>(text, steps, std::move(dom));
  if (world_rank() != 0) return;
  ASSERT_EQ(serial.first.size(), par.first.size());
  EXPECT_EQ(std::memcmp(serial.first.data(), par.first.data(), serial.first.size() * sizeof(Row)), 0);
  ASSERT_GT(serial.second.size(), 300u) << "too few contacts with a state: the scene tests too little";
  ASSERT_EQ(serial.second.size(), par.second.size());
  std::size_t bad = 0, positive = 0;
  for (std::size_t k = 0; k < serial.second.size(); ++k) {
    bad += std::memcmp(&serial.second[k], &par.second[k], sizeof(HRow)) != 0;
    positive += serial.second[k].impulse > 0;
  }
  EXPECT_EQ(bad, 0u) << "of " << serial.second.size() << " contact records differ from the serial run";
  EXPECT_EQ(positive, serial.second.size()) << "an impulse that is not positive";
  expect_paired(par.second);
}

TEST(MpiIdentity, ContactHistoryVibratedBed2dRk2) { history_identity<2>(vibrated_bed_2d(), 8000, false); }
TEST(MpiIdentity, ContactHistorySettlingBed3dVerlet) { history_identity<3>(settling_bed_3d(), 400, false); }

// ---- the same scenes on a METIS partition ----

/// Repartition at every 3rd rebuild, and whenever max/mean passes 1.02.
MetisOptions often() {
  MetisOptions o;
  o.balance_every = 3;
  o.imbalance_threshold = 1.02;
  o.min_interval = 1;
  return o;
}

TEST(MpiIdentityMetis, VibratedBed2dMigratesAndRepartitions) {
  const std::string text = vibrated_bed_2d();
  const long long steps = 2000;
  const auto serial = reference<2>(text, steps);
  const SlabResult par = run_metis<2>(text, steps, often());
  expect_identical(serial, par);
  EXPECT_GT(par.migrated, 0) << "no grain changed rank: the scene tests too little";
  EXPECT_GE(par.balances, 2);
  EXPECT_GE(par.max_imbalance, 1.0);
}

TEST(MpiIdentityMetis, SettlingBed3dVerlet) {
  const std::string text = settling_bed_3d();
  const long long steps = 400;
  const auto serial = reference<3>(text, steps);
  const SlabResult par = run_metis<3>(text, steps, often());
  expect_identical(serial, par);
  EXPECT_GE(par.rebuilds, 2);
  EXPECT_GT(par.migrated, 0);
}

TEST(MpiIdentityMetis, GrainsFlyAcrossSubdomainsBetweenRebuilds) {
  const std::string text = flying_grains_2d();
  const long long steps = 3000;
  const auto serial = reference<2>(text, steps);
  const SlabResult par = run_metis<2>(text, steps);
  expect_identical(serial, par);
  EXPECT_EQ(par.global_count, 120);
  EXPECT_GT(par.migrated, 0);
}

TEST(MpiIdentityMetis, HalfEmptyBox) {
  const std::string text = half_box_2d();
  const long long steps = 1000;
  const auto serial = reference<2>(text, steps);
  expect_identical(serial, run_metis<2>(text, steps, often()));
}

template <int D>
void straddling_metis() {
  const std::string text = straddling_pairs(D);
  const auto serial = reference<D>(text, 1);
  expect_identical(serial, run_metis<D>(text, 1));
}

TEST(MpiIdentityMetis, ContactPairs2d) { straddling_metis<2>(); }
TEST(MpiIdentityMetis, ContactPairs3d) { straddling_metis<3>(); }

}  // namespace

TEST(MpiIdentityMetis, ContactHistoryVibratedBed2dRk2) { history_identity<2>(vibrated_bed_2d(), 8000, true); }

namespace {

/// Simulation::reduce_flags between steps, as the run loop's blow-up guard calls it: the flags
/// come back ORed over the ranks, and the next step's list test takes the bound it carried, so
/// a step without a rebuild makes exactly one reduction (counted by parallel::comm_counts);
/// the trajectory is the serial run's (without reduce_flags) bit for bit, rebuilds included.
template <int D>
void one_reduction_a_step(const std::string& text, long long steps) {
  const auto serial = reference<D>(text, steps);
  const auto cfg = granula::io::parse_case_string(text, "<parallel>");
  auto sim = granula::sim::build_simulation<D>(cfg, std::make_unique<SlabDomain<D>>(MPI_COMM_WORLD, SlabOptions{}));
  sim->initialize();
  const int mine = 1 << (world_rank() % 3), all = world_size() >= 3 ? 7 : world_size() == 2 ? 3 : 1;
  long long quiet = 0, quiet_reductions = 0, bad_flags = 0;
  for (long long k = 0; k < steps; ++k) {
    const granula::parallel::CommCounts before = granula::parallel::comm_counts();
    const long long builds = sim->rebuilds() + sim->wall_rebuilds();
    sim->step();
    (void)sim->scan_state();  // (as the guard: its pass, which the bound then reads)
    if (sim->reduce_flags(mine) != all) ++bad_flags;
    const granula::parallel::CommCounts c = granula::parallel::comm_counts() - before;
    if (k > 0 && sim->rebuilds() + sim->wall_rebuilds() == builds) {
      ++quiet;
      quiet_reductions += c.reductions;
    }
  }
  SlabResult par;
  par.rows = granula_test::gather_by_id(state_rows(sim->store()));
  par.global_count = sim->global_count();
  expect_identical(serial, par);
  EXPECT_EQ(bad_flags, 0);
  EXPECT_GE(sim->rebuilds(), 2);
  EXPECT_GT(quiet, steps / 2);
  EXPECT_EQ(quiet_reductions, quiet) << "reductions in " << quiet << " steps without a rebuild";
}

}  // namespace

TEST(MpiIdentity, OneReductionAStepSettlingBed3dVerlet) { one_reduction_a_step<3>(settling_bed_3d(), 400); }
TEST(MpiIdentity, OneReductionAStepVibratedBed2dRk2) { one_reduction_a_step<2>(vibrated_bed_2d(), 2000); }
