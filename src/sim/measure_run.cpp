#include "measure_run.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <sstream>

#include "granula/core/error.hpp"
#include "granula/core/exact_sum.hpp"

namespace granula::sim::detail {

namespace {

const char* axis(int k) { return k == 0 ? "x" : k == 1 ? "y" : "z"; }

}  // namespace

template <int D>
RunMeasures<D>::RunMeasures(const io::CaseConfig& c, Simulation<D>& sim, const std::string& dir, bool rank0,
                            long long restart_step)
    : c_(c), rank0_(rank0) {
  const auto& o = c.output;
  fields_ = o.fields;
  grain_fields_ = !fields_.empty();
  contacts_every_ = o.contacts_every;
  energy_ = o.energy;
  walls_csv_ = o.walls && !sim.walls().empty();
  if (walls_csv_) sim.enable_wall_loads();
  row_t_ = sim.time();
  req_.grain_fields = grain_fields_;
  req_.stress_region = o.stress_region;
  for (int k = 0; k < D && o.stress_region; ++k) {
    req_.lo(k) = o.region_lo[static_cast<std::size_t>(k)];
    req_.hi(k) = o.region_hi[static_cast<std::size_t>(k)];
  }
  // Series rows: every series_every of simulated time (fixed steps: a whole number of steps),
  // by default at every frame; rk2_adaptive: at the frames.
  const double every = o.series_every < 0 ? o.every : o.series_every;
  if (every > 0 && !sim.adaptive()) series_stride_ = std::max(1LL, static_cast<long long>(std::llround(every / c.dt)));
  if (every > 0 && sim.adaptive()) series_stride_ = -1;  // (runner: at the frames)
  if (rank0_) {
    if (every > 0) {
      std::ostringstream h;
      h << "time,step,grains,ke_trans,ke_rot,elastic,potential";
      if (energy_) h << ",wall_work,dissipated,balance";
      h << ",contacts,wall_contacts,coordination,max_overlap_shells";
      if (o.stress_region) {
        h << ",region_grains";
        for (int r = 0; r < D; ++r)
          for (int k = 0; k < D; ++k) h << ",stress_" << axis(r) << axis(k);
      }
      open_csv(series_, dir + "/series.csv", h.str(), restart_step);
    }
    if (walls_csv_) {
      std::ostringstream h;
      h << "time,step,wall,name";
      for (int k = 0; k < D; ++k) h << ",f" << axis(k);
      if constexpr (D == 2)
        h << ",tz";
      else
        h << ",tx,ty,tz";
      open_csv(walls_, dir + "/walls.csv", h.str(), restart_step);
    }
  }
}

template <int D>
void RunMeasures<D>::open_csv(std::ofstream& out, const std::string& path, const std::string& header,
                              long long restart_step) {
  // A restart keeps the rows up to its checkpoint's step (a later one was written by the run it
  // continues after the checkpoint, and is written again).
  std::vector<std::string> kept;
  if (restart_step >= 0) {
    std::ifstream in(path);
    std::string line;
    bool first = true;
    while (std::getline(in, line)) {
      if (first) {
        first = false;
        if (line != header) break;  // another layout: start anew
        continue;
      }
      const auto a = line.find(',');
      const auto b = a == std::string::npos ? a : line.find(',', a + 1);
      if (b == std::string::npos) continue;
      if (std::stoll(line.substr(a + 1, b - a - 1)) <= restart_step) kept.push_back(line);
    }
  }
  const std::string tmp = path + ".tmp";
  out.open(tmp, std::ios::trunc);
  if (!out) throw RunError("cannot write " + tmp);
  out << header << "\n";
  for (const auto& l : kept) out << l << "\n";
  out.flush();
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);  // (the open stream follows the file)
  if (ec) throw RunError("cannot rename " + tmp + " to " + path + ": " + ec.message());
}

