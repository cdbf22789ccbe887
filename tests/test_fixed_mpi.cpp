// Fixed grains at several ranks: a scene with held, harmonic and rotating fixed blocks
// among falling grains gives bit for bit the serial run's state (id, x, v, w, f, tq) with the
// slab and the METIS domains, for RK2 and velocity Verlet (the turning pair sweeps 2.5 rad
// about the box's middle, x = 0.1: at 2 ranks both of them change rank, seen in the 'rank'
// dataset of the same scene run by the command line). A fixed grain stirring a closed box (harmonic and turning)
// does work that series.csv's energy balance counts in wall_work: the balance closes to the
// scheme's error, as with a wall stirring. Runs under mpiexec (main in mpi_main.cpp).
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <memory>
#include <string>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/parallel/metis_domain.hpp"
#include "granula/parallel/slab_domain.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/runner.hpp"
#include "mpi_test_util.hpp"

namespace {

using granula_test::world_rank;

using Row = granula_test::StateRow;
using granula_test::state_rows;

/// 4 held disks, 2 on a harmonic law along x, 2 turning about (0.1, 0.1) at 100 rad/s, and 250
/// disks thrown down on them in a box.
std::string scene(const std::string& integrator) {
  return R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = ")" +
         integrator + R"("
seed = 11

[contact]
friction = "capped"

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.5
viscosity = 1.0
damping_ratio = 0.3

[[wall]]
type = "box"
min = [0.0, 0.0]
max = [0.2, 0.3]
open = ["+y"]

[[particles]]
fixed = true
radius = 0.008
positions = [[0.03, 0.02], [0.07, 0.02], [0.11, 0.02], [0.15, 0.02]]

[[particles]]
radius = 0.006
positions = [[0.05, 0.05], [0.15, 0.05]]
motion = { type = "harmonic", axis = [1.0, 0.0], amplitude = 0.01, frequency = 9.0 }

[[particles]]
radius = 0.005
positions = [[0.08, 0.1], [0.12, 0.1]]
motion = { rotation = { center = [0.1, 0.1], omega = 100.0 } }

[[particles]]
generator = "random"
count = 250
size = { distribution = "uniform", min = 0.002, max = 0.0025 }
velocity = [0.0, -1.0]
region = { min = [0.005, 0.065], max = [0.195, 0.29] }
)";
}

template <class Domain>
std::vector<Row> run(const std::string& text, long long steps, std::unique_ptr<Domain> dom, long long* migrated) {
  const auto cfg = granula::io::parse_case_string(text, "<fixed>");
  const Domain* d = dom.get();
  auto sim = granula::sim::build_simulation<2>(cfg, std::move(dom));
  sim->initialize();
  sim->run_steps(steps);
  if (migrated) {
    long long m = d->stats().migrated, out = 0;
    MPI_Allreduce(&m, &out, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
    *migrated = out;
  }
  return granula_test::gather_by_id(state_rows(sim->store()));
}

std::vector<Row> serial(const std::string& text, long long steps) {
  if (world_rank() != 0) return {};
  const auto cfg = granula::io::parse_case_string(text, "<serial>");
  auto sim = granula::sim::build_simulation<2>(cfg);
  sim->initialize();
  sim->run_steps(steps);
  auto rows = state_rows(sim->store());
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
  return rows;
}

void expect_identical(const std::vector<Row>& a, const std::vector<Row>& b) {
  if (world_rank() != 0) return;
  ASSERT_EQ(a.size(), 258u);
  ASSERT_EQ(b.size(), a.size());
  std::size_t bad = 0;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (std::memcmp(&a[k], &b[k], sizeof(Row)) != 0 && bad++ == 0)
      ADD_FAILURE() << "grain " << a[k].id << " differs: x0 " << a[k].x[0] << " vs " << b[k].x[0];
  EXPECT_EQ(bad, 0u) << "grains differ from the serial run";
  // The fixed grains took forces (the falling grains reached them), and the held ones kept
  // their places and zero velocities.
  double fsum = 0;
  for (std::size_t k = 0; k < 8; ++k) fsum += std::abs(a[k].f[0]) + std::abs(a[k].f[1]);
  std::printf("[ measured ] %zu grains identical but %zu; |f| summed over the 8 fixed grains %.3e N\n", a.size(), bad,
              fsum);
  EXPECT_GT(fsum, 0) << "no falling grain reached a fixed grain: the scene tests too little";
  const double held_x[4] = {0.03, 0.07, 0.11, 0.15};
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(a[k].x[0], held_x[k]);
    EXPECT_EQ(a[k].x[1], 0.02);
    EXPECT_EQ(a[k].v[0], 0.0);
    EXPECT_EQ(a[k].v[1], 0.0);
  }
}

