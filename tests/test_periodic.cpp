// Periodic boundaries (parallel/periodic.hpp, [simulation] periodic).
//  - The grid: lo and L snapped, x + L and every difference of grid values exact, so that a
//    pair's difference across the boundary is exactly the negative of its mirror's.
//  - A pair in contact across the boundary feels the force of the same pair in the middle of the
//    box (within rounding), and the two forces are exact opposites (Newton's third law bit for
//    bit, as for a pair inside the box).
//  - A grain flying along a periodic axis is wrapped, its image counter counts the periods, and
//    the unwrapped position is the straight line's.
//  - A head-on elastic collision across the boundary is the one in the middle of the box.
//  - A gas of disks periodic in x between frictionless plates keeps its x momentum, and its
//    energy to the scheme's error.
//  - A fixed grain moved by a law across the boundary stays wrapped, on its law.
//  - Bad input: no domain box, an unknown or repeated axis, clumps, a box shorter than twice the
//    lists' reach: errors that name the key.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>

#include "granula/io/case_file.hpp"
#include "granula/parallel/periodic.hpp"
#include "granula/sim/builder.hpp"

using namespace granula;

namespace {

template <int D>
std::unique_ptr<sim::Simulation<D>> build(const std::string& text) {
  const auto cfg = io::parse_case_string(text, "<periodic>");
  auto sim = sim::build_simulation<D>(cfg);
  sim->initialize();
  return sim;
}

template <int D>
std::size_t index_of(const particles::Store<D>& s, Id id) {
  for (std::size_t i = 0; i < s.n_owned; ++i)
    if (s.id[i] == id) return i;
  ADD_FAILURE() << "no grain " << id;
  return 0;
}

std::string two_disks(double xa, double xb, double va, double vb, bool periodic) {
  char buf[2048];
  std::snprintf(buf, sizeof buf, R"(
[simulation]
dimension = 2
dt = 2e-6
duration = 1.0
gravity = [0.0, 0.0]
domain_min = [0.0, 0.0]
domain_max = [0.1, 0.05]
%s

[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5
friction = 0.0

[[particles]]
generator = "list"
positions = [[%.17g, 0.025], [%.17g, 0.025]]
radii = [0.005, 0.005]
velocities = [[%.17g, 0.0], [%.17g, 0.0]]
)",
                periodic ? "periodic = [\"x\"]" : "", xa, xb, va, vb);
  return buf;
}

/// n disks of radius r on a jittered grid in [0, 0.1] x [0.003, 0.047], random velocities.
std::string gas_grains(int n, Real r, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<Real> u(-1, 1);
  std::string pos, vel;
  const int cols = 15;
  for (int k = 0; k < n; ++k) {
    const Real x = (k % cols + 0.5) * (0.1 / cols), y = 0.006 + (k / cols) * 0.0042;
    char b[160];
    std::snprintf(b, sizeof b, "%s[%.6f, %.6f]", k ? ", " : "", x, y);
    pos += b;
    std::snprintf(b, sizeof b, "%s[%.6f, %.6f]", k ? ", " : "", 0.5 + 2 * u(rng), 2 * u(rng));
    vel += b;
  }
  char b[64];
  std::snprintf(b, sizeof b, "%.6f", r);
  std::string radii;
  for (int k = 0; k < n; ++k) radii += std::string(k ? ", " : "") + b;
  return "[[particles]]\ngenerator = \"list\"\npositions = [" + pos + "]\nradii = [" + radii + "]\nvelocities = [" +
         vel + "]\n";
}

}  // namespace

