// granula::core — one classical RK4 step of a 1D second-order ODE x'' = acc(x, x'), for the
// small analyses that integrate an isolated contact (integrate/stability.cpp's one-step maps,
// contact/restitution.cpp's restitution of a damping ratio). Depends on: core/types.
#pragma once
#include "granula/core/types.hpp"

namespace granula {

template <class Acc>
inline void rk4_step_1d(const Acc& acc, Real& x, Real& v, Real h) {
  const Real k1x = v, k1v = acc(x, v);
  const Real k2x = v + 0.5 * h * k1v, k2v = acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v);
  const Real k3x = v + 0.5 * h * k2v, k3v = acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v);
  const Real k4x = v + h * k3v, k4v = acc(x + h * k3x, v + h * k3v);
  const Real xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
  const Real vn = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
  x = xn;
  v = vn;
}

}  // namespace granula
