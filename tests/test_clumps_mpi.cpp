// Rigid clumps across MPI ranks: rank 0 runs each scene alone (SerialDomain), the world runs
// it with SlabDomain; the id-sorted ball states (x, v, w, f, tq) and body states (x, v, q, w,
// L) gathered on rank 0 must be equal under memcmp. The scenes are built from case text
// ([[clump]] templates, clump blocks), move clumps across the slab boundaries (counted:
// bodies that changed owner, bodies straddling a boundary) and run at 2, 3 and 4 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <vector>

#include "granula/io/case_file.hpp"
#include "granula/parallel/metis_domain.hpp"
#include "granula/parallel/slab_domain.hpp"
#include "granula/sim/builder.hpp"
#include "mpi_test_util.hpp"

using namespace granula;

namespace {

using granula_test::world_rank;
using granula_test::world_size;

struct BallRow {
  std::int64_t id, clump;
  double x[3], v[3], w[3], f[3], tq[3];
};
struct BodyRow {
  std::int64_t id;
  double x[3], v[3], q[4], w[3], L[3];
};

template <int D>
std::vector<BallRow> ball_rows(const particles::Store<D>& s) {
  std::vector<BallRow> out(s.n_owned);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    BallRow& r = out[i];
    std::memset(&r, 0, sizeof r);
    r.id = s.id[i];
    r.clump = s.clump[i];
    for (int d = 0; d < D; ++d) r.x[d] = s.x[i](d), r.v[d] = s.v[i](d), r.f[d] = s.f[i](d);
    for (int a = 0; a < kAngDim<D>; ++a) r.w[a] = s.w[i](a), r.tq[a] = s.tq[i](a);
  }
  return out;
}

template <int D>
std::vector<BodyRow> body_rows(const clumps::Bodies<D>& b) {
  std::vector<BodyRow> out(b.size());
  for (std::size_t i = 0; i < b.size(); ++i) {
    BodyRow& r = out[i];
    std::memset(&r, 0, sizeof r);
    r.id = b.id[i];
    for (int d = 0; d < D; ++d) r.x[d] = b.x[i](d), r.v[d] = b.v[i](d);
    for (int k = 0; k < b.q[i].size(); ++k) r.q[k] = b.q[i](k);
    for (int a = 0; a < kAngDim<D>; ++a) r.w[a] = b.w[i](a), r.L[a] = b.L[i](a);
  }
  return out;
}

/// Rows of every rank on rank 0, sorted by id.
using granula_test::gather_by_id;

struct Outcome {
  std::vector<BallRow> balls;
  std::vector<BodyRow> bodies;
  long long owner_changes = 0, straddling = 0;
  std::vector<std::uint64_t> hashes;  ///< per step (debugging: CLUMP_HASH=1)
};

template <class Row>
std::uint64_t hash_rows(std::vector<Row> rows) {
  std::sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
  std::uint64_t h = 1469598103934665603ULL;
  const unsigned char* p = reinterpret_cast<const unsigned char*>(rows.data());
  for (std::size_t k = 0; k < rows.size() * sizeof(Row); ++k) h = (h ^ p[k]) * 1099511628211ULL;
  return h;
}