TEST(PeriodicBox, GridMakesImageShiftsExact) {
  const Vec<3> lo(-0.05, 0, 0.013), hi(0.1, 1, 0.0731);
  const auto b = parallel::PeriodicBox<3>::make({true, false, true}, lo, hi);
  ASSERT_TRUE(b.any());
  // q is a power of two, lo and L are on the grid and within q of the asked box.
  int e = 0;
  EXPECT_EQ(std::frexp(b.q, &e), 0.5);
  for (int a : {0, 2}) {
    EXPECT_EQ(b.snap(b.lo(a)), b.lo(a));
    EXPECT_EQ(b.snap(b.len(a)), b.len(a));
    EXPECT_LE(std::abs(b.lo(a) - lo(a)), b.q);
    EXPECT_LE(std::abs(b.lo(a) + b.len(a) - hi(a)), 2 * b.q);
  }
  EXPECT_EQ(b.len(1), 0);  // (not periodic)
  // For grid values x, y in the box: (x + L) - y is exactly -((y - L) - x) (both are the exact
  // difference), and (x + L) - L gives x back.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<Real> u(0, 1);
  int bad = 0;
  for (int k = 0; k < 100000; ++k) {
    const Real L = b.len(0);
    const Real x = b.snap(b.lo(0) + u(rng) * L), y = b.snap(b.lo(0) + u(rng) * L);
    const Real d1 = (x + L) - y, d2 = (y - L) - x;
    bad += !(d1 == -d2) || !((x + L) - L == x) || !(b.snap(x) == x);
  }
  EXPECT_EQ(bad, 0);
  // The image codes: a grain near lo needs +L, near hi -L, near a corner three images.
  int n = 0;
  b.for_each_image(Vec<3>(b.lo(0) + 0.001, 0.5, b.lo(2) + b.len(2) - 0.001), 0.002, [&](int code) {
    ++n;
    const Vec<3> p = b.shifted(Vec<3>(0, 0, 0), code);
    EXPECT_TRUE(p(0) == 0 || p(0) == b.len(0));
    EXPECT_TRUE(p(2) == 0 || p(2) == -b.len(2));
    EXPECT_EQ(p(1), 0);
  });
  EXPECT_EQ(n, 3);
  n = 0;
  b.for_each_image(Vec<3>(0.02, 0.5, 0.04), 0.002, [&](int) { ++n; });
  EXPECT_EQ(n, 0);
}

TEST(Periodic, PairAcrossTheBoundaryFeelsTheForceOfThePairInside) {
  // Centres 9.96 mm apart (0.04 mm overlap, within the shell): across x = 0 / 0.1, and in the
  // middle.
  const Real gap = 0.00996;
  auto across = build<2>(two_disks(0.0036, 0.1 - (gap - 0.0036), 0, 0, true));
  auto inside = build<2>(two_disks(0.05 - gap / 2, 0.05 + gap / 2, 0, 0, false));
  // One RK2 step from rest: its forces are those of its midpoint, x0 + 0 dt / 2 = x0.
  across->run_steps(1);
  inside->run_steps(1);
  const auto& a = across->store();
  const auto& m = inside->store();
  const std::size_t a0 = index_of(a, 0), a1 = index_of(a, 1);
  const std::size_t m0 = index_of(m, 0), m1 = index_of(m, 1);
  // Grain 0 is right of the boundary, grain 1 left of it (at 0.0940): 0 is pushed to +x.
  const Real f_expect = 1.0e5 * (0.01 - gap);
  EXPECT_NEAR(a.f[a0](0), f_expect, 1e-9 * f_expect);
  EXPECT_NEAR(m.f[m1](0), f_expect, 1e-9 * f_expect);
  EXPECT_NEAR(a.f[a0](0), m.f[m1](0), 1e-9 * f_expect);
  EXPECT_EQ(a.f[a0](0), -a.f[a1](0));  // exact opposites across the boundary
  EXPECT_EQ(a.f[a0](1), 0.0);
  EXPECT_EQ(m.f[m0](0), -m.f[m1](0));
  std::printf("[ measured ] across %.17g N, inside %.17g N, closed form %.17g N\n", a.f[a0](0), m.f[m1](0), f_expect);
}