void identity(const std::string& integrator) {
  const std::string text = scene(integrator);
  const long long steps = 2500;
  const auto ref = serial(text, steps);
  long long migrated = 0;
  const auto slabs =
      run(text, steps, std::make_unique<granula::parallel::SlabDomain<2>>(MPI_COMM_WORLD, granula::parallel::SlabOptions{}),
          &migrated);
  expect_identical(ref, slabs);
  if (world_rank() == 0) std::printf("[ measured ] %s: %lld migrations (slabs)\n", integrator.c_str(), migrated);
  EXPECT_GT(migrated, 0);
  granula::parallel::MetisOptions mo;
  const auto metis = run(text, steps, std::make_unique<granula::parallel::MetisDomain<2>>(MPI_COMM_WORLD, mo), nullptr);
  expect_identical(ref, metis);
}

TEST(FixedGrainsMpi, HeldMovedAndTurningBlocksRk2) { identity("rk2"); }
TEST(FixedGrainsMpi, HeldMovedAndTurningBlocksVerlet) { identity("verlet"); }

/// A closed 2D box of 100 disks stirred for 0.02 s (1e4 steps) by a fixed disk on a harmonic
/// law (2 cm, 8 Hz) turning at 30 rad/s, or by a segment wall on the same law: the last row
/// of series.csv (the run on every rank of the world).
std::vector<double> stirred(bool by_grain) {
  const std::string stirrer = by_grain ? R"(
[[particles]]
radius = 0.008
positions = [[0.05, 0.03]]
)"
                                       : R"(
[[wall]]
type = "segment"
a = [0.042, 0.03]
b = [0.058, 0.03]
)";
  const std::string law = by_grain ? "particles" : "wall";
  const std::string text = R"(
[simulation]
dimension = 2
dt = 2e-6
duration = 0.02
seed = 4

[contact]
friction = "capped"

[[material]]
density = 1200.0
stiffness = 1.0e4
friction = 0.4
viscosity = 0.5
damping_ratio = 0.2

[[wall]]
type = "box"
min = [0.0, 0.0]
max = [0.1, 0.1]
)" + stirrer + "[" + law + ".motion]\ntype = \"harmonic\"\naxis = [1.0, 0.0]\namplitude = 0.02\nfrequency = 8.0\n" +
                           "[" + law + R"(.motion.rotation]
center = [0.05, 0.03]
omega = 30.0

[[particles]]
fixed = true
radius = 0.006
positions = [[0.02, 0.06], [0.08, 0.06]]

[[particles]]
generator = "random"
count = 100
radius = 0.003
region = { min = [0.005, 0.005], max = [0.095, 0.095] }

[output]
every = 0.005
energy = true
progress = false
)";
  const auto dir = std::filesystem::temp_directory_path() /
                   ("granula_fixed_stir_" + std::to_string(granula_test::world_size()) + (by_grain ? "_grain" : "_wall"));
  if (world_rank() == 0) std::filesystem::remove_all(dir);
  MPI_Barrier(MPI_COMM_WORLD);
  granula::sim::RunOptions o;
  o.out_dir = dir.string();
  o.out_given = true;
  o.progress = false;
  o.quiet = true;
  std::ostringstream log;
  granula::sim::run_case(granula::io::parse_case_string(text, "<stir>"), o, MPI_COMM_WORLD, log);
  std::vector<double> row;
  if (world_rank() == 0) {
    std::ifstream in(dir / "series.csv");
    std::string line, last;
    while (std::getline(in, line))
      if (!line.empty()) last = line;
    std::stringstream ss(last);
    for (std::string cell; std::getline(ss, cell, ',');) row.push_back(std::stod(cell));
    std::filesystem::remove_all(dir);
  }
  return row;
}

TEST(FixedGrainsMpi, AStirringFixedGrainsWorkClosesTheEnergyBalance) {
  const auto g = stirred(true), w = stirred(false);
  if (world_rank() != 0) return;
  ASSERT_GE(g.size(), 11u);
  ASSERT_GE(w.size(), 11u);
  // time,step,grains,mass,ke_trans,ke_rot,elastic,potential,wall_work,dissipated,balance
  const double work = g[8], balance = g[10], work_w = w[8], balance_w = w[10];
  std::printf("[ measured ] stirred 0.02 s: by a fixed grain wall_work %.4e J, balance %.3e J (%.1e of it); by a wall "
              "%.4e J, balance %.3e J (%.1e); mass %.6e kg (the 100 free disks only)\n",
              work, balance, std::abs(balance / work), work_w, balance_w, std::abs(balance_w / work_w), g[3]);
  EXPECT_GT(work, 1e-4) << "the stirrer did no work: the scene tests too little";
  EXPECT_LT(std::abs(balance), 1e-3 * work) << "the fixed grain's work is not in the balance";
  EXPECT_LT(std::abs(balance_w), 1e-3 * work_w);
  EXPECT_NEAR(g[3], 100 * 1200 * 3.141592653589793 * 0.003 * 0.003 * 0.006, 1e-15) << "the mass counts fixed grains";
}

}  // namespace
