// granula::sim — stop signals, the blow-up guard, and Simulation <-> checkpoint.
#include "granula/sim/run_control.hpp"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <iomanip>
#include <limits>
#include <numeric>
#include <sstream>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include "granula/core/error.hpp"
#include "granula/integrate/stability.hpp"
#include "granula/sim/builder.hpp"
#include "granula/sim/generators.hpp"

namespace granula::sim {
namespace {

volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_stop_signal(int sig) { g_signal = sig; }

/// The signals that end a run after its step, with a checkpoint: an interrupt and a
/// termination, a closed terminal or a dropped ssh connection (SIGHUP), the user signals batch
/// systems send ahead of a time limit (Slurm's --signal, PBS), and the CPU-time limit.
constexpr int kStopSignals[] = {SIGTERM, SIGINT, SIGHUP, SIGUSR1, SIGUSR2, SIGXCPU};
constexpr std::size_t kNStop = sizeof kStopSignals / sizeof kStopSignals[0];
struct sigaction g_old[kNStop];
bool g_installed[kNStop];

template <int D>
std::string vec_str(const Vec<D>& v) {
  std::ostringstream o;
  o << std::setprecision(6) << "(";
  for (int d = 0; d < D; ++d) o << (d ? ", " : "") << v(d);
  return o.str() + ")";
}

}  // namespace

StopSignals::StopSignals() {
  g_signal = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  // A signal the run was started to ignore stays ignored: `nohup` ignores SIGHUP so that the run
  // outlives its terminal, and a shell's background job ignores SIGINT.
  for (std::size_t k = 0; k < kNStop; ++k) {
    g_installed[k] = sigaction(kStopSignals[k], nullptr, &g_old[k]) == 0 && g_old[k].sa_handler != SIG_IGN;
    if (g_installed[k]) sigaction(kStopSignals[k], &sa, nullptr);
  }
}

StopSignals::~StopSignals() {
  for (std::size_t k = 0; k < kNStop; ++k)
    if (g_installed[k]) sigaction(kStopSignals[k], &g_old[k], nullptr);
}

bool StopSignals::raised() { return g_signal != 0; }
int StopSignals::which() { return g_signal; }
const char* StopSignals::name(int sig) {
  switch (sig) {
    case SIGTERM:
      return "SIGTERM";
    case SIGINT:
      return "SIGINT";
    case SIGHUP:
      return "SIGHUP";
    case SIGUSR1:
      return "SIGUSR1";
    case SIGUSR2:
      return "SIGUSR2";
    case SIGXCPU:
      return "SIGXCPU";
    default:
      return "a signal";
  }
}

// ---- the blow-up guard -------------------------------------------------------------------

template <int D>
BlowupGuard<D>::BlowupGuard(const io::CaseConfig& c, const Simulation<D>& sim) {
  max_overlap_ = c.max_overlap;
  const auto scheme = integrate::parse_scheme(c.integrator);
  const auto mode = sim.stiffest_mode();  // collective
  require_resolvable_contacts(c, mode);
  critical_ = integrate::critical_step(scheme, mode);  // (rk2_adaptive: the midpoint rule's map)
  scheme_ = integrate::scheme_name(scheme);
  if (const char* e = std::getenv("GRANULA_TEST_INJECT_NAN")) inject_nan_at_ = std::atoll(e);

  const auto& s = sim.store();
  const auto& dom = sim.domain();
  Real vwall = 0;
  for (const auto& w : sim.walls()) vwall = std::max(vwall, w.motion.max_speed());
  vwall = std::max(vwall, sim.fixed().max_speed());  // grains moved by a law count as walls
  Real g = 0;
  for (double x : c.gravity) g += x * x;
  g = std::sqrt(g);
  // The domain's extent: the exit box, else the grains and the feeder regions.
  Vec<D> lo = Vec<D>::Constant(std::numeric_limits<Real>::max()), hi = -lo;
  Real v0 = 0, shell_r = 0, rmax = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    lo = lo.cwiseMin(s.x[i]);
    hi = hi.cwiseMax(s.x[i]);
    v0 = std::max(v0, s.v[i].norm());
    rmax = std::max(rmax, s.radius[i]);
    shell_r = std::max(shell_r, s.radius[i] * sim.materials()[s.material[i]].shell);
  }
  for (const auto& f : c.feeders) {
    for (int d = 0; d < D && d < static_cast<int>(f.region_min.size()); ++d) {
      lo(d) = std::min<Real>(lo(d), f.region_min[d]);
      hi(d) = std::max<Real>(hi(d), f.region_max[d]);
    }
    Real vf = 0;
    for (double x : f.velocity) vf += x * x;
    v0 = std::max<Real>(v0, std::sqrt(vf));
    shell_r = std::max<Real>(shell_r, 0.02 * max_radius(f.size));
  }
  // Per axis: the exit box where it is finite (a tray's box is open upwards), else the
  // extent of the grains and feeder regions.
  Real H = 0;
  const auto& ex = sim.exit_rules();
  for (int d = 0; d < D; ++d) {
    const Real box = ex.box ? ex.hi(d) - ex.lo(d) : std::numeric_limits<Real>::infinity();
    const Real grains = dom.max_all(hi(d)) + dom.max_all(-lo(d));
    const Real e = box < 1e30 ? box : grains;  // (an open side is +-inf or +-max)
    if (std::isfinite(e)) H = std::max(H, e);
  }
  v0 = dom.max_all(v0);
  shell_r = dom.max_all(shell_r);
  const Real v_shell = shell_r * mode.omega;
  const Real v_char = std::max({vwall, std::sqrt(2 * g * std::max<Real>(H, 0)), v0, v_shell});
  vmax_ = c.max_speed > 0 ? c.max_speed : 10 * v_char;
  if (!(vmax_ > 0) || !std::isfinite(vmax_)) vmax_ = std::numeric_limits<Real>::infinity();
}

