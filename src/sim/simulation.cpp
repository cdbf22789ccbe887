#include "granula/sim/simulation.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

#include "granula/core/error.hpp"
#include "granula/diagnostics/energy.hpp"
#include "granula/diagnostics/state_scan.hpp"
#include "granula/diagnostics/stiffest_mode.hpp"

namespace granula::sim {

template <int D>
void Simulation<D>::initialize() {
  if (opt_.contact.match_step) {
    if (!normal_law().constant_stiffness)
      throw InputError("match_step needs a normal law of constant stiffness (linear): a '" + opt_.contact.normal +
                       "' contact has no fixed frequency");
    if (scheme().matched_onset() == integrate::MatchedOnset::None)
      throw InputError(std::string("match_step needs a fixed step with rk2 or verlet (") + scheme().name() +
                       " has no matched map: rk4 would need a negative dashpot, rk2_adaptive changes its step)");
    opt_.contact.dashpot = true;  // the matched dashpot is > 0 even for zeta = 0 (RK2)
  }
  kernel_ = contact::make_force_kernel<D>(opt_.contact);
  pairs_ = particles::PairTable(materials_);
  for (const auto& pv : opt_.pair_values) pairs_.set_pair(pv.a, pv.b, pv.mu, pv.zeta);
  if (const contact::SurfaceModels sm = contact::surface_models(materials_, opt_.contact.rolling); sm.any())
    surface_ = std::make_unique<contact::SurfacePass<D>>(sm, materials_, normal_law(), opt_.contact.friction,
                                                         opt_.disk_thickness, opt_.contact.isa);
  pairs_.set_tangential_ratio(opt_.contact.kt_ratio);
  if (opt_.contact.match_step) build_step_match();
  body_.gravity = opt_.gravity;
  body_.eta.clear();
  shell_of_material_.clear();
  for (const auto& m : materials_) {
    body_.eta.push_back(m.viscosity);
    shell_of_material_.push_back(m.shell);
  }
  body_.rotation = kernel_->rotation();
  body_.bodies = clumps_.get();
  body_.isa = opt_.contact.isa;
  if (opt_.periodic.any()) {  // (position increments on the periodic grid: parallel/periodic.hpp)
    body_.snap_magic = opt_.periodic.magic;
    for (int a = 0; a < D; ++a) body_.snap_axis[static_cast<std::size_t>(a)] = opt_.periodic.axis[a];
  }
  // Global radius bounds (all ranks agree).
  Real rmin = std::numeric_limits<Real>::max(), rmax = 0;
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    rmin = std::min(rmin, store_.radius[i]);
    rmax = std::max(rmax, store_.radius[i]);
  }
  rmax = domain_->max_all(rmax);
  rmin = -domain_->max_all(-rmin);
  if (rmax == 0) rmin = rmax = 0;
  // No grains at the start (a feeder fills the scene): the skin from the grains to come.
  if (rmax == 0 && expected_rmin_ < std::numeric_limits<Real>::max()) rmin = expected_rmin_;
  if (restored_) {  // the values of the interrupted run (skin_ and r_max_ set by restore)
    r_max_ = std::max(r_max_, rmax);
  } else {
    r_max_ = rmax;
    skin_ = opt_.skin > 0 ? opt_.skin : std::max(kSkinMin * rmin, 1e-12);
  }
  pairs_.bound_radius(r_max_);  // (Hertz from E and nu: the estimates' stiffest contact)
  // The adaptive step takes the skin into its step limit, so there the skin stays put.
  auto_skin_ = !(opt_.skin > 0) && !adaptive() && rmin > 0;
  // Never below the fixed default (0.3 r_min): a step right after a rebuild is taken on the
  // fresh lists without a second look, so a thinner skin would only widen the speed above
  // which a grain could close a gap within one step unseen.
  skin_lo_ = kSkinMin * rmin;
  skin_hi_ = kSkinMax * rmin;
  last_rebuild_step_ = -1;
  // The tangential spring keeps its state in the history (the case reader says so too).
  if (opt_.contact.friction == "spring" && opt_.contact.history == "none") opt_.contact.history = "spring";
  opt_.contact.history = contact::history_kind(opt_.contact, materials_);  // (EPSD rolling: its spring too)
  const std::string& kind = opt_.contact.history;
  if (opt_.contact.friction == "spring" && !contact::history_has(kind, "spring"))
    throw InputError("friction = \"spring\" keeps the spring's state; it takes no other history");
  if (const int w = contact::history_width(kind); w > 0 && !history_) {
    // A spring's displacement vector changes sign with the side (odd; in 2D it is a number
    // along t, which changes sign with the side itself: the same from both), and so does the
    // rolling spring's angle in 3D (in 2D it is kept from the lower id's side: the same from
    // both, contact/rolling_cohesion.hpp); walls keep theirs too.
    // (JKR's flag is kept as +-1 and read by its magnitude: either parity.)
    const bool springs = contact::history_has(kind, "spring") || contact::history_has(kind, "rolling");
    history_ = std::make_unique<contact::ContactHistory>(w, springs && D == 3);
    if (springs || contact::history_has(kind, "jkr")) wall_history_ = std::make_unique<contact::ContactHistory>(w);
    // Velocity Verlet evaluates the forces once a step and rejects none: the proposal can be
    // the committed state (ContactHistory::set_in_place; 24 bytes a 3D spring's entry).
    const bool one_stage = scheme().single_stage();
    history_->set_in_place(one_stage);
    if (wall_history_) wall_history_->set_in_place(one_stage);
  }
  // Velocity Verlet's springs integrate the half-step velocities (ForceInput::v_half).
  half_springs_ =
      scheme().half_step_springs() && (contact::history_has(kind, "spring") || contact::history_has(kind, "rolling"));
  initialized_ = true;
  apply_fixed(t_);  // (the lists are built on the fixed grains' places at t)
  rebuild();
  if (!restored_) scheme().prime(*this, t_);  // restored: f, tq as stored
}

