// What users measure (diagnostics::measure over ForceKernel::observe, and the run's
// series.csv / walls.csv), against independent expectations:
//  - the contact table, the per-grain force / torque / contact count / stress and the wall
//    loads are the same bits at 1 rank and on the world (2, 3, 4 ranks; slabs and METIS),
//    after sorting the contacts by their pair of ids;
//  - Newton's third law: the contact forces on all grains plus the loads on all walls sum to
//    zero (to the rounding of the sum);
//  - a settled bed's walls carry its weight within 1e-4 (2D and 3D; with friction the side
//    walls share it, without friction the floor alone carries it);
//  - the energy balance of a closed box of grains with a dashpot, regularised friction and
//    viscosity (no gravity): kinetic + elastic + dissipated stays the initial energy within
//    1e-6 of it over 10^5 steps of 2e-7 s (about 1600 steps a contact; 4.0e-7 RK2, 5.4e-7
//    Verlet, 78 % of it dissipated), and doubling dt multiplies the residual by more than 2.5
//    (its own truncation error, second order: 3.8x RK2, 4.2x Verlet, measured 2026-12-24);
//  - the measures of a state's contacts handed on in blocks of any size are the bits of all of
//    them at once (diagnostics::Measurer).
// Runs under mpiexec (mpi_main.cpp) at 2, 3 and 4 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "granula/core/exact_sum.hpp"
#include "granula/diagnostics/measure.hpp"
#include "granula/io/case_file.hpp"
#include "granula/parallel/metis_domain.hpp"
#include "granula/parallel/slab_domain.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/runner.hpp"
#include "mpi_test_util.hpp"

namespace {

using granula::Id;
using granula::Real;
using granula_test::world_rank;
using granula_test::world_size;
namespace fs = std::filesystem;

std::string bed_2d(double mu, const char* friction = "capped", int count = 300) {
  std::ostringstream o;
  o << R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = "rk2"
seed = 7

[contact]
friction = ")"
    << friction << R"("

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = )"
    << mu << R"(
viscosity = 8.0
damping_ratio = 0.4

[[wall]]
type = "box"
min = [0.0, 0.0]
max = [0.12, 0.4]
open = ["+y"]

[[particles]]
generator = "lattice"
count = )"
    << count << R"(
size = { distribution = "uniform", min = 0.0025, max = 0.003 }
jitter = 0.4
velocity = [0.3, -0.2]
region = { min = [0.0001, 0.0001], max = [0.12, 0.4] }
)";
  return o.str();
}

std::string bed_3d(double mu, const char* friction = "capped") {
  std::ostringstream o;
  o << R"(
[simulation]
dimension = 3
dt = 2e-5
duration = 1.0
integrator = "verlet"
seed = 5

[contact]
friction = ")"
    << friction << R"("

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = )"
    << mu << R"(
viscosity = 8.0
damping_ratio = 0.4

[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.05, 0.3, 0.05]
open = ["+y"]

[[particles]]
generator = "lattice"
count = 300
size = { distribution = "uniform", min = 0.0032, max = 0.004 }
jitter = 0.4
velocity = [0.4, -0.3, 0.2]
region = { min = [0.0001, 0.0001, 0.0001], max = [0.05, 0.3, 0.05] }
)";
  return o.str();
}

/// A contact table row, for memcmp (unused components zero).
struct CRow {
  Id id;  // = i (gather_by_id's key)
  Id j;
  double point[3], normal[3], overlap, fn[3], ft[3];
  Id sliding;
};
/// A grain's measured fields.
struct GRow {
  Id id;
  double f[3], t[3], s[9];
  Id count;
};

template <int D>
struct Measured {
  std::vector<CRow> contacts;  // rank 0
  std::vector<GRow> grains;    // rank 0
  granula::diagnostics::Measures<D> m;
  double weight = 0;  // M g
};