template <int D>
int BlowupGuard<D>::check(Simulation<D>& sim, int local_flags) {
  if (inject_nan_at_ >= 0 && sim.step_count() == inject_nan_at_) {  // test hook
    auto& m = sim.store();  // (the mutable store: the step's maxima are dropped)
    for (std::size_t i = 0; i < m.n_owned; ++i)
      if (m.id[i] == 0) m.v[i](0) = std::numeric_limits<Real>::quiet_NaN();
  }
  const auto& s = std::as_const(sim).store();
  why_ = 0;
  bad_ = -1;
  const Real v2max = vmax_ * vmax_;
  // One pass without branches first (Simulation::scan_state, which the next step's rebuild
  // test reuses): whether all is finite, and the largest speed says whether one is too fast;
  // only then the loop that finds the grain.
  const auto scan = sim.scan_state();
  const bool suspect = !scan.finite || scan.v2 > v2max;
  for (std::size_t i = 0; i < s.n_owned && suspect; ++i) {
    if (!s.x[i].allFinite() || !s.v[i].allFinite() || !s.w[i].allFinite()) {
      why_ = 1;
      bad_ = static_cast<long long>(i);
      break;
    }
    if (s.v[i].squaredNorm() > v2max) {
      why_ = 2;
      bad_ = static_cast<long long>(i);
      break;
    }
  }
  const Real ov = sim.local_overlap_ratio();
  if (!why_ && (ov > max_overlap_ || std::isnan(ov))) why_ = 3;
  // One reduction, which also carries the next step's list test (Simulation::reduce_flags).
  return sim.reduce_flags(local_flags | (why_ ? kBlowup : 0));
}

