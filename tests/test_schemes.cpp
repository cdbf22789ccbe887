// The integrator interface (integrate::Integrator, src/integrate/schemes.cpp): the registry
// finds every scheme by its key and its names, and each scheme does what it declares: its
// force evaluations a step, its stages (the contact history's first and last, weights that sum
// to the step), one commit a step (none for a proposed step), prime's forces, and a step of
// the grains that is its own one-step map of the stability analysis (oscillator_step).
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/integrate/integrators.hpp"

using namespace granula;
using integrate::Integrator;
using integrate::Scheme;

TEST(Schemes, EveryKeyHasOneEntryFoundByItsName) {
  const std::vector<Scheme> all = integrate::schemes();
  ASSERT_EQ(all.size(), 4u);
  for (Scheme s : {Scheme::RK2, Scheme::Verlet, Scheme::RK4, Scheme::RK2Adaptive}) {
    const Integrator& sc = integrate::integrator(s);
    EXPECT_EQ(sc.id(), s);
    EXPECT_EQ(integrate::parse_scheme(sc.name()), s) << sc.name();
    EXPECT_EQ(std::string(integrate::scheme_name(s)), sc.name());
  }
  EXPECT_EQ(integrate::parse_scheme("velocity_verlet"), Scheme::Verlet);
  EXPECT_EQ(integrate::parse_scheme("midpoint"), Scheme::RK2);
  try {
    integrate::parse_scheme("leapfrog");
    ADD_FAILURE() << "an unknown name was taken";
  } catch (const InputError& e) {  // the message lists the registry's names
    const std::string m = e.what();
    for (Scheme s : all) EXPECT_NE(m.find(integrate::scheme_name(s)), std::string::npos) << m;
  }
}

namespace {

/// One grain on a linear spring to the origin, f = -k x, that counts what the scheme does.
struct Spring final : integrate::Rhs<3> {
  particles::Store<3>* s = nullptr;
  Real k = 0;
  int calls = 0, staged = 0, firsts = 0, lasts = 0, commits = 0;
  Real weights = 0;
  void forces(Real, const integrate::ForceCall& c) override {
    ++calls;
    if (c.stage) {
      ++staged;
      firsts += c.first;
      lasts += c.last;
      weights += c.weight;
    }
    for (std::size_t i = 0; i < s->n_owned; ++i) {
      s->f[i] = -k * s->x[i];
      s->tq[i].setZero();
    }
  }
  void commit() override { ++commits; }
};

struct Scene {
  particles::Store<3> s;
  Spring rhs;
  integrate::BodyTerms<3> body;
  explicit Scene(Real k) {
    s.push_back(0, 0, 0.01, 1 / 0.5, 1 / 2e-5, Vec<3>(0.01, -0.02, 0.005), Vec<3>(0.3, 0.1, -0.2), Ang<3>::Zero());
    s.n_owned = 1;
    rhs.s = &s;
    rhs.k = k;
    body.eta = {0};
  }
};

}  // namespace

TEST(Schemes, EachDoesWhatItDeclares) {
  const Real k = 200, h = 1e-3;  // w = 20 rad/s: 0.02 rad a step
  for (Scheme id : integrate::schemes()) {
    const Integrator& sc = integrate::integrator(id);
    Scene a(k);
    sc.prime(a.rhs, 0);
    EXPECT_EQ(a.rhs.calls, sc.forces_in_state() ? 1 : 0) << sc.name();
    EXPECT_EQ(a.rhs.staged, 0) << sc.name();  // (prime's forces are no stage)
    a.rhs.calls = 0;
    const int steps = 10;
    for (int n = 0; n < steps; ++n) {
      // The scheme's own test-system step on the same spring (w2 = k / m) foretells the step.
      Real x = a.s.x[0](0), v = a.s.v[0](0), f = a.s.f[0](0) * a.s.inv_mass[0];
      sc.oscillator_step(x, v, f, h, k * a.s.inv_mass[0], 0, 0);
      sc.step(a.s, a.rhs, a.body, n * h, h, nullptr);
      EXPECT_NEAR(a.s.x[0](0), x, 1e-15 * std::abs(x) + 1e-18) << sc.name() << " step " << n;
      EXPECT_NEAR(a.s.v[0](0), v, 1e-14 * std::abs(v) + 1e-18) << sc.name() << " step " << n;
    }
    EXPECT_EQ(a.rhs.calls, steps * sc.force_evaluations()) << sc.name();
    EXPECT_EQ(a.rhs.staged, a.rhs.calls) << sc.name();  // every evaluation of a step is a stage
    EXPECT_EQ(a.rhs.firsts, steps) << sc.name();
    EXPECT_EQ(a.rhs.lasts, steps) << sc.name();
    EXPECT_NEAR(a.rhs.weights, steps * h, 1e-15) << sc.name();  // the quadrature weights sum to h
    EXPECT_EQ(a.rhs.commits, steps) << sc.name();
    EXPECT_EQ(sc.single_stage(), sc.force_evaluations() == 1) << sc.name();
    EXPECT_GE(sc.friction_window(h), h) << sc.name();
    if (!sc.adaptive()) {
      EXPECT_THROW(sc.propose(a.s, a.rhs, a.body, 0, h, integrate::ErrorControl{}), std::logic_error);
      continue;
    }
    // A proposed step commits nothing, and restore gives the state back bit for bit.
    const Vec<3> x0 = a.s.x[0], v0 = a.s.v[0];
    const Real err = sc.propose(a.s, a.rhs, a.body, steps * h, h, integrate::ErrorControl{});
    EXPECT_TRUE(std::isfinite(err) && err > 0) << err;
    EXPECT_NE(std::bit_cast<std::uint64_t>(a.s.x[0](0)), std::bit_cast<std::uint64_t>(x0(0)));
    EXPECT_EQ(a.rhs.commits, steps);
    sc.restore(a.s, a.body);
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(std::bit_cast<std::uint64_t>(a.s.x[0](c)), std::bit_cast<std::uint64_t>(x0(c)));
      EXPECT_EQ(std::bit_cast<std::uint64_t>(a.s.v[0](c)), std::bit_cast<std::uint64_t>(v0(c)));
    }
  }
}