template <int D>
Outcome run(const std::string& text, long long steps, bool parallel, bool metis = false) {
  const io::CaseConfig c = io::parse_case_string(text, "clumps_mpi");
  std::unique_ptr<parallel::Domain<D>> dom;
  if (parallel && metis) {
    parallel::MetisOptions mo;
    mo.balance_every = 10;  // repartition often: bodies change owner across METIS cells
    dom = std::make_unique<parallel::MetisDomain<D>>(MPI_COMM_WORLD, mo);
  } else if (parallel) {
    parallel::SlabOptions so;
    so.balance_every = 10;
    dom = std::make_unique<parallel::SlabDomain<D>>(MPI_COMM_WORLD, so);
  }
  auto sim = sim::build_simulation<D>(c, std::move(dom));
  sim->initialize();
  Outcome out;
  std::map<std::int64_t, int> owner;
  for (long long k = 0; k < steps; ++k) {
    sim->step();
    if (std::getenv("CLUMP_HASH")) {
      auto rows = ball_rows(sim->store());
      if (parallel) rows = gather_by_id(rows);
      out.hashes.push_back(hash_rows(rows));
    }
    if (parallel && k % 50 == 0) {
      const auto& b = sim->clumps()->bodies;
      const auto& s = sim->store();
      std::vector<BodyRow> ids(b.size());
      for (std::size_t i = 0; i < b.size(); ++i) ids[i].id = b.id[i], ids[i].x[0] = world_rank();
      for (std::size_t i = 0; i < s.n_owned; ++i)
        if (s.clump[i] >= 0 && !sim->domain().owns(s.x[i])) ++out.straddling;
      for (const BodyRow& r : gather_by_id(ids)) {
        const int now = static_cast<int>(r.x[0]);
        auto it = owner.find(r.id);
        if (it != owner.end() && it->second != now) ++out.owner_changes;
        owner[r.id] = now;
      }
    }
  }
  {
    const auto& cs = *sim->clumps();
    const auto& s = sim->store();
    int bad = 0;
    for (std::size_t b = 0; b < cs.bodies.size(); ++b)
      for (std::uint32_t k = cs.bodies.ms[b]; k < cs.bodies.ms[b + 1]; ++k) {
        const std::uint32_t i = cs.bodies.mi[k];
        const auto& t = cs.templates[cs.bodies.tmpl[b]];
        const Vec<D> e = cs.bodies.x[b] + clumps::rotation<D>(cs.bodies.q[b]) * t.offset[s.id[i] - s.clump[i]];
        if ((e - s.x[i]).norm() > 1e-12 || s.clump[i] != cs.bodies.id[b]) ++bad;
      }
    if (bad)
      std::printf("rank %d parallel %d: %d inconsistent members of %zu bodies, n_owned %zu\n", world_rank(), parallel,
                  bad, cs.bodies.size(), s.n_owned);
  }
  out.balls = ball_rows(sim->store());
  out.bodies = body_rows(sim->clumps()->bodies);
  if (parallel) {
    out.balls = gather_by_id(out.balls);
    out.bodies = gather_by_id(out.bodies);
    out.straddling = sim->domain().sum_all(out.straddling);
  } else {
    std::sort(out.balls.begin(), out.balls.end(), [](const BallRow& a, const BallRow& b) { return a.id < b.id; });
    std::sort(out.bodies.begin(), out.bodies.end(), [](const BodyRow& a, const BodyRow& b) { return a.id < b.id; });
  }
  return out;
}

template <int D>
void check(const std::string& text, long long steps, const char* what, bool metis = false) {
  if (const char* e = std::getenv("CLUMP_STEPS")) steps = std::atoll(e);
  Outcome ref;
  if (world_rank() == 0) ref = run<D>(text, steps, false);
  const Outcome par = run<D>(text, steps, true, metis);
  if (world_rank() != 0) return;
  for (std::size_t k = 0; k < ref.hashes.size(); ++k)
    if (ref.hashes[k] != par.hashes[k]) {
      std::printf("first differing step: %zu\n", k + 1);
      break;
    }
  std::printf(
      "[ measured ] %s at %d ranks: %zu balls, %zu clumps, %lld owner changes, %lld straddling member samples\n", what,
      world_size(), par.balls.size(), par.bodies.size(), par.owner_changes, par.straddling);
  ASSERT_EQ(ref.balls.size(), par.balls.size());
  ASSERT_EQ(ref.bodies.size(), par.bodies.size());
  ASSERT_GT(par.bodies.size(), 0u);
  EXPECT_GT(par.owner_changes, 0);
  EXPECT_GT(par.straddling, 0);
  for (std::size_t i = 0; i < ref.balls.size(); ++i)
    if (std::memcmp(&ref.balls[i], &par.balls[i], sizeof(BallRow)) != 0) {
      const BallRow &a = ref.balls[i], &b = par.balls[i];
      std::printf(
          "difference: ball %lld/%lld (clump %lld/%lld): x %.6e %.6e %.6e dx %.3e dv %.3e f %.6e %.6e %.6e / %.6e %.6e "
          "%.6e\n",
          (long long)a.id, (long long)b.id, (long long)a.clump, (long long)b.clump, a.x[0], a.x[1], a.x[2],
          a.x[0] - b.x[0], a.v[0] - b.v[0], a.f[0], a.f[1], a.f[2], b.f[0], b.f[1], b.f[2]);
    }
  for (std::size_t i = 0; i < ref.bodies.size(); ++i)
    if (std::memcmp(&ref.bodies[i], &par.bodies[i], sizeof(BodyRow)) != 0) {
      const BodyRow &a = ref.bodies[i], &b = par.bodies[i];
      std::printf("first body difference: %lld/%lld: x %.4f %.4f / %.4f %.4f q %.3f %.3f\n", (long long)a.id,
                  (long long)b.id, a.x[0], a.x[1], b.x[0], b.x[1], a.q[0], b.q[0]);
      break;
    }
  EXPECT_EQ(0, std::memcmp(ref.balls.data(), par.balls.data(), ref.balls.size() * sizeof(BallRow))) << what;
  EXPECT_EQ(0, std::memcmp(ref.bodies.data(), par.bodies.data(), ref.bodies.size() * sizeof(BodyRow))) << what;
}

