// Hertz from material constants (E, nu, restitution) against closed forms: the pair table's
// E* and kr, the damping ratio of a restitution, and normal impacts in the manner of Chung & Ooi
// (2011) tests 1 and 2 (a sphere on a rigid plane; two equal spheres), read from case files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "granula/contact/law_registry.hpp"
#include "granula/io/case_file.hpp"
#include "granula/sim/builder.hpp"

using namespace granula;

namespace {

/// A 3D case: one sphere (wall = true: above a rigid plane y = 0) or two equal spheres along y,
/// approaching at v (relative), Hertz from E and nu, the restitution e (<= 0: none).
std::string impact_case(bool wall, Real r, Real v, Real e, Real dt, const std::string& integ) {
  const Real gap = 0.05 * r;
  char num[64];
  std::snprintf(num, sizeof num, "%.17g", dt);
  std::string s = "[simulation]\ndimension = 3\ndt = " + std::string(num) + "\nduration = 1.0\nintegrator = \"" +
                  integ +
                  "\"\ngravity = [0.0, 0.0, 0.0]\ndomain_min = [-1.0, -1.0, -1.0]\ndomain_max = [1.0, 1.0, 1.0]\n";
  s += "[contact]\nnormal = \"hertz\"\nfriction = \"none\"\n";
  // Chung & Ooi's test 1 sphere: alumina, E = 380 GPa, nu = 0.23, rho = 4000.
  s += "[[material]]\nname = \"alumina\"\ndensity = 4000.0\nyoungs_modulus = 3.8e11\npoisson_ratio = 0.23\nshell = "
       "0.5\n";
  std::snprintf(num, sizeof num, "%.17g", e);
  if (e > 0) s += "restitution = " + std::string(num) + "\n";
  s += "[[material]]\nname = \"rigid\"\ndensity = 1000.0\nyoungs_modulus = 1.0e30\npoisson_ratio = 0.0\nshell = 0.5\n";
  if (e > 0) s += "restitution = " + std::string(num) + "\n";  // (a pair's zeta is the two materials' mean)
  char buf[512];
  if (wall) {
    s += "[[wall]]\ntype = \"plane\"\nmaterial = \"rigid\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n";
    std::snprintf(buf, sizeof buf,
                  "[[particles]]\ngenerator = \"list\"\nmaterial = \"alumina\"\npositions = [[0.0, %.17g, 0.0]]\n"
                  "radius = %.17g\nvelocities = [[0.0, %.17g, 0.0]]\n",
                  r + gap, r, -v);
  } else {
    std::snprintf(buf, sizeof buf,
                  "[[particles]]\ngenerator = \"list\"\nmaterial = \"alumina\"\npositions = [[0.0, 0.0, 0.0], [0.0, "
                  "%.17g, 0.0]]\nradius = %.17g\nvelocities = [[0.0, %.17g, 0.0], [0.0, %.17g, 0.0]]\n",
                  2 * r + gap, r, 0.5 * v, -0.5 * v);
  }
  return s + buf;
}

struct Impact {
  Real duration = 0, peak = 0, restitution = 0;
};

Impact run_impact(bool wall, Real r, Real v, Real e, Real steps_per_contact, const std::string& integ = "rk2") {
  const Real rho = 4000, E = 3.8e11, nu = 0.23;
  const Real m = rho * 4.0 / 3.0 * kPi * r * r * r;
  const Real ms = wall ? m : m / 2, Rs = wall ? r : r / 2;
  const Real es = wall ? E / (1 - nu * nu) : E / (2 * (1 - nu * nu));
  const Real tc = 2.868 * std::pow(ms * ms / (Rs * es * es * v), 0.2);
  const io::CaseConfig c = io::parse_case_string(impact_case(wall, r, v, e, tc / steps_per_contact, integ), "impact");
  auto sim = sim::build_simulation<3>(c);
  sim->initialize();
  const auto& s = sim->store();
  auto overlap = [&] { return wall ? r - s.x[0](1) : 2 * r - (s.x[1] - s.x[0]).norm(); };
  Impact out;
  Real prev = overlap(), tprev = sim->time(), t_on = -1, t_off = -1;
  for (int k = 0; k < 1000000 && t_off < 0; ++k) {
    sim->step();
    const Real o = overlap(), t = sim->time();
    if (t_on < 0 && prev <= 0 && o > 0) t_on = tprev + (t - tprev) * prev / (prev - o);
    if (t_on >= 0 && prev > 0 && o <= 0) t_off = tprev + (t - tprev) * prev / (prev - o);
    out.peak = std::max(out.peak, o);
    prev = o;
    tprev = t;
  }
  sim->run_steps(3);
  out.duration = t_off - t_on;
  const Real vrel = wall ? s.v[0](1) : std::abs(s.v[1](1) - s.v[0](1));
  out.restitution = std::abs(vrel) / v;
  return out;
}

}  // namespace