template <int D>
Measured<D> measure_after(const std::string& text, long long steps,
                          std::unique_ptr<granula::parallel::MpiDomain<D>> dom) {
  const auto cfg = granula::io::parse_case_string(text, "<measure>");
  auto sim = dom ? granula::sim::build_simulation<D>(cfg, std::move(dom)) : granula::sim::build_simulation<D>(cfg);
  sim->initialize();
  sim->run_steps(steps);
  std::vector<granula::contact::ObservedContact<D>> obs;
  sim->observe_contacts(obs);
  granula::diagnostics::MeasureRequest<D> req;
  req.grain_fields = true;
  req.contacts = true;
  req.mesh_pressure = true;
  Measured<D> out;
  out.m = granula::diagnostics::measure<D>(obs, sim->store(), sim->walls(), sim->materials(), 0, sim->time(),
                                           sim->domain(), req);
  const auto& R = out.m.rows;
  std::vector<CRow> crows(R.size());
  for (std::size_t k = 0; k < R.size(); ++k) {
    CRow& r = crows[k];
    std::memset(&r, 0, sizeof r);
    r.id = R.i[k];
    r.j = R.j[k];
    for (int c = 0; c < D; ++c) {
      r.point[c] = R.point[k * D + c];
      r.normal[c] = R.normal[k * D + c];
      r.fn[c] = R.force_normal[k * D + c];
      r.ft[c] = R.force_tangential[k * D + c];
    }
    r.overlap = R.overlap[k];
    r.sliding = R.sliding[k];
  }
  const auto& s = sim->store();
  std::vector<GRow> grows(s.n_owned);
  double mass = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    GRow& g = grows[i];
    std::memset(&g, 0, sizeof g);
    g.id = s.id[i];
    for (int c = 0; c < D; ++c) g.f[c] = out.m.force[i](c);
    for (int c = 0; c < granula::kAngDim<D>; ++c) g.t[c] = out.m.torque[i](c);
    for (int c = 0; c < D * D; ++c) g.s[c] = out.m.stress[i * D * D + c];
    g.count = out.m.contact_count[i];
    mass += 1 / s.inv_mass[i];
  }
  double all_mass = 0;
  MPI_Allreduce(&mass, &all_mass, 1, MPI_DOUBLE, MPI_SUM,
                sim->domain().size() == 1 ? MPI_COMM_SELF : MPI_COMM_WORLD);
  out.weight = all_mass * 9.81;
  if (sim->domain().size() == 1) {
    out.contacts = crows;
    out.grains = grows;
    std::sort(out.grains.begin(), out.grains.end(), [](const GRow& a, const GRow& b) { return a.id < b.id; });
  } else {
    out.contacts = granula_test::gather_by_id(crows);
    out.grains = granula_test::gather_by_id(grows);
  }
  std::sort(out.contacts.begin(), out.contacts.end(),
            [](const CRow& a, const CRow& b) { return a.id != b.id ? a.id < b.id : a.j < b.j; });
  return out;
}

template <int D>
void expect_same(const Measured<D>& a, const Measured<D>& b) {
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  ASSERT_GT(a.contacts.size(), 100u);
  for (std::size_t k = 0; k < a.contacts.size(); ++k)
    ASSERT_EQ(0, std::memcmp(&a.contacts[k], &b.contacts[k], sizeof(CRow)))
        << "contact " << a.contacts[k].id << "-" << a.contacts[k].j;
  ASSERT_EQ(a.grains.size(), b.grains.size());
  for (std::size_t k = 0; k < a.grains.size(); ++k)
    ASSERT_EQ(0, std::memcmp(&a.grains[k], &b.grains[k], sizeof(GRow))) << "grain " << a.grains[k].id;
  ASSERT_EQ(a.m.wall_force.size(), b.m.wall_force.size());
  for (std::size_t w = 0; w < a.m.wall_force.size(); ++w) {
    for (int c = 0; c < D; ++c) EXPECT_EQ(a.m.wall_force[w](c), b.m.wall_force[w](c)) << "wall " << w;
    for (int c = 0; c < granula::kAngDim<D>; ++c) EXPECT_EQ(a.m.wall_torque[w](c), b.m.wall_torque[w](c));
  }
  EXPECT_EQ(a.m.elastic, b.m.elastic);
  EXPECT_EQ(a.m.dissipation, b.m.dissipation);
  EXPECT_EQ(a.m.pair_contacts, b.m.pair_contacts);
  EXPECT_EQ(a.m.wall_contacts, b.m.wall_contacts);
  EXPECT_EQ(a.m.max_overlap_shells, b.m.max_overlap_shells);
  EXPECT_EQ(a.m.mesh_pressure, b.m.mesh_pressure) << "the meshes' pressure maps";
}

template <int D>
Measured<D> rank_invariance(const std::string& text, long long steps, bool metis) {
  Measured<D> serial;
  if (world_rank() == 0) serial = measure_after<D>(text, steps, nullptr);
  std::unique_ptr<granula::parallel::MpiDomain<D>> dom;
  if (metis)
    dom = std::make_unique<granula::parallel::MetisDomain<D>>(MPI_COMM_WORLD);
  else
    dom = std::make_unique<granula::parallel::SlabDomain<D>>(MPI_COMM_WORLD);
  const Measured<D> par = measure_after<D>(text, steps, std::move(dom));
  if (world_rank() == 0) expect_same(serial, par);
  return serial;  // (rank 0's)
}

