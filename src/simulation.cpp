#include "granula/sim/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "granula/core/error.hpp"

namespace granula::sim {

template <int D>
Simulation<D>::Simulation(SimOptions<D> opt, std::vector<particles::Material> materials,
                          std::unique_ptr<parallel::Domain<D>> domain)
    : opt_(std::move(opt)), materials_(std::move(materials)), domain_(std::move(domain)) {
  if (!domain_) domain_ = std::make_unique<parallel::SerialDomain<D>>();
  if (materials_.empty()) throw InputError("a simulation needs at least one material");
  if (!(opt_.dt > 0)) throw InputError("the time step must be > 0");
}

template <int D>
int Simulation<D>::add_wall(const geometry::Wall<D>& w) {
  if (walls_.size() >= 65535) throw InputError("too many walls (at most 65535)");
  if (w.material < 0 || w.material >= static_cast<int>(materials_.size()))
    throw InputError("wall '" + w.name + "' names a material that does not exist");
  walls_.push_back(w);
  return static_cast<int>(walls_.size()) - 1;
}

template <int D>
Id Simulation<D>::add_particle(int material, Real radius, const Vec<D>& x, const Vec<D>& v, const Ang<D>& w) {
  const Real mass = materials_.at(material).density * grain_volume(D, radius, opt_.disk_thickness);
  return add_particle_with_mass(material, radius, mass, x, v, w);
}

template <int D>
Id Simulation<D>::add_particle_with_mass(int material, Real radius, Real mass, const Vec<D>& x,
                                         const Vec<D>& v, const Ang<D>& w) {
  const Id id = insert(material, radius, mass, x, v, w);
  if (initialized_) rebuild();  // ghosts and lists must see the newcomer
  return id;
}

template <int D>
void Simulation<D>::add_particles(const NewGrainList& grains) {
  for (const NewGrain& g : grains) {
    const Real mass = materials_.at(g.material).density * grain_volume(D, g.radius, opt_.disk_thickness);
    insert(g.material, g.radius, mass, g.x, g.v, Ang<D>::Zero());
  }
  if (initialized_ && !grains.empty()) rebuild();
}

template <int D>
Id Simulation<D>::insert(int material, Real radius, Real mass, const Vec<D>& x, const Vec<D>& v, const Ang<D>& w) {
  if (!(radius > 0)) throw InputError("a particle radius must be > 0");
  if (!(mass > 0)) throw InputError("a particle mass must be > 0");
  if (material < 0 || material >= static_cast<int>(materials_.size())) throw InputError("unknown material index");
  const Id id = next_id_++;
  if (!domain_->owns(x)) return id;
  // Keep owned particles first: insertion only happens between steps, when ghosts can go.
  store_.truncate_to_owned();
  const Real J = inertia_factor(D) * mass * radius * radius;
  store_.push_back(id, material, radius, 1 / mass, 1 / J, x, v, w);
  store_.n_owned = store_.size();
  if (initialized_) {
    // A newcomer may be larger than any grain so far: the ghost width and skin follow.
    r_max_ = std::max(r_max_, domain_->max_all(radius));
  }
  return id;
}

template <int D>
void Simulation<D>::initialize() {
  kernel_ = contact::make_force_kernel<D>(opt_.contact);
  pairs_ = particles::PairTable(materials_);
  body_.gravity = opt_.gravity;
  body_.eta.clear();
  shell_of_material_.clear();
  for (const auto& m : materials_) {
    body_.eta.push_back(m.viscosity);
    shell_of_material_.push_back(m.shell);
  }
  body_.rotation = kernel_->rotation();
  // Global radius bounds (all ranks agree).
  Real rmin = std::numeric_limits<Real>::max(), rmax = 0;
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    rmin = std::min(rmin, store_.radius[i]);
    rmax = std::max(rmax, store_.radius[i]);
  }
  rmax = domain_->max_all(rmax);
  rmin = -domain_->max_all(-rmin);
  if (rmax == 0) rmin = rmax = 0;
  r_max_ = rmax;
  skin_ = opt_.skin > 0 ? opt_.skin : std::max(0.3 * rmin, 1e-12);
  initialized_ = true;
  rebuild();
  integrate::prime<D>(opt_.scheme, *this, t_);
}

template <int D>
long long Simulation<D>::global_count() const {
  return domain_->sum_all(static_cast<long long>(store_.n_owned));
}

