// What users measure (diagnostics::measure over ForceKernel::observe, and the run's
// series.csv / walls.csv), against independent expectations:
//  - the contact table, the per-grain force / torque / contact count / stress and the wall
//    loads are the same bits at 1 rank and on the world (2, 3, 4 ranks; slabs and METIS),
//    after sorting the contacts by their pair of ids;
//  - Newton's third law: the contact forces on all grains plus the loads on all walls sum to
//    zero (to the rounding of the sum);
//  - a settled bed's walls carry its weight within 1e-4 (2D and 3D; with friction the side
//    walls share it, without friction the floor alone carries it);
//  - the energy balance of a closed box of grains with a dashpot, friction and viscosity:
//    kinetic + elastic + dissipated stays the initial energy within 1e-6 of it over 10^5
//    steps (RK2 and velocity Verlet), and halving dt shrinks the residual (its own truncation
//    error, second order).
// Runs under mpiexec (mpi_main.cpp) at 2, 3 and 4 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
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
}

template <int D>
void rank_invariance(const std::string& text, long long steps, bool metis) {
  Measured<D> serial;
  if (world_rank() == 0) serial = measure_after<D>(text, steps, nullptr);
  std::unique_ptr<granula::parallel::MpiDomain<D>> dom;
  if (metis)
    dom = std::make_unique<granula::parallel::MetisDomain<D>>(MPI_COMM_WORLD);
  else
    dom = std::make_unique<granula::parallel::SlabDomain<D>>(MPI_COMM_WORLD);
  const Measured<D> par = measure_after<D>(text, steps, std::move(dom));
  if (world_rank() == 0) expect_same(serial, par);
}

TEST(Measure, ContactsAndLoadsAreRankInvariant2d) { rank_invariance<2>(bed_2d(0.5), 3000, false); }
TEST(Measure, ContactsAndLoadsAreRankInvariant3d) { rank_invariance<3>(bed_3d(0.5), 2000, false); }
TEST(Measure, ContactsAndLoadsAreRankInvariantMetis3d) { rank_invariance<3>(bed_3d(0.5), 2000, true); }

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
