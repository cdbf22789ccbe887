// The contact loop's per-list constants (private to the contact module): what the pair loop
// (pair_loop.hpp) and the wall loop (wall_loop.hpp) share, resolved at each build of the pair
// list or of the wall candidates — the dashpot coefficients, the step matching's stiffnesses
// and the fixed-point units of the order-free sums (fixed_sum.hpp).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "granula/contact/fixed_sum.hpp"
#include "granula/contact/force_loop.hpp"

namespace granula::contact {
namespace {

template <int D, class Law>
struct PairConstants {
  /// The half list's entries (offsets()[n_owned]); entry h in [offsets[i], offsets[i + 1]) is
  /// the pair (i, partners[h]), evaluated from i's side. (No array of the owners: 4 bytes an
  /// entry, some 12 a ball in a bed, that the loops get from the offsets as they go.)
  std::size_t entries = 0;
  std::vector<Real> c_pair, c_wall;  ///< dashpot coefficients per half entry / wall candidate
  Real c_one = 0;                    ///< c_pair empty: the one coefficient of every pair
  Real r_one = 0;                    ///< > 0: every grain's radius (prepare_pairs), else 0
  std::vector<Real> k_pair, k_wall;  ///< step matching: the stiffness per half entry / wall candidate (else empty)
  /// > 0 (k_pair empty): Hertz from E and nu with one material and one radius, every pair's
  /// kr sqrt(R*) (the same bits as per entry; no array, 8 bytes a half entry).
  Real k_one = 0;
  Real unit = 1;                     ///< resolve_units: the largest reference's unit
  bool two = false;                  ///< some material's unit differs from unit
  std::vector<Real> unit_mat, to_units_mat;

  /// The half list: each pair once. A pair of two owned grains is evaluated from the side of
  /// the smaller id, a pair with a ghost from the owned side; the force goes to both grains
  /// (-F on the partner; a torque is always the own radius x the pair's moment). The law is
  /// antisymmetric bit for bit (law_point) and the sums are order-free (fixed_sum.hpp), so
  /// each grain's force is the same whichever rank holds which grain.
  void prepare_pairs(const ForceInput<D>& in) {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const auto& off = nl.offsets();
    const std::size_t n = s.n_owned;
    // The list is the half list (neighbor_list.hpp).
    entries = off[n];
    // Per-entry arrays of an exact size: a doubling vector's spare capacity would be a large
    // bed's peak.
    auto size_exactly = [&](std::vector<Real>& a) {
      if (a.size() != entries) std::vector<Real>(entries).swap(a);
    };
    resolve_units(in);
    // One radius (owned and ghosts): the pair loop reads none (the same bits: r + r,
    // r w_i + r w_j; the wall loop still reads each grain's for its torque and walls).
    r_one = s.size() > 0 ? s.radius[0] : 0;
    for (std::size_t i = 1; i < s.size() && r_one > 0; ++i)
      if (s.radius[i] != r_one) r_one = 0;
    // Hertz from E and nu (PairTable::from_moduli): each entry's k = kr sqrt(R*).
    const bool moduli = in.pairs->from_moduli();
    k_one = 0;
    if (moduli && r_one > 0 && in.pairs->size() == 1 && !in.match) {
      std::vector<Real>().swap(k_pair);
      k_one = (*in.pairs)(0, 0).kr * std::sqrt(r_one * r_one / (r_one + r_one));
    } else if (moduli) {
      size_exactly(k_pair);
      for (std::size_t i = 0; i < n; ++i)
        for (std::uint32_t h = off[i]; h < off[i + 1]; ++h) {
          const std::uint32_t j = nl.partners()[h];
          const Real ri = s.radius[i], rj = s.radius[j];
          k_pair[h] = (*in.pairs)(s.material[i], s.material[j]).kr * std::sqrt(ri * rj / (ri + rj));
        }
    } else if (!in.match) {
      std::vector<Real>().swap(k_pair);
    }
    if constexpr (Law::dashpot::enabled) {
      // c = 2 zeta sqrt(k' m_eff) per half entry, k' the stiffness scale of the law (the
      // Hertz law multiplies by delta^(1/4) at run time).
      const Real kscale = Law::normal_law::stiffness(1, 1);
      // One material and one mass (a monodisperse bed, owned and ghosts alike): every pair has
      // the same coefficient, the same bits as per pair; no array (8 bytes a half entry).
      bool uniform = in.pairs->size() == 1 && !in.match && (!moduli || k_one > 0) && s.size() > 0;
      for (std::size_t i = 1; i < s.size() && uniform; ++i) uniform = s.inv_mass[i] == s.inv_mass[0];
      if (uniform) {
        const auto& p = (*in.pairs)(0, 0);
        c_one = p.two_zeta * std::sqrt(kscale * (moduli ? k_one : p.k) / (s.inv_mass[0] + s.inv_mass[0]));
        std::vector<Real>().swap(c_pair);
        return;
      }
      size_exactly(c_pair);
      if (in.match) size_exactly(k_pair);
      for (std::size_t i = 0; i < n; ++i)
        for (std::uint32_t h = off[i]; h < off[i + 1]; ++h) {
          const std::uint32_t j = nl.partners()[h];
          const auto& p = (*in.pairs)(s.material[i], s.material[j]);
          const Real im = s.inv_mass[i] + s.inv_mass[j];
          if (in.match) {
            matched(*in.match, s.material[i], s.material[j], p.k, im, k_pair[h], c_pair[h]);
          } else {
            const Real k = !moduli ? p.k : (k_one > 0 ? k_one : k_pair[h]);
            c_pair[h] = p.two_zeta * std::sqrt(kscale * k / im);
          }
        }
    }
  }