template <int D>
long long Simulation<D>::global_count() const {
  return domain_->sum_all(static_cast<long long>(store_.n_owned));
}

template <int D>
typename Simulation<D>::StateScan Simulation<D>::scan_state() {
  const std::size_t n = store_.n_owned;
  static_assert(sizeof(Vec<D>) == D * sizeof(Real) && sizeof(Ang<D>) == kAngDim<D> * sizeof(Real));
  static_assert(sizeof(store_.x_build[0]) == D * sizeof(float));
  // (no grains: no arrays to point into; the pass then reads nothing)
  const Real* x = n > 0 ? store_.x.data()->data() : nullptr;
  const Real* v = n > 0 ? store_.v.data()->data() : nullptr;
  const Real* w = n > 0 ? store_.w.data()->data() : nullptr;
  const bool built = store_.x_build.size() == n;
  std::uint64_t out[3] = {0, 0, 0};
  const bool from_step = maxima_.valid && maxima_step_ == step_ && maxima_n_ == n && maxima_x_ == store_.x.data() &&
                         maxima_.built == built;
  if (from_step) {
    out[0] = maxima_.big;  // the step's own passes formed them (integrate::StepMaxima)
    out[1] = maxima_.v2;
    out[2] = maxima_.d2;
  } else if (built) {
    diagnostics::scan_state<D>(opt_.contact.isa, n, x, v, w, n > 0 ? store_.x_build.data()->data() : nullptr, out);
  } else {
    diagnostics::scan_state<D>(opt_.contact.isa, n, x, v, w, nullptr, out);
  }
  maxima_.valid = false;
  constexpr std::uint64_t kInf = 0x7ff0000000000000;
  const bool finite = out[0] < kInf;
  const Real v2 = std::bit_cast<Real>(out[1]), d2 = std::bit_cast<Real>(out[2]);
  // Kept for rebuild_due only when all is finite (its own pass skips what is not).
  if (built && finite)
    scan_ = ScanCache{step_, rebuilds_, n, store_.x.data(), d2, v2};
  else
    scan_ = ScanCache{};
  return StateScan{finite, v2, built ? d2 : 0, from_step};
}

