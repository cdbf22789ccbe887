// The schemes, one class each, and their registry (integrate::integrator). A scheme steps the
// grains with its passes (passes.hpp, integrators.cpp), its stages tell the contact history
// where they stand (ForceCall::staged), and its step ends by committing (Rhs::commit). What
// the rest of the program asks of a scheme (its evaluations, the capped friction's window, the
// onset policy under step matching, its test-system maps) it asks here, never by its name.
#include <stdexcept>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/core/ode.hpp"
#include "granula/integrate/integrators.hpp"
#include "passes.hpp"

namespace granula::integrate {

void Integrator::prime(Rhs<2>& rhs, Real t) const {
  if (forces_in_state()) rhs.forces(t);
}
void Integrator::prime(Rhs<3>& rhs, Real t) const {
  if (forces_in_state()) rhs.forces(t);
}
Real Integrator::propose(particles::Store<2>&, Rhs<2>&, const BodyTerms<2>&, Real, Real, const ErrorControl&) const {
  throw std::logic_error(std::string(name()) + " takes no proposed steps (not adaptive)");
}
Real Integrator::propose(particles::Store<3>&, Rhs<3>&, const BodyTerms<3>&, Real, Real, const ErrorControl&) const {
  throw std::logic_error(std::string(name()) + " takes no proposed steps (not adaptive)");
}
void Integrator::restore(particles::Store<2>&, const BodyTerms<2>&) const {
  throw std::logic_error(std::string(name()) + " restores no step (not adaptive)");
}
void Integrator::restore(particles::Store<3>&, const BodyTerms<3>&) const {
  throw std::logic_error(std::string(name()) + " restores no step (not adaptive)");
}

namespace {

/// A scheme's step in both dimensions from its one template advance<D>.
template <class Self>
class SchemeOf : public Integrator {
 public:
  void step(particles::Store<2>& s, Rhs<2>& rhs, const BodyTerms<2>& b, Real t, Real dt,
            StepMaxima* maxima) const override {
    if (maxima) *maxima = StepMaxima{};
    static_cast<const Self&>(*this).template advance<2>(s, rhs, b, t, dt, maxima);
  }
  void step(particles::Store<3>& s, Rhs<3>& rhs, const BodyTerms<3>& b, Real t, Real dt,
            StepMaxima* maxima) const override {
    if (maxima) *maxima = StepMaxima{};
    static_cast<const Self&>(*this).template advance<3>(s, rhs, b, t, dt, maxima);
  }
};

/// The midpoint rule's test-system steps (RK2 and the adaptive RK2's step).
inline void midpoint_oscillator(Real& x, Real& v, Real h, Real w2, Real eta, Real gd) {
  auto acc = [&](Real xx, Real vv) { return -w2 * xx - (gd + eta) * vv; };
  const Real xm = x + 0.5 * h * v, vm = v + 0.5 * h * acc(x, v);
  const Real xn = x + h * vm, vn = v + h * acc(xm, vm);
  x = xn;
  v = vn;
}
inline void midpoint_impact(Real& x, Real& v, Real h) {
  const Real xm = x + 0.5 * h * v, vm = v + 0.5 * h * Integrator::impact_force(x);
  v += h * Integrator::impact_force(xm);
  x += h * vm;
}

/// RK2 midpoint, the paper's scheme: a stage at t from the committed history (its proposal's
/// start, weight 0) and one at t + h/2 over the window h that decides the step's contacts.
class Rk2 : public SchemeOf<Rk2> {
 public:
  Scheme id() const override { return Scheme::RK2; }
  const char* name() const override { return "rk2"; }
  int force_evaluations() const override { return 2; }
  /// Its factor 1 - z + z^2 / 2 of the capped friction's decay is smallest, 1/2, at z = 1.
  Real friction_window(Real h) const override { return h; }
  MatchedOnset matched_onset() const override { return MatchedOnset::FromStepStart; }
  void oscillator_step(Real& x, Real& v, Real&, Real h, Real w2, Real eta, Real gd) const override {
    midpoint_oscillator(x, v, h, w2, eta, gd);
  }
  void impact_step(Real& x, Real& v, Real&, Real h) const override { midpoint_impact(x, v, h); }
  template <int D>
  void advance(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt, StepMaxima* m) const {
    passes::rk2(s, rhs, b, t, dt, nullptr, m);
    rhs.commit();
  }
};

/// RK2 with the Euler step it contains as its error estimate, under sim::Simulation's step-size
/// controller (which proposes, then commits or restores). Its map is the midpoint rule's.
class Rk2Adaptive : public SchemeOf<Rk2Adaptive> {
 public:
  Scheme id() const override { return Scheme::RK2Adaptive; }
  const char* name() const override { return "rk2_adaptive"; }
  int force_evaluations() const override { return 2; }
  bool adaptive() const override { return true; }
  void oscillator_step(Real& x, Real& v, Real&, Real h, Real w2, Real eta, Real gd) const override {
    midpoint_oscillator(x, v, h, w2, eta, gd);
  }
  void impact_step(Real& x, Real& v, Real&, Real h) const override { midpoint_impact(x, v, h); }
  /// A step of dt without the controller (taken as it comes).
  template <int D>
  void advance(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt, StepMaxima*) const {
    passes::rk2(s, rhs, b, t, dt, nullptr, nullptr);
    rhs.commit();
  }
  Real propose(particles::Store<2>& s, Rhs<2>& rhs, const BodyTerms<2>& b, Real t, Real dt,
               const ErrorControl& ec) const override {
    return passes::rk2(s, rhs, b, t, dt, &ec, nullptr);
  }
  Real propose(particles::Store<3>& s, Rhs<3>& rhs, const BodyTerms<3>& b, Real t, Real dt,
               const ErrorControl& ec) const override {
    return passes::rk2(s, rhs, b, t, dt, &ec, nullptr);
  }
  void restore(particles::Store<2>& s, const BodyTerms<2>& b) const override { passes::restore(s, b); }
  void restore(particles::Store<3>& s, const BodyTerms<3>& b) const override { passes::restore(s, b); }
};

/// Velocity Verlet: one evaluation a step, at t + h, which is its only stage; its force is
/// part of the state (prime); its springs take the half-step velocities.
class Verlet : public SchemeOf<Verlet> {
 public:
  Scheme id() const override { return Scheme::Verlet; }
  const char* name() const override { return "verlet"; }
  int force_evaluations() const override { return 1; }
  /// Its forces see the predicted velocity v_n + h a_n, and its two-step map of the capped
  /// friction's decay has the eigenvalues of l^2 - (1 - 3z/2) l - z/2: at z = 1 one is -1, no
  /// decay; at z = 1/2, 0.64 and -0.39. So H = 2 h.
  Real friction_window(Real h) const override { return 2 * h; }
  bool single_stage() const override { return true; }
  bool half_step_springs() const override { return true; }
  MatchedOnset matched_onset() const override { return MatchedOnset::StormerHat; }
  bool forces_in_state() const override { return true; }
  /// Its dashpot sees the velocity predicted at the new time, v_{n+1/2} + (h/2) f_n, and the
  /// viscosity is implicit in the second half kick, as integrators.cpp gives them.
  void oscillator_step(Real& x, Real& v, Real& f, Real h, Real w2, Real eta, Real gd) const override {
    const Real vh = v + 0.5 * h * (f - eta * v);
    x = x + h * vh;
    f = -w2 * x - gd * (vh + 0.5 * h * f);
    v = (vh + 0.5 * h * f) / (1 + 0.5 * h * eta);
  }
  void impact_step(Real& x, Real& v, Real& f, Real h) const override {
    const Real vh = v + 0.5 * h * f;
    x += h * vh;
    f = impact_force(x);
    v = vh + 0.5 * h * f;
  }
  template <int D>
  void advance(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt, StepMaxima* m) const {
    passes::verlet(s, rhs, b, t, dt, m);
    rhs.commit();
  }
};

/// Classical RK4 (the accuracy reference): four stages, weights h/6, h/3, h/3, h/6.
class Rk4 : public SchemeOf<Rk4> {
 public:
  Scheme id() const override { return Scheme::RK4; }
  const char* name() const override { return "rk4"; }
  int force_evaluations() const override { return 4; }
  void oscillator_step(Real& x, Real& v, Real&, Real h, Real w2, Real eta, Real gd) const override {
    rk4_step_1d([&](Real xx, Real vv) { return -w2 * xx - (gd + eta) * vv; }, x, v, h);
  }
  void impact_step(Real& x, Real& v, Real&, Real h) const override {
    rk4_step_1d([&](Real xx, Real) { return impact_force(xx); }, x, v, h);
  }
  template <int D>
  void advance(particles::Store<D>& s, Rhs<D>& rhs, const BodyTerms<D>& b, Real t, Real dt, StepMaxima*) const {
    passes::rk4(s, rhs, b, t, dt);
    rhs.commit();
  }
};

struct Entry {
  const Integrator* scheme;
  std::vector<std::string> aliases;  ///< names a case may give besides scheme->name()
};

/// The registry: one line a scheme.
const std::vector<Entry>& registry() {
  static const Rk2 rk2;
  static const Verlet verlet;
  static const Rk4 rk4;
  static const Rk2Adaptive rk2_adaptive;
  static const std::vector<Entry> r = {
      {&rk2, {"rk2_midpoint", "midpoint"}},
      {&verlet, {"velocity_verlet"}},
      {&rk4, {}},
      {&rk2_adaptive, {}},
  };
  return r;
}

}  // namespace

const Integrator& integrator(Scheme s) {
  for (const Entry& e : registry())
    if (e.scheme->id() == s) return *e.scheme;
  throw std::logic_error("integrate::integrator: a scheme without a registry entry");
}

Scheme parse_scheme(const std::string& n) {
  std::string known;
  for (const Entry& e : registry()) {
    if (n == e.scheme->name()) return e.scheme->id();
    for (const std::string& a : e.aliases)
      if (n == a) return e.scheme->id();
    known += (known.empty() ? "" : " | ") + std::string(e.scheme->name());
  }
  throw InputError("unknown integrator '" + n + "' (" + known + ")");
}

const char* scheme_name(Scheme s) { return integrator(s).name(); }

const std::vector<Scheme>& schemes() {
  static const std::vector<Scheme> all = [] {
    std::vector<Scheme> v;
    for (const Entry& e : registry()) v.push_back(e.scheme->id());
    return v;
  }();
  return all;
}

}  // namespace granula::integrate
