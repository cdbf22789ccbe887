#include "granula/diagnostics/measure.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "granula/core/exact_sum.hpp"
#include "granula/geometry/wall_centre.hpp"

namespace granula::diagnostics {

namespace {

/// One side of a contact in a grain's sums: the grain, its partner's key (an id, or -1 - a
/// wall's index), the contact, and the sign of the force on this grain.
struct Side {
  std::uint32_t grain;
  Id key;
  std::uint32_t c;
  bool b_side;
};

}  // namespace

template <int D>
Measurer<D>::Measurer(const particles::Store<D>& s, const std::vector<geometry::Wall<D>>& walls,
                      const std::vector<particles::Material>& materials, Real disk_thickness, Real t,
                      const MeasureRequest<D>& req)
    : s_(s), walls_(walls), materials_(materials), disk_thickness_(disk_thickness), req_(req) {
  const std::size_t nw = walls.size();
  per_grain_ = req.grain_fields || req.stress_region;
  wf_.resize(nw * D);
  wt_.resize(nw * kAngDim<D>);
  woff_.resize(nw);
  for (std::size_t w = 0; w < nw; ++w) woff_[w] = walls[w].motion.offset(t);
  // Floors' pressure maps: each cut into floor_cells along u (3D: and along v).
  const int nc = req.floor_cells;
  fp_.resize(nw);
  for (std::size_t w = 0; w < nw; ++w) {
    if (nc <= 0 || walls[w].kind != geometry::Wall<D>::Kind::Floor) continue;
    fp_[w].resize(D == 2 ? static_cast<std::size_t>(nc) : static_cast<std::size_t>(nc) * static_cast<std::size_t>(nc));
  }
  if constexpr (D == 3) {
    for (const auto& wl : walls) meshes_ = meshes_ || wl.kind == geometry::Wall<D>::Kind::Mesh;
    meshes_ = meshes_ && req.mesh_pressure;
    if (meshes_) {
      pose_.resize(nw);
      for (std::size_t w = 0; w < nw; ++w)
        if (walls[w].kind == geometry::Wall<D>::Kind::Mesh) pose_[w] = walls[w].motion.pose(t);
    }
  }
}

template <int D>
template <class C>
Vec<D> Measurer<D>::contact_point(const C& o) const {
  // A pair: the middle of the overlap, x_a + (r_a - delta / 2) n; a wall: its surface.
  const Real ra = s_.radius[o.a];
  return s_.x[o.a] + (o.b >= 0 ? ra - 0.5 * o.delta : ra - o.delta) * o.n;
}

template <int D>
Real Measurer<D>::shell(std::size_t i) const {
  const auto mat = static_cast<std::size_t>(s_.material[i]);
  return (mat < materials_.size() ? materials_[mat].shell : Real(0.01)) * s_.radius[i];
}

template <int D>
void Measurer<D>::add(std::span<const contact::ObservedContact<D>> block) {
  const auto& s = s_;
  const std::size_t n = s.n_owned;
  auto owned = [&](std::int64_t k) { return k >= 0 && static_cast<std::size_t>(k) < n; };
  // The run's totals: each contact once (a pair on the rank owning its lower id).
  for (const auto& o : block) {
    if (per_grain_ && (owned(o.a) || owned(o.b)))
      grain_contacts_.push_back({o.a, o.b, o.n, o.delta, o.force, o.moment, o.couple});
    if (!owned(o.a)) continue;
    const Vec<D> p = contact_point(o);
    el_.add(o.energy);
    const Vec<D> nonelastic = o.force + o.elastic * o.n;
    diss_.add(-nonelastic.dot(o.slip));
    Real sh = shell(o.a);
    if (o.b >= 0) {
      ++npair_;
      sh = std::min(sh, shell(static_cast<std::size_t>(o.b)));
    } else {
      ++nwall_;
      const auto w = static_cast<std::size_t>(-1 - o.b);
      wpow_.add(o.force.dot(o.wall_velocity));
      const Vec<D> fw = -o.force;  // on the wall
      // (and the rolling resistance's couple: -couple on the wall)
      const Ang<D> tw = cross<D>(Vec<D>(p - geometry::wall_centre(walls_[w], woff_[w])), fw) - o.couple;
      for (int c = 0; c < D; ++c) wf_[w * D + c].add(fw(c));
      for (int c = 0; c < kAngDim<D>; ++c) wt_[w * kAngDim<D> + c].add(tw(c));
      // A floor's pressure map: the normal force on the wall, binned by where the contact
      // point falls on the sheet (centre c, half-edges u, v).
      if (!fp_[w].empty()) {
        const int nc = req_.floor_cells;
        const auto& wl = walls_[w];
        const Vec<D> rel = p - (wl.p + woff_[w]);
        auto cell = [&](const Vec<D>& half) {
          const Real l2 = half.squaredNorm();
          const Real frac = l2 > 0 ? rel.dot(half) / l2 : 0;  // -1 .. 1 across the sheet
          return std::clamp(static_cast<int>(std::floor((frac + 1) * 0.5 * nc)), 0, nc - 1);
        };
        int k = cell(wl.u);
        if constexpr (D == 3) k = k * nc + cell(wl.v);
        fp_[w][static_cast<std::size_t>(k)].add(-o.force.dot(o.n));  // (the push on the wall along n)
      }
      // A mesh's pressure map: the row (wall, triangle nearest the contact point in the mesh's
      // rest frame, grain id, normal load).
      if constexpr (D == 3) {
        if (meshes_ && walls_[w].kind == geometry::Wall<D>::Kind::Mesh) {
          const geometry::TriMesh& mesh = *walls_[w].mesh;
          const Vec<D> q = pose_[w].to_rest(p);
          mesh.near(q, s.radius[o.a], cand_);
          Real best = std::numeric_limits<Real>::infinity();
          std::uint32_t tri = 0;
          for (const std::uint32_t k : cand_) {  // (sorted: the lowest index wins a tie)
            geometry::Feature f;
            const Real d = (mesh.closest(k, q, f) - q).squaredNorm();
            if (d < best) {
              best = d;
              tri = k;
            }
          }
          if (!cand_.empty())
            mesh_rows_.insert(mesh_rows_.end(), {static_cast<double>(w), static_cast<double>(tri),
                                                 static_cast<double>(s.id[o.a]), -o.force.dot(o.n)});
        }
      }
    }
    if (sh > 0) max_shells_ = std::max(max_shells_, o.delta / sh);
    if (req_.contacts) {
      auto& R = m_.rows;
      R.i.push_back(s.id[o.a]);
      R.j.push_back(o.b >= 0 ? s.id[static_cast<std::size_t>(o.b)] : o.b);
      const Vec<D> fn = o.force.dot(o.n) * o.n;
      const Vec<D> ft = o.force - fn;
      for (int c = 0; c < D; ++c) {
        R.point.push_back(p(c));
        R.normal.push_back(o.n(c));
        R.force_normal.push_back(fn(c));
        R.force_tangential.push_back(ft(c));
      }
      R.overlap.push_back(o.delta);
      const Vec<D> e = o.b >= 0 ? s.x[static_cast<std::size_t>(o.b)] : p;
      for (int c = 0; c < D; ++c) R.segment.push_back(s.x[o.a](c));
      for (int c = 0; c < D; ++c) R.segment.push_back(e(c));
      R.normal_force.push_back(fn.norm());
      const Real lim = o.mu * o.elastic;
      R.sliding.push_back(lim > 0 && ft.norm() >= lim * (1 - 1e-9) ? 1 : 0);
    }
  }
}

/// Per owned grain: the sums of its contacts, sorted by partner (then by normal, for two
/// contacts with one wall): its force, torque and contact count into m, and its stress (the
/// returned D x D rows, over its volume; a disk's: its thickness, as its mass).
template <int D>
std::vector<double> Measurer<D>::grain_sums(Measures<D>& m) {
  const auto& s = s_;
  const std::size_t n = s.n_owned;
  auto owned = [&](std::int64_t k) { return k >= 0 && static_cast<std::size_t>(k) < n; };
  std::vector<double> stress;
  const auto& gc = grain_contacts_;
  std::vector<Side> sides;
  sides.reserve(2 * gc.size());
  for (std::uint32_t c = 0; c < gc.size(); ++c) {
    const auto& o = gc[c];
    if (owned(o.a)) sides.push_back({o.a, o.b >= 0 ? s.id[static_cast<std::size_t>(o.b)] : o.b, c, false});
    if (owned(o.b)) sides.push_back({static_cast<std::uint32_t>(o.b), s.id[o.a], c, true});
  }
  std::sort(sides.begin(), sides.end(), [&](const Side& x, const Side& y) {
    if (x.grain != y.grain) return x.grain < y.grain;
    if (x.key != y.key) return x.key < y.key;
    const Vec<D>& nx = gc[x.c].n;
    const Vec<D>& ny = gc[y.c].n;
    for (int k = 0; k < D; ++k)
      if (nx(k) != ny(k)) return nx(k) < ny(k);
    return false;
  });
  m.force.assign(n, Vec<D>::Zero());
  m.torque.assign(n, Ang<D>::Zero());
  m.contact_count.assign(n, 0);
  stress.assign(n * D * D, 0.0);
  for (const Side& sd : sides) {
    const auto& o = gc[sd.c];
    const std::size_t g = sd.grain;
    const Vec<D> f = sd.b_side ? Vec<D>(-o.force) : o.force;
    m.force[g] += f;
    m.torque[g] += s.radius[g] * o.moment + (sd.b_side ? Ang<D>(-o.couple) : o.couple);
    ++m.contact_count[g];
    const Vec<D> arm = contact_point(o) - s.x[g];
    for (int r = 0; r < D; ++r)
      for (int c = 0; c < D; ++c) stress[g * D * D + r * D + c] += arm(r) * f(c);
  }
  grain_contacts_ = {};
  // Over the grain's volume (a disk's: its thickness, as its mass).
  for (std::size_t g = 0; g < n; ++g) {
    const Real v = grain_volume(D, s.radius[g], disk_thickness_);
    for (int k = 0; k < D * D; ++k) stress[g * D * D + k] /= v;
  }
  return stress;
}

/// Meshes' pressure maps: the rows gathered from every rank and summed in their order (wall,
/// triangle, grain id, load): the same bits on any rank count.
template <int D>
void Measurer<D>::mesh_pressure_maps(Measures<D>& m, const parallel::Domain<D>& domain) {
  const auto& walls = walls_;
  const std::size_t nw = walls.size();
  m.mesh_pressure.assign(nw, {});
  if constexpr (D == 3) {
    if (meshes_) {
      const std::vector<double> all = domain.gather_all(mesh_rows_);
      std::vector<std::size_t> order(all.size() / 4);
      for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
      std::sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) {
        return std::lexicographical_compare(all.begin() + 4 * x, all.begin() + 4 * x + 4, all.begin() + 4 * y,
                                            all.begin() + 4 * y + 4);
      });
      for (std::size_t w = 0; w < nw; ++w)
        if (walls[w].kind == geometry::Wall<D>::Kind::Mesh) m.mesh_pressure[w].assign(walls[w].mesh->size(), 0.0);
      for (const std::size_t k : order)
        m.mesh_pressure[static_cast<std::size_t>(all[4 * k])][static_cast<std::size_t>(all[4 * k + 1])] +=
            all[4 * k + 3];
      for (std::size_t w = 0; w < nw; ++w) {
        if (m.mesh_pressure[w].empty()) continue;
        const geometry::TriMesh& mesh = *walls[w].mesh;
        for (std::size_t k = 0; k < mesh.size(); ++k) {
          const auto& tr = mesh.triangles()[k];
          const auto& v = mesh.vertices();
          m.mesh_pressure[w][k] /= 0.5 * (v[tr[1]] - v[tr[0]]).cross(v[tr[2]] - v[tr[0]]).norm();
        }
      }
    }
  }
}