template <int D>
std::array<Real, 2> Simulation<D>::local_motion() const {
  Real dmax = 0, vmax = 0;
  if (scan_.step == step_ && scan_.builds == rebuilds_ && scan_.n == store_.n_owned && scan_.x == store_.x.data()) {
    dmax = scan_.d2;  // scan_state's pass over this same state (the same maxima)
    vmax = scan_.v2;
  } else {
    for (std::size_t i = 0; i < store_.n_owned; ++i) {
      dmax = std::max(dmax, (store_.x[i] - store_.x_build[i].template cast<Real>()).squaredNorm());
      vmax = std::max(vmax, store_.v[i].squaredNorm());
    }
  }
  // (displacement_bound looks ahead over the coming step: the midpoint and later stages reuse
  // the lists; plus x_build's rounding to single precision.)
  return {std::sqrt(dmax), std::sqrt(vmax)};
}

template <int D>
int Simulation<D>::reduce_flags(int flags) {
  constexpr int kBits = 8;
  if (flags < 0 || flags >= (1 << kBits)) throw std::logic_error("Simulation::reduce_flags: flags beyond 8 bits");
  // (The bound is of the next fixed step; an adaptive step's size is not known yet.)
  const bool bound = initialized_ && !adaptive();
  std::vector<Real> v(2 + kBits, 0);
  if (bound) {
    const auto m = local_motion();
    v[0] = m[0];
    v[1] = m[1];
  }
  for (int b = 0; b < kBits; ++b) v[2 + b] = (flags >> b) & 1;
  domain_->max_all(v);
  reduced_ = bound ? ReducedBound{step_, rebuilds_, opt_.dt, displacement_bound({v[0], v[1]}, opt_.dt)} : ReducedBound{};
  int out = 0;
  for (int b = 0; b < kBits; ++b)
    if (v[2 + b] > 0) out |= 1 << b;
  return out;
}

template <int D>
typename Simulation<D>::Rebuild Simulation<D>::rebuild_due(Real& dp_out, Real h) {
  // reduce_flags' bound where it is of this state (the same step, lists and h on every rank);
  // else this rank's figure and a reduction.
  const bool reduced = reduced_.step == step_ && reduced_.builds == rebuilds_ && reduced_.h == h;
  Real dp = reduced_.dp;
  if (!reduced) {
    const auto m = local_motion();
    std::vector<Real> v{m[0], m[1]};
    domain_->max_all(v);
    dp = displacement_bound({v[0], v[1]}, h);
  }
  reduced_ = ReducedBound{};
  dp_out = dp;
  // Contacts that act across a gap (JKR's neck: SurfacePass::reach) narrow the skin's margin.
  const Real reach = surface_ ? surface_->acting_reach() : Real(0);
  if (2 * dp + reach >= skin_) return Rebuild::All;
  // Wall candidates: a grain moved at most dp + dp_at_wall_build_ since the wall lists were
  // built (the triangle inequality through x_build), the walls moved dw.
  Real dw = 0;
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    const auto& m = walls_[w].motion;
    if (!m.moving()) continue;
    // A rotating wall's points within Motion::radius of its centre moved at most the arc.
    const Real moved =
        m.rotating() ? m.displacement(wall_time_build_, t_) : (m.offset(t_) - wall_offset_build_[w]).norm();
    dw = std::max(dw, moved + 2 * h * m.max_speed());
  }
  if (dp + dp_at_wall_build_ + dw + reach >= skin_) return Rebuild::Walls;
  return Rebuild::None;
}