template <int D>
typename RunMeasures<D>::Totals RunMeasures<D>::totals(const Simulation<D>& sim) const {
  const auto& s = sim.store();
  const auto& mats = sim.materials();
  const Vec<D> g = sim.options().gravity;
  ExactSum kt, kr, pot, visc;
  auto eta_of = [&](int m) { return m >= 0 && static_cast<std::size_t>(m) < mats.size() ? mats[m].viscosity : 0.0; };
  const auto* cl = sim.clumps();
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (cl && s.clump[i] >= 0) continue;  // with its body
    const Real m = 1 / s.inv_mass[i];
    const Real v2 = s.v[i].squaredNorm();
    const Real jw2 = s.w[i].squaredNorm() / s.inv_inertia[i];
    kt.add(0.5 * m * v2);
    kr.add(0.5 * jw2);
    pot.add(-m * g.dot(s.x[i]));
    const Real eta = eta_of(s.material[i]);
    if (eta > 0) visc.add(eta * (m * v2 + jw2));
  }
  if (cl) {
    const auto& b = cl->bodies;
    for (std::size_t k = 0; k < b.size(); ++k) {
      const auto& tp = cl->templates[static_cast<std::size_t>(b.tmpl[k])];
      const Real lw = b.w[k].dot(cl->angular_momentum(k));
      kt.add(0.5 * tp.mass * b.v[k].squaredNorm());
      kr.add(0.5 * lw);
      pot.add(-tp.mass * g.dot(b.x[k]));
      const Real eta = eta_of(tp.material);
      if (eta > 0) visc.add(eta * (tp.mass * b.v[k].squaredNorm() + lw));
    }
  }
  std::vector<long long> buf;
  kt.append_to(buf);
  kr.append_to(buf);
  pot.append_to(buf);
  visc.append_to(buf);
  buf.push_back(static_cast<long long>(s.n_owned) - (cl ? 0 : 0));
  sim.domain().sum_all(buf);
  Totals t;
  t.ke_trans = ExactSum::from(buf.data()).value();
  t.ke_rot = ExactSum::from(buf.data() + ExactSum::kSlots).value();
  t.potential = ExactSum::from(buf.data() + 2 * ExactSum::kSlots).value();
  t.viscous = ExactSum::from(buf.data() + 3 * ExactSum::kSlots).value();
  t.grains = buf[4 * ExactSum::kSlots];
  return t;
}

template <int D>
void RunMeasures<D>::integrate_powers(Simulation<D>& sim) {
  obs_.clear();
  sim.observe_contacts(obs_);
  const diagnostics::MeasureRequest<D> none;
  const auto m = diagnostics::measure<D>(obs_, sim.store(), sim.walls(), sim.materials(), sim.options().disk_thickness,
                                         sim.time(), sim.domain(), none);
  const Totals t = totals(sim);
  const Real p_diss = m.dissipation + t.viscous, p_wall = m.wall_power;
  if (!started_) {
    started_ = true;
    e0_ = t.ke_trans + t.ke_rot + t.potential + m.elastic;
  } else {
    const Real h = sim.last_dt();
    dissipated_ += 0.5 * h * (p_diss_ + p_diss);
    wall_work_ += 0.5 * h * (p_wall_ + p_wall);
  }
  p_diss_ = p_diss;
  p_wall_ = p_wall;
}

