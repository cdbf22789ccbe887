// Periodic boundaries at several ranks: grains that cross the periodic faces many times give
// bit for bit the serial run's state (id, x, v, w, f, tq and the image counters) with the slab
// domain (its first and last slabs meet across the boundary) and the METIS domain:
//  - 2D, periodic in x, a floor below, tangential springs (the contact records of pairs across
//    the boundary), RK2;
//  - 3D, periodic in x and z (the corners' images), a floor below, velocity Verlet;
//  - 2D, periodic in x and y (no wall at all: a gas), RK2;
//  - 2D, periodic in x, a floor of the period's length (a finite wall: which side of the face
//    a grain's centre lies on between rebuilds matters to it), where the rebuilds must also
//    come at the serial run's steps (their bound from the global maxima of the displacement and
//    the speed, not from each rank's sum of its own).
// Runs under mpiexec (main in mpi_main.cpp) at 2, 3 and 4 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/parallel/metis_domain.hpp"
#include "granula/parallel/slab_domain.hpp"
#include "granula/sim/builder.hpp"
#include "mpi_test_util.hpp"

namespace {

using granula_test::world_rank;

using Row = granula_test::StateRow;
using granula_test::state_rows;

/// 2D: 200 disks thrown sideways at 2 m/s over a floor, periodic in x (0.1 m).
std::string scene_2d() {
  return R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = "rk2"
seed = 5
domain_min = [0.0, -0.05]
domain_max = [0.1, 0.3]
periodic = ["x"]

[contact]
friction = "spring"

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.5
viscosity = 1.0
damping_ratio = 0.3

[[wall]]
type = "line"
point = [0.0, 0.0]
normal = [0.0, 1.0]

[[particles]]
generator = "random"
count = 200
size = { distribution = "uniform", min = 0.002, max = 0.0025 }
velocity = [2.0, -1.0]
region = { min = [0.0025, 0.003], max = [0.0975, 0.1] }
)";
}

/// 3D: 300 balls, periodic in x and z (0.06 m each), thrown diagonally over a floor.
std::string scene_3d() {
  return R"(
[simulation]
dimension = 3
dt = 1e-5
duration = 1.0
integrator = "verlet"
seed = 9
domain_min = [0.0, -0.05, 0.0]
domain_max = [0.06, 0.3, 0.06]
periodic = ["x", "z"]

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.5
viscosity = 1.0
damping_ratio = 0.3

[[wall]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]

[[particles]]
generator = "random"
count = 300
size = { distribution = "uniform", min = 0.0025, max = 0.003 }
velocity = [1.5, -1.0, 1.0]
region = { min = [0.003, 0.004, 0.003], max = [0.057, 0.06, 0.057] }
)";
}

/// 2D gas, periodic in x and y, no walls, no gravity.
std::string scene_gas() {
  return R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = "rk2"
gravity = [0.0, 0.0]
seed = 2
domain_min = [0.0, 0.0]
domain_max = [0.08, 0.08]
periodic = ["x", "y"]

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.3
damping_ratio = 0.1

[[particles]]
generator = "random"
count = 200
size = { distribution = "uniform", min = 0.0015, max = 0.002 }
velocity = [1.0, 1.7]
region = { min = [0.002, 0.002], max = [0.078, 0.078] }

[[particles]]
generator = "random"
count = 60
radius = 0.0015
velocity = [-2.0, 0.5]
region = { min = [0.002, 0.002], max = [0.078, 0.078] }
)";
}

/// 2D: 18 disks sliding at 0.6 m/s over a floor exactly one period (0.02 m) long, periodic in x.
std::string scene_finite_floor() {
  return R"(
[simulation]
dimension = 2
dt = 1.0e-5
duration = 0.3
seed = 4
gravity = [0.0, -9.81]
skin = 0.0008
domain_min = [0.0, -0.01]
domain_max = [0.02, 0.03]
periodic = ["x"]

[[material]]
density = 2500.0
stiffness = 2.0e3
shell = 0.05
friction = 0.3
damping_ratio = 0.3

[[wall]]
type = "floor"
center = [0.01, 0.0]
u = [0.01, 0.0]

[[wall]]
type = "line"
point = [0.0, -0.008]
normal = [0.0, 1.0]

[[particles]]
generator = "lattice"
count = 18
radius = 0.001
jitter = 0.3
velocity = [0.6, 0.0]
region = { min = [0.0, 0.0], max = [0.02, 0.0045] }
)";
}