/// The 3D bed on a floor that is a mesh: a 4 x 4 grid of squares (32 triangles) over the
/// box's footprint at y = 0, written as an OBJ file; the box's own floor open.
std::string bed_3d_mesh_floor() {
  const std::string obj =
      (std::filesystem::temp_directory_path() / ("granula_test_mesh_floor_np" + std::to_string(world_size()) + ".obj"))
          .string();
  if (world_rank() == 0) {
    std::ofstream f(obj);
    for (int i = 0; i <= 4; ++i)
      for (int k = 0; k <= 4; ++k) f << "v " << 0.0125 * i << " 0 " << 0.0125 * k << "\n";
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < 4; ++k) {
        const int a = 1 + 5 * i + k, b = a + 5, c = b + 1, d = a + 1;  // (OBJ: 1-based)
        f << "f " << a << " " << b << " " << c << "\nf " << a << " " << c << " " << d << "\n";
      }
  }
  MPI_Barrier(MPI_COMM_WORLD);
  std::string text = bed_3d(0.5);
  text.replace(text.find("open = [\"+y\"]"), 13, "open = [\"+y\", \"-y\"]");
  return text + "\n[[wall]]\ntype = \"mesh\"\nname = \"floor\"\nfile = \"" + obj + "\"\n";
}

TEST(Measure, ContactsAndLoadsAreRankInvariant2d) { rank_invariance<2>(bed_2d(0.5), 3000, false); }
TEST(Measure, ContactsAndLoadsAreRankInvariant3d) { rank_invariance<3>(bed_3d(0.5), 2000, false); }
TEST(Measure, ContactsAndLoadsAreRankInvariantMetis3d) { rank_invariance<3>(bed_3d(0.5), 2000, true); }
TEST(Measure, ContactsLoadsAndMeshPressureAreRankInvariant3d) {
  const auto serial = rank_invariance<3>(bed_3d_mesh_floor(), 2000, false);
  if (world_rank() == 0) {
    ASSERT_EQ(serial.m.mesh_pressure.back().size(), 32u);  // (the mesh: the last wall)
    EXPECT_GT(*std::max_element(serial.m.mesh_pressure.back().begin(), serial.m.mesh_pressure.back().end()), 0.0);
  }
}

/// Newton's third law over the whole scene.
template <int D>
void newton_and_loop(const std::string& text, long long steps) {
  if (world_rank() != 0) return;
  const auto cfg = granula::io::parse_case_string(text, "<newton>");
  auto sim = granula::sim::build_simulation<D>(cfg);
  sim->initialize();
  sim->run_steps(steps);
  std::vector<granula::contact::ObservedContact<D>> obs;
  sim->observe_contacts(obs);
  granula::diagnostics::MeasureRequest<D> req;
  req.grain_fields = true;
  const auto m = granula::diagnostics::measure<D>(obs, sim->store(), sim->walls(), sim->materials(), 0, sim->time(),
                                                  sim->domain(), req);
  granula::Vec<D> total = granula::Vec<D>::Zero();
  Real scale = 0;
  for (std::size_t i = 0; i < sim->store().n_owned; ++i) {
    total += m.force[i];
    scale += m.force[i].norm();
  }
  for (const auto& f : m.wall_force) total += f;
  ASSERT_GT(scale, 0);
  EXPECT_LT(total.norm(), 1e-12 * scale) << "sum of all contact forces and wall loads";
}

/// The same bits, byte for byte, of two arrays.
template <class V>
bool same_bits(const V& a, const V& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(typename V::value_type)) == 0);
}