template <int D>
std::string BlowupGuard<D>::diagnose(const Simulation<D>& sim) const {
  const auto& s = sim.store();
  const Real t = sim.time();
  const Real dt_now = sim.adaptive() ? sim.last_dt() : sim.dt();  // (the step that blew up)
  std::string local;
  long long i = bad_;
  std::string what;
  if (why_ == 3) {
    // The deepest overlap of this rank's owned grains (pairs by a sweep along x, walls).
    std::vector<std::size_t> order(s.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return s.x[a](0) < s.x[b](0); });
    Real rmax = 0;
    for (std::size_t k = 0; k < s.size(); ++k) rmax = std::max(rmax, s.radius[k]);
    Real best = -1;
    for (std::size_t a = 0; a < order.size(); ++a)
      for (std::size_t b = a + 1; b < order.size() && s.x[order[b]](0) - s.x[order[a]](0) < 2 * rmax; ++b) {
        const std::size_t p = order[a], q = order[b];
        if (p >= s.n_owned && q >= s.n_owned) continue;
        const Real rmin = std::min(s.radius[p], s.radius[q]);
        const Real ratio = (s.radius[p] + s.radius[q] - (s.x[p] - s.x[q]).norm()) / rmin;
        if (ratio > best) {
          best = ratio;
          i = static_cast<long long>(p < s.n_owned ? p : q);
        }
      }
    for (std::size_t k = 0; k < s.n_owned; ++k)
      for (const auto& w : sim.walls()) {
        const Real ratio = (s.radius[k] - w.gap(s.x[k], t)) / s.radius[k];
        if (ratio > best) {
          best = ratio;
          i = static_cast<long long>(k);
        }
      }
    std::ostringstream o;
    o << "an overlap of " << sim.local_overlap_ratio()
      << " x the radius in the last force evaluation (max_overlap = " << max_overlap_ << ")";
    what = o.str();
  } else if (why_ == 2) {
    std::ostringstream o;
    o << "a speed of " << s.v[i].norm() << " m/s (max_speed = " << vmax_ << " m/s)";
    what = o.str();
  } else if (why_ == 1) {
    what = "a non-finite position or velocity";
  }
  if (why_) {
    std::ostringstream o;
    o << std::setprecision(6);
    if (i >= 0 && static_cast<std::size_t>(i) < s.n_owned) {
      const std::size_t g = static_cast<std::size_t>(i);
      o << "grain " << s.id[g] << " at " << vec_str<D>(s.x[g]) << " m, velocity " << vec_str<D>(s.v[g])
        << " m/s, radius " << s.radius[g] << " m: " << what << "; its contacts:";
      int shown = 0;
      for (std::size_t j = 0; j < s.size() && shown < 8; ++j) {
        if (j == g) continue;
        const Real delta = s.radius[g] + s.radius[j] - (s.x[g] - s.x[j]).norm();
        if (!(delta > 0)) continue;
        o << " grain " << s.id[j] << " (overlap " << delta / std::min(s.radius[g], s.radius[j]) << " r)";
        ++shown;
      }
      for (const auto& w : sim.walls()) {
        const Real delta = s.radius[g] - w.gap(s.x[g], t);
        if (!(delta > 0)) continue;
        o << " wall '" << w.name << "' (overlap " << delta / s.radius[g] << " r)";
        ++shown;
      }
      if (shown == 0 && !s.x[g].allFinite()) {
        o << " unknown (its position is not finite)";
      } else if (shown == 0) {
        o << " none";
        if (critical_ > 0 && dt_now > critical_)  // (the contacts threw it: the step is unstable)
          o << " (it left them at a step above the stable one, below)";
        else if (why_ == 2)  // too fast with nothing touching it: a free fall (or flight), not the contacts
          o << " (nothing touches it: a grain in free flight, e.g. falling with nothing below it, is not a blow-up of "
               "the contacts; give it a wall to land on, or raise simulation.max_speed above the speed it reaches)";
      }
    } else {
      o << what;
    }
    local = o.str();
  }
  const std::string first = sim.domain().first_message(local);
  std::ostringstream m;
  m << std::setprecision(6) << "the integration blew up at step " << sim.step_count() << " (t = " << t
    << " s, dt = " << dt_now << " s): " << first << ". ";
  if (critical_ > 0 && dt_now > critical_)
    m << "The step is above the stable one for " << scheme_ << ", " << critical_
      << " s, of the stiffest contact (`granula check` on the case)";
  else if (critical_ > 0)
    m << "The stable step for " << scheme_ << " is " << critical_ << " s (`granula check` on the case)";
  else
    m << "Run `granula check` on the case for a stable step";
  return m.str();
}