TEST(HertzMaterial, PairTableCombinesTheModuli) {
  particles::Material a, b;
  a.youngs_modulus = 7e10;
  a.poisson_ratio = 0.3;
  b.youngs_modulus = 2e11;
  b.poisson_ratio = 0.25;
  const particles::PairTable t({a, b});
  const Real es = 1 / ((1 - 0.09) / 7e10 + (1 - 0.0625) / 2e11);
  EXPECT_NEAR(t(0, 1).kr / (4.0 / 3.0 * es), 1, 1e-14);
  EXPECT_NEAR(t(1, 0).kr, t(0, 1).kr, 0);
  EXPECT_NEAR(t(0, 0).kr / (4.0 / 3.0 * 7e10 / (2 * 0.91)), 1, 1e-14);
  EXPECT_TRUE(t.from_moduli());
  // Mindlin's tangential stiffness 8 G* sqrt(R* delta) over Hertz's 2 E* sqrt(R* delta): for
  // equal materials 2 (1 - nu) / (2 - nu); the other pairs 2/7 unless a ratio is given.
  particles::PairTable m = t;
  m.set_tangential_ratio(0);
  EXPECT_NEAR(m(0, 0).kt_ratio, 2 * (1 - 0.3) / (2 - 0.3), 1e-14);
  EXPECT_NEAR(m(1, 1).kt_ratio, 2 * (1 - 0.25) / (2 - 0.25), 1e-14);
  const Real ga = 7e10 / 2.6, gb = 2e11 / 2.5, gs = 1 / ((2 - 0.3) / ga + (2 - 0.25) / gb);
  EXPECT_NEAR(m(0, 1).kt_ratio, 4 * gs / es, 1e-14);
  m.set_tangential_ratio(0.5);
  EXPECT_EQ(m(0, 1).kt_ratio, 0.5);
  particles::Material c;
  const particles::PairTable lin({c});
  particles::PairTable l2 = lin;
  l2.set_tangential_ratio(0);
  EXPECT_NEAR(l2(0, 0).kt_ratio, 2.0 / 7.0, 1e-16) << "a Hooke pair: LAMMPS' default k_t = 2/7 k_n";
  particles::PairTable u = t;
  u.bound_radius(0.01);
  EXPECT_NEAR(u(0, 1).k, u(0, 1).kr * 0.1, 1e-9 * u(0, 1).k) << "k at R* = 0.01 m";
}