/// diagnostics::Measurer fed a state's contacts in blocks of any size gives the bits of all of
/// them at once (its sums are order-free or sorted per grain, its rows kept in order): the 3D
/// bed on a mesh floor, every measure asked for, blocks of 1, 3, 97, 5 and 64 in turn.
TEST(Measure, BlocksOfAnySizeGiveTheSameBits) {
  const std::string text = bed_3d_mesh_floor();  // (collective: rank 0 writes the mesh, all wait)
  if (world_rank() != 0) return;
  const auto cfg = granula::io::parse_case_string(text, "<blocks>");
  auto sim = granula::sim::build_simulation<3>(cfg);
  sim->initialize();
  sim->run_steps(2000);
  std::vector<granula::contact::ObservedContact<3>> obs;
  sim->observe_contacts(obs);
  ASSERT_GT(obs.size(), 200u);
  granula::diagnostics::MeasureRequest<3> req;
  req.grain_fields = req.contacts = req.mesh_pressure = req.stress_region = true;
  req.lo = granula::Vec<3>(0.0, 0.0, 0.0);
  req.hi = granula::Vec<3>(0.05, 0.03, 0.05);
  req.floor_cells = 8;
  const auto& s = sim->store();
  const auto all =
      granula::diagnostics::measure<3>(obs, s, sim->walls(), sim->materials(), 0, sim->time(), sim->domain(), req);
  granula::diagnostics::Measurer<3> ms(s, sim->walls(), sim->materials(), 0, sim->time(), req);
  const std::size_t sizes[] = {1, 3, 97, 5, 64};
  std::size_t blocks = 0;
  for (std::size_t at = 0; at < obs.size(); ++blocks) {
    const std::size_t n = std::min(sizes[blocks % 5], obs.size() - at);
    ms.add(std::span<const granula::contact::ObservedContact<3>>(obs.data() + at, n));
    at += n;
  }
  const auto m = ms.finish(sim->domain());
  EXPECT_GT(blocks, 5u);
  EXPECT_TRUE(same_bits(all.force, m.force));
  EXPECT_TRUE(same_bits(all.torque, m.torque));
  EXPECT_TRUE(same_bits(all.contact_count, m.contact_count));
  EXPECT_TRUE(same_bits(all.stress, m.stress));
  EXPECT_TRUE(same_bits(all.rows.i, m.rows.i) && same_bits(all.rows.j, m.rows.j));
  EXPECT_TRUE(same_bits(all.rows.point, m.rows.point) && same_bits(all.rows.normal, m.rows.normal));
  EXPECT_TRUE(same_bits(all.rows.force_normal, m.rows.force_normal));
  EXPECT_TRUE(same_bits(all.rows.force_tangential, m.rows.force_tangential));
  EXPECT_TRUE(same_bits(all.rows.overlap, m.rows.overlap) && same_bits(all.rows.sliding, m.rows.sliding));
  EXPECT_TRUE(same_bits(all.rows.segment, m.rows.segment) && same_bits(all.rows.normal_force, m.rows.normal_force));
  EXPECT_TRUE(same_bits(all.wall_force, m.wall_force));
  EXPECT_TRUE(same_bits(all.wall_torque, m.wall_torque));
  EXPECT_EQ(all.pair_contacts, m.pair_contacts);
  EXPECT_EQ(all.wall_contacts, m.wall_contacts);
  EXPECT_GT(m.wall_contacts, 0);
  EXPECT_EQ(0, std::memcmp(&all.elastic, &m.elastic, sizeof(Real)));
  EXPECT_EQ(0, std::memcmp(&all.dissipation, &m.dissipation, sizeof(Real)));
  EXPECT_EQ(0, std::memcmp(&all.wall_power, &m.wall_power, sizeof(Real)));
  EXPECT_EQ(all.max_overlap_shells, m.max_overlap_shells);
  EXPECT_EQ(0, std::memcmp(all.region_stress.data(), m.region_stress.data(), 9 * sizeof(Real)));
  EXPECT_GT(m.region_grains, 0);
  EXPECT_EQ(all.region_grains, m.region_grains);
  ASSERT_EQ(all.mesh_pressure.size(), m.mesh_pressure.size());
  for (std::size_t w = 0; w < m.mesh_pressure.size(); ++w)
    EXPECT_TRUE(same_bits(all.mesh_pressure[w], m.mesh_pressure[w]));
  ASSERT_FALSE(m.mesh_pressure.back().empty());
  EXPECT_GT(*std::max_element(m.mesh_pressure.back().begin(), m.mesh_pressure.back().end()), 0.0);
  // And the run's own path, the observation's blocks straight into a Measurer.
  granula::diagnostics::Measurer<3> streamed(s, sim->walls(), sim->materials(), 0, sim->time(), req);
  std::size_t largest = 0;
  sim->observe_contacts([&](std::span<const granula::contact::ObservedContact<3>> b) {
    largest = std::max(largest, b.size());
    streamed.add(b);
  });
  const auto m2 = streamed.finish(sim->domain());
  EXPECT_LE(largest, granula::contact::kObserveBlock);
  EXPECT_TRUE(same_bits(all.force, m2.force) && same_bits(all.stress, m2.stress));
  EXPECT_TRUE(same_bits(all.rows.force_tangential, m2.rows.force_tangential));
  EXPECT_EQ(0, std::memcmp(&all.dissipation, &m2.dissipation, sizeof(Real)));
}

TEST(Measure, NewtonsThirdLaw2d) { newton_and_loop<2>(bed_2d(0.5), 3000); }
TEST(Measure, NewtonsThirdLaw3d) { newton_and_loop<3>(bed_3d(0.5), 2000); }