template <int D>
typename Simulation<D>::Rebuild Simulation<D>::rebuild_due(Real& dp_out) const {
  Real dmax = 0, vmax = 0;
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    dmax = std::max(dmax, (store_.x[i] - store_.x_build[i]).squaredNorm());
    vmax = std::max(vmax, store_.v[i].squaredNorm());
  }
  // Look ahead over the coming step (the midpoint and later stages reuse the lists).
  const Real dp = domain_->max_all(std::sqrt(dmax) + 2 * opt_.dt * std::sqrt(vmax));
  dp_out = dp;
  if (2 * dp >= skin_) return Rebuild::All;
  // Wall candidates: a grain moved at most dp + dp_at_wall_build_ since the wall lists were
  // built (the triangle inequality through x_build), the walls moved dw.
  Real dw = 0;
  for (std::size_t w = 0; w < walls_.size(); ++w) {
    const auto& m = walls_[w].motion;
    if (!m.moving()) continue;
    dw = std::max(dw, (m.offset(t_) - wall_offset_build_[w]).norm() + 2 * opt_.dt * m.max_speed());
  }
  if (dp + dp_at_wall_build_ + dw >= skin_) return Rebuild::Walls;
  return Rebuild::None;
}

template <int D>
void Simulation<D>::rebuild_walls(Real dp) {
  list_.build_walls(store_, walls_, t_, skin_);
  kernel_->prepare_walls(contact::ForceInput<D>{&store_, &list_, &walls_, &pairs_, t_});
  wall_offset_build_.resize(walls_.size());
  for (std::size_t w = 0; w < walls_.size(); ++w) wall_offset_build_[w] = walls_[w].motion.offset(t_);
  dp_at_wall_build_ = dp;
  ++wall_rebuilds_;
}

template <int D>
void Simulation<D>::rebuild() {
  store_.truncate_to_owned();
  domain_->balance(store_);
  domain_->migrate(store_);  // also drops ghosts
  if (opt_.reorder && store_.n_owned > 1) {
    store_.permute_owned(neighbor::cell_order(store_, 2 * r_max_ + skin_));
  }
  domain_->build_ghosts(store_, 2 * r_max_ + skin_);
  list_.build(store_, t_, skin_);
  store_.x_build.assign(store_.x.begin(), store_.x.begin() + static_cast<long>(store_.n_owned));
  kernel_->prepare_pairs(contact::ForceInput<D>{&store_, &list_, &walls_, &pairs_, t_});
  rebuild_walls(0);
  ++rebuilds_;
}

template <int D>
void Simulation<D>::forces(Real t) {
  domain_->update_ghosts(store_);
  const contact::ForceInput<D> in{&store_, &list_, &walls_, &pairs_, t};
  const contact::ForceStats st = kernel_->compute(in, store_.f, store_.tq);
  last_overlap_ratio_ = st.max_overlap_ratio;
}

template <int D>
void Simulation<D>::step() {
  if (!initialized_) initialize();
  Real dp = 0;
  switch (rebuild_due(dp)) {
    case Rebuild::All: rebuild(); break;
    case Rebuild::Walls: rebuild_walls(dp); break;
    case Rebuild::None: break;
  }
  integrate::step<D>(opt_.scheme, store_, *this, body_, t_, opt_.dt);
  ++step_;
  t_ = static_cast<Real>(step_) * opt_.dt;
  if (exits_.floor >= 0 || exits_.box) process_exits();
  // Largest overlap relative to the shell (the midpoint's or the last stage's contacts).
  Real smin = 1;
  for (Real s : shell_of_material_) smin = std::min(smin, s);
  max_overlap_shell_ = std::max(max_overlap_shell_, last_overlap_ratio_ / smin);
}

template <int D>
Real Simulation<D>::max_overlap_ratio() const {
  return domain_->max_all(last_overlap_ratio_);
}

template <int D>
Real Simulation<D>::max_overlap_over_shell() const {
  return domain_->max_all(max_overlap_shell_);
}

template <int D>
Real Simulation<D>::kinetic_energy() const {
  Real e = 0;
  for (std::size_t i = 0; i < store_.n_owned; ++i) {
    e += 0.5 * store_.v[i].squaredNorm() / store_.inv_mass[i];
    e += 0.5 * store_.w[i].squaredNorm() / store_.inv_inertia[i];
  }
  return e;
}

template <int D>
integrate::Mode Simulation<D>::stiffest_mode() const {
  // The stiffest mode: the largest pair stiffness between the two lightest grains
  // (m_eff = m_min / 2); its damping = viscosity + dashpot 2 zeta omega.
  Real mmin = std::numeric_limits<Real>::max();
  for (std::size_t i = 0; i < store_.n_owned; ++i) mmin = std::min(mmin, 1 / store_.inv_mass[i]);
  mmin = -domain_->max_all(-mmin);
  Real kmax = 0, zeta_at = 0, eta_min = std::numeric_limits<Real>::max();
  for (int a = 0; a < pairs_.size(); ++a)
    for (int b = 0; b < pairs_.size(); ++b)
      if (pairs_(a, b).k > kmax) {
        kmax = pairs_(a, b).k;
        zeta_at = pairs_(a, b).zeta;
      }
  for (const auto& m : materials_) eta_min = std::min(eta_min, m.viscosity);
  if (kernel_ && std::string(kernel_->describe()).rfind("hertz", 0) == 0) {
    // Hertz: stiffness at the overlap of one shell thickness (the designed limit).
    Real smin = 1, rmin = r_max_;
    for (const auto& m : materials_) smin = std::min(smin, m.shell);
    for (std::size_t i = 0; i < store_.n_owned; ++i) rmin = std::min(rmin, store_.radius[i]);
    kmax = 1.5 * kmax * std::sqrt(smin * rmin);
  }
  integrate::Mode m;
  m.omega = std::sqrt(kmax / (mmin / 2));
  m.eta = eta_min;
  m.gd = 2 * zeta_at * m.omega;
  return m;
}