TEST(Periodic, AFlyingGrainWrapsAndCountsItsPeriods) {
  // One disk at 3 m/s along x through a 0.1 m period for 0.2 s: six periods.
  auto sim = build<2>(R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
gravity = [0.0, 0.0]
domain_min = [0.0, 0.0]
domain_max = [0.1, 0.05]
periodic = ["x"]

[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5

[[particles]]
radius = 0.004
positions = [[0.05, 0.025]]
velocity = [3.0, 0.0]
)");
  const Real L = sim->options().periodic.len(0);
  for (int k = 1; k <= 20; ++k) {
    sim->run_steps(1000);
    const auto& s = sim->store();
    ASSERT_EQ(s.n_owned, 1u);
    const Real t = sim->time(), unwrapped = s.x[0](0) + s.image[0](0) * L;
    EXPECT_GE(s.x[0](0), -0.002);  // wrapped at the rebuilds (the skin's travel beyond)
    EXPECT_LT(s.x[0](0), 0.102);
    EXPECT_NEAR(unwrapped, 0.05 + 3.0 * t, 1e-12);
    EXPECT_EQ(s.x[0](1), 0.025);
  }
  const auto& s = sim->store();
  EXPECT_EQ(s.image[0](0), 5 + (s.x[0](0) < 0.05 ? 1 : 0));  // 0.05 + 0.6 = 0.65: 6 periods and 0.05
  std::printf("[ measured ] after 0.2 s: x %.6f, image %d, unwrapped %.15f (line 0.65)\n", s.x[0](0), s.image[0](0),
              s.x[0](0) + s.image[0](0) * L);
}

TEST(Periodic, HeadOnCollisionAcrossTheBoundaryIsTheOneInside) {
  // Disk 0 at 1 m/s towards +x, 2 cm from disk 1 at rest across the boundary (0.085 -> 0.005:
  // 1 cm between surfaces), and the same pair in the middle. Linear elastic, no damping: they
  // exchange velocities, to RK2's error at 150 steps a contact.
  auto across = build<2>(two_disks(0.085, 0.005, 1.0, 0, true));
  auto inside = build<2>(two_disks(0.03, 0.05, 1.0, 0, false));
  Real worst_x = 0, worst_v = 0;
  const Real L = across->options().periodic.len(0);
  for (int k = 0; k < 100; ++k) {
    across->run_steps(100);
    inside->run_steps(100);
    const auto& a = across->store();
    const auto& m = inside->store();
    const std::size_t a0 = index_of(a, 0), a1 = index_of(a, 1), m0 = index_of(m, 0), m1 = index_of(m, 1);
    // The separation seen through the boundary: (x1 + image L) - x0 against the pair inside.
    const Real sa = (a.x[a1](0) + a.image[a1](0) * L + L) - (a.x[a0](0) + a.image[a0](0) * L);
    const Real sm = m.x[m1](0) - m.x[m0](0);
    worst_x = std::max(worst_x, std::abs(sa - sm));
    worst_v = std::max({worst_v, std::abs(a.v[a0](0) - m.v[m0](0)), std::abs(a.v[a1](0) - m.v[m1](0))});
    // Momentum: the two forces are exact opposites at every evaluation.
    EXPECT_NEAR(a.v[a0](0) + a.v[a1](0), 1.0, 1e-13);
  }
  const auto& a = across->store();
  const auto& m = inside->store();
  EXPECT_NEAR(a.v[index_of(a, 0)](0), 0.0, 5e-5);  // exchanged (RK2: 1.2e-5 off, the same inside)
  EXPECT_NEAR(a.v[index_of(a, 1)](0), 1.0, 5e-5);
  EXPECT_NEAR(a.v[index_of(a, 0)](0), m.v[index_of(m, 0)](0), 1e-8);
  // The grid's rounding of each step's move (up to q / 2 = 5.5e-17 m, here a bias of the same
  // sign every step: 1e4 steps at 1 m/s) shifts the pair by up to 1e4 q / 2; through the contact
  // that becomes omega dx in velocity (omega = sqrt(2 k / m) = 1e4 1/s).
  const Real q = across->options().periodic.q;
  EXPECT_LT(worst_x, 1e4 * q);
  EXPECT_LT(worst_v, 1e4 * 1e4 * q);
  std::printf(
      "[ measured ] across vs inside: separation within %.3e m (q %.3e m), velocities within %.3e m/s; "
      "v after %.3e, %.15f\n",
      worst_x, q, worst_v, a.v[index_of(a, 0)](0), a.v[index_of(a, 1)](0));
}

TEST(Periodic, GasBetweenPlatesKeepsItsMomentumAndEnergy) {
  // 150 disks at random speeds, periodic in x, frictionless plates at y = 0 and 0.05, no
  // gravity, no dissipation: x momentum is conserved (the pair forces are exact opposites, the
  // plates push along y only), and the kinetic energy returns after the contacts end.
  auto sim = build<2>(R"(
[simulation]
dimension = 2
dt = 2e-6
duration = 1.0
gravity = [0.0, 0.0]
integrator = "verlet"
domain_min = [0.0, -0.01]
domain_max = [0.1, 0.06]
periodic = ["x"]
seed = 3

[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5
friction = 0.0

[[wall]]
type = "line"
point = [0.0, 0.0]
normal = [0.0, 1.0]

[[wall]]
type = "line"
point = [0.0, 0.05]
normal = [0.0, -1.0]

)" + gas_grains(150, 0.0015, 3));
  auto momentum = [&] {
    long double p = 0;
    const auto& s = sim->store();
    for (std::size_t i = 0; i < s.n_owned; ++i) p += s.v[i](0) / s.inv_mass[i];
    // (the elastic energy counts a pair with an image half from each side)
    return std::pair<long double, long double>(p, sim->kinetic_energy() + sim->elastic_energy());
  };
  const auto [p0, e0] = momentum();
  long long crossings = 0;
  for (int k = 0; k < 50; ++k) {
    sim->run_steps(400);
    const auto& s = sim->store();
    for (std::size_t i = 0; i < s.n_owned; ++i) crossings += s.image[i](0) != 0;
  }
  const auto [p1, e1] = momentum();
  std::printf("[ measured ] x momentum %.17Lg -> %.17Lg, energy %.10Lg -> %.10Lg J, %lld grain-checks off image 0\n",
              p0, p1, e0, e1, crossings);
  EXPECT_GT(crossings, 0);
  EXPECT_NEAR(static_cast<double>(p1 / p0), 1.0, 1e-12);
  EXPECT_NEAR(static_cast<double>(e1 / e0), 1.0, 2e-3);  // (Verlet at 26 steps a contact)
}

TEST(Periodic, AFixedGrainOnALawCrossesTheBoundaryWrapped) {
  auto sim = build<2>(R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
gravity = [0.0, 0.0]
domain_min = [0.0, 0.0]
domain_max = [0.1, 0.05]
periodic = ["x"]

[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5

[[particles]]
radius = 0.004
positions = [[0.09, 0.025]]
motion = { type = "linear", velocity = [1.0, 0.0] }
)");
  const Real L = sim->options().periodic.len(0);
  for (int k = 0; k < 30; ++k) {
    sim->run_steps(1000);  // 1 cm a thousand steps
    const auto& s = sim->store();
    const Real t = sim->time();
    EXPECT_NEAR(s.x[0](0) + s.image[0](0) * L, 0.09 + 1.0 * t, 1e-12);
    EXPECT_GE(s.x[0](0), -0.002);
    EXPECT_LT(s.x[0](0), 0.102);
  }
  EXPECT_EQ(sim->store().image[0](0), 3);  // 0.09 + 0.3 = 0.39
}

// The store keeps image counters only with periodic axes (particles::Store::with_images: 12
// bytes a ball in 3D, 8 in 2D).
TEST(Periodic, OnlyAPeriodicSceneKeepsImageCounters) {
  const auto a = build<2>(two_disks(0.02, 0.08, 0, 0, true));
  EXPECT_TRUE(a->store().with_images);
  EXPECT_EQ(a->store().image.size(), a->store().size());
  const auto b = build<2>(two_disks(0.02, 0.08, 0, 0, false));
  EXPECT_FALSE(b->store().with_images);
  EXPECT_TRUE(b->store().image.empty());
  EXPECT_TRUE(b->store().clump.empty());
}

TEST(Periodic, BadInputNamesTheKey) {
  auto fails = [](const std::string& text, const std::string& what) {
    try {
      build<2>(text);
      ADD_FAILURE() << "no error for: " << what;
    } catch (const std::exception& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const std::string head = R"(
[simulation]
dimension = 2
dt = 1e-5
duration = 1.0
)";
  const std::string tail = R"(
[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5

[[particles]]
radius = 0.004
positions = [[0.05, 0.025]]
)";
  fails(head + "periodic = [\"x\"]\n" + tail, "needs the domain box");
  fails(head + "domain_min = [0.0, 0.0]\ndomain_max = [0.1, 0.05]\nperiodic = [\"z\"]\n" + tail, "'z' is not an axis");
  fails(head + "domain_min = [0.0, 0.0]\ndomain_max = [0.1, 0.05]\nperiodic = [\"x\", \"x\"]\n" + tail, "twice");
  fails(head + "domain_min = [0.0, 0.0]\ndomain_max = [0.1, 0.05]\nperiodic = \"x\"\n" + tail, "simulation.periodic");
  // 0.015 m period against 2 (2 x 0.004 + skin): too short.
  fails(head + "domain_min = [0.0, 0.0]\ndomain_max = [0.015, 0.05]\nperiodic = [\"x\"]\n" +
            R"(
[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5

[[particles]]
radius = 0.004
positions = [[0.0075, 0.025]]
)",
        "the period along x");
  fails(head + "domain_min = [0.0, 0.0]\ndomain_max = [0.1, 0.05]\nperiodic = [\"x\"]\n" + R"(
[[material]]
name = "grain"
density = 2500.0
stiffness = 1.0e5

[[clump]]
name = "dimer"
material = "grain"
dipole = { radii = [0.003, 0.003], distance = 0.004 }

[[particles]]
generator = "lattice"
clump = "dimer"
count = 1
region = { min = [0.04, 0.01], max = [0.06, 0.04] }
)",
        "rigid clumps");
}