void require_resolvable_contacts(const io::CaseConfig& c, const integrate::Mode& mode) {
  if (mode.omega < 1e15) return;  // (and not NaN)
  // The material whose figures are farthest out of the range DEM uses: a stiffness or
  // modulus above 1e13 (N/m, N/m^1.5, Pa), else a density below 1 kg/m^3, else the stiffest.
  std::size_t who = 0;
  bool density = false;
  Real worst = -1;
  for (std::size_t a = 0; a < c.materials.size(); ++a) {
    const auto& m = c.materials[a];
    const Real k = m.youngs_modulus > 0 ? m.youngs_modulus : m.stiffness;
    const Real k_out = std::isfinite(k) ? std::log10(std::max<Real>(k, 1) / 1e13) : 1e300;
    const Real d_out = m.density > 0 ? std::log10(1 / m.density) : 1e300;
    if (k_out > worst) {
      worst = k_out;
      who = a;
      density = false;
    }
    if (d_out > worst) {
      worst = d_out;
      who = a;
      density = true;
    }
  }
  const auto& m = c.materials.at(who);
  const bool moduli = m.youngs_modulus > 0;
  const std::string key = "material[" + std::to_string(who) + "]." +
                          (density  ? "density"
                           : moduli ? "youngs_modulus"
                                    : "stiffness");
  const int line = who < c.material_lines.size()
                       ? (density ? c.material_lines[who].density : c.material_lines[who].stiffness)
                       : (who < c.material_origin.size() ? c.material_origin[who].line : 0);
  std::ostringstream msg;
  msg << std::setprecision(6) << "material '" << m.name << "' (density " << m.density << " kg/m^3, "
      << (moduli ? "youngs_modulus " : "stiffness ") << (moduli ? m.youngs_modulus : m.stiffness)
      << (moduli                        ? " Pa"
          : c.contact.normal == "hertz" ? " N/m^1.5"
          : c.contact.normal == "cone"  ? " N/m^2"
                                        : " N/m")
      << ") gives its lightest grains a contact frequency sqrt(k / m_eff) = " << mode.omega
      << " rad/s, beyond the 1e15 rad/s any step resolves: the " << (density ? "density" : "stiffness")
      << " is out of range";
  throw InputError(c.file, line, key, msg.str());
}

// ---- checkpoints -----------------------------------------------------------------------------

template <int D>
io::CheckpointState checkpoint_state(const io::CaseConfig& c, const Simulation<D>& sim,
                                     const std::vector<Feeder<D>>& feeders) {
  const auto rs = sim.run_state();  // collective
  io::CheckpointState st;
  st.dimension = D;
  st.case_file = c.file;
  st.case_text = c.text;
  st.t = rs.t;
  st.dt = rs.dt;
  st.last_dt = rs.last_dt;
  st.max_overlap_shell = rs.max_overlap_shell;
  st.skin = rs.skin;
  st.r_max = rs.r_max;
  st.step = rs.step;
  st.rejected = rs.rejected;
  st.removed = rs.removed;
  st.next_id = rs.next_id;
  st.hole_counts = rs.hole_counts;
  for (const auto& f : feeders) st.feeders.push_back(f.state());
  return st;
}