  void prepare_walls(const ForceInput<D>& in) {
    const auto& s = *in.store;
    const auto& nl = *in.list;
    const bool moduli = in.pairs->from_moduli();
    // Hertz from E and nu: a grain on a wall has R* = r_i (the wall taken as flat there).
    if (moduli) {
      k_wall.resize(nl.wall_ids().size());
      for (std::size_t i = 0; i < s.n_owned; ++i)
        for (std::uint32_t k = nl.wall_offsets()[i]; k < nl.wall_offsets()[i + 1]; ++k)
          k_wall[k] = (*in.pairs)(s.material[i], (*in.walls)[nl.wall_ids()[k]].material).kr * std::sqrt(s.radius[i]);
    } else if (!in.match) {
      std::vector<Real>().swap(k_wall);
    }
    if constexpr (Law::dashpot::enabled) {
      const Real kscale = Law::normal_law::stiffness(1, 1);
      c_wall.resize(nl.wall_ids().size());
      if (in.match) k_wall.resize(nl.wall_ids().size());
      for (std::size_t i = 0; i < s.n_owned; ++i)
        for (std::uint32_t k = nl.wall_offsets()[i]; k < nl.wall_offsets()[i + 1]; ++k) {
          const int wm = (*in.walls)[nl.wall_ids()[k]].material;
          const auto& p = (*in.pairs)(s.material[i], wm);
          if (in.match)
            matched(*in.match, s.material[i], wm, p.k, s.inv_mass[i], k_wall[k], c_wall[k]);
          else
            c_wall[k] = p.two_zeta * std::sqrt(kscale * (moduli ? k_wall[k] : p.k) / s.inv_mass[i]);
        }
    }
  }

  /// Step matching: k' and c' of a contact with inverse effective mass im.
  static void matched(const StepMatch& sm, int a, int b, Real k, Real im, Real& kk, Real& c) {
    Real kf, g;
    sm.factors(a, b, sm.dt * std::sqrt(k * im), kf, g);
    kk = kf * k;
    c = g * std::sqrt(k / im);
  }

  /// The fixed-point units (FixedSum), at each list build: 2^-47 of the reference force, from
  /// ForceInput::force_ref_mat (Simulation::force_reference(a): the pairs of the materials grains
  /// can have, the same on every rank) or, for a caller without it, the whole pair table at
  /// this store's largest radius. unit (the largest reference) and each material's; two
  /// where some material's unit differs from unit (0: a material no grain has, unit).
  void resolve_units(const ForceInput<D>& in) {
    const std::size_t nm = static_cast<std::size_t>(in.pairs->size());
    const std::vector<Real>* ref = in.force_ref_mat && in.force_ref_mat->size() >= nm ? in.force_ref_mat : nullptr;
    Real fref = 0;
    if (ref) {
      for (std::size_t a = 0; a < nm; ++a) fref = std::max(fref, (*ref)[a]);
    } else {
      Real kmax = 0, r = 0;
      for (std::size_t a = 0; a < nm; ++a)
        for (std::size_t b = 0; b < nm; ++b)
          kmax = std::max(kmax, (*in.pairs)(static_cast<int>(a), static_cast<int>(b)).k);
      for (std::size_t i = 0; i < in.store->size(); ++i) r = std::max(r, in.store->radius[i]);
      fref = Law::normal_law::force(kmax, r);
    }
    unit = FixedSum::unit_for(fref);
    unit_mat.assign(nm, unit);
    two = false;
    for (std::size_t a = 0; ref && a < nm; ++a) {
      if ((*ref)[a] > 0) unit_mat[a] = FixedSum::unit_for((*ref)[a]);
      two |= unit_mat[a] != unit;
    }
    to_units_mat.resize(nm);
    for (std::size_t a = 0; a < nm; ++a) to_units_mat[a] = 1 / unit_mat[a];
  }
};

/// One evaluation's window (ForceLoop::compute): contact onset and exit inside
/// [t - hw, t + hw] with the dashpot (resolve), the reach of the candidate test, and the
/// integrator's onset policy — the exact onset impulse from the step's start x0 (RK2 under
/// step matching) or the Stormer hat (Verlet under step matching), or neither.
template <int D>
struct Window {
  bool resolve = false;
  Real hw = 0;
  Real move = 0;   ///< how far a grain can move in the window (its reach before the walls' motion)
  Real reach = 0;  ///< the pair candidates' reach (0 without the window)
  const Vec<D>* x0 = nullptr;
  bool hat = false;
};

}  // namespace
}  // namespace granula::contact
