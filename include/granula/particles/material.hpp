// granula::particles — materials and the per-pair parameter table resolved at set-up
// (no mixing rule in the pair loop). Depends on: core.
#pragma once
#include <cmath>
#include <string>
#include <utility>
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
  /// Hertz from material constants (0: not given, the pair stiffness is `stiffness`): a
  /// contact of two such materials has k = (4/3) E* sqrt(R*) (F = k delta^1.5), with
  /// 1 / E* = (1 - nu_a^2) / E_a + (1 - nu_b^2) / E_b and R* = r_i r_j / (r_i + r_j) (a wall: r_i).
  Real youngs_modulus = 0;  ///< E, Pa
  Real poisson_ratio = 0;   ///< nu
  // Rolling resistance and cohesion (contact/rolling_cohesion.hpp; 0: none).
  Real rolling_friction = 0;         ///< mu_r: the rolling torque's limit's lever over R*
  Real rolling_damping = 0;          ///< eta_r: the EPSD rolling dashpot over its critical value
  Real cohesion_energy_density = 0;  ///< k_c, J/m^3: the simplified JKR's attraction k_c x the contact area
  Real surface_energy = 0;           ///< gamma, J/m^2: JKR's (the work of adhesion w = 2 gamma)
};

/// Parameters of one material pair, resolved once: springs in series give the pair
/// stiffness (k for equal materials), friction and damping ratio are the means.
struct PairParams {
  Real k = 0;
  Real mu = 0;
  Real zeta = 0;
  Real two_zeta = 0;  ///< 2 zeta, for c = 2 zeta sqrt(k_eff m_eff)
  /// Hertz from material constants: (4/3) E* (Pa; 0: k is the material's). Each contact's k is
  /// kr sqrt(R*) (contact::PairConstants); k itself is then kr sqrt(r_bound), the stiffest a
  /// contact of grains up to r_bound can be (PairTable::bound_radius), for the estimates.
  Real kr = 0;
  /// A tangential spring's k_t over the normal law's dF / d delta (set_tangential_ratio).
  Real kt_ratio = 0;
  Real mindlin = 0;  ///< Hertz from E and nu: Mindlin's 4 G* / E* (1 / G* = sum (2 - nu) / G)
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
        if (m[a].youngs_modulus > 0 && m[b].youngs_modulus > 0) {
          const Real ca = (1 - m[a].poisson_ratio * m[a].poisson_ratio) / m[a].youngs_modulus;
          const Real cb = (1 - m[b].poisson_ratio * m[b].poisson_ratio) / m[b].youngs_modulus;
          p.kr = (4.0 / 3.0) / (ca + cb);
          const Real ga = m[a].youngs_modulus / (2 * (1 + m[a].poisson_ratio));
          const Real gb = m[b].youngs_modulus / (2 * (1 + m[b].poisson_ratio));
          const Real gs = 1 / ((2 - m[a].poisson_ratio) / ga + (2 - m[b].poisson_ratio) / gb);
          p.mindlin = 4 * gs * (ca + cb);  // 4 G* / E*
          p.k = 0;
          any_kr_ = true;
        }
      }
  }
  /// The tangential springs' ratio k_t / (dF / d delta): r > 0 for every pair, else Mindlin's
  /// 4 G* / E* for pairs from E and nu and 2/7 (LAMMPS' and LIGGGHTS' default k_t / k_n of a
  /// Hooke contact) for the others.
  void set_tangential_ratio(Real r) {
    for (PairParams& p : t_) p.kt_ratio = r > 0 ? r : (p.kr > 0 ? p.mindlin : 2.0 / 7.0);
  }
  /// A pair's own friction and damping ratio in place of the materials' means ([[pair]]: what
  /// LIGGGHTS' peratomtypepair values set); a negative value keeps the mean. Both orders.
  void set_pair(int a, int b, Real mu, Real zeta) {
    for (const auto& [p, q] : {std::pair{a, b}, std::pair{b, a}}) {
      PairParams& pp = t_[static_cast<std::size_t>(p) * n_ + q];
      if (mu >= 0) pp.mu = mu;
      if (zeta >= 0) {
        pp.zeta = zeta;
        pp.two_zeta = 2 * zeta;
      }
    }
  }
  /// Whether some pair's stiffness comes from E and nu (then each contact's is kr sqrt(R*)).
  bool from_moduli() const { return any_kr_; }
  /// Those pairs' k = kr sqrt(r): the stiffest contact of grains of radius up to r (R* <= r,
  /// a grain on a wall), which the estimates, the stiffest mode and the fixed-point sums'
  /// reference force take.
  void bound_radius(Real r) {
    for (PairParams& p : t_)
      if (p.kr > 0) p.k = p.kr * std::sqrt(r);
  }
  const PairParams& operator()(int a, int b) const { return t_[static_cast<std::size_t>(a) * n_ + b]; }
  int size() const { return n_; }

 private:
  int n_ = 0;
  bool any_kr_ = false;
  std::vector<PairParams> t_;
};

}  // namespace granula::particles
