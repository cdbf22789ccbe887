#include "granula/sim/exits.hpp"

#include <cmath>
#include <sstream>

#include "granula/core/error.hpp"

namespace granula::sim {
namespace {

/// The floor's frame at time t: origin, unit tangents, upward unit normal.
template <int D>
struct FloorFrame {
  const geometry::Wall<D>* fl = nullptr;
  Vec<D> o = Vec<D>::Zero(), eu = Vec<D>::Zero(), ev = Vec<D>::Zero(), nrm = Vec<D>::Zero();

  FloorFrame(const geometry::Wall<D>* floor, Real t) : fl(floor) {
    if (!fl) return;
    o = fl->p + fl->motion.offset(t);
    eu = fl->u / fl->u.norm();
    if constexpr (D == 2) {
      nrm = Vec<D>(-eu(1), eu(0));
    } else {
      ev = fl->v / fl->v.norm();
      nrm = eu.cross(ev);
    }
    if (nrm(1) < 0) nrm = -nrm;
  }
  /// The hole a point below the floor (rel from the floor's origin) passed through, -1: none.
  int hole_of(const Vec<D>& rel, Real tol) const {
    const Real su = rel.dot(eu), sv = D == 3 ? rel.dot(ev) : 0;
    int hole = -1;
    for (std::size_t h = 0; h < fl->holes.size() && hole < 0; ++h) {
      const auto& hl = fl->holes[h];
      const Vec<D> hc = hl.center - fl->p;
      const Real hu = hc.dot(eu), hv = D == 3 ? hc.dot(ev) : 0;
      bool in;
      if (hl.shape == geometry::Hole<D>::Shape::Circle)
        in = std::hypot(su - hu, sv - hv) < hl.radius + tol;
      else
        in = std::abs(su - hu) < hl.half_u + tol && (D == 2 || std::abs(sv - hv) < hl.half_v + tol);
      if (in) hole = static_cast<int>(h);
    }
    return hole;
  }
};

template <int D>
std::string describe(const particles::Store<D>& s, std::size_t i, Real t, long long step) {
  std::ostringstream m;
  m << "grain " << s.id[i] << " at (";
  for (int d = 0; d < D; ++d) m << (d ? ", " : "") << s.x[i](d);
  m << ") m, velocity (";
  for (int d = 0; d < D; ++d) m << (d ? ", " : "") << s.v[i](d);
  m << ") m/s, step " << step << ", t = " << t << " s";
  return m.str();
}

/// A clump is counted once, when its centre of mass passes below the floor (in a hole widened
/// by its bounding radius), and removed with all its members (unless kept).
template <int D, class Scan>
void scan_clumps(particles::Store<D>& s, clumps::System<D>& clumps, const FloorFrame<D>& ff, bool keep_counted,
                 std::vector<long long>& counts, Real t, long long step, Scan& out) {
  auto& B = clumps.bodies;
  std::vector<char> keep_body(B.size(), 1);
  bool gone = false;
  for (std::size_t b = 0; b < B.size(); ++b) {
    if (B.flags[b] & particles::Store<D>::kCounted) continue;
    const Vec<D> rel = B.x[b] - ff.o;
    if (rel.dot(ff.nrm) >= 0) continue;
    const int hole = ff.hole_of(rel, clumps.templates[B.tmpl[b]].extent);
    if (hole < 0) {
      std::ostringstream m;
      m << "clump " << B.id[b] << " (centre of mass at (";
      for (int d = 0; d < D; ++d) m << (d ? ", " : "") << B.x[b](d);
      m << ") m, step " << step << ", t = " << t << " s): passed through the floor '" << ff.fl->name
        << "' outside its holes (the step is too large or the grains too soft)";
      out.error = m.str();
      break;
    }
    ++counts[hole];
    B.flags[b] |= particles::Store<D>::kCounted;
    for (std::uint32_t k = B.ms[b]; k < B.ms[b + 1]; ++k) {
      const std::uint32_t i = B.mi[k];
      s.flags[i] |= particles::Store<D>::kCounted;
      if (keep_counted) continue;
      if (out.keep.empty()) out.keep.assign(s.n_owned, 1);
      out.keep[i] = 0;
      ++out.removed;
    }
    if (!keep_counted) keep_body[b] = 0, gone = true;
  }
  if (gone) clumps.remove(keep_body);
}

}  // namespace

template <int D>
void Exits<D>::set_rules(const ExitRules<D>& r, const std::vector<geometry::Wall<D>>& walls) {
  if (r.floor >= static_cast<int>(walls.size()) ||
      (r.floor >= 0 && walls[r.floor].kind != geometry::Wall<D>::Kind::Floor))
    throw InputError("the exit floor must be a floor wall");
  rules_ = r;
  counts_.assign(r.floor >= 0 ? walls[r.floor].holes.size() : 0, 0);
}

template <int D>
typename Exits<D>::Scan Exits<D>::scan(particles::Store<D>& s, const std::vector<geometry::Wall<D>>& walls,
                                       clumps::System<D>* clumps, Real t, long long step) {
  const std::size_t n = s.n_owned;
  Scan out;
  const FloorFrame<D> ff(rules_.floor >= 0 ? &walls[rules_.floor] : nullptr, t);
  const geometry::Wall<D>* fl = ff.fl;
  // The common step: no grain's centre below the floor's plane and none outside the box. One
  // pass without branches decides it (the same tests as below), and the loop below runs only
  // when it finds one (or when counted grains are kept below the floor).
  bool any = false;
  const Vec<D> lo = rules_.lo, hi = rules_.hi;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec<D>& x = s.x[i];
    bool hit = fl && (x - ff.o).dot(ff.nrm) < 0;
    if (rules_.box)
      for (int d = 0; d < D; ++d) hit |= (x(d) < lo(d)) | (x(d) > hi(d));
    any |= hit;
  }
  for (std::size_t i = 0; i < n && out.error.empty() && any; ++i) {
    const Vec<D>& x = s.x[i];
    // (members of clumps: their body is counted below, once; fixed grains are never counted)
    if (fl && !(s.flags[i] & (particles::Store<D>::kCounted | particles::Store<D>::kFixed)) &&
        (!s.with_clumps || s.clump[i] < 0)) {
      const Vec<D> rel = x - ff.o;
      if (rel.dot(ff.nrm) < 0) {  // the centre passed below the floor's plane
        const int hole = ff.hole_of(rel, s.radius[i]);
        if (hole < 0) {
          out.error = describe(s, i, t, step) + ": passed through the floor '" + fl->name +
                      "' outside its holes (the step is too large or the grains too soft)";
          break;
        }
        ++counts_[hole];
        if (rules_.keep_counted) {
          s.flags[i] |= particles::Store<D>::kCounted;
        } else {
          if (out.keep.empty()) out.keep.assign(n, 1);
          out.keep[i] = 0;
          ++out.removed;
          continue;
        }
      }
    }
    if (rules_.box) {
      bool left = false;
      for (int d = 0; d < D; ++d) left = left || x(d) < rules_.lo(d) || x(d) > rules_.hi(d);
      if (left)
        out.error = describe(s, i, t, step) +
                    ((s.flags[i] & particles::Store<D>::kCounted)
                         ? ": counted through a hole and kept (keep_counted), then left the domain box: a kept "
                           "grain needs a wall to land on below the floor (a catch wall inside the domain), or "
                           "set keep_counted = false to remove counted grains"
                         : ": left the domain other than through a hole");
    }
  }
  if (clumps && fl && out.error.empty()) scan_clumps(s, *clumps, ff, rules_.keep_counted, counts_, t, step, out);
  return out;
}

template class Exits<2>;
template class Exits<3>;

}  // namespace granula::sim