TEST(HertzMaterial, DampingRatioOfARestitution) {
  const auto& lin = contact::normal_law("linear");
  for (const Real e : {0.1, 0.5, 0.9}) {
    const Real l = std::log(e);
    EXPECT_NEAR(contact::zeta_for_restitution(lin, e), -l / std::sqrt(kPi * kPi + l * l), 1e-15);
  }
  EXPECT_EQ(contact::zeta_for_restitution(contact::normal_law("hertz"), 1), 0);
  // Hertz: more damping than the linear formula's for the same e (LIGGGHTS' sqrt(5/6) beta
  // mapping gives e = 0.5 -> about 0.54 instead).
  const Real zh = contact::zeta_for_restitution(contact::normal_law("hertz"), 0.5);
  std::printf("[ measured ] Hertz, e = 0.5: zeta = %.6f (LIGGGHTS' sqrt(5/6) |beta| = %.6f)\n", zh,
              std::sqrt(5.0 / 6.0) * std::log(2.0) / std::sqrt(kPi * kPi + std::log(2.0) * std::log(2.0)));
  EXPECT_GT(zh, 0.1);
  EXPECT_LT(zh, 0.5);
  EXPECT_THROW(contact::zeta_for_restitution(lin, 0), InputError);
  EXPECT_THROW(contact::zeta_for_restitution(lin, 1.5), InputError);
}

TEST(HertzMaterial, ChungOoiTest1ElasticSphereOnARigidPlane) {
  // Chung & Ooi (2011) test 1: alumina sphere (E 380 GPa, nu 0.23, rho 4000, R 0.01 m) on a
  // rigid plane at 0.2 m/s: Hertz's duration 2.868 (m*^2 / (R* E*^2 v))^(1/5), deepest overlap
  // (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), restitution 1. At 50 steps a contact, RK2 and Verlet.
  const Real r = 0.01, v = 0.2, E = 3.8e11, nu = 0.23, m = 4000 * 4.0 / 3.0 * kPi * r * r * r;
  const Real es = E / (1 - nu * nu);
  const Real tc = 2.868 * std::pow(m * m / (r * es * es * v), 0.2);
  const Real dmax = std::pow(15 * m * v * v / (16 * es * std::sqrt(r)), 0.4);
  for (const char* integ : {"rk2", "verlet"}) {
    const Impact im = run_impact(true, r, v, 0, 50, integ);
    std::printf("[ measured ] C&O test 1, %s: duration %+.2e, deepest overlap %+.2e, restitution %+.2e (relative)\n",
                integ, im.duration / tc - 1, im.peak / dmax - 1, im.restitution - 1);
    EXPECT_NEAR(im.duration / tc, 1, 2e-3);  // (2.868 is Hertz's constant to 4 digits)
    EXPECT_NEAR(im.peak / dmax, 1, 2e-3);
    EXPECT_NEAR(im.restitution, 1, 1e-3);
  }
}

TEST(HertzMaterial, RestitutionIsTheOneGivenAtEverySpeed) {
  // Chung & Ooi test 2's kind: the restitution a material gives (the dashpot of Tsuji et al.,
  // c ~ delta^(1/4), its ratio solved for e) is the impact's, sphere-plane and sphere-sphere,
  // over two decades of speed.
  for (const bool wall : {true, false})
    for (const Real e : {0.5, 0.8})
      for (const Real v : {0.05, 0.5, 5.0}) {
        const Impact im = run_impact(wall, 0.01, v, e, 100);
        std::printf("[ measured ] %s, e %.1f, v %.2f m/s: restitution %.5f (%+.2e)\n",
                    wall ? "sphere-plane" : "two spheres", e, v, im.restitution, im.restitution - e);
        EXPECT_NEAR(im.restitution, e, 2e-3) << (wall ? "wall" : "pair") << " v " << v;
      }
}