template <int D>
void Simulation<D>::remove_owned(const std::vector<char>& keep) {
  store_.compact_owned(keep);
  rebuild();
}

template <int D>
void Simulation<D>::set_exit_rules(const ExitRules<D>& r) {
  if (r.floor >= static_cast<int>(walls_.size()) || (r.floor >= 0 && walls_[r.floor].kind != geometry::Wall<D>::Kind::Floor))
    throw InputError("the exit floor must be a floor wall");
  exits_ = r;
  hole_counts_local_.assign(r.floor >= 0 ? walls_[r.floor].holes.size() : 0, 0);
}

template <int D>
std::vector<long long> Simulation<D>::hole_counts() const {
  std::vector<long long> c = hole_counts_local_;
  domain_->sum_all(c);
  return c;
}

template <int D>
void Simulation<D>::process_exits() {
  const std::size_t n = store_.n_owned;
  std::vector<char> keep;
  long long removed = 0;
  std::string error;
  // The floor's frame at this time: origin, unit tangents, upward unit normal.
  const geometry::Wall<D>* fl = exits_.floor >= 0 ? &walls_[exits_.floor] : nullptr;
  Vec<D> o = Vec<D>::Zero(), eu = Vec<D>::Zero(), ev = Vec<D>::Zero(), nrm = Vec<D>::Zero();
  Real lu = 0, lv = 0;
  if (fl) {
    o = fl->p + fl->motion.offset(t_);
    lu = fl->u.norm();
    eu = fl->u / lu;
    if constexpr (D == 2) {
      nrm = Vec<D>(-eu(1), eu(0));
    } else {
      lv = fl->v.norm();
      ev = fl->v / lv;
      nrm = eu.cross(ev);
    }
    if (nrm(1) < 0) nrm = -nrm;
  }
  auto describe = [&](std::size_t i) {
    std::ostringstream m;
    m << "grain " << store_.id[i] << " at (";
    for (int d = 0; d < D; ++d) m << (d ? ", " : "") << store_.x[i](d);
    m << ") m, velocity (";
    for (int d = 0; d < D; ++d) m << (d ? ", " : "") << store_.v[i](d);
    m << ") m/s, step " << step_ << ", t = " << t_ << " s";
    return m.str();
  };
  for (std::size_t i = 0; i < n && error.empty(); ++i) {
    const Vec<D>& x = store_.x[i];
    if (fl && !(store_.flags[i] & particles::Store<D>::kCounted)) {
      const Vec<D> rel = x - o;
      if (rel.dot(nrm) < 0) {  // the centre passed below the floor's plane
        const Real su = rel.dot(eu), sv = D == 3 ? rel.dot(ev) : 0, tol = store_.radius[i];
        int hole = -1;
        for (std::size_t h = 0; h < fl->holes.size() && hole < 0; ++h) {
          const auto& hl = fl->holes[h];
          const Vec<D> hc = hl.center - fl->p;
          const Real hu = hc.dot(eu), hv = D == 3 ? hc.dot(ev) : 0;
          bool in;
          if (hl.shape == geometry::Hole<D>::Shape::Circle) in = std::hypot(su - hu, sv - hv) < hl.radius + tol;
          else in = std::abs(su - hu) < hl.half_u + tol && (D == 2 || std::abs(sv - hv) < hl.half_v + tol);
          if (in) hole = static_cast<int>(h);
        }
        if (hole < 0) {
          error = describe(i) + ": passed through the floor '" + fl->name + "' outside its holes (the step is too large or the grains too soft)";
          break;
        }
        ++hole_counts_local_[hole];
        if (exits_.keep_counted) {
          store_.flags[i] |= particles::Store<D>::kCounted;
        } else {
          if (keep.empty()) keep.assign(n, 1);
          keep[i] = 0;
          ++removed;
          continue;
        }
      }
    }
    if (exits_.box) {
      bool out = false;
      for (int d = 0; d < D; ++d) out = out || x(d) < exits_.lo(d) || x(d) > exits_.hi(d);
      if (out) error = describe(i) + ": left the domain other than through a hole";
    }
  }
  const long long flags = domain_->sum_all(removed + (error.empty() ? 0 : (1LL << 40)));
  if (flags >= (1LL << 40)) throw RunError(domain_->first_message(error));
  removed_local_ += removed;
  if (flags > 0) {
    if (keep.empty()) keep.assign(n, 1);
    remove_owned(keep);
  }
}

template class Simulation<2>;
template class Simulation<3>;

}  // namespace granula::sim