template <int D>
void restore_simulation(Simulation<D>& sim, const io::CheckpointState& st, const std::string& path, MPI_Comm comm) {
  if (st.dimension != D) throw InputError("checkpoint '" + path + "': dimension mismatch");
  particles::Store<D> all;
  io::read_checkpoint_grains<D>(comm, path, all);
  if (static_cast<long long>(all.size()) != st.grains)
    throw InputError("checkpoint '" + path + "' is damaged: it lists " + std::to_string(st.grains) +
                     " grains and holds " + std::to_string(all.size()));
  // Clumps: a body belongs to the rank owning its centre of mass, its members go with it.
  clumps::Bodies<D> bodies;
  const bool has_clumps = sim.clumps() != nullptr;
  if (has_clumps) io::read_checkpoint_bodies<D>(comm, path, bodies);
  AlignedVector<Vec<D>> where(all.x.begin(), all.x.end());  // where each grain is owned
  std::unordered_map<Id, std::size_t> body_at;
  for (std::size_t b = 0; b < bodies.size(); ++b) body_at.emplace(bodies.id[b], b);
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (all.clump[i] < 0) continue;
    const auto it = body_at.find(all.clump[i]);
    if (it == body_at.end())
      throw InputError("checkpoint '" + path + "' is damaged: grain " + std::to_string(all.id[i]) +
                       " belongs to clump " + std::to_string(all.clump[i]) + ", which it does not hold");
    where[i] = bodies.x[it->second];
  }
  sim.domain().decompose(where);
  std::vector<char> keep(all.size());
  for (std::size_t i = 0; i < all.size(); ++i) keep[i] = sim.domain().owns(where[i]) ? 1 : 0;
  all.compact_owned(keep);
  // The contact history: the records of the grains this rank keeps.
  if (const int width = contact::history_width(sim.options().contact.history); width > 0) {
    particles::ContactRecords recs;
    io::read_checkpoint_contacts(comm, path, width, recs);
    std::unordered_set<Id> mine(all.id.begin(), all.id.end());
    std::vector<char> keep_rec(recs.size());
    for (std::size_t r = 0; r < recs.size(); ++r) keep_rec[r] = mine.count(recs.owner[r]) ? 1 : 0;
    recs.compact(keep_rec);
    sim.restore_contact_records(std::move(recs));
  }
  if (has_clumps) {
    std::vector<char> keep_body(bodies.size());
    for (std::size_t b = 0; b < bodies.size(); ++b) keep_body[b] = sim.domain().owns(bodies.x[b]) ? 1 : 0;
    std::size_t k = 0;
    bodies.for_each_field([&](auto& vec) {
      k = 0;
      for (std::size_t b = 0; b < keep_body.size(); ++b)
        if (keep_body[b]) vec[k++] = vec[b];
      vec.resize(k);
    });
  }
  typename Simulation<D>::RunState rs;
  rs.t = st.t;
  rs.dt = st.dt;
  rs.last_dt = st.last_dt;
  rs.max_overlap_shell = st.max_overlap_shell;
  rs.skin = st.skin;
  rs.r_max = st.r_max;
  rs.step = st.step;
  rs.rejected = st.rejected;
  rs.removed = st.removed;
  rs.next_id = st.next_id;
  rs.hole_counts = st.hole_counts;
  sim.restore(rs, std::move(all), has_clumps ? &bodies : nullptr);
}

template class BlowupGuard<2>;
template class BlowupGuard<3>;
template io::CheckpointState checkpoint_state<2>(const io::CaseConfig&, const Simulation<2>&,
                                                 const std::vector<Feeder<2>>&);
template io::CheckpointState checkpoint_state<3>(const io::CaseConfig&, const Simulation<3>&,
                                                 const std::vector<Feeder<3>>&);
template void restore_simulation<2>(Simulation<2>&, const io::CheckpointState&, const std::string&, MPI_Comm);
template void restore_simulation<3>(Simulation<3>&, const io::CheckpointState&, const std::string&, MPI_Comm);

}  // namespace granula::sim
