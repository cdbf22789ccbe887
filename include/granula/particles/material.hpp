// granula::particles — materials and the per-pair parameter table resolved at set-up
// (no mixing rule in the pair loop). Depends on: core.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "granula/core/types.hpp"

namespace granula::particles {

struct Material {
  std::string name;
  Real density = 1000;     ///< kg/m^3
  Real stiffness = 1e4;    ///< k: N/m (linear) or N/m^1.5 (Hertz)
  Real shell = 0.01;       ///< shell thickness h as a fraction of the radius
  Real friction = 0.5;     ///< mu (Coulomb)
  Real viscosity = 0;      ///< eta, 1/s: du/dt = F/m - eta u, dw/dt = M/J - eta w
  Real damping_ratio = 0;  ///< zeta of the optional linear normal dashpot (0 = none)
};

/// Parameters of one material pair, resolved once: springs in series give the pair
/// stiffness (k for equal materials), friction and damping ratio are the means.
struct PairParams {
  Real k = 0;
  Real mu = 0;
  Real zeta = 0;
  Real two_zeta = 0;  ///< 2 zeta, for c = 2 zeta sqrt(k_eff m_eff)
};

class PairTable {
 public:
  PairTable() = default;
  explicit PairTable(const std::vector<Material>& m) : n_(static_cast<int>(m.size())) {
    t_.resize(static_cast<std::size_t>(n_) * n_);
    for (int a = 0; a < n_; ++a)
      for (int b = 0; b < n_; ++b) {
        PairParams& p = t_[static_cast<std::size_t>(a) * n_ + b];
        const Real ka = m[a].stiffness, kb = m[b].stiffness;
        p.k = (a == b) ? ka : 2 * ka * kb / (ka + kb);
        p.mu = 0.5 * (m[a].friction + m[b].friction);
        p.zeta = 0.5 * (m[a].damping_ratio + m[b].damping_ratio);
        p.two_zeta = 2 * p.zeta;
      }
  }
  const PairParams& operator()(int a, int b) const { return t_[static_cast<std::size_t>(a) * n_ + b]; }
  int size() const { return n_; }

 private:
  int n_ = 0;
  std::vector<PairParams> t_;
};

}  // namespace granula::particles
