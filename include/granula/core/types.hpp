// granula::core — scalar and vector types, ids, small vector helpers shared by every module.
// Depends on: Eigen only.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace granula {

using Real = double;
using Id = std::int64_t;

/// A position, velocity or force in D dimensions (D = 2 or 3).
template <int D>
using Vec = Eigen::Matrix<Real, D, 1>;

/// Number of components of an angular quantity: 1 in 2D (about z), 3 in 3D.
template <int D>
inline constexpr int kAngDim = (D == 2) ? 1 : 3;

/// Angular velocity / torque: a scalar (as a 1-vector) in 2D, a 3-vector in 3D.
template <int D>
using Ang = Eigen::Matrix<Real, kAngDim<D>, 1>;

template <class T>
using AlignedVector = std::vector<T, Eigen::aligned_allocator<T>>;

/// w x r: velocity of a point at offset r on a body spinning with w.
template <int D>
inline Vec<D> cross(const Ang<D>& w, const Vec<D>& r) {
  if constexpr (D == 2) {
    return Vec<D>(-w(0) * r(1), w(0) * r(0));
  } else {
    return w.cross(r);
  }
}

/// r x F: torque of force F applied at offset r.
template <int D>
inline Ang<D> cross(const Vec<D>& r, const Vec<D>& f) {
  if constexpr (D == 2) {
    Ang<D> t;
    t(0) = r(0) * f(1) - r(1) * f(0);
    return t;
  } else {
    return r.cross(f);
  }
}

/// Volume of a grain: a ball in 3D; in 2D a disk of the given thickness
/// (thickness <= 0 means "as thick as it is wide", 2r).
inline Real grain_volume(int dim, Real r, Real disk_thickness) {
  constexpr Real pi = 3.14159265358979323846;
  if (dim == 3) return 4.0 / 3.0 * pi * r * r * r;
  const Real t = disk_thickness > 0 ? disk_thickness : 2 * r;
  return pi * r * r * t;
}

/// Moment of inertia factor J = c m r^2: disk 1/2, ball 2/5.
inline Real inertia_factor(int dim) { return dim == 2 ? 0.5 : 0.4; }

inline constexpr Real kPi = 3.14159265358979323846;

}  // namespace granula