template <int D>
void Simulation<D>::build_step_match() {
  // Nodes every 1/512 in s = dt omega up to s = 2 (1.6 steps per contact), each solved from
  // the previous one (the branch that starts at the true k, c for s -> 0); the table ends at
  // the first node without a solution.
  auto& sm = match_;
  sm.dt = opt_.dt;
  sm.ds = 1.0 / 512;
  sm.nodes = 1025;
  sm.n_mat = pairs_.size();
  const std::size_t n = static_cast<std::size_t>(sm.n_mat) * sm.n_mat * sm.nodes;
  sm.kf.assign(n, 1);
  sm.g.assign(n, 0);
  for (int a = 0; a < sm.n_mat; ++a)
    for (int b = 0; b < sm.n_mat; ++b) {
      const Real zeta = pairs_(a, b).zeta;
      Real* kf = &sm.kf[(static_cast<std::size_t>(a) * sm.n_mat + b) * sm.nodes];
      Real* g = &sm.g[(static_cast<std::size_t>(a) * sm.n_mat + b) * sm.nodes];
      kf[0] = 1;
      g[0] = 2 * zeta;
      bool ok = true;
      for (int i = 1; i < sm.nodes; ++i) {
        Real k = kf[i - 1], gg = g[i - 1];
        if (ok) ok = integrate::match_step(opt_.scheme, i * sm.ds, zeta, k, gg);
        kf[i] = ok ? k : kf[i - 1];
        g[i] = ok ? gg : g[i - 1];
      }
    }
}

template <int D>
contact::ForceInput<D> Simulation<D>::build_input() const {
  contact::ForceInput<D> in{&store_, &list_, &walls_, &pairs_, t_};
  if (opt_.contact.match_step) in.match = &match_;
  return in;
}

template <int D>
void Simulation<D>::rebuild_walls(Real dp, particles::ContactRecords* records) {
  // The walls' history (SpringFriction) across the new candidates: from the rebuild's records,
  // or its own (a walls-only rebuild: the store is as it was).
  particles::ContactRecords own;
  if (wall_history_ && !records) wall_history_->detach(own);
  // A rotating wall's speed bound (Motion::radius): the farthest a grain can meet it from its
  // centre until the next build, from every rank's grains (an exact max, so all ranks agree).
  for (auto& w : walls_) {
    auto& m = w.motion;
    if (!m.rotating()) continue;
    const Vec<D> c = m.rot_center + m.offset(t_);
    Real far = 0;
    for (std::size_t i = 0; i < store_.n_owned; ++i) far = std::max(far, (store_.x[i] - c).norm() + store_.radius[i]);
    m.radius = domain_->max_all(far) + 2 * skin_;
  }
  list_.build_walls(store_, walls_, t_, skin_);
  if (wall_history_) wall_history_->attach_walls(store_, list_, records ? *records : own);
  kernel_->prepare_walls(build_input());
  wall_offset_build_.resize(walls_.size());
  for (std::size_t w = 0; w < walls_.size(); ++w) wall_offset_build_[w] = walls_[w].motion.offset(t_);
  wall_time_build_ = t_;
  dp_at_wall_build_ = dp;
  ++wall_rebuilds_;
}

template <int D>
void Simulation<D>::tune_skin() {
  if (!auto_skin_ || last_rebuild_step_ < 0) return;
  const long long evals = (step_ - last_rebuild_step_) * scheme().force_evaluations();
  if (evals < kSkinGrowBelow)
    skin_ = std::min(kSkinStep * skin_, skin_hi_);
  else if (evals > kSkinShrinkAbove)
    skin_ = std::max(skin_ / kSkinStep, skin_lo_);
}