template <int D>
void RunMeasures<D>::sample(Simulation<D>& sim, io::Frame* f, bool series_row) {
  const bool contacts = f && contacts_every_ > 0 && frames_ % contacts_every_ == 0;
  if (f) ++frames_;
  if (!f && !series_row) return;
  diagnostics::MeasureRequest<D> req = req_;
  req.grain_fields = f && grain_fields_;
  req.contacts = contacts;
  req.stress_region = series_row && req_.stress_region;
  obs_.clear();
  sim.observe_contacts(obs_);
  last_ = diagnostics::measure<D>(obs_, sim.store(), sim.walls(), sim.materials(), sim.options().disk_thickness,
                                  sim.time(), sim.domain(), req);
  const auto& m = last_;
  const std::size_t nw = sim.walls().size();
  if (f) {
    for (const std::string& name : fields_) {
      if (name == "force") f->fields.push_back({"force", D, reinterpret_cast<const double*>(m.force.data())});
      if (name == "torque")
        f->fields.push_back({"torque", kAngDim<D>, reinterpret_cast<const double*>(m.torque.data())});
      if (name == "contact_count") f->int_fields.push_back({"contact_count", m.contact_count.data()});
      if (name == "stress") f->fields.push_back({"stress", D * D, m.stress.data()});
    }
    if (contacts) {
      const auto& R = m.rows;
      io::FrameGroup g{"contacts", R.size(), {{"i", R.i.data()}, {"j", R.j.data()}, {"sliding", R.sliding.data()}},
                       {}};
      g.fields.push_back({"point", D, R.point.data()});
      g.fields.push_back({"normal", D, R.normal.data()});
      g.fields.push_back({"overlap", 1, R.overlap.data()});
      g.fields.push_back({"force_normal", D, R.force_normal.data()});
      g.fields.push_back({"force_tangential", D, R.force_tangential.data()});
      f->groups.push_back(std::move(g));
    }
    if (nw > 0) {
      std::vector<double> wf, wt;
      for (std::size_t w = 0; w < nw; ++w) {
        for (int k = 0; k < D; ++k) wf.push_back(m.wall_force[w](k));
        for (int k = 0; k < kAngDim<D>; ++k) wt.push_back(m.wall_torque[w](k));
      }
      f->globals.emplace_back("wall_force", std::move(wf));
      f->globals.emplace_back("wall_torque", std::move(wt));
    }
    if (walls_csv_) write_wall_loads(sim);
  }
  if (series_row) {
    const Totals t = totals(sim);
    if (rank0_ && series_.is_open()) {
      series_ << std::setprecision(17) << sim.time() << "," << sim.step_count() << "," << t.grains << ","
              << t.ke_trans << "," << t.ke_rot << "," << m.elastic << "," << t.potential;
      if (energy_) {
        const Real e = t.ke_trans + t.ke_rot + m.elastic + t.potential;
        series_ << "," << wall_work_ << "," << dissipated_ << "," << (e + dissipated_ - wall_work_ - e0_);
      }
      const Real z = t.grains > 0 ? 2.0 * static_cast<Real>(m.pair_contacts) / static_cast<Real>(t.grains) : 0.0;
      series_ << "," << m.pair_contacts + m.wall_contacts << "," << m.wall_contacts << "," << z << ","
              << m.max_overlap_shells;
      if (req_.stress_region) {
        series_ << "," << m.region_grains;
        for (int r = 0; r < D; ++r)
          for (int k = 0; k < D; ++k) series_ << "," << m.region_stress(r, k);
      }
      series_ << "\n";
      series_.flush();
    }
  }
}

template <int D>
void RunMeasures<D>::write_wall_loads(Simulation<D>& sim) {
  // The impulses since the last row (every rank's ExactSums, reduced: exact), over the time.
  auto& imp = sim.wall_impulses();
  std::vector<long long> buf;
  for (const auto& e : imp) e.append_to(buf);
  sim.domain().sum_all(buf);
  for (auto& e : imp) e.clear();
  const Real dt = sim.time() - row_t_;
  row_t_ = sim.time();
  if (!(dt > 0) || !rank0_) return;
  constexpr int kw = D + kAngDim<D>;
  walls_ << std::setprecision(17);
  for (std::size_t w = 0; w < sim.walls().size(); ++w) {
    walls_ << sim.time() << "," << sim.step_count() << "," << w << "," << sim.walls()[w].name;
    for (int k = 0; k < kw; ++k) walls_ << "," << ExactSum::from(buf.data() + (w * kw + k) * ExactSum::kSlots).value() / dt;
    walls_ << "\n";
  }
  walls_.flush();
}

template <int D>
std::string RunMeasures<D>::describe() const {
  std::ostringstream o;
  if (series_stride_ != 0) o << "series.csv";
  if (walls_csv_) o << (o.tellp() > 0 ? ", " : "") << "walls.csv";
  return o.str();
}

template class RunMeasures<2>;
template class RunMeasures<3>;

}  // namespace granula::sim::detail