template <int D>
Measures<D> Measurer<D>::finish(const parallel::Domain<D>& domain) {
  Measures<D> m = std::move(m_);
  const auto& s = s_;
  const auto& walls = walls_;
  const auto& req = req_;
  const std::size_t n = s.n_owned;
  const std::size_t nw = walls.size();

  std::vector<double> stress = per_grain_ ? grain_sums(m) : std::vector<double>();

  // The bulk stress of a box: the grains' virials (centres inside it) over its volume.
  std::vector<ExactSum> rs(D * D);
  long long rg = 0;
  Real rvol = 1;
  for (int c = 0; c < D; ++c) rvol *= req.hi(c) - req.lo(c);
  if (req.stress_region) {
    for (std::size_t g = 0; g < n; ++g) {
      bool in = true;
      for (int c = 0; c < D; ++c) in = in && s.x[g](c) >= req.lo(c) && s.x[g](c) < req.hi(c);
      if (!in) continue;
      ++rg;
      const Real v = grain_volume(D, s.radius[g], disk_thickness_);
      for (int k = 0; k < D * D; ++k) rs[k].add(stress[g * D * D + k] * v);
    }
  }
  if (req.grain_fields) m.stress = std::move(stress);

  // One reduction: every ExactSum's bins and the counts.
  std::vector<long long> buf;
  auto pack = [&](const ExactSum& e) { e.append_to(buf); };
  for (const auto& e : wf_) pack(e);
  for (const auto& e : wt_) pack(e);
  pack(el_);
  pack(diss_);
  pack(wpow_);
  for (const auto& e : rs) pack(e);
  for (const auto& f : fp_)
    for (const auto& e : f) pack(e);
  buf.push_back(npair_);
  buf.push_back(nwall_);
  buf.push_back(rg);
  domain.sum_all(buf);
  std::size_t at = 0;
  auto unpack = [&]() {
    const Real v = ExactSum::from(buf.data() + at).value();
    at += ExactSum::kSlots;
    return v;
  };
  m.wall_force.assign(nw, Vec<D>::Zero());
  m.wall_torque.assign(nw, Ang<D>::Zero());
  for (std::size_t w = 0; w < nw; ++w)
    for (int c = 0; c < D; ++c) m.wall_force[w](c) = unpack();
  for (std::size_t w = 0; w < nw; ++w)
    for (int c = 0; c < kAngDim<D>; ++c) m.wall_torque[w](c) = unpack();
  m.elastic = unpack();
  m.dissipation = unpack();
  m.wall_power = unpack();
  for (int r = 0; r < D; ++r)
    for (int c = 0; c < D; ++c) m.region_stress(r, c) = unpack() / rvol;
  const int nc = req.floor_cells;
  m.floor_pressure.assign(nw, {});
  for (std::size_t w = 0; w < nw; ++w) {
    if (fp_[w].empty()) continue;
    // A cell's size: 2D its length, 3D its area (the sheet's 2|u| x 2|v| over the cells).
    Real size = 2 * walls[w].u.norm() / nc;
    if constexpr (D == 3) size *= 2 * walls[w].v.norm() / nc;
    for (std::size_t k = 0; k < fp_[w].size(); ++k) m.floor_pressure[w].push_back(unpack() / size);
  }
  m.pair_contacts = buf[at++];
  m.wall_contacts = buf[at++];
  m.region_grains = buf[at++];

  mesh_pressure_maps(m, domain);  // (collective)
  m.max_overlap_shells = domain.max_all(max_shells_);
  return m;
}

template <int D>
Measures<D> measure(const std::vector<contact::ObservedContact<D>>& obs, const particles::Store<D>& s,
                    const std::vector<geometry::Wall<D>>& walls, const std::vector<particles::Material>& materials,
                    Real disk_thickness, Real t, const parallel::Domain<D>& domain, const MeasureRequest<D>& req) {
  Measurer<D> ms(s, walls, materials, disk_thickness, t, req);
  ms.add(obs);
  return ms.finish(domain);
}

template class Measurer<2>;
template class Measurer<3>;
template Measures<2> measure<2>(const std::vector<contact::ObservedContact<2>>&, const particles::Store<2>&,
                                const std::vector<geometry::Wall<2>>&, const std::vector<particles::Material>&, Real,
                                Real, const parallel::Domain<2>&, const MeasureRequest<2>&);
template Measures<3> measure<3>(const std::vector<contact::ObservedContact<3>>&, const particles::Store<3>&,
                                const std::vector<geometry::Wall<3>>&, const std::vector<particles::Material>&, Real,
                                Real, const parallel::Domain<3>&, const MeasureRequest<3>&);

}  // namespace granula::diagnostics