template <int D>
void Simulation<D>::rebuild() {
  last_rebuild_step_ = step_;
  maxima_.valid = false;
  // The contact history as records keyed by ids (valid whatever changed in the store since the
  // list was built: an insertion, a removal); they migrate with their grains.
  if (history_) history_->detach(records_);
  if (wall_history_) wall_history_->detach(records_);
  store_.truncate_to_owned();
  if (clumps_) clumps_->pin_members(store_);  // members migrate to their body's owner
  if (opt_.periodic.any()) opt_.periodic.wrap_owned(store_);  // (before their owners are found)
  domain_->balance(store_);
  domain_->migrate(store_, history_ ? &records_ : nullptr);  // also drops ghosts
  if (clumps_) clumps_->migrate(*domain_);
  if (opt_.reorder && store_.n_owned > 1) {
    store_.permute_owned(neighbor::cell_order(store_, 2 * r_max_ + skin_));
  }
  if (clumps_) clumps_->attach(store_);  // member map; members back at their places
  if (surface_) {
    // JKR's contacts act beyond touching, down to its neck: the lists hold them while every
    // grain has moved less than (skin - reach) / 2 (rebuild_due), and the skin never changes a
    // result (the sums are order-free), so it is raised to twice the reach.
    const Real reach = surface_->reach(pairs_, r_max_);
    skin_lo_ = std::max(skin_lo_, 2 * reach);
    skin_ = std::max(skin_, 2 * reach);
  }
  if (opt_.periodic.any()) fit_skin_to_period();
  // A member may sit max_bound() away from its owner's subdomain: widen the ghosts by that.
  domain_->build_ghosts(store_, 2 * r_max_ + skin_ + (clumps_ ? clumps_->max_bound() : 0));
  list_.build(store_, t_, skin_);
  if (history_) history_->attach(store_, list_, records_, /*consume=*/!wall_history_);
  store_.x_build.resize(store_.n_owned);
  x_build_err_ = 0;
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    store_.x_build[i] = store_.x[i].template cast<float>();
    x_build_err_ = std::max(x_build_err_, 1.001 * (store_.x[i] - store_.x_build[i].template cast<Real>()).norm());
  }
  // The same on every rank, so that the rebuilds come at the same steps whatever the rank count
  // (with periodic boundaries the rebuilds wrap the grains: the state's bits follow them).
  x_build_err_ = domain_->max_all(x_build_err_);
  // The fixed-point units follow r_max_ (it grows only with an insertion, which rebuilds).
  pairs_.bound_radius(r_max_);
  force_ref_mat_.resize(static_cast<std::size_t>(pairs_.size()));
  for (int a = 0; a < pairs_.size(); ++a) force_ref_mat_[static_cast<std::size_t>(a)] = force_reference(a);
  if (surface_) surface_->set_units(pairs_, force_reference(), r_max_);
  contact::ForceInput<D> in = build_input();
  in.force_ref_mat = &force_ref_mat_;
  kernel_->prepare_pairs(in);
  rebuild_walls(0, &records_);
  ++rebuilds_;
}

