// granula::clumps — templates: the mass properties of a union of members (exact sums or the
// refined volume integral) and the construction of a Template (see clumps.hpp, DESIGN).
#include "granula/clumps/clumps.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "granula/core/error.hpp"

namespace granula::clumps {

namespace {

/// Pieces of the union of weighted intervals along one column (weight: the largest of the
/// intervals covering a point); adds the moments int w, int w x, int w x^2.
struct Column {
  std::vector<Real> a, b, w, pts;
  void clear() { a.clear(), b.clear(), w.clear(); }
  void moments(Real& m0, Real& m1, Real& m2) {
    m0 = m1 = m2 = 0;
    const std::size_t k = a.size();
    if (k == 0) return;
    if (k == 1) {
      add(a[0], b[0], w[0], m0, m1, m2);
      return;
    }
    pts.clear();
    for (std::size_t i = 0; i < k; ++i) pts.push_back(a[i]), pts.push_back(b[i]);
    std::sort(pts.begin(), pts.end());
    for (std::size_t p = 0; p + 1 < pts.size(); ++p) {
      const Real lo = pts[p], hi = pts[p + 1];
      if (!(hi > lo)) continue;
      const Real mid = 0.5 * (lo + hi);
      Real wt = 0;
      for (std::size_t i = 0; i < k; ++i)
        if (a[i] <= mid && mid <= b[i]) wt = std::max(wt, w[i]);
      if (wt > 0) add(lo, hi, wt, m0, m1, m2);
    }
  }
  static void add(Real lo, Real hi, Real wt, Real& m0, Real& m1, Real& m2) {
    m0 += wt * (hi - lo);
    m1 += wt * (hi * hi - lo * lo) / 2;
    m2 += wt * (hi * hi * hi - lo * lo * lo) / 3;
  }
};

}  // namespace

MassProperties integrate_union(int dim, const std::vector<Eigen::Vector3d>& c, const std::vector<Real>& r,
                               const std::vector<Real>& t, Real density, int n) {
  MassProperties out;
  out.grid = n;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (std::size_t m = 0; m < c.size(); ++m) {
    lo = lo.cwiseMin(c[m] - Eigen::Vector3d::Constant(r[m]));
    hi = hi.cwiseMax(c[m] + Eigen::Vector3d::Constant(r[m]));
  }
  const Real hy = (hi(1) - lo(1)) / n;
  const Real hz = dim == 3 ? (hi(2) - lo(2)) / n : 1;
  const int nz = dim == 3 ? n : 1;
  const Real dA = hy * hz;
  Column col;
  for (int kz = 0; kz < nz; ++kz) {
    const Real z = dim == 3 ? lo(2) + (kz + 0.5) * hz : 0;
    for (int ky = 0; ky < n; ++ky) {
      const Real y = lo(1) + (ky + 0.5) * hy;
      col.clear();
      for (std::size_t m = 0; m < c.size(); ++m) {
        const Real dy = y - c[m](1), dz = dim == 3 ? z - c[m](2) : 0;
        const Real h2 = r[m] * r[m] - dy * dy - dz * dz;
        if (h2 <= 0) continue;
        const Real half = std::sqrt(h2);
        col.a.push_back(c[m](0) - half);
        col.b.push_back(c[m](0) + half);
        col.w.push_back(dim == 3 ? 1 : t[m]);
      }
      Real m0, m1, m2;
      col.moments(m0, m1, m2);
      if (m0 == 0) continue;
      const Real s = density * dA;
      out.mass += s * m0;
      out.first += s * Eigen::Vector3d(m1, y * m0, z * m0);
      out.second(0, 0) += s * m2;
      out.second(1, 1) += s * (y * y + hy * hy / 12) * m0;
      if (dim == 3) out.second(2, 2) += s * (z * z + hz * hz / 12) * m0;
      out.second(0, 1) += s * y * m1;
      out.second(0, 2) += s * z * m1;
      out.second(1, 2) += s * y * z * m0;
    }
  }
  out.second(1, 0) = out.second(0, 1);
  out.second(2, 0) = out.second(0, 2);
  out.second(2, 1) = out.second(1, 2);
  return out;
}

template <int D>
Template<D> make_template(const std::string& name, int material, const AlignedVector<Vec<D>>& offsets,
                          const std::vector<Real>& radii, Real density, Real disk_thickness, Real tol, Real mass,
                          const std::vector<Real>& inertia) {
  if (offsets.empty() || offsets.size() != radii.size())
    throw InputError("clump '" + name + "': give one radius per member and at least one member");
  for (Real r : radii)
    if (!(r > 0)) throw InputError("clump '" + name + "': every member radius must be > 0");
  Template<D> T;
  T.name = name;
  T.material = material;
  const std::size_t k = radii.size();
  std::vector<Eigen::Vector3d> c(k);
  std::vector<Real> th(k);
  for (std::size_t m = 0; m < k; ++m) {
    c[m].setZero();
    for (int d = 0; d < D; ++d) c[m](d) = offsets[m](d);
    th[m] = D == 2 ? (disk_thickness > 0 ? disk_thickness : 2 * radii[m]) : 1;
    T.member_mass.push_back(density * grain_volume(D, radii[m], disk_thickness));
  }
  bool overlap = false;
  for (std::size_t i = 0; i < k; ++i)
    for (std::size_t j = i + 1; j < k; ++j) {
      if ((c[i] - c[j]).norm() < radii[i] + radii[j]) overlap = true;
      if ((c[i] - c[j]).norm() + std::min(radii[i], radii[j]) <= std::max(radii[i], radii[j]))
        throw InputError("clump '" + name + "': member " + std::to_string(i) + " or " + std::to_string(j) +
                         " lies inside the other");
    }
  MassProperties mp;
  if (!overlap) {  // exact: the members' own moments plus the parallel-axis terms
    for (std::size_t m = 0; m < k; ++m) {
      const Real mm = T.member_mass[m];
      const Real s = (D == 3 ? 0.2 : 0.25) * mm * radii[m] * radii[m];  // int x_a^2 dm per axis
      mp.mass += mm;
      mp.first += mm * c[m];
      Eigen::Matrix3d own = Eigen::Matrix3d::Zero();
      for (int d = 0; d < D; ++d) own(d, d) = s;
      mp.second += mm * c[m] * c[m].transpose() + own;
    }
  } else {
    MassProperties prev;
    const int nmax = D == 2 ? 1 << 16 : 2048;
    bool converged = false;
    for (int n = 32; n <= nmax; n *= 2) {
      mp = integrate_union(D, c, radii, th, density, n);
      if (prev.grid > 0) {
        const Real scale = mp.second.trace();
        const Real dm = std::abs(mp.mass - prev.mass) / mp.mass;
        const Real d1 = (mp.first / mp.mass - prev.first / prev.mass).norm() * mp.mass / std::sqrt(scale * mp.mass);
        const Real d2 = (mp.second - prev.second).cwiseAbs().maxCoeff() / scale;
        if (dm < tol && d1 < tol && d2 < tol) {
          converged = true;
          break;
        }
      }
      prev = mp;
    }
    if (!converged) throw InputError("clump '" + name + "': the volume integral did not converge");
  }
  T.grid = mp.grid;
  T.mass = mp.mass;
  T.volume = mp.mass / density;
  const Eigen::Vector3d com3 = mp.first / mp.mass;
  const Eigen::Matrix3d C = mp.second - mp.mass * com3 * com3.transpose();
  for (int d = 0; d < D; ++d) T.com(d) = com3(d);
  if constexpr (D == 2) {
    T.inertia(0) = C(0, 0) + C(1, 1);
    T.axes.setIdentity();
  } else {
    const Eigen::Matrix3d I = C.trace() * Eigen::Matrix3d::Identity() - C;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(I);
    T.inertia = es.eigenvalues();
    T.axes = es.eigenvectors();
    if (T.axes.determinant() < 0) T.axes.col(2) = -T.axes.col(2);
  }
  for (std::size_t m = 0; m < k; ++m) {
    T.offset.push_back(T.axes.transpose() * (offsets[m] - T.com));
    T.radius.push_back(radii[m]);
    T.bound = std::max(T.bound, T.offset.back().norm());
    T.extent = std::max(T.extent, T.offset.back().norm() + radii[m]);
  }
  if (mass > 0) {
    T.inertia *= mass / T.mass;
    // The members' masses too (each contact's dashpot and the stability check take them): a
    // clump of 1e-12 kg whose members kept their density's masses was called stable at a step
    // 5 000 times its critical one.
    for (Real& mm : T.member_mass) mm *= mass / T.mass;
    T.mass = mass;
  }
  if (!inertia.empty()) {
    if (static_cast<int>(inertia.size()) != kAngDim<D>)
      throw InputError("clump '" + name + "': inertia takes " + std::to_string(kAngDim<D>) + " principal moment(s)");
    for (int a = 0; a < kAngDim<D>; ++a) {
      if (!(inertia[a] > 0)) throw InputError("clump '" + name + "': every principal moment must be > 0");
      T.inertia(a) = inertia[a];
    }
  }
  return T;
}

template Template<2> make_template<2>(const std::string&, int, const AlignedVector<Vec<2>>&, const std::vector<Real>&,
                                      Real, Real, Real, Real, const std::vector<Real>&);
template Template<3> make_template<3>(const std::string&, int, const AlignedVector<Vec<3>>&, const std::vector<Real>&,
                                      Real, Real, Real, Real, const std::vector<Real>&);

}  // namespace granula::clumps
