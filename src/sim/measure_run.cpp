#include "measure_run.hpp"

#include <fcntl.h>
#include <mpi.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <tuple>
#include <utility>

#include "granula/core/error.hpp"
#include "granula/core/exact_sum.hpp"
#include "granula/parallel/comm_counts.hpp"

namespace granula::sim::detail {

namespace {

const char* axis(int k) { return k == 0 ? "x" : k == 1 ? "y" : "z"; }

}  // namespace

template <int D>
RunMeasures<D>::RunMeasures(const io::CaseConfig& c, Simulation<D>& sim, const std::string& dir, bool rank0,
                            long long restart_step, bool frame_at_restart, MPI_Comm comm)
    : c_(c), rank0_(rank0), dir_(dir), comm_(comm) {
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
  req_.floor_cells = o.floor_cells;
  if constexpr (D == 3) {
    for (std::size_t w = 0; o.meshes && w < sim.walls().size(); ++w) {
      const auto& wl = sim.walls()[w];
      if (wl.kind != geometry::Wall<D>::Kind::Mesh) continue;
      MeshOut mo;
      mo.wall = w;
      for (const char ch : wl.name.empty() ? "mesh_" + std::to_string(w) : wl.name)  // (XML-escaped)
        mo.name += ch == '&'   ? "&amp;"
                   : ch == '<' ? "&lt;"
                   : ch == '>' ? "&gt;"
                   : ch == '"' ? "&quot;"
                               : std::string(1, ch);
      if (rank0) {
        for (const auto& t : wl.mesh->triangles())
          for (const std::uint32_t v : t) mo.triangles.push_back(static_cast<std::int64_t>(v));
        mo.vertices.resize(3 * wl.mesh->vertices().size());
      }
      meshes_.push_back(std::move(mo));
    }
    req_.mesh_pressure = !meshes_.empty();
  }
  if (!meshes_.empty() && restart_step < 0) agreed([&] { append_xdmf("meshes", "", true, meshes_tail_); });
  for (int k = 0; k < D && o.stress_region; ++k) {
    req_.lo(k) = o.region_lo[static_cast<std::size_t>(k)];
    req_.hi(k) = o.region_hi[static_cast<std::size_t>(k)];
  }
  // Series rows: by default at every frame (the first, the last, and those between: also with
  // every = 0, and at an end off the frame grid, so that walls.csv's rows pair with them);
  // series_every > 0: at the steps nearest its multiples (on_step_grid; rk2_adaptive: at the
  // frames); 0: none.
  const double every = o.series_every;
  if (every < 0 || (every > 0 && sim.adaptive())) {
    series_stride_ = -1;  // (runner: at the frames)
  } else if (every > 0) {
    series_stride_ = std::max(1LL, static_cast<long long>(std::llround(every / c.dt)));
    series_every_ = every;
  }
  if (rank0_) {
    if (series_stride_ != 0) {
      std::ostringstream h;
      h << "time,step,grains,mass,ke_trans,ke_rot,elastic,potential";
      if (energy_) h << ",wall_work,dissipated,balance";
      h << ",contacts,wall_contacts,coordination,max_overlap_shells";
      if (o.stress_region) {
        h << ",region_grains";
        for (int r = 0; r < D; ++r)
          for (int k = 0; k < D; ++k) h << ",stress_" << axis(r) << axis(k);
      }
      // (rows on their own grid: kept at the checkpoint's step; at the frames: with its frame)
      open_csv(series_, dir + "/series.csv", h.str(), restart_step, series_stride_ > 0 || frame_at_restart);
    }
    if (walls_csv_) {
      std::ostringstream h;
      h << "time,step,wall,name";
      for (int k = 0; k < D; ++k) h << ",f" << axis(k);
      if constexpr (D == 2)
        h << ",tz";
      else
        h << ",tx,ty,tz";
      open_csv(walls_, dir + "/walls.csv", h.str(), restart_step, frame_at_restart);
    }
  }
}

template <int D>
void RunMeasures<D>::open_csv(std::ofstream& out, const std::string& path, const std::string& header,
                              long long restart_step, bool keep_at) {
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
      long long step = 0;
      try {
        step = std::stoll(line.substr(a + 1, b - a - 1));
      } catch (const std::exception&) {
        continue;  // (a row cut short by a kill: dropped, and written again)
      }
      if (step < restart_step || (keep_at && step == restart_step)) kept.push_back(line);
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
  ExactSum kt, kr, pot, visc, mass;
  auto eta_of = [&](int m) { return m >= 0 && static_cast<std::size_t>(m) < mats.size() ? mats[m].viscosity : 0.0; };
  const auto* cl = sim.clumps();
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (cl && s.clump[i] >= 0) continue;                     // with its body
    if (s.flags[i] & particles::Store<D>::kFixed) continue;  // infinitely heavy: no energy, no mass
    const Real m = 1 / s.inv_mass[i];
    const Real v2 = s.v[i].squaredNorm();
    const Real jw2 = s.w[i].squaredNorm() / s.inv_inertia[i];
    kt.add(0.5 * m * v2);
    kr.add(0.5 * jw2);
    mass.add(m);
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
      mass.add(tp.mass);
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
  mass.append_to(buf);
  buf.push_back(static_cast<long long>(s.n_owned));
  sim.domain().sum_all(buf);
  Totals t;
  t.ke_trans = ExactSum::from(buf.data()).value();
  t.ke_rot = ExactSum::from(buf.data() + ExactSum::kSlots).value();
  t.potential = ExactSum::from(buf.data() + 2 * ExactSum::kSlots).value();
  t.viscous = ExactSum::from(buf.data() + 3 * ExactSum::kSlots).value();
  t.mass = ExactSum::from(buf.data() + 4 * ExactSum::kSlots).value();
  t.grains = buf[5 * ExactSum::kSlots];
  return t;
}

template <int D>
void RunMeasures<D>::integrate_powers(Simulation<D>& sim) {
  // This state's powers over the window h around it (the dashpot over the part of it in
  // contact: a contact's onset inside the window counts as the step counts it), each term
  // h p once over the ranks (a pair on the rank owning its lower id), into order-free sums: the
  // integrals are the trapezoidal rule on these windowed powers, sum_n h P_n less half of the
  // first and of the last state's.
  const Real h = sim.adaptive() ? sim.last_dt() : sim.dt();
  const auto& s = sim.store();
  ExactSum d, w;
  constexpr std::uint8_t kFixed = particles::Store<D>::kFixed;
  auto powers = [&](std::span<const contact::ObservedContact<D>> block) {
    for (const auto& o : block) {
      if (o.a >= s.n_owned) continue;  // (read here: the observation may initialize the run)
      d.add(-h * (o.force + o.elastic * o.n).dot(o.slip));
      if (o.b < 0) {
        w.add(h * o.force.dot(o.wall_velocity));
      } else if ((s.flags[o.a] | s.flags[static_cast<std::size_t>(o.b)]) & kFixed) {
        // A fixed grain works as a wall does: the force on the free grain times the velocity of
        // the fixed grain's contact point (a's at x_a + r_a n, b's at x_b - r_b n).
        const bool a_fixed = s.flags[o.a] & kFixed;
        const std::size_t k = a_fixed ? o.a : static_cast<std::size_t>(o.b);
        const Vec<D> r = (a_fixed ? s.radius[k] : -s.radius[k]) * o.n;
        Vec<D> vp = s.v[k];
        if constexpr (D == 2)
          vp += Vec<D>(-s.w[k](0) * r(1), s.w[k](0) * r(0));
        else
          vp += s.w[k].cross(r);
        w.add(h * (a_fixed ? -o.force : o.force).dot(vp));
      }
    }
  };
  sim.observe_contacts(powers, h);
  const std::size_t n = s.n_owned;
  // The viscosity's: eta (m v^2 + J w^2) (a clump's body with its own mass and momentum).
  const auto& mats = sim.materials();
  const auto* cl = sim.clumps();
  for (std::size_t i = 0; i < n; ++i) {
    if ((cl && s.clump[i] >= 0) || (s.flags[i] & kFixed)) continue;
    const Real eta = mats[static_cast<std::size_t>(s.material[i])].viscosity;
    if (eta > 0) d.add(h * eta * (s.v[i].squaredNorm() / s.inv_mass[i] + s.w[i].squaredNorm() / s.inv_inertia[i]));
  }
  if (cl) {
    const auto& b = cl->bodies;
    for (std::size_t k = 0; k < b.size(); ++k) {
      const auto& tp = cl->templates[static_cast<std::size_t>(b.tmpl[k])];
      const Real eta = mats[static_cast<std::size_t>(tp.material)].viscosity;
      if (eta > 0) d.add(h * eta * (tp.mass * b.v[k].squaredNorm() + b.w[k].dot(cl->angular_momentum(k))));
    }
  }
  d_sum_ += d;
  w_sum_ += w;
  if (!started_) {
    started_ = true;
    d_first_ = d;
    w_first_ = w;
  }
  d_last_ = d;
  w_last_ = w;
}

template <int D>
std::pair<Real, Real> RunMeasures<D>::integrals(const Simulation<D>& sim) const {
  std::vector<long long> buf;
  for (const ExactSum* e : {&d_sum_, &d_first_, &d_last_, &w_sum_, &w_first_, &w_last_}) e->append_to(buf);
  sim.domain().sum_all(buf);
  auto at = [&](int k) { return ExactSum::from(buf.data() + k * ExactSum::kSlots); };
  ExactSum dis = at(0), wall = at(3);
  // Less half of the first and of the last state's terms (halving is exact).
  dis += at(1).scaled_half_negated();
  dis += at(2).scaled_half_negated();
  wall += at(4).scaled_half_negated();
  wall += at(5).scaled_half_negated();
  return {dis.value(), wall.value()};
}

template <int D>
void RunMeasures<D>::sample(Simulation<D>& sim, io::Frame* f, bool series_row, int frame_index) {
  const bool contacts = f && contacts_every_ > 0 && frames_ % contacts_every_ == 0;
  if (f) ++frames_;
  if (!f && !series_row) return;
  diagnostics::MeasureRequest<D> req = req_;
  req.grain_fields = f && grain_fields_;
  req.contacts = contacts;
  req.stress_region = series_row && req_.stress_region;
  req.floor_cells = f ? req_.floor_cells : 0;
  {
    diagnostics::Measurer<D> ms(sim.store(), sim.walls(), sim.materials(), sim.options().disk_thickness, sim.time(),
                                req);
    sim.observe_contacts([&](std::span<const contact::ObservedContact<D>> block) { ms.add(block); });
    last_ = ms.finish(sim.domain());
  }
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
      io::FrameGroup g{"contacts", R.size(), {{"i", R.i.data()}, {"j", R.j.data()}, {"sliding", R.sliding.data()}}, {}};
      g.fields.push_back({"point", D, R.point.data()});
      g.fields.push_back({"normal", D, R.normal.data()});
      g.fields.push_back({"overlap", 1, R.overlap.data()});
      g.fields.push_back({"force_normal", D, R.force_normal.data()});
      g.fields.push_back({"force_tangential", D, R.force_tangential.data()});
      // Force chains in ParaView (DIR/contacts.xdmf): each row a line between its ends, points
      // 2 k and 2 k + 1 of the group contact_ends, numbered over all ranks.
      long long offset = 0, rows = static_cast<long long>(R.size()), total = 0;
      MPI_Exscan(&rows, &offset, 1, MPI_LONG_LONG, MPI_SUM, comm_);
      if (sim.domain().rank() == 0) offset = 0;
      MPI_Allreduce(&rows, &total, 1, MPI_LONG_LONG, MPI_SUM, comm_);
      parallel::count_reduction(sizeof rows);
      parallel::count_reduction(sizeof rows);
      connectivity_.resize(2 * R.size());
      for (std::size_t k = 0; k < 2 * R.size(); ++k) connectivity_[k] = 2 * offset + static_cast<long long>(k);
      g.int_fields.push_back({"connectivity", connectivity_.data(), 2});
      g.fields.push_back({"normal_force", 1, R.normal_force.data()});
      f->groups.push_back(std::move(g));
      io::FrameGroup ends{"contact_ends", 2 * R.size(), {}, {}};  // (the segments' ends, 2 a contact)
      ends.fields.push_back({"position", D, R.segment.data()});
      f->groups.push_back(std::move(ends));
      agreed([&] { write_contacts_xdmf(frame_index, sim.time(), total); });
    }
    if (nw > 0) {
      std::vector<double> wf, wt;
      for (std::size_t w = 0; w < nw; ++w) {
        for (int k = 0; k < D; ++k) wf.push_back(m.wall_force[w](k));
        for (int k = 0; k < kAngDim<D>; ++k) wt.push_back(m.wall_torque[w](k));
      }
      f->globals.emplace_back("wall_force", std::move(wf));
      f->globals.emplace_back("wall_torque", std::move(wt));
      for (std::size_t w = 0; w < nw; ++w)
        if (!m.floor_pressure[w].empty())
          f->globals.emplace_back("floor_pressure_" + std::to_string(w), m.floor_pressure[w]);
    }
    if (!meshes_.empty()) {
      for (MeshOut& mo : meshes_) {
        const auto& wl = sim.walls()[mo.wall];
        const std::string name = "mesh_" + std::to_string(mo.wall);
        if constexpr (D == 3) {
          if (rank0_) {
            const geometry::Pose<D> pose = wl.motion.pose(sim.time());
            const auto& v = wl.mesh->vertices();
            for (std::size_t k = 0; k < v.size(); ++k) {
              const Vec<D> x = pose.from_rest(v[k]);
              for (int c = 0; c < 3; ++c) mo.vertices[3 * k + static_cast<std::size_t>(c)] = x(c);
            }
            mo.pressure = m.mesh_pressure[mo.wall];
          }
        }
        const std::size_t nt = rank0_ ? mo.triangles.size() / 3 : 0, nv = rank0_ ? mo.vertices.size() / 3 : 0;
        io::FrameGroup g{name, nt, {{"triangles", mo.triangles.data(), 3}}, {{"pressure", 1, mo.pressure.data()}}};
        f->groups.push_back(std::move(g));
        io::FrameGroup gv{name + "_vertices", nv, {}, {{"position", 3, mo.vertices.data()}}};
        f->groups.push_back(std::move(gv));
      }
      agreed([&] { append_xdmf("meshes", mesh_grids(frame_index, sim.time()), false, meshes_tail_); });
    }
    if (walls_csv_) write_wall_loads(sim, f->off_grid);
  }
  if (series_row) {
    const Totals t = totals(sim);
    Real dissipated = 0, wall = 0;
    if (energy_) std::tie(dissipated, wall) = integrals(sim);  // (collective)
    if (rank0_ && series_.is_open()) {
      series_ << std::setprecision(17) << sim.time() << "," << sim.step_count() << "," << t.grains << "," << t.mass
              << "," << t.ke_trans << "," << t.ke_rot << "," << m.elastic << "," << t.potential;
      if (energy_) {
        const Real e = t.ke_trans + t.ke_rot + m.elastic + t.potential;
        if (!have_e0_) {
          e0_ = e;
          have_e0_ = true;
        }
        series_ << "," << wall << "," << dissipated << "," << (e + dissipated - wall - e0_);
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
void RunMeasures<D>::write_wall_loads(Simulation<D>& sim, bool off_grid) {
  // The impulses since the last row (every rank's ExactSums, reduced: exact), over the time.
  auto& imp = sim.wall_impulses();
  std::vector<long long> buf;
  for (const auto& e : imp) e.append_to(buf);
  sim.domain().sum_all(buf);
  const Real dt = sim.time() - row_t_;
  if (!off_grid) {
    for (auto& e : imp) e.clear();
    row_t_ = sim.time();
  }
  if (!(dt > 0) || !rank0_) return;
  constexpr int kw = D + kAngDim<D>;
  walls_ << std::setprecision(17);
  for (std::size_t w = 0; w < sim.walls().size(); ++w) {
    walls_ << sim.time() << "," << sim.step_count() << "," << w << "," << sim.walls()[w].name;
    for (int k = 0; k < kw; ++k)
      walls_ << "," << ExactSum::from(buf.data() + (w * kw + k) * ExactSum::kSlots).value() / dt;
    walls_ << "\n";
  }
  walls_.flush();
}

template <int D>
void RunMeasures<D>::write_contacts_xdmf(int frame, double t, long long rows) {
  // One grid a frame with contacts, in a file of its own (granula.xdmf's grids are the
  // grains): appended in place of the closing tags (the first written whole through
  // contacts.xdmf.tmp), so a frame's cost does not grow with the frames before.
  char name[16];
  std::snprintf(name, sizeof name, "%06d", frame);
  const std::string ref = std::string("granula.h5:/frames/") + name + "/";
  const std::string m = std::to_string(rows), m2 = std::to_string(2 * rows), d = std::to_string(D);
  auto item = [&](const std::string& dims, const char* type, const std::string& ds) {
    return "          <DataItem Dimensions=\"" + dims + "\" NumberType=\"" + type +
           "\" Precision=\"8\" Format=\"HDF\">" + ref + ds + "</DataItem>\n";
  };
  std::ostringstream g;
  g << std::setprecision(17);
  g << "      <Grid Name=\"contacts_" << name << "\" GridType=\"Uniform\">\n        <Time Value=\"" << t
    << "\"/>\n        <Topology TopologyType=\"Polyline\" NumberOfElements=\"" << m << "\" NodesPerElement=\"2\">\n"
    << item(m + " 2", "Int", "contacts/connectivity") << "        </Topology>\n        <Geometry GeometryType=\""
    << (D == 3 ? "XYZ" : "XY") << "\">\n"
    << item(m2 + " " + d, "Float", "contact_ends/position") << "        </Geometry>\n";
  for (const char* a : {"normal_force", "overlap"})
    g << "        <Attribute Name=\"" << a << "\" AttributeType=\"Scalar\" Center=\"Cell\">\n"
      << item(m, "Float", std::string("contacts/") + a) << "        </Attribute>\n";
  g << "        <Attribute Name=\"force_tangential\" AttributeType=\"Vector\" Center=\"Cell\">\n"
    << item(m + " " + d, "Float", "contacts/force_tangential") << "        </Attribute>\n      </Grid>\n";
  // (ParaView's reader refuses an empty grid: a frame without contacts adds none.)
  append_xdmf("contacts", rows > 0 ? g.str() : std::string(), false, contacts_tail_);
}

template <int D>
std::string RunMeasures<D>::mesh_grids(int frame, double t) const {
  // One spatial collection a frame: a triangle grid a mesh wall, its cell data the pressure.
  char name[16];
  std::snprintf(name, sizeof name, "%06d", frame);
  const std::string ref = std::string("granula.h5:/frames/") + name + "/";
  std::ostringstream g;
  g << std::setprecision(17);
  g << "      <Grid Name=\"meshes_" << name << "\" GridType=\"Collection\" CollectionType=\"Spatial\">\n"
    << "        <Time Value=\"" << t << "\"/>\n";
  for (const MeshOut& mo : meshes_) {
    const std::string grp = ref + "mesh_" + std::to_string(mo.wall);
    const std::string nt = std::to_string(mo.triangles.size() / 3), nv = std::to_string(mo.vertices.size() / 3);
    g << "        <Grid Name=\"" << mo.name << "\" GridType=\"Uniform\">\n"
      << "          <Topology TopologyType=\"Triangle\" NumberOfElements=\"" << nt << "\">\n"
      << "            <DataItem Dimensions=\"" << nt << " 3\" NumberType=\"Int\" Precision=\"8\" Format=\"HDF\">" << grp
      << "/triangles</DataItem>\n          </Topology>\n          <Geometry GeometryType=\"XYZ\">\n"
      << "            <DataItem Dimensions=\"" << nv << " 3\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">"
      << grp << "_vertices/position</DataItem>\n          </Geometry>\n"
      << "          <Attribute Name=\"pressure\" AttributeType=\"Scalar\" Center=\"Cell\">\n"
      << "            <DataItem Dimensions=\"" << nt << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << grp
      << "/pressure</DataItem>\n          </Attribute>\n        </Grid>\n";
  }
  g << "      </Grid>\n";
  return g.str();
}

template <int D>
void RunMeasures<D>::append_xdmf(const std::string& name, const std::string& grids, bool fresh, long long& tail_at) {
  static const std::string tail = "    </Grid>\n  </Domain>\n</Xdmf>\n";
  const std::string path = dir_ + "/" + name + ".xdmf";
  if (fresh || tail_at < 0) {
    // Written whole to NAME.xdmf.tmp, then renamed over it.
    const std::string head = "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n    <Grid Name=\"" + name +
                             "\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    const std::string tmp = path + ".tmp";
    std::error_code ec;
    {
      std::ofstream out(tmp, std::ios::trunc);
      out << head << grids << tail;
      out.close();  // (a full disk shows at the flush: checked after it)
      if (!out) {
        std::filesystem::remove(tmp, ec);
        throw RunError("cannot write " + tmp);
      }
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec) throw RunError("cannot rename " + tmp + ": " + ec.message());
    tail_at = static_cast<long long>(head.size() + grids.size());
    return;
  }
  if (grids.empty()) return;
  // In place: the new grids and the closing tags over the old closing tags.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw RunError("cannot open " + path + " for writing: " + std::strerror(errno));
  auto pwrite_all = [fd](const std::string& s, long long at) {
    for (std::size_t done = 0; done < s.size();) {
      const ssize_t n =
          ::pwrite(fd, s.data() + done, s.size() - done, static_cast<off_t>(at) + static_cast<off_t>(done));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return false;
      done += static_cast<std::size_t>(n);
    }
    return true;
  };
  if (!pwrite_all(grids + tail, tail_at)) {
    // (a full disk) The closing tags back where they were and the file cut after them: it
    // lists the grids it listed before.
    const int err = errno;
    const bool kept = pwrite_all(tail, tail_at) && ::ftruncate(fd, static_cast<off_t>(tail_at + tail.size())) == 0;
    ::close(fd);
    throw RunError("cannot write " + path + ": " + std::strerror(err) +
                   (kept ? " (kept as it was)" : " (it could not be restored)"));
  }
  if (::close(fd) != 0) throw RunError("cannot write " + path + ": " + std::strerror(errno));
  tail_at += static_cast<long long>(grids.size());
}

template <int D>
void RunMeasures<D>::keep_frames(const std::vector<double>& times) {
  if (meshes_.empty()) return;
  agreed([&] {
    std::string grids;
    for (std::size_t i = 0; i < times.size(); ++i) grids += mesh_grids(static_cast<int>(i), times[i]);
    append_xdmf("meshes", grids, true, meshes_tail_);
  });
}

template <int D>
void RunMeasures<D>::agreed(const std::function<void()>& write) {
  // Rank 0 writes; its error (a full disk) becomes every rank's, never a rank left waiting.
  std::string err;
  if (rank0_) {
    try {
      write();
    } catch (const std::exception& e) {
      err = e.what();
    }
  }
  unsigned long long n = err.size();
  MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, comm_);
  err.resize(n);
  if (n) MPI_Bcast(err.data(), static_cast<int>(n), MPI_CHAR, 0, comm_);
  parallel::count_reduction(sizeof n);
  if (n) parallel::count_reduction(n);
  if (n) throw RunError(err);
}

template <int D>
std::string RunMeasures<D>::describe() const {
  std::ostringstream o;
  if (series_stride_ != 0) o << "series.csv";
  if (walls_csv_) o << (o.tellp() > 0 ? ", " : "") << "walls.csv";
  if (!meshes_.empty()) o << (o.tellp() > 0 ? ", " : "") << "meshes.xdmf";
  return o.str();
}

template class RunMeasures<2>;
template class RunMeasures<3>;

}  // namespace granula::sim::detail