const char* kBed3d = R"(
[simulation]
dimension = 3
dt = 2e-5
duration = 1
seed = 7
integrator = "rk2"
[contact]
friction = "regularized"
[[material]]
name = "m"
density = 2500
stiffness = 2e4
friction = 0.4
damping_ratio = 0.3
[[wall]]
type = "box"
min = [0, 0, 0]
max = [0.16, 0.25, 0.05]
open = ["+y"]
[[clump]]
name = "dip"
dipole = {radii = [0.004, 0.004], distance = 0.006}
[[clump]]
name = "tet"
members = [{offset = [0, 0, 0], radius = 0.004}, {offset = [0.006, 0, 0], radius = 0.0035},
           {offset = [0, 0.006, 0], radius = 0.003}, {offset = [0, 0, 0.006], radius = 0.003}]
[[particles]]
generator = "random"
clump = "dip"
count = 30
region = {min = [0.01, 0.01, 0.01], max = [0.15, 0.12, 0.04]}
velocity = [1.5, -0.5, 0]
[[particles]]
generator = "lattice"
clump = "tet"
clump_fraction = 0.6
radius = 0.004
count = 24
region = {min = [0.01, 0.13, 0.01], max = [0.15, 0.24, 0.04]}
velocity = [-1.5, 0, 0]
)";

const char* kTray2d = R"(
[simulation]
dimension = 2
dt = 2e-5
duration = 1
seed = 3
integrator = "verlet"
[contact]
friction = "regularized"
[[material]]
name = "m"
density = 1200
stiffness = 1e3
friction = 0.5
damping_ratio = 0.2
[[wall]]
type = "box"
min = [0, 0]
max = [0.2, 0.2]
open = ["+y"]
[[clump]]
name = "dip"
dipole = {radii = [0.003, 0.0025], distance = 0.004}
[[clump]]
name = "chain"
chain = {n = 4, radius = 0.0025, spacing = 0.004}
[[particles]]
generator = "random"
clump = "dip"
count = 60
region = {min = [0.01, 0.01], max = [0.19, 0.1]}
velocity = [2, 0]
[[particles]]
generator = "random"
clump = "chain"
clump_fraction = 0.5
radius = 0.003
count = 25
region = {min = [0.01, 0.1], max = [0.19, 0.19]}
velocity = [-2, -1]
)";

}  // namespace

TEST(ClumpsMpi, Bed3DRk2) { check<3>(kBed3d, 3000, "3D bed of dipoles and 4-ball clumps (RK2)"); }
TEST(ClumpsMpi, Bed3DRk2Metis) { check<3>(kBed3d, 3000, "3D bed of dipoles and 4-ball clumps (RK2, METIS)", true); }
TEST(ClumpsMpi, Tray2DVerlet) { check<2>(kTray2d, 3000, "2D box of dipoles and chains (Verlet)"); }