template <int D>
void Simulation<D>::forces(Real t, const integrate::ForceCall& call) {
  const Real window = call.window;
  // (Periodic boundaries: the positions are on the box's grid, for exact images. The
  // integrators keep them there (BodyTerms::grid_step), the rebuilds' wrap puts a newcomer or a
  // restored grain there, and apply_fixed the fixed grains.)
  apply_fixed(t);  // the fixed grains at this stage's time, before their ghosts are sent
  // Velocity Verlet's springs integrate the half-step velocities (ForceInput::v_half): the
  // integrator left the free grains' (and the clump members') in v0, w0, sized with the ghosts;
  // the fixed grains' are their law's at t - h / 2; the ghosts' are sent with them.
  const bool half = half_springs_ && call.stage;
  const Real t_half = t - 0.5 * call.span;  // (the half-step velocities' time)
  if (half) fixed_.half_velocities(store_, t_half);
  domain_->update_ghosts(store_, half);
  contact::ForceInput<D> in{&store_, &list_, &walls_, &pairs_, t};
  in.step = scheme().friction_window(opt_.dt);
  if (window > 0 && opt_.contact.resolve_onset) {
    // The largest speed of this rank's owned and ghost grains bounds every relative speed it
    // evaluates: it only selects the pairs whose exact test runs (no reduction needed).
    // Step matching, the scheme's onset policy (integrate::MatchedOnset): from the step's start
    // (RK2: its midpoint stage, the one with a window, starts from x0, and the same pass bounds
    // the grains' moves since then) or the Stormer hat (velocity Verlet).
    const integrate::MatchedOnset onset =
        opt_.contact.match_step ? scheme().matched_onset() : integrate::MatchedOnset::None;
    const bool from_x0 = onset == integrate::MatchedOnset::FromStepStart && store_.x0.size() >= store_.size();
    // The integrator's bound of the owned grains (ForceCall::v2_owned: the same maximum) leaves
    // only the ghosts to this pass.
    Real v2 = 0, d2 = 0;
    std::size_t i = 0;
    if (!from_x0 && call.v2_owned >= 0 && fixed_.empty()) {  // (fixed grains: set after the integrator's bound)
      v2 = call.v2_owned;
      i = store_.n_owned;
    }
    for (; i < store_.size(); ++i) {
      v2 = std::max(v2, store_.v[i].squaredNorm());
      if (from_x0) d2 = std::max(d2, (store_.x[i] - store_.x0[i]).squaredNorm());
    }
    in.hat = onset == integrate::MatchedOnset::StormerHat;  // over [t - h, t + h] (ForceInput::hat)
    in.window = in.hat ? 2 * window : window;
    in.vmax = std::sqrt(v2);
    if (from_x0) {
      in.x0 = store_.x0.data();
      in.vmax0 = std::sqrt(d2) / (0.5 * window);
    }
  }
  const bool staged = history_ && call.stage;  // a stage of a step: the history's share
  in.history_read = history_.get();
  in.wall_history_read = wall_history_.get();
  if (staged) {
    in.history = history_.get();
    in.wall_history = wall_history_.get();
    in.history_weight = call.weight;
    in.history_last = call.last;
    in.history_offset = t - t_;  // (the step starts at t_)
    in.history_span = call.span;
    if (half) {
      in.v_half = store_.v0.data();
      in.w_half = store_.w0.data();
      in.t_half = t_half;
    }
    history_->begin_stage(call.first, call.last);
    if (wall_history_) wall_history_->begin_stage(call.first, call.last);
  }
  if (wall_loads_ && call.stage && call.weight > 0 && wall_pending_.size() == walls_.size() * (D + kAngDim<D>)) {
    in.wall_impulse = wall_pending_.data();
    in.wall_impulse_unit = wall_unit_;
    in.wall_impulse_weight = call.weight;
  }
  const contact::ForceStats st = kernel_->compute(law_input(in), store_.f, store_.tq);
  if (surface_) surface_->add(in, store_.f, store_.tq);
  if (staged) {
    history_->end_stage(call.last);
    if (wall_history_) wall_history_->end_stage(call.last);
  }
  last_overlap_ratio_ = st.max_overlap_ratio;
}

template <int D>
void Simulation<D>::step() {
  if (!initialized_) initialize();
  if (adaptive()) {
    step_adaptive();
  } else {
    Real dp = 0;
    switch (rebuild_due(dp, opt_.dt)) {
      case Rebuild::All:
        tune_skin();
        rebuild();
        break;
      case Rebuild::Walls:
        rebuild_walls(dp);
        break;
      case Rebuild::None:
        break;
    }
    scheme().step(store_, *this, body_, t_, opt_.dt, &maxima_);  // (and commit())
    ++step_;
    maxima_step_ = step_;
    maxima_n_ = store_.n_owned;
    maxima_x_ = store_.x.data();
    last_dt_ = opt_.dt;
    t_ = static_cast<Real>(step_) * opt_.dt;  // fixed steps: no sum of rounding errors
  }
  apply_fixed(t_);  // (the integrator moved them as free grains: back onto their law)
  if (exits_.active()) process_exits();
  // Largest overlap relative to the shell (the midpoint's or the last stage's contacts).
  Real smin = 1;
  for (Real s : shell_of_material_) smin = std::min(smin, s);
  max_overlap_shell_ = std::max(max_overlap_shell_, last_overlap_ratio_ / smin);
}

