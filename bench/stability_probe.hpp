// Scenes and the bisection of the largest stable step on actual simulations (bench/stability
// and tests/test_stability): a step is stable if the run stays finite and its kinetic
// energy stays below `factor` times the scene's energy scale over a fixed number of periods.
#pragma once
#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <string>

#include "../tests/helpers.hpp"
#include "granula/sim/simulation.hpp"

namespace granula::bench {

/// tests/helpers.hpp's material, with a thicker shell (0.05 r: the stress scenes overlap more).
inline particles::Material material(Real density, Real k, Real mu = 0, Real eta = 0, Real zeta = 0) {
  particles::Material m = test::material(density, k, mu, eta, zeta);
  m.shell = 0.05;
  return m;
}

/// tests/helpers.hpp's make_sim, gravity before the friction law.
template <int D>
std::unique_ptr<sim::Simulation<D>> make_sim(const particles::Material& m, Real dt, integrate::Scheme scheme,
                                             Real g = 0, const std::string& friction = "none", Real v_eps = 1e-4) {
  return test::make_sim<D>(m, dt, scheme, friction, g, v_eps);
}

template <int D>
geometry::Wall<D> plane(int axis, Real at, Real sign) {
  geometry::Wall<D> w;
  w.kind = geometry::Wall<D>::Kind::Plane;
  w.name = "plane";
  w.p = Vec<D>::Zero();
  w.p(axis) = at;
  w.normal = Vec<D>::Zero();
  w.normal(axis) = sign;
  return w;
}

/// A scene: builds the simulation for a scheme and step; `period` is its shortest contact
/// period 2 pi / omega (from the set-up, for the run length), `energy` its kinetic energy scale.
template <int D>
struct Scene {
  std::string name;
  std::function<std::unique_ptr<sim::Simulation<D>>(integrate::Scheme, Real)> make;
  Real period = 0;
  Real energy = 0;
  Real periods = 30;  ///< run length in periods
  Real factor = 5;    ///< unstable when the kinetic energy exceeds factor * energy
  long long max_steps = 2000000;
  /// ... and at least this many steps: near the bound an unstable mode grows by a small
  /// factor per step, and at 2-5 steps per period a run of 30 periods is too short to see it.
  long long min_steps = 0;
  /// > 0: also unstable when the total mechanical energy (kinetic + elastic, no gravity in
  /// such a scene) exceeds this factor x its initial value. A prestressed bed holds nearly
  /// all of its energy in the contacts, and an unstable network mode saturates once it has
  /// opened contacts (the pairs alone are stable at that step): its kinetic energy then stays
  /// near the energy scale while the total energy has grown several-fold (RK4 at 1.2 x its
  /// bound: 5.9 x the initial total, kinetic 2.5 x the scale; bench/README.md).
  Real total_factor = 0;
  /// Damped scenes: also unstable when the kinetic energy's peak over the last tenth of the
  /// run exceeds its peak over the first tenth. A stable damped scene decays; an unstable
  /// mode grows from its share of the start, and this sees it while it is still small (the
  /// energy bounds above only where contacts have opened and the growth saturates).
  bool growth = false;
  /// > 0: each run first settles for settle_steps steps at settle_dt (a step well inside the
  /// bound), then continues at the step under test from that state of rest, and is also
  /// unstable when its kinetic energy exceeds settled_factor x energy (the growth criterion
  /// is then off: both of its peaks are at the rounding floor). From rest a linear instability
  /// starts at the rounding level and grows by orders of magnitude while the contact network is
  /// still the linear one; from the scene's violent start (the damped dense bed releases its
  /// prestress at the walls) the same unstable mode saturated at 4e-3 of the energy scale
  /// (contacts going partial inside the window weaken the dashpot that drives Verlet's
  /// instability) and decayed with the transient, and Verlet passed 28 % above the bound that
  /// its settled runs do show (bench/README.md).
  long long settle_steps = 0;
  Real settle_dt = 0;
  Real settled_factor = 1e-12;
};

/// Runs the scene; true if it stayed finite with bounded kinetic energy (checked after every
/// step).
template <int D>
bool stable_run(const Scene<D>& sc, integrate::Scheme scheme, Real dt, long long* steps_out = nullptr) {
  const bool settle = sc.settle_steps > 0;
  auto sim = sc.make(scheme, settle ? sc.settle_dt : dt);
  sim->initialize();
  if (settle) {
    try {
      sim->run_steps(sc.settle_steps);
    } catch (const std::exception&) {
      return false;
    }
    sim->set_dt(dt);
  }
  const long long n = static_cast<long long>(
      std::min<double>(static_cast<double>(sc.max_steps),
                       std::max(static_cast<double>(sc.min_steps), std::ceil(sc.periods * sc.period / dt))));
  if (steps_out) *steps_out = n;
  const Real e0 = sc.total_factor > 0 ? sim->kinetic_energy() + sim->elastic_energy() : 0;
  Real early = 0, late = 0;
  for (long long k = 0; k < n; ++k) {
    try {
      sim->step();
    } catch (const std::exception&) {
      return false;  // a grain left through a wall: blown up
    }
    {  // every step: at 2-3 steps per period a sparser sample can miss every peak
      const Real e = sim->kinetic_energy();
      if (!std::isfinite(e) || e > sc.factor * sc.energy) return false;
      if (settle && e > sc.settled_factor * sc.energy) return false;
      if (sc.total_factor > 0 && e + sim->elastic_energy() > sc.total_factor * e0) return false;
      if (k < n / 10) early = std::max(early, e);
      if (k >= n - n / 10) late = std::max(late, e);
    }
  }
  return !(sc.growth && !settle && late > early);
}

/// Largest stable step by bisection on a log scale between lo (stable) and hi (unstable),
/// both widened by factors of 2 if needed; relative resolution `rel`.
template <int D>
Real bisect_step(const Scene<D>& sc, integrate::Scheme scheme, Real guess, Real rel = 0.005) {
  Real lo = 0.7 * guess, hi = 1.3 * guess;
  for (int k = 0; k < 12 && !stable_run(sc, scheme, lo); ++k) {
    hi = lo;
    lo *= 0.5;
  }
  for (int k = 0; k < 12 && stable_run(sc, scheme, hi); ++k) {
    lo = hi;
    hi *= 2;
  }
  while (hi / lo > 1 + rel) {
    const Real mid = std::sqrt(lo * hi);
    (stable_run(sc, scheme, mid) ? lo : hi) = mid;
  }
  return lo;
}

// ---- the scenes ----

/// One ball on a floor (m_eff = m), displaced from rest by 1e-3 of its static overlap: a single
/// contact oscillating for the whole run ("the pair": a wall is an infinitely heavy partner),
/// small enough to stay closed, so the run sees the linear map the theory analyses.
inline Scene<3> resting_contact(Real zeta, Real eta = 0) {
  const Real r = 0.01, k = 1e4, rho = 1000, g = 9.81;
  const Real m = rho * grain_volume(3, r, 0), w = std::sqrt(k / m);
  Scene<3> sc;
  sc.name = zeta > 0 ? "damped pair" : "undamped pair";
  const Real y_eq = r - m * g / k, a = 1e-3 * m * g / k;
  sc.make = [=](integrate::Scheme s, Real dt) {
    auto sim = make_sim<3>(material(rho, k, 0, eta, zeta), dt, s, g);
    sim->add_wall(plane<3>(1, 0, 1));
    sim->add_particle(0, r, Vec<3>(0, y_eq + a, 0));
    return sim;
  };
  sc.period = 2 * kPi / w;
  sc.energy = 0.5 * k * a * a;
  // Beyond the bound the amplitude grows; a ball displaced by half its static overlap (the
  // earlier set-up) soon left the floor, and bouncing saturated the growth: with a dashpot
  // those runs passed as stable up to 1.08-1.32 x the linear bound (Verlet, zeta 0.1-0.4).
  // From 1e-3 of it the amplitude must grow 1000 x before the contact opens, and an energy
  // of 100 x the initial one (amplitude 10 x) marks the growth while the map is still linear.
  // Stable runs' transients stay below 3 x.
  sc.factor = 100;
  sc.periods = 200;
  return sc;
}

/// A 2D hexagonal lattice of n x n disks compressed by 0.5 % of the diameter inside a box,
/// no gravity, small random velocities: six contacts per grain, all loaded.
inline Scene<2> dense_bed(int nx, Real zeta) {
  const Real r = 0.005, k = 1e4, rho = 1000, d = 2 * r * 0.995, v = 1e-3;
  const Real m = rho * grain_volume(2, r, 0);
  Scene<2> sc;
  sc.name = "dense bed";
  sc.make = [=](integrate::Scheme s, Real dt) {
    auto sim = make_sim<2>(material(rho, k, 0, 0, zeta), dt, s, 0);
    const Real dy = d * std::sqrt(3.0) / 2;
    const Real xmax = (nx - 1) * d + 0.5 * d + 2 * r * 0.995, ymax = (nx - 1) * dy + 2 * r * 0.995;
    sim->add_wall(plane<2>(0, 0, 1));
    sim->add_wall(plane<2>(0, xmax, -1));
    sim->add_wall(plane<2>(1, 0, 1));
    sim->add_wall(plane<2>(1, ymax, -1));
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<Real> u(-1, 1);
    for (int j = 0; j < nx; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vec<2> x(r * 0.995 + i * d + (j % 2) * 0.5 * d, r * 0.995 + j * dy);
        sim->add_particle(0, r, x, Vec<2>(v * u(rng), v * u(rng)));
      }
    return sim;
  };
  sc.period = 2 * kPi / std::sqrt(2 * k / m);
  // the prestress is not in equilibrium at the walls: its elastic energy is released too
  sc.energy = 0.5 * m * v * v * nx * nx * (2.0 / 3) + 3 * nx * nx * 0.5 * k * std::pow(2 * r - d, 2);
  // Damped: at least 20 000 steps (a slowly growing network mode needs them to show). Not
  // undamped: there contacts opening and closing inside the steps heat the bed slowly at any
  // step (the integrators conserve energy only for smooth forces), and a long run measures
  // that heating instead (Verlet then "fails" at 0.57 x its bound).
  if (zeta > 0) sc.min_steps = 20000;
  // Damped: from rest (Scene::settle_steps). 30 000 steps at period / 25 bring the kinetic
  // energy from the start's 3e-4 J to the rounding floor, ~1e-28 J (measured with Verlet).
  if (zeta > 0) {
    sc.settle_steps = 30000;
    sc.settle_dt = sc.period / 25;
  }
  sc.total_factor = 1.5;
  sc.growth = zeta > 0;
  return sc;
}

/// Radius ratio 10: a row of large disks resting on a floor under gravity, held together by
/// two side walls (without them the small disks wedge the large ones apart, roll out of the
/// valleys and the stiff mode is never loaded), a small disk (r = R / 10) resting in every
/// valley between two large ones, on both, with a small sideways velocity.
inline Scene<2> polydisperse_bed(int n_big, Real zeta) {
  const Real R = 0.01, r = R / 10, k = 1e4, rho = 1000, g = 9.81;
  const Real m = rho * grain_volume(2, r, 0);
  Scene<2> sc;
  sc.name = "polydisperse bed (R/r = 10)";
  const Real M = rho * grain_volume(2, R, 0);
  sc.make = [=](integrate::Scheme s, Real dt) {
    auto sim = make_sim<2>(material(rho, k, 0, 0, zeta), dt, s, g);
    sim->add_wall(plane<2>(1, 0, 1));
    const Real half = R;            // large ones touching
    const Real squeeze = 1e-4 * R;  // the side walls press the row by this
    sim->add_wall(plane<2>(0, -R + squeeze, 1));
    sim->add_wall(plane<2>(0, (n_big - 1) * 2 * half + R - squeeze, -1));
    const Real yb = R - M * g / k * 1.5;  // near rest (the big ones carry the small ones)
    for (int i = 0; i < n_big; ++i) sim->add_particle(0, R, Vec<2>(i * 2 * half, yb));
    const Real h = std::sqrt(std::pow(R + r * 0.999, 2) - half * half);
    for (int i = 0; i + 1 < n_big; ++i) sim->add_particle(0, r, Vec<2>((2 * i + 1) * half, yb + h), Vec<2>(1e-3, 0));
    return sim;
  };
  sc.period = 2 * kPi / std::sqrt(2 * k / m);
  sc.energy = 0.5 * k * std::pow(0.5 * M * g / k, 2) * n_big + 0.5 * m * 1e-6 * n_big;
  sc.periods = 60;
  sc.min_steps = 20000;
  return sc;
}

/// A 10 m/s impact of a ball on a floor, stiff grains (k = 1e7 N/m): bounded means the
/// rebound energy does not exceed the impact energy by more than 20 %.
inline Scene<3> hard_impact(Real zeta) {
  const Real r = 0.005, k = 1e7, rho = 7800, v = 10;
  const Real m = rho * grain_volume(3, r, 0), w = std::sqrt(k / m);
  Scene<3> sc;
  sc.name = "10 m/s impact, k = 1e7";
  sc.make = [=](integrate::Scheme s, Real dt) {
    auto sim = make_sim<3>(material(rho, k, 0, 0, zeta), dt, s, 0);
    sim->add_wall(plane<3>(1, 0, 1));
    sim->add_particle(0, r, Vec<3>(0, r + 2 * v * dt, 0), Vec<3>(0, -v, 0));
    return sim;
  };
  sc.period = 2 * kPi / w;
  sc.periods = 2;
  sc.energy = 0.5 * m * v * v;
  sc.factor = 1.2;
  return sc;
}

}  // namespace granula::bench