/// A bed settled for `steps`, then its walls' mean load over `window` more steps (the
/// impulses the steps apply, Simulation::enable_wall_loads) against its weight.
template <int D>
void settled_load(const std::string& text, long long steps, long long window, bool floor_only) {
  const auto cfg = granula::io::parse_case_string(text, "<settled>");
  auto sim = granula::sim::build_simulation<D>(cfg, std::make_unique<granula::parallel::SlabDomain<D>>(MPI_COMM_WORLD));
  sim->initialize();
  sim->run_steps(steps);
  sim->enable_wall_loads();
  sim->run_steps(window);
  constexpr int kw = D + granula::kAngDim<D>;
  std::vector<long long> buf;
  for (const auto& e : sim->wall_impulses()) e.append_to(buf);
  sim->domain().sum_all(buf);
  double mass = 0;
  for (std::size_t i = 0; i < sim->store().n_owned; ++i) mass += 1 / sim->store().inv_mass[i];
  double all_mass = 0;
  MPI_Allreduce(&mass, &all_mass, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  const double weight = 9.81 * all_mass, T = static_cast<double>(window) * cfg.dt;
  double floor_y = 0, all_y = 0;
  for (std::size_t w = 0; w < sim->walls().size(); ++w) {
    const double fy = granula::ExactSum::from(buf.data() + (w * kw + 1) * granula::ExactSum::kSlots).value() / T;
    all_y += fy;
    if (sim->walls()[w].normal(1) > 0.5) floor_y = fy;  // the box's floor (normal +y)
  }
  const double load = floor_only ? -floor_y : -all_y;
  if (world_rank() == 0) std::printf("[ figure ] mean wall load / weight - 1 = %.3e\n", load / weight - 1);
  EXPECT_NEAR(load / weight, 1.0, 1e-4) << "load " << load << " N, weight " << weight << " N";
  // The sampled forces at the end (diagnostics::measure): the same load, frictionless (the
  // capped law's sampled tangential force of a sticking contact is not the step's).
  std::vector<granula::contact::ObservedContact<D>> obs;
  sim->observe_contacts(obs);
  const auto m = granula::diagnostics::measure<D>(obs, sim->store(), sim->walls(), sim->materials(), 0, sim->time(),
                                                  sim->domain(), granula::diagnostics::MeasureRequest<D>{});
  if (floor_only) {
    double fy = 0;
    for (std::size_t w = 0; w < sim->walls().size(); ++w)
      if (sim->walls()[w].normal(1) > 0.5) fy = m.wall_force[w](1);
    if (world_rank() == 0) std::printf("[ figure ] sampled floor load / weight - 1 = %.3e\n", -fy / weight - 1);
    EXPECT_NEAR(-fy / weight, 1.0, 1e-4) << "sampled floor load " << -fy << " N";
  }
}

TEST(Measure, SettledBedWallsCarryItsWeight2d) { settled_load<2>(bed_2d(0.5, "spring"), 100000, 20000, false); }
TEST(Measure, SettledFrictionlessBedFloorCarriesItsWeight2d) { settled_load<2>(bed_2d(0.0), 100000, 20000, true); }
TEST(Measure, SettledBedWallsCarryItsWeight3d) { settled_load<3>(bed_3d(0.5, "spring"), 40000, 10000, false); }

}  // namespace

namespace {

/// 64 grains on an 8 x 8 grid of the box, with velocities of up to 0.6 m/s (a fixed LCG).
std::string grains() {
  std::ostringstream p, v, r;
  unsigned long long state = 12345;
  auto uniform = [&]() {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * 0x1p-53;
  };
  p << "positions = [";
  v << "velocities = [";
  r << "radii = [";
  for (int k = 0; k < 64; ++k) {
    const char* sep = k ? ", " : "";
    p << sep << "[" << 0.005 + 0.01 * (k % 8) << ", " << 0.005 + 0.01 * (k / 8) << "]";
    v << sep << "[" << 1.2 * (uniform() - 0.5) << ", " << 1.2 * (uniform() - 0.5) << "]";
    r << sep << 0.0035 + 0.001 * uniform();
  }
  p << "]\n";
  v << "]\n";
  r << "]\n";
  return p.str() + v.str() + r.str();
}

/// A closed 2D box of grains flying about without gravity (a dashpot, regularised friction,
/// viscosity): E0 all kinetic.
std::string closed_box(const char* integrator, double dt, double duration, const char* onset = "resolve") {
  std::ostringstream o;
  o << R"(
[simulation]
dimension = 2
dt = )" << dt << R"(
duration = )" << duration << R"(
integrator = ")" << integrator << R"("
seed = 11
gravity = [0.0, 0.0]

[contact]
friction = "regularized"
friction_v_eps = 0.01
onset = ")" << onset << R"("

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.4
viscosity = 2.0
damping_ratio = 0.2

[[wall]]
type = "box"
min = [0.0, 0.0]
max = [0.08, 0.08]

[[particles]]
generator = "list"
)" << grains() << R"(
[output]
every = )" << duration << R"(
series_every = )" << duration / 20 << R"(
energy = true
)";
  return o.str();
}