namespace {
/// Two balls of materials a (restitution 0.9, mu 0.2) and b (0.5, mu 0.6) meeting head-on at
/// 1 m/s under LAW, with PAIR appended to the case; the restitution of their impact and the
/// pair table's friction and damping ratio.
struct PairImpact {
  Real e, mu, zeta;
};
PairImpact pair_impact(const std::string& law, const std::string& pair) {
  const bool hertz = law == "hertz";
  const std::string mat = hertz ? "youngs_modulus = 1.0e8\npoisson_ratio = 0.3\n" : "stiffness = 1.0e4\n";
  const std::string text = "[simulation]\ndimension = 3\ndt = " + std::string(hertz ? "2.0e-7" : "1.0e-6") +
                           "\nduration = 0.01\nintegrator = \"verlet\"\ngravity = [0.0, 0.0, 0.0]\n"
                           "[contact]\nnormal = \"" +
                           law +
                           "\"\nfriction = \"regularized\"\n"
                           "[[material]]\nname = \"a\"\ndensity = 2500.0\n" +
                           mat +
                           "restitution = 0.9\nfriction = 0.2\n"
                           "[[material]]\nname = \"b\"\ndensity = 2500.0\n" +
                           mat + "restitution = 0.5\nfriction = 0.6\n" + pair +
                           "[[particles]]\ngenerator = \"list\"\nmaterial = \"a\"\nradius = 0.005\n"
                           "positions = [[0.0, 0.0, 0.0]]\nvelocities = [[0.5, 0.0, 0.0]]\n"
                           "[[particles]]\ngenerator = \"list\"\nmaterial = \"b\"\nradius = 0.005\n"
                           "positions = [[0.0101, 0.0, 0.0]]\nvelocities = [[-0.5, 0.0, 0.0]]\n";
  auto sim = sim::build_simulation<3>(io::parse_case_string(text, "pair_impact"));
  sim->initialize();
  const auto& s = sim->store();
  auto rel = [&] {
    const std::size_t a = s.id[0] == 0 ? 0 : 1, b = 1 - a;
    return s.v[b](0) - s.v[a](0);
  };
  const Real before = rel();
  for (int k = 0; k < 10000; ++k) sim->step();
  const auto& p = sim->pairs()(0, 1);
  return {-rel() / before, p.mu, p.zeta};
}
}  // namespace

TEST(HertzMaterial, APairsOwnRestitutionAndFrictionReplaceTheMeans) {
  // [[pair]] (LIGGGHTS' peratomtypepair values): a pair of materials meets with its own
  // restitution and friction. Without it the pair takes the means: mu 0.4, and the mean of the
  // materials' damping ratios (e 0.9 and 0.5 meet at about 0.674 under the linear law).
  for (const std::string law : {"linear", "hertz"}) {
    SCOPED_TRACE(law);
    const PairImpact mean = pair_impact(law, "");
    const PairImpact own =
        pair_impact(law, "[[pair]]\nmaterials = [\"b\", \"a\"]\nrestitution = 0.7\nfriction = 0.35\n");
    std::printf("[ measured ] %s: e %.5f from the means (mu %.3f), %.5f with [[pair]] restitution 0.7 (mu %.3f)\n",
                law.c_str(), mean.e, mean.mu, own.e, own.mu);
    EXPECT_NEAR(mean.mu, 0.4, 1e-15);
    EXPECT_NEAR(own.mu, 0.35, 1e-15);
    EXPECT_GT(std::abs(mean.e - 0.7), 0.02);  // (the means differ from the pair's value)
    EXPECT_NEAR(own.e, 0.7, 2e-3);            // (the step's error in the dashpot)
    EXPECT_NEAR(own.zeta, contact::zeta_for_restitution(contact::normal_law(law), 0.7), 1e-15);
  }
  // Refused: an unknown material, a pair given twice, a pair that sets nothing.
  auto error_of = [](const std::string& pair) {
    try {
      (void)pair_impact("linear", pair);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of("[[pair]]\nmaterials = [\"a\", \"c\"]\nfriction = 0.3\n").find("no material named 'c'"),
            std::string::npos);
  EXPECT_NE(error_of("[[pair]]\nmaterials = [\"a\", \"b\"]\nfriction = 0.3\n[[pair]]\nmaterials = [\"b\", \"a\"]\n"
                     "friction = 0.3\n")
                .find("given twice"),
            std::string::npos);
  EXPECT_NE(error_of("[[pair]]\nmaterials = [\"a\", \"b\"]\n").find("changes nothing"), std::string::npos);
}