/// The last run's neighbour-list builds (serial: rank 0's).
long long g_rebuilds = 0;

template <int D, class Domain>
std::vector<Row> run(const std::string& text, long long steps, std::unique_ptr<Domain> dom) {
  const auto cfg = granula::io::parse_case_string(text, "<periodic>");
  auto sim = granula::sim::build_simulation<D>(cfg, std::move(dom));
  sim->initialize();
  sim->run_steps(steps);
  g_rebuilds = sim->rebuilds();
  return granula_test::gather_by_id(state_rows(sim->store()));
}

template <int D>
std::vector<Row> serial(const std::string& text, long long steps) {
  if (world_rank() != 0) return {};
  const auto cfg = granula::io::parse_case_string(text, "<serial>");
  auto sim = granula::sim::build_simulation<D>(cfg);
  sim->initialize();
  sim->run_steps(steps);
  g_rebuilds = sim->rebuilds();
  auto rows = state_rows(sim->store());
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
  return rows;
}

void expect_identical(const std::vector<Row>& a, const std::vector<Row>& b, std::size_t n, const char* what) {
  if (world_rank() != 0) return;
  ASSERT_EQ(a.size(), n);
  ASSERT_EQ(b.size(), a.size());
  std::size_t bad = 0;
  long long crossed = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (std::memcmp(&a[k], &b[k], sizeof(Row)) != 0 && bad++ == 0)
      ADD_FAILURE() << what << ": grain " << a[k].id << " differs: x0 " << a[k].x[0] << " vs " << b[k].x[0]
                    << ", image " << a[k].image[0] << " vs " << b[k].image[0];
    for (int d = 0; d < 3; ++d) crossed += std::abs(a[k].image[d]);
  }
  EXPECT_EQ(bad, 0u) << what << ": grains differ from the serial run";
  std::printf("[ measured ] %s: %zu grains, %zu differ; %lld periods crossed in all\n", what, a.size(), bad, crossed);
  EXPECT_GT(crossed, static_cast<long long>(n / 2)) << "too few crossings: the scene tests too little";
}

template <int D>
void identity(const std::string& text, long long steps, std::size_t n, const char* tag) {
  const auto ref = serial<D>(text, steps);
  const long long builds = g_rebuilds;
  const auto slabs =
      run<D>(text, steps,
             std::make_unique<granula::parallel::SlabDomain<D>>(MPI_COMM_WORLD, granula::parallel::SlabOptions{}));
  expect_identical(ref, slabs, n, (std::string(tag) + ", slabs").c_str());
  if (world_rank() == 0) {
    EXPECT_EQ(g_rebuilds, builds) << tag << ", slabs: the rebuilds came at other steps";
  }
  granula::parallel::MetisOptions mo;
  const auto metis = run<D>(text, steps, std::make_unique<granula::parallel::MetisDomain<D>>(MPI_COMM_WORLD, mo));
  expect_identical(ref, metis, n, (std::string(tag) + ", metis").c_str());
  if (world_rank() == 0) {
    EXPECT_EQ(g_rebuilds, builds) << tag << ", metis: the rebuilds came at other steps";
  }
}

TEST(PeriodicMpi, SidewaysThrowOverAFloorWithSpringsRk2) { identity<2>(scene_2d(), 4000, 200, "2D x"); }
TEST(PeriodicMpi, DiagonalThrowPeriodicInXAndZVerlet3d) { identity<3>(scene_3d(), 3000, 300, "3D x z"); }
TEST(PeriodicMpi, GasPeriodicInXAndYRk2) { identity<2>(scene_gas(), 3000, 260, "2D gas x y"); }
TEST(PeriodicMpi, SlidingOverAFloorOneLongRk2) { identity<2>(scene_finite_floor(), 30000, 18, "2D finite floor"); }

}  // namespace