/// The largest |balance| / E0 over the series of a run of the closed box.
double balance_residual(const char* integrator, double dt, double duration, const std::string& dir) {
  auto cfg = granula::io::parse_case_string(closed_box(integrator, dt, duration), "<closed box>");
  granula::sim::RunOptions o;
  o.out_dir = dir;
  o.out_given = true;
  o.overwrite = true;
  o.quiet = true;
  std::ostringstream log;
  granula::sim::run_case(cfg, o, MPI_COMM_WORLD, log);
  double worst = -1;
  if (world_rank() == 0) {
    std::ifstream in(dir + "/series.csv");
    std::string line;
    std::getline(in, line);
    std::vector<std::string> names;
    {
      std::stringstream h(line);
      std::string x;
      while (std::getline(h, x, ',')) names.push_back(x);
    }
    const auto col = [&](const char* n) {
      return static_cast<std::size_t>(std::find(names.begin(), names.end(), n) - names.begin());
    };
    const std::size_t kb = col("balance"), kt = col("ke_trans"), kr = col("ke_rot"), kd = col("dissipated");
    double e0 = 0, dissipated = 0;
    bool first = true;
    worst = 0;
    while (std::getline(in, line)) {
      std::vector<double> v;
      std::stringstream r(line);
      std::string x;
      while (std::getline(r, x, ',')) v.push_back(std::stod(x));
      if (first) e0 = v[kt] + v[kr];
      first = false;
      worst = std::max(worst, std::abs(v[kb]));
      dissipated = v[kd];
    }
    worst /= e0;
    std::printf("[ figure ] %s dt %.1e: %.0f%% of E0 dissipated, max |balance| / E0 = %.3e\n", integrator, dt,
                100 * dissipated / e0, worst);
  }
  return worst;
}

void energy_balance(const char* integrator) {
  const fs::path base =
      fs::temp_directory_path() / ("granula_energy_np" + std::to_string(world_size()) + "_" + integrator);
  const double fine = balance_residual(integrator, 2e-7, 0.02, (base / "fine").string());      // 10^5 steps
  const double coarse = balance_residual(integrator, 4e-7, 0.02, (base / "coarse").string());  // 5 10^4
  if (world_rank() != 0) return;
  EXPECT_LT(fine, 1e-6);
  // Its own truncation error: second order in dt (the integrator's and the trapezoidal rule's).
  EXPECT_GT(coarse / fine, 2.5) << "coarse " << coarse << ", fine " << fine;
  std::error_code ec;
  fs::remove_all(base, ec);
}

TEST(Measure, EnergyBalanceClosesRk2) { energy_balance("rk2"); }
TEST(Measure, EnergyBalanceClosesVerlet) { energy_balance("verlet"); }

}  // namespace

namespace {

/// A bed on a floor shaken horizontally, as the paper's tray (no viscosity: the walls and
/// gravity are the only external forces), RK2 or Verlet.
std::string shaken_bed(const char* integrator) {
  return std::string(R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
integrator = ")") + integrator + R"("
seed = 3

[contact]
friction = "capped"

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.5
damping_ratio = 0.3

[[wall]]
type = "box"
min = [0.0, -1.0]
max = [0.1, 0.3]
open = ["+y", "-y"]

[[wall]]
type = "line"
name = "floor"
point = [0.0, 0.0]
normal = [0.0, 1.0]
motion = { type = "harmonic", axis = [1.0, 0.0], amplitude = 0.01, frequency = 9.0 }

[[particles]]
generator = "lattice"
count = 250
size = { distribution = "uniform", min = 0.0017, max = 0.002 }
jitter = 0.5
region = { min = [0.0001, 0.0001], max = [0.1, 0.1] }
)";
}