/// Adaptive RK2: the midpoint step with the Euler step it contains as the error estimate
/// (integrate::Integrator::propose), the global max norm over all ranks (max is exact, so every
/// rank takes the same step for any rank count), the standard controller
/// h_new = h min(fmax, max(fmin, safety err^-1/2)) (the estimate is O(h^2)), rejected steps
/// redone from the saved state with the smaller step. Time is the sum of the steps taken.
template <int D>
void Simulation<D>::step_adaptive() {
  constexpr Real kSafety = 0.9, kFmin = 0.2, kFmax = 2.0;
  const Real proposed = opt_.dt;
  Real h = proposed;
  if (opt_.dt_max > 0) h = std::min(h, opt_.dt_max);
  // A grain moves at most a quarter of the skin per step relative to any wall, so the list
  // lookahead (2 h v, rebuild_due) fits in the skin even right after a rebuild; and at most
  // half a shell thickness, so that a contact the step enters is entered shallowly and the
  // error estimate sees it on the next step (it cannot see one that starts after its midpoint).
  Real v2 = 0, rmin = std::numeric_limits<Real>::max();
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    v2 = std::max(v2, store_.v[i].squaredNorm());
    rmin = std::min(rmin, store_.radius[i] * shell_of_material_[store_.material[i]]);
  }
  Real vw = 0;
  for (const auto& w : walls_) vw = std::max(vw, w.motion.max_speed());
  vw = std::max(vw, fixed_.max_speed());
  const Real vmax = domain_->max_all(std::sqrt(v2)) + vw,
             travel = std::min(0.25 * skin_, -0.5 * domain_->max_all(-rmin));
  if (vmax > 0) h = std::min(h, travel / vmax);
  h = std::max(h, opt_.dt_min);
  // Land on the stop time exactly (frames); a leftover under 1 % of h is absorbed.
  bool to_stop = false;
  if (t_stop_ > t_ && t_ + 1.01 * h >= t_stop_) {
    h = t_stop_ - t_;
    to_stop = true;
  }
  Real dp = 0;
  switch (rebuild_due(dp, h)) {  // the largest step this call may take
    case Rebuild::All:
      rebuild();
      break;
    case Rebuild::Walls:
      rebuild_walls(dp);
      break;
    case Rebuild::None:
      break;
  }
  Real err = 0;
  for (;;) {
    err = domain_->max_all(scheme().propose(store_, *this, body_, t_, h, opt_.error));
    if (err <= 1 || h <= opt_.dt_min) break;  // NaN is never <= 1
    scheme().restore(store_, body_);
    std::fill(wall_pending_.begin(), wall_pending_.end(), 0);  // (the retry's impulses replace them)
    ++rejected_;
    h = std::max(opt_.dt_min, h * (std::isfinite(err) ? std::max(kFmin, kSafety / std::sqrt(err)) : kFmin));
    to_stop = false;
  }
  commit();  // (a rejected step's proposal is dropped: the retry starts anew)
  ++step_;
  last_dt_ = h;
  t_ = to_stop ? t_stop_ : t_ + h;
  Real next = h * (err <= 1 ? (err > 0 ? std::min(kFmax, std::max(kFmin, kSafety / std::sqrt(err))) : kFmax) : kFmin);
  if (to_stop) next = std::max(next, proposed);  // a step shortened for a frame says nothing
  if (opt_.dt_max > 0) next = std::min(next, opt_.dt_max);
  opt_.dt = std::max(next, opt_.dt_min);
}

template <int D>
void Simulation<D>::expect_grains(int material, Real radius) {
  expected_mmin_ =
      std::min(expected_mmin_, materials_.at(material).density * grain_volume(D, radius, opt_.disk_thickness));
  expected_rmin_ = std::min(expected_rmin_, radius);
}

template <int D>
diagnostics::ModeInput<D> Simulation<D>::mode_input() const {
  diagnostics::ModeInput<D> in{&store_,      &list_, &walls_, &pairs_, &materials_, kernel_ ? &normal_law() : nullptr,
                               domain_.get()};
  in.t = t_;
  in.r_max = r_max_;
  in.grain_materials = &grain_mat_;
  in.expected_mmin = expected_mmin_;
  in.expected_rmin = expected_rmin_;
  return in;
}

template <int D>
integrate::Mode Simulation<D>::stiffest_mode() const {
  diagnostics::ModeInput<D> in = mode_input();
  in.global_count = global_count();  // (collective)
  return diagnostics::stiffest_mode(in);
}

template class Simulation<2>;
template class Simulation<3>;

}  // namespace granula::sim
