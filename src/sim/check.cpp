// granula check: a case's resolved parameters, its stiffest contact mode and what the step does
// to it (src/sim/runner.cpp runs cases; this file judges them).
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <sstream>
#include <utility>

#include "granula/integrate/stability.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/generators.hpp"
#include "granula/sim/run_control.hpp"
#include "granula/sim/runner.hpp"

namespace granula::sim {
namespace {

/// The grains at the start: the ranges of radius, mass and height, and the heaviest column.
struct GrainRanges {
  Real rmin = std::numeric_limits<Real>::max(), rmax = 0, mmin = std::numeric_limits<Real>::max(), mmax = 0;
  Real ymin = std::numeric_limits<Real>::max(), ymax = -std::numeric_limits<Real>::max();
  Real vmax = 0;               ///< the fastest initial grain
  Real column_mass = 0;        ///< the heaviest vertical column of grains, one largest diameter wide (3D: square)
  long long column_count = 0;  ///< its grains
};

template <int D>
GrainRanges grain_ranges(const particles::Store<D>& s) {
  GrainRanges g;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    g.rmin = std::min(g.rmin, s.radius[i]);
    g.rmax = std::max(g.rmax, s.radius[i]);
    if (s.inv_mass[i] > 0) {  // (a fixed grain is infinitely heavy)
      g.mmin = std::min(g.mmin, 1 / s.inv_mass[i]);
      g.mmax = std::max(g.mmax, 1 / s.inv_mass[i]);
    }
    g.ymin = std::min(g.ymin, s.x[i](1));
    g.ymax = std::max(g.ymax, s.x[i](1));
    g.vmax = std::max(g.vmax, s.v[i].norm());
  }
  // The static load: the grains binned into vertical columns one largest diameter wide (along
  // x, and z in 3D; y is up); the heaviest column's weight rests, at worst, on one contact.
  if (g.rmax > 0) {
    std::map<std::pair<long long, long long>, std::pair<Real, long long>> cols;
    const Real w = 2 * g.rmax;
    for (std::size_t i = 0; i < s.n_owned; ++i) {
      if (!(s.inv_mass[i] > 0)) continue;
      const auto bx = static_cast<long long>(std::floor(s.x[i](0) / w));
      const auto bz = D == 3 ? static_cast<long long>(std::floor(s.x[i](D - 1) / w)) : 0LL;
      auto& c = cols[{bx, bz}];
      c.first += 1 / s.inv_mass[i];
      c.second += 1;
    }
    for (const auto& [key, c] : cols)
      if (c.first > g.column_mass) {
        g.column_mass = c.first;
        g.column_count = c.second;
      }
  }
  return g;
}

/// The grains the feeders will insert, folded into g (their radii and masses; a clump feeder's
/// body counts with its template's mass and its members' radii): a scene of fed grains (a heap
/// poured on a fixed floor) has its estimates from them.
template <int D>
void add_fed_grains(const io::CaseConfig& c, const Simulation<D>& sim, GrainRanges& g) {
  for (const auto& f : c.feeders) {
    Real rlo = 0, rhi = 0, mlo = 0, mhi = 0;
    if (!f.clump.empty()) {
      const int ti = c.clump_index(f.clump);
      if (!sim.clumps() || ti < 0 || ti >= static_cast<int>(sim.clumps()->templates.size())) continue;
      const auto& t = sim.clumps()->templates[static_cast<std::size_t>(ti)];
      if (t.radius.empty()) continue;
      rlo = *std::min_element(t.radius.begin(), t.radius.end());
      rhi = *std::max_element(t.radius.begin(), t.radius.end());
      mlo = mhi = t.mass;
    } else {
      rlo = min_radius(f.size);
      rhi = max_radius(f.size);
      const int mat = c.material_index(f.material, f.origin, "material");
      const Real rho = c.materials[static_cast<std::size_t>(mat)].density;
      mlo = rho * grain_volume(D, rlo, c.disk_thickness);
      mhi = rho * grain_volume(D, rhi, c.disk_thickness);
    }
    if (!(rlo > 0) || !(mhi > 0)) continue;
    g.rmin = std::min(g.rmin, rlo);
    g.rmax = std::max(g.rmax, rhi);
    g.mmin = std::min(g.mmin, mlo);
    g.mmax = std::max(g.mmax, mhi);
    for (int k = 0; k < static_cast<int>(f.region_min.size()) && k < D; ++k)
      if (k == 1) {
        g.ymin = std::min<Real>(g.ymin, f.region_min[1]);
        g.ymax = std::max<Real>(g.ymax, f.region_max[1]);
      }
  }
}

/// The case as resolved: integrator, contact law, materials, step matching, walls, grains,
/// feeders, skin.
template <int D>
void print_scene(const io::CaseConfig& c, Simulation<D>& sim, const GrainRanges& gr, std::ostream& out) {
  const auto& s = sim.store();
  const Real rmin = gr.rmin, rmax = gr.rmax, mmin = gr.mmin, mmax = gr.mmax;
  out << std::setprecision(5);
  out << "case:        " << c.file << "\n"
      << "dimension:   " << D << "\n"
      << "integrator:  " << c.integrator << ", dt = " << c.dt << " s, duration = " << c.duration << " s ("
      << std::llround(c.duration / c.dt) << " steps)\n"
      << "contact:     " << sim.kernel().describe() << " (friction_v_eps = " << c.contact.v_eps << " m/s)\n"
      << (sim.surface() ? "             " + sim.surface()->describe() + "\n" : "")
      << (sim.options().periodic.any() ? "boundaries:  " + sim.options().periodic.describe() + "\n" : "")
      << "gravity:     (";
  for (std::size_t d = 0; d < c.gravity.size(); ++d) out << (d ? ", " : "") << c.gravity[d];
  out << ") m/s^2\n";
  for (std::size_t a = 0; a < c.materials.size(); ++a) {
    const auto& m = c.materials[a];
    out << "material:    " << m.name << ": density " << m.density << " kg/m^3, ";
    if (m.youngs_modulus > 0) {
      // Hertz from E and nu: k = (4/3) E* sqrt(R*) per contact; the Rayleigh time of its
      // smallest grains, pi r sqrt(rho / G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)), of
      // which Hertz-Mindlin practice takes a step of 0.1-0.4.
      const Real G = m.youngs_modulus / (2 * (1 + m.poisson_ratio));
      const Real tr = kPi * rmin * std::sqrt(m.density / G) / (0.1631 * m.poisson_ratio + 0.8766);
      const auto& p = sim.pairs()(static_cast<int>(a), static_cast<int>(a));
      out << "E " << m.youngs_modulus << " Pa, nu " << m.poisson_ratio << " (k = (4/3) E* sqrt(R*) = " << p.kr
          << " sqrt(R*), up to " << p.k << " at the largest radius); Rayleigh time " << tr << " s (dt = " << c.dt / tr
          << " of it)";
    } else {
      out << "k " << m.stiffness;
    }
    out << ", shell " << m.shell << " r, mu " << m.friction << ", eta " << m.viscosity << " 1/s, zeta "
        << m.damping_ratio << "\n";
  }
  if (!c.departures.dashpot.empty())
    out << "departure:   a normal dashpot, the case's choice ([departures] dashpot: " << c.departures.dashpot << ")\n";
  if (!c.departures.soft_contacts.empty())
    out << "departure:   soft contacts, overlaps beyond the shell accepted ([departures] soft_contacts: "
        << c.departures.soft_contacts << ")\n";
  if (c.contact.match_step && !c.materials.empty() && mmin > 0) {
    // The factors of the first material's lightest pair (each pair gets its own).
    const Real k = c.materials[0].stiffness, sm = c.dt * std::sqrt(k / (0.5 * mmin));
    Real kf = 1, g = 0;
    sim.step_match().factors(0, 0, sm, kf, g);
    out << "match_step:  spring and dashpot matched to the step (exact on an isolated contact); " << c.materials[0].name
        << "'s lightest pair at dt omega = " << sm << ": k' = " << kf << " k, c' = " << g
        << " sqrt(k m_eff) (2 zeta = " << 2 * c.materials[0].damping_ratio << ")\n";
  }
  out << "walls:       " << sim.walls().size() << "\n";
  for (const auto& w : sim.walls()) {
    out << "             " << w.name;
    if (!w.holes.empty()) out << " (" << w.holes.size() << " holes)";
    if (w.mesh)
      out << " (mesh of " << w.mesh->size() << " triangles from " << w.mesh->source() << ", "
          << (w.mesh->closed() ? (w.mesh->oriented() ? "closed and oriented" : "closed, not oriented") : "open")
          << "; a two-sided surface)";
    if (w.motion.rotating()) out << ", rotating (max " << w.motion.max_rate() << " rad/s)";
    if (w.motion.moving()) out << ", moving (max speed " << w.motion.max_speed() << " m/s)";
    out << "\n";
  }
  if (s.n_owned == 0)
    out << "grains:      0 at the start\n";
  else {
    out << "grains:      " << s.n_owned << ", radius " << rmin << " .. " << rmax << " m";
    if (mmin <= mmax)
      out << ", mass " << mmin << " .. " << mmax << " kg\n";
    else
      out << ", all fixed (no finite mass)\n";
  }
  if (!sim.fixed().empty())
    out << "fixed:       " << sim.fixed().size() << " of them in " << sim.fixed().groups().size()
        << " blocks (held, or moved by a law at up to " << sim.fixed().max_speed()
        << " m/s; infinitely heavy, their mass left out above)\n";
  if (sim.clumps())  // each template's rigid-body figures (the grains' masses above are its members')
    for (const auto& t : sim.clumps()->templates) {
      out << "clump:       " << t.name << ": " << t.size() << " members, mass " << t.mass << " kg, principal moments";
      for (int a = 0; a < kAngDim<D>; ++a) out << (a ? ", " : " ") << t.inertia(a);
      out << " kg m^2, bounding radius " << t.extent << " m\n";
    }
  for (std::size_t f = 0; f < c.feeders.size(); ++f)
    if (c.feeders[f].clump.empty())
      out << "feeder " << f << ":    radius " << min_radius(c.feeders[f].size) << " .. "
          << max_radius(c.feeders[f].size) << " m (its smallest count in the stiffest mode below)\n";
  out << "skin:        " << sim.skin() << " m";
  using Sim = Simulation<D>;
  if (sim.auto_skin())
    out << " to start; automatic: x " << Sim::kSkinStep << " while the lists last < " << Sim::kSkinGrowBelow
        << " force evaluations, / " << Sim::kSkinStep << " above " << Sim::kSkinShrinkAbove << ", within "
        << Sim::kSkinMin << " .. " << Sim::kSkinMax << " x the smallest radius (set [simulation] skin to fix it)";
  out << "\n";
}

/// The stiffest mode, the critical steps, what this step does to the mode and to an impact.
template <int D>
integrate::StabilityReport print_stability(const io::CaseConfig& c, const Simulation<D>& sim, std::ostream& out) {
  const integrate::Mode mode = sim.stiffest_mode();
  const auto scheme = integrate::parse_scheme(c.integrator);
  const auto rep = integrate::analyse(scheme, mode, c.dt);
  out << "stiffest mode: omega = " << mode.omega
      << " rad/s (the larger of the two lightest grains' sqrt(k / m_eff) and the contact network's highest mode), "
         "viscosity "
      << mode.eta << " 1/s, dashpot 2 zeta omega = " << mode.gd << " 1/s, contact time pi/omega = " << rep.contact_time
      << " s\n";
  out << "critical step:";
  for (auto sc : integrate::schemes())
    if (!integrate::integrator(sc).adaptive())  // (rk2_adaptive's is rk2's)
      out << "  " << integrate::scheme_name(sc) << " " << integrate::critical_step(sc, mode) << " s";
  out << "\n";
  if (mode.omega > 0 && !integrate::integrator(scheme).adaptive()) {  // a map that grows undamped (RK2: (w dt)^4 / 4)
    const integrate::Mode bare{mode.omega, 0, 0, 0};
    const Real a = integrate::amplification(scheme, bare, c.dt);
    if (a > 1 + 1e-14)
      out << integrate::scheme_name(scheme) << " energy growth without damping: " << a * a - 1 << " per step\n";
  }
  out << "this step:   dt = " << c.dt << " s = " << c.dt / rep.contact_time << " contact times; amplification "
      << 1 + rep.growth_per_step << " per step, " << 1 + rep.growth_per_contact << " per contact time\n";
  if (!integrate::integrator(scheme).adaptive() && mode.omega > 0) {
    // Stability is not accuracy: a brief impact at a few steps per contact gains energy at any
    // stable step (bench/stability's 10 m/s impact).
    const Real gain = integrate::impact_rebound_energy(scheme, mode.omega * c.dt);
    out << "impact:      an undamped contact of the stiffest mode, met at this step, rebounds with " << std::fixed
        << std::setprecision(4) << gain << std::defaultfloat << std::setprecision(5)
        << " x its energy (worst of 16 onset phases)" << (gain > 1.05 ? ": impacts gain energy at this step" : "")
        << "\n";
  }
  return rep;
}

/// Overlap estimates against the shell and the regularised friction's sticking rate. Returns
/// "" or why the run cannot go through: an impact that overlaps the grains beyond the blow-up
/// guard's limit (max_overlap x the radius), which stops the run at the first such impact.
template <int D>
std::string print_estimates(const io::CaseConfig& c, const Simulation<D>& sim, const GrainRanges& gr,
                            std::ostream& out) {
  const auto scheme = integrate::parse_scheme(c.integrator);
  const Real rmin = gr.rmin, mmax = gr.mmax, ymin = gr.ymin, ymax = gr.ymax;
  // Overlap estimates against the shell: the weight of the column above the lowest grain,
  // and an impact at the characteristic speed (free fall over the bed height, or the walls).
  Real g = 0;
  for (double gc : c.gravity) g += gc * gc;
  g = std::sqrt(g);
  Real vwall = 0;
  for (const auto& w : sim.walls()) vwall = std::max(vwall, w.motion.max_speed());
  vwall = std::max(vwall, sim.fixed().max_speed());  // grains moved by a law count as walls
  Real kmin = std::numeric_limits<Real>::max();
  for (std::size_t a = 0; a < c.materials.size(); ++a)  // (Hertz from E and nu: at the largest radius)
    kmin = std::min(kmin, c.materials[a].youngs_modulus > 0 ? sim.pairs()(static_cast<int>(a), static_cast<int>(a)).k
                                                            : c.materials[a].stiffness);
  // (in grain weights: the heaviest column over the heaviest grain)
  const Real layers = std::max<Real>(1, mmax > 0 ? gr.column_mass / mmax : 1);
  // The normal law's exponent: F = k delta^p (linear 1, Hertz 3/2, the cone 2), so a load F
  // overlaps by (F / k)^(1/p), and an impact at v stores 0.5 m_eff v^2 = k delta^(p+1) / (p + 1).
  const Real p = c.contact.normal == "hertz" ? 1.5 : c.contact.normal == "cone" ? 2.0 : 1.0;
  const Real d_static = std::pow(gr.column_mass * g / kmin, 1 / p);
  // The impact speed: the fastest of the walls, the grains' initial velocities, the feeders'
  // and a free fall over the bed's height (or the domain's, where it is given).
  Real vfeed = 0;
  for (const auto& fd : c.feeders) {
    Real v2 = 0;
    for (double vc : fd.velocity) v2 += vc * vc;
    vfeed = std::max(vfeed, std::sqrt(v2));
  }
  Real height = std::max<Real>(0, ymax - ymin);
  if (c.domain_min.size() > 1 && c.domain_max.size() > 1)
    height = std::max<Real>(height, c.domain_max[1] - c.domain_min[1]);
  const Real v_char = std::max({vwall, gr.vmax, vfeed, std::sqrt(2 * g * height)});
  // (m_eff = m / 2: two of the heaviest grains; linear: v sqrt(m_eff / k))
  const Real d_dyn = std::pow((p + 1) / 2 * 0.5 * mmax * v_char * v_char / kmin, 1 / (p + 1));
  Real smin = 1;
  for (const auto& m : c.materials) smin = std::min(smin, m.shell);
  const Real shell = smin * rmin;
  std::string fatal;
  if (gr.mmax > 0) {  // (of the free grains there at the start, and the feeders')
    out << "overlap estimate: " << std::setprecision(3);
    if (gr.column_count > 0)
      out << "static (the heaviest column, " << gr.column_count << " grains " << 2 * gr.rmax
          << " m wide, on one contact) " << d_static << " m = " << d_static / shell << " shells; ";
    else
      out << "static: no free grain at the start; ";
    out << "impact at " << v_char << " m/s " << d_dyn << " m = " << d_dyn / shell << " shells (shell = " << shell
        << " m)\n";
    // The stiffness that keeps such an impact within the shell: 0.5 m_eff v^2 = k d^(p+1) / (p + 1)
    // with m_eff = m / 2, as d_dyn takes it (two of the heaviest grains).
    const Real k_shell = (p + 1) / 2 * 0.5 * mmax * v_char * v_char / std::pow(shell, p + 1);
    // (k's unit: of F = k delta^p; from E and nu, k = (4/3) E* sqrt(R*) at the largest radius)
    const std::string ku = p == 1 ? " N/m" : p == 2 ? " N/m^2" : " N/m^1.5";
    if (!c.departures.soft_contacts.empty()) {
      if (d_static > shell || d_dyn > shell)
        out << "             beyond the shell: the soft-contact regime, the case's choice ([departures] "
               "soft_contacts: "
            << c.departures.soft_contacts << ")\n";
    } else {
      if (d_static > shell) out << "warning: the static load alone overlaps grains by more than the shell; raise k\n";
      if (d_dyn > shell && d_dyn <= c.max_overlap * gr.rmax)
        out << "             an impact at that speed (the fastest wall, initial grain or feeder, or a fall over the "
               "height) would overlap beyond the shell: the rigid cores would meet (k >= "
            << k_shell << ku << " keeps it within the shell, or declare [departures] soft_contacts)\n";
    }
    // (The estimate is of the heaviest grain at the fastest speed on the softest material: an
    // upper bound, so an overlap of the whole radius is what fails the check, and one past the
    // guard's limit is a warning.)
    if (d_dyn > gr.rmax) {
      std::ostringstream m;
      m << std::setprecision(3) << "an impact at " << v_char << " m/s overlaps grains by about " << d_dyn / gr.rmax
        << " x their radius (the blow-up guard stops a run at max_overlap = " << c.max_overlap
        << "): raise k (>= " << k_shell << ku << " keeps it within the shell) or lower the speed";
      fatal = m.str();
    } else if (d_dyn > c.max_overlap * gr.rmax) {
      out << "warning: an impact at " << v_char << " m/s may overlap grains by " << std::setprecision(3)
          << d_dyn / gr.rmax << " x their radius, past the blow-up guard's max_overlap = " << c.max_overlap
          << ", which stops the run there; raise k (>= " << k_shell << ku << " keeps it within the shell)\n";
    }
  }
  // The regularised friction below v_eps is a viscous coupling of a sticking contact's slip;
  // the slip moves the centre and spins the grain (1/m + r^2/J = (1 + 1/c)/m, J = c m r^2), and
  // at the bottom of the bed F_n is about the weight of the layers above (issue 7: what limits
  // rk2_adaptive on the tray; the fixed steps are far above it there).
  Real mu = 0;
  for (const auto& m : c.materials) mu = std::max<Real>(mu, m.friction);
  for (const auto& pc : c.pairs) mu = std::max<Real>(mu, pc.friction);
  if (c.contact.friction == "regularized" && mu > 0 && g > 0 && c.contact.v_eps > 0) {
    const Real rate = mu * layers * g * (1 + 1 / inertia_factor(D)) / c.contact.v_eps;
    out << "friction:    below friction_v_eps = " << c.contact.v_eps
        << " m/s a sticking contact's slip decays at mu F_n (1 + m r^2 / J) / (m v_eps) ~ " << rate
        << " 1/s at the bottom (the weight of " << layers << " layers): steps above ~2 / rate = " << 2 / rate
        << " s let sticking contacts chatter (bounded by mu F_n; stable)";
    if (integrate::integrator(scheme).adaptive())
      out << "; rk2_adaptive resolves it and takes steps of about that size or less (a larger friction_v_eps allows "
             "larger ones)";
    out << "; friction = \"capped\" sticks at any step\n";
  }
  if (mu > 0 && c.contact.friction == "exact")
    out << "friction:    the exact law's force is mu F_n whatever the slip, so sticking contacts (rolling, resting, "
           "an oblique impact that ends rolling) chatter at any step; friction = \"capped\" sticks at any step\n";
  if (mu > 0 && c.contact.friction == "regularized" && g == 0)
    out << "friction:    below friction_v_eps = " << c.contact.v_eps
        << " m/s a sticking contact's slip decays at mu F_n (1 + m r^2 / J) / (m v_eps), which exceeds 2 / dt at "
           "ordinary steps for impacts too: sticking contacts chatter; friction = \"capped\" sticks at any step\n";
  if (mu > 0 && c.contact.friction == "capped") {
    const Real window = integrate::integrator(scheme).friction_window(1);  // in steps
    out << "friction:    capped: a sticking contact's slip is stopped within "
        << (window == 1   ? std::string("the step")
            : window == 2 ? std::string("two steps")
                          : std::to_string(window) + " steps")
        << " (F_t <= m_t |u| / h); sliding, it is the exact Coulomb law\n";
  }
  return fatal;
}

/// [tray] keep_counted: a counted grain stays below the floor, so something must catch it
/// before it leaves the domain box (or, without one, falls for ever): a wall within the largest
/// radius of the line down from each hole's centre (in steps of the smallest radius, to the
/// box's bottom or 100 largest radii down). A warning names each hole nothing catches.
template <int D>
void print_exit_catch(const Simulation<D>& sim, const GrainRanges& gr, std::ostream& out) {
  const auto& rules = sim.exit_rules();
  if (!rules.keep_counted || rules.floor < 0 || !(gr.rmax > 0) || !(gr.rmin > 0)) return;
  const auto& walls = sim.walls();
  const auto& fl = walls[static_cast<std::size_t>(rules.floor)];
  Vec<D> down = Vec<D>::Zero();
  down(1) = -1;
  for (std::size_t h = 0; h < fl.holes.size(); ++h) {
    const Vec<D> c = fl.holes[h].center + fl.motion.offset(0);
    const Real depth = rules.box ? c(1) - rules.lo(1) : 100 * gr.rmax;
    bool caught = false;
    for (Real z = gr.rmax; z <= depth && !caught; z += gr.rmin) {
      const Vec<D> p = c + z * down;
      for (std::size_t w = 0; w < walls.size() && !caught; ++w)
        caught = static_cast<int>(w) != rules.floor && walls[w].gap(p, 0) < gr.rmax;
    }
    if (!caught)
      out << "warning: [tray] keep_counted = true, but nothing below hole " << h + 1
          << " catches a counted grain before it "
          << (rules.box ? "leaves the domain box (the run stops there)" : "falls for ever (no domain box)")
          << ": add a catch wall below the floor, or keep_counted = false\n";
  }
}

/// The verdict. Exit 1 ("UNSTABLE") means the step blows the run up: the stiffest mode grows by
/// more than 1 % a contact time, or by more than 10 x over the run's duration. A scheme whose
/// map amplifies slowly (RK2 without damping: (w dt)^4 / 8 a step) is stable enough where the
/// growth over the run stays small, and the verdict says by how much. Non-finite figures (a
/// step or a stiffness out of floating point's range) are an input error naming the key.
bool print_verdict(const io::CaseConfig& c, const integrate::Mode& mode, const integrate::StabilityReport& rep,
                   const std::string& fatal, std::ostream& out) {
  const auto scheme = integrate::parse_scheme(c.integrator);
  const Real wdt = mode.omega * c.dt;
  require_resolvable_contacts(c, mode);  // (an InputError naming the key)
  if (!std::isfinite(wdt) || !std::isfinite(rep.growth_per_step) || !(wdt < 1e6)) {
    std::ostringstream m;
    m << std::setprecision(6) << "dt = " << c.dt << " s is out of range for the stiffest contact (omega dt = " << wdt
      << "): the step's figures are not finite";
    throw InputError(c.file, c.dt_line, "simulation.dt", m.str());
  }
  Real suggest = rep.contact_time / 50;
  if (rep.dt_critical > 0) suggest = std::min(suggest, 0.5 * rep.dt_critical);
  const Real steps = c.duration / c.dt;
  // The amplitude factor over the run: (1 + g)^steps, in logarithms (log1p: g may be tiny).
  const Real log_run = steps * std::log1p(rep.growth_per_step);
  const Real run_growth = log_run < 700 ? std::exp(log_run) : std::numeric_limits<Real>::infinity();
  const bool blows_up = !rep.stable && (rep.growth_per_contact > 0.01 || run_growth > 10);
  out << std::setprecision(5);
  if (!fatal.empty() && (rep.stable || !blows_up)) {
    out << "verdict:     UNSTABLE: " << fatal << "\n";
    return false;
  }
  if (rep.stable || !blows_up) {
    if (rep.stable) {
      out << "verdict:     STABLE (dt = " << c.dt << " s <= critical " << rep.dt_critical << " s)";
    } else {
      out << "verdict:     STABLE for this run: " << integrate::scheme_name(scheme)
          << " amplifies the undamped stiffest mode at any step, here by " << rep.growth_per_contact
          << " a contact time and x " << run_growth << " over the run's " << c.duration
          << " s (exit 1 above 1 % a contact time or x 10 over the run)";
    }
    // Accuracy: at least 20 steps per contact time pi / omega of the stiffest mode (the
    // network's highest where it is above a binary contact's). A looser rule on the binary
    // contact alone is not borne out: the seed tray's packing fraction moves by 6 standard
    // errors between 17 and 69 steps per contact time of that mode (24 and 98 per binary
    // contact; docs/verification.md, "The seed tray's model: dashpot, stiffness and step").
    const Real pair_time = mode.pair_omega > 0 ? kPi / mode.pair_omega : rep.contact_time;
    const Real per_pair = pair_time / c.dt, per_mode = rep.contact_time / c.dt;
    out << "; " << std::setprecision(3) << per_mode << " steps per contact time of the stiffest mode, " << per_pair
        << " per binary contact" << std::setprecision(5);
    if (per_mode < 20)
      out << ": fewer than 20, inaccurate; suggest dt = " << suggest << " s";
    else
      out << ": accurate";
    out << "\n";
    return true;
  }
  out << "verdict:     UNSTABLE: ";
  if (rep.dt_critical > 0)
    out << "dt = " << c.dt << " s exceeds the critical step " << rep.dt_critical << " s; suggested dt = " << suggest
        << " s\n";
  else if (mode.eta * c.dt > 1 && std::string(integrate::scheme_name(scheme)) != "verlet")
    // (the viscosity itself beyond what the explicit stages follow: Verlet's kick takes it implicitly)
    out << "the viscosity eta = " << mode.eta << " 1/s is too strong for " << integrate::scheme_name(scheme)
        << "'s explicit stages at dt = " << c.dt << " s (eta dt = " << mode.eta * c.dt
        << "): lower the material's viscosity, take a step of " << 1 / mode.eta
        << " s or less, or integrator = \"verlet\" (its kick takes the viscosity implicitly)\n";
  else  // (no step is stable: a smaller one only slows the growth)
    out << integrate::scheme_name(scheme) << " amplifies this undamped contact by " << rep.growth_per_contact
        << " a contact time, x " << run_growth
        << " over the run: add viscosity or damping_ratio, take a smaller step, or integrator = \"verlet\" "
           "(stable below its critical step), or \"rk4\"\n";
  return false;
}

template <int D>
bool check_dim(const io::CaseConfig& c, std::ostream& out) {
  auto sim = build_simulation<D>(c);
  expect_fed_grains(*sim, c);
  sim->initialize();
  GrainRanges gr = grain_ranges(sim->store());
  print_scene(c, *sim, gr, out);
  const integrate::StabilityReport rep = print_stability(c, *sim, out);
  add_fed_grains(c, *sim, gr);
  const std::string fatal = print_estimates(c, *sim, gr, out);
  print_exit_catch(*sim, gr, out);
  return print_verdict(c, sim->stiffest_mode(), rep, fatal, out);
}

}  // namespace

bool check_case(const io::CaseConfig& c, std::ostream& out) {
  return c.dimension == 2 ? check_dim<2>(c, out) : check_dim<3>(c, out);
}

}  // namespace granula::sim