/// The momentum balance of the walls' impulses: J_walls + M g T = P(T) - P(0), each grain's
/// momentum change being the step's forces times the step (the pair forces cancel exactly in
/// the fixed-point sums), to the rounding of the sums with RK2 (its midpoint force, weight h).
/// Verlet's momentum at a state holds half a kick of that state's force, (h / 2) F: its
/// balance closes to h / 2 |F(T) - F(0)|, bounded here by h / T of M g T.
void momentum_balance(const char* integrator) {
  const auto cfg = granula::io::parse_case_string(shaken_bed(integrator), "<shaken>");
  auto sim = granula::sim::build_simulation<2>(cfg, std::make_unique<granula::parallel::SlabDomain<2>>(MPI_COMM_WORLD));
  sim->initialize();
  sim->run_steps(30000);  // (settled)
  auto momentum = [&]() {
    double p[3] = {0, 0, 0};
    const auto& s = sim->store();
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      p[0] += s.v[i](0) / s.inv_mass[i];
      p[1] += s.v[i](1) / s.inv_mass[i];
      p[2] += 1 / s.inv_mass[i];
    }
    double all[3];
    MPI_Allreduce(p, all, 3, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
    return std::vector<double>(all, all + 3);
  };
  const auto p0 = momentum();
  sim->enable_wall_loads();
  const long long n = 30000;
  sim->run_steps(n);
  const auto p1 = momentum();
  std::vector<long long> buf;
  for (const auto& e : sim->wall_impulses()) e.append_to(buf);
  sim->domain().sum_all(buf);
  double J[2] = {0, 0};
  for (std::size_t w = 0; w < sim->walls().size(); ++w)
    for (int c = 0; c < 2; ++c) J[c] += granula::ExactSum::from(buf.data() + (w * 3 + c) * granula::ExactSum::kSlots).value();
  const double T = static_cast<double>(n) * cfg.dt, Mg = 9.81 * p0[2];
  // On the grains: -J (J is on the walls).
  const double rx = (-J[0] - (p1[0] - p0[0])) / (Mg * T), ry = (-J[1] - Mg * T - (p1[1] - p0[1])) / (Mg * T);
  const double mean_load = -J[1] / T / Mg - 1;
  if (world_rank() == 0)
    std::printf("[ figure ] %s: momentum balance residual x %.2e y %.2e (of M g T); mean vertical load / weight "
                "- 1 = %.2e over %.2f s\n",
                integrator, rx, ry, mean_load, T);
  const bool verlet = std::string(integrator) == "verlet";
  const double tol = verlet ? cfg.dt / T : 1e-12;
  EXPECT_LT(std::abs(rx), tol);
  EXPECT_LT(std::abs(ry), tol);
  // (The mean vertical load is the weight less the bed's own momentum change over T, which the
  // balance above checks; its size over 0.3 s is a figure, not a bound.)
}

TEST(Measure, WallImpulsesBalanceMomentumRk2) { momentum_balance("rk2"); }
TEST(Measure, WallImpulsesBalanceMomentumVerlet) { momentum_balance("verlet"); }

}  // namespace

