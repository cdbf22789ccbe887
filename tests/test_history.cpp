// The contact history (contact::ContactHistory) on a state with a closed form: kind
// "impulse" keeps each contact's elastic normal impulse, the time integral of the normal
// law's force since the contact closed. For an undamped head-on impact of two equal grains it
// grows to the momentum change of each, m u (u the approach speed), and the record goes when
// the contact opens. Each scheme's stage weights (RK2 midpoint: 0, h; Verlet: h; RK4: h/6,
// h/3, h/3, h/6; the adaptive RK2 with its rejections) integrate it; a memoryless run keeps
// none. The rank invariance, rebuilds, migration and restarts: test_mpi_identity and
// test_checkpoint.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "helpers.hpp"

using namespace granula;

namespace {

struct ImpulseRun {
  Real largest = 0;       ///< the largest impulse record seen while in contact
  Real expected = 0;      ///< m u
  std::size_t after = 0;  ///< records left once the grains have parted
  bool records_paired = true;
};

template <int D>
ImpulseRun head_on(integrate::Scheme scheme, Real steps_per_contact, const std::string& normal = "linear") {
  const bool hertz = normal == "hertz";
  const Real r = 0.01, k = hertz ? 1e9 : 1e5, rho = 2500, u = 0.5;  // (Hertz: N/m^1.5)
  const Real m = rho * grain_volume(D, r, 0), meff = 0.5 * m;
  // The contact's duration: pi sqrt(m*/k) (linear); 3.2180 (m*^2 / (k^2 u))^(1/5) (Hertz,
  // F = k delta^1.5).
  const Real tc = hertz ? 3.2180 * std::pow(meff * meff / (k * k * u), 0.2) : kPi * std::sqrt(meff / k);
  sim::SimOptions<D> o;
  o.dt = tc / steps_per_contact;
  o.scheme = scheme;
  o.contact.friction = "none";
  o.contact.normal = normal;
  o.contact.history = "impulse";
  if (scheme == integrate::Scheme::RK2Adaptive) {
    o.error.atol = o.error.rtol = 1e-7;
    o.dt_max = o.dt;
  }
  auto sim = std::make_unique<sim::Simulation<D>>(o, std::vector<particles::Material>{test::material(rho, k)});
  Vec<D> ux = Vec<D>::Zero();
  ux(0) = 1;
  sim->add_particle(0, r, Vec<D>::Zero(), 0.5 * u * ux);
  sim->add_particle(0, r, ux * (2 * r + 0.1 * r), -0.5 * u * ux);
  sim->initialize();
  ImpulseRun out;
  out.expected = m * u;
  while (sim->time() < 0.1 * r / u + 3 * tc) {  // (the gap closes, the contact lasts tc)
    sim->step();
    const particles::ContactRecords rec = sim->contact_records();
    if (rec.size() == 2) {
      out.records_paired = out.records_paired && rec.owner[0] == rec.partner[1] && rec.owner[1] == rec.partner[0] &&
                           rec.state_of(0)[0] == rec.state_of(1)[0];
      out.largest = std::max(out.largest, rec.state_of(0)[0]);
    }
    out.after = rec.size();
  }
  return out;
}

}  // namespace

TEST(ContactHistory, ImpulseOfAnElasticImpactIsTheMomentumChange) {
  using integrate::Scheme;
  for (Scheme sc : {Scheme::RK2, Scheme::Verlet, Scheme::RK4, Scheme::RK2Adaptive}) {
    for (int D : {2, 3}) {
      const ImpulseRun a = D == 2 ? head_on<2>(sc, 100) : head_on<3>(sc, 100);
      const std::string what = std::string(integrate::scheme_name(sc)) + " " + std::to_string(D) + "D";
      std::printf("  %s: largest impulse / (m u) - 1 = %.3e\n", what.c_str(), a.largest / a.expected - 1);
      // At 100 steps a contact, the last step in contact misses at most the impulse of its
      // tail, about (pi / 100)^2 / 2 = 5e-4 of m u; the quadrature's own error is of the
      // order of (pi / 100)^2 / 24 = 4e-5, of either sign.
      EXPECT_NEAR(a.largest / a.expected, 1.0, 2e-3) << what;
      EXPECT_LT(a.largest, a.expected * (1 + 1e-4)) << what << ": more than the momentum change";
      EXPECT_TRUE(a.records_paired) << what;
      EXPECT_EQ(a.after, 0u) << what << ": the record outlives the contact";
    }
  }
}

TEST(ContactHistory, ConvergesWithTheStep) {
  // RK2's midpoint quadrature: the error of the impulse before release falls with the step.
  const Real e50 =
      std::abs(head_on<3>(integrate::Scheme::RK2, 50).largest / head_on<3>(integrate::Scheme::RK2, 50).expected - 1);
  const Real e200 =
      std::abs(head_on<3>(integrate::Scheme::RK2, 200).largest / head_on<3>(integrate::Scheme::RK2, 200).expected - 1);
  EXPECT_LT(e200, 0.25 * e50) << e50 << " at 50 steps a contact, " << e200 << " at 200";
}

TEST(ContactHistory, HertzImpulseIsTheMomentumChangeToo) {
  const ImpulseRun a = head_on<3>(integrate::Scheme::RK2, 100, "hertz");
  EXPECT_NEAR(a.largest / a.expected, 1.0, 5e-3);
}

TEST(ContactHistory, AMemorylessRunKeepsNone) {
  auto sim = test::make_sim<3>(test::material(2500, 1e5), 1e-5, integrate::Scheme::RK2);
  sim->add_particle(0, 0.01, Vec<3>::Zero());
  sim->initialize();
  sim->step();
  EXPECT_EQ(sim->history(), nullptr);
  EXPECT_TRUE(sim->contact_records().empty());
}