namespace {

/// A floor's pressure map: a 2D tray 0.2 m long with one hole 2 cm wide at x = 0.1, a bed
/// settling on it. The map's cells times their length sum to the floor's normal load (every
/// floor contact's push along its normal), and the cells inside the hole carry nothing.
TEST(Measure, FloorPressureMapSumsToTheFloorLoad) {
  const std::string text = R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
seed = 4

[[material]]
name = "grain"
density = 1200.0
stiffness = 1.0e4
friction = 0.5
viscosity = 4.0
damping_ratio = 0.3

[tray]
origin = [0.0, 0.0]
length = 0.2
height = 0.3

[[tray.hole]]
x = 0.1
width = 0.02

[[particles]]
generator = "lattice"
count = 200
size = { distribution = "uniform", min = 0.0025, max = 0.003 }
jitter = 0.4
region = { min = [0.0001, 0.01], max = [0.2, 0.3] }
)";
  const auto cfg = granula::io::parse_case_string(text, "<floor map>");
  auto sim = granula::sim::build_simulation<2>(cfg, std::make_unique<granula::parallel::SlabDomain<2>>(MPI_COMM_WORLD));
  sim->initialize();
  sim->run_steps(8000);
  std::vector<granula::contact::ObservedContact<2>> obs;
  sim->observe_contacts(obs);
  granula::diagnostics::MeasureRequest<2> req;
  req.floor_cells = 20;  // 1 cm cells: the hole is cells 9 and 10
  const auto m = granula::diagnostics::measure<2>(obs, sim->store(), sim->walls(), sim->materials(), 0, sim->time(),
                                                  sim->domain(), req);
  std::size_t floor = sim->walls().size();
  for (std::size_t w = 0; w < sim->walls().size(); ++w)
    if (sim->walls()[w].kind == granula::geometry::Wall<2>::Kind::Floor) floor = w;
  ASSERT_LT(floor, sim->walls().size());
  double load = 0;  // this rank's floor contacts, each once
  for (const auto& o : obs)
    if (o.b == -1 - static_cast<std::int64_t>(floor) && o.a < sim->store().n_owned) load -= o.force.dot(o.n);
  double all = 0;
  MPI_Allreduce(&load, &all, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  const auto& p = m.floor_pressure[floor];
  ASSERT_EQ(p.size(), 20u);
  double sum = 0;
  for (double x : p) sum += x * 0.01;
  ASSERT_GT(all, 0);
  EXPECT_NEAR(sum / all, 1.0, 1e-12);
  EXPECT_EQ(p[9] + p[10], 0.0) << "the hole's cells (the rims are their neighbours)";
  for (std::size_t w = 0; w < m.floor_pressure.size(); ++w)
    if (w != floor) {
      EXPECT_TRUE(m.floor_pressure[w].empty()) << "only floors have a map";
    }
}

// A mesh's pressure map: its triangles' loads times their areas sum to the mesh's normal load
// (every contact counted on one triangle, whether at a face, an edge or a vertex), and each
// triangle's load is that of the contacts whose contact point lies over it (binned here from
// the floor's grid: square (i, k), then which side of its diagonal).
TEST(Measure, MeshPressureMapSumsToTheMeshLoad) {
  const auto cfg = granula::io::parse_case_string(bed_3d_mesh_floor(), "<mesh map>");
  auto sim = granula::sim::build_simulation<3>(cfg, std::make_unique<granula::parallel::SlabDomain<3>>(MPI_COMM_WORLD));
  sim->initialize();
  sim->run_steps(20000);
  std::vector<granula::contact::ObservedContact<3>> obs;
  sim->observe_contacts(obs);
  granula::diagnostics::MeasureRequest<3> req;
  req.mesh_pressure = true;
  const auto m = granula::diagnostics::measure<3>(obs, sim->store(), sim->walls(), sim->materials(), 0, sim->time(),
                                                  sim->domain(), req);
  std::size_t mesh = sim->walls().size();
  for (std::size_t w = 0; w < sim->walls().size(); ++w)
    if (sim->walls()[w].kind == granula::geometry::Wall<3>::Kind::Mesh) mesh = w;
  ASSERT_LT(mesh, sim->walls().size());
  double load = 0;
  long long contacts = 0;
  std::vector<double> binned(32, 0.0);
  for (const auto& o : obs)
    if (o.b == -1 - static_cast<std::int64_t>(mesh) && o.a < sim->store().n_owned) {
      load -= o.force.dot(o.n);
      ++contacts;
      const granula::Vec<3> x = sim->store().x[o.a] + (sim->store().radius[o.a] - o.delta) * o.n;
      const int i = std::clamp(static_cast<int>(x(0) / 0.0125), 0, 3),
                k = std::clamp(static_cast<int>(x(2) / 0.0125), 0, 3);
      const bool first = x(0) - 0.0125 * i > x(2) - 0.0125 * k;  // (a, b, c): below the diagonal a-c
      binned[static_cast<std::size_t>(2 * (4 * i + k) + (first ? 0 : 1))] -= o.force.dot(o.n);
    }
  double all = 0;
  long long all_contacts = 0;
  MPI_Allreduce(&load, &all, 1, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  MPI_Allreduce(&contacts, &all_contacts, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  MPI_Allreduce(MPI_IN_PLACE, binned.data(), 32, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  const auto& p = m.mesh_pressure[mesh];
  ASSERT_EQ(p.size(), 32u);
  const double area = 0.5 * 0.0125 * 0.0125;
  double sum = 0;
  int loaded = 0;
  for (std::size_t t = 0; t < 32; ++t) {
    sum += p[t] * area;
    loaded += p[t] > 0 ? 1 : 0;
    EXPECT_NEAR(p[t] * area, binned[t], 1e-12 * all) << "triangle " << t;
  }
  ASSERT_GT(all_contacts, 30);
  ASSERT_GT(loaded, 16);
  EXPECT_NEAR(sum / all, 1.0, 1e-12);
  EXPECT_NEAR(m.wall_force[mesh](1) / all, -1.0, 1e-9) << "the load on a flat floor is its normal push";
  for (std::size_t w = 0; w < m.mesh_pressure.size(); ++w)
    if (w != mesh) {
      EXPECT_TRUE(m.mesh_pressure[w].empty()) << "only meshes have a map";
    }
}

}  // namespace
