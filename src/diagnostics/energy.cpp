#include "granula/diagnostics/energy.hpp"

namespace granula::diagnostics {

template <int D>
Real kinetic_energy(const particles::Store<D>& s, const clumps::System<D>* clumps) {
  Real e = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    if (clumps && s.clump[i] >= 0) continue;  // counted with its body
    if (s.flags[i] & particles::Store<D>::kFixed) continue;  // infinitely heavy: not the grains' energy
    e += 0.5 * s.v[i].squaredNorm() / s.inv_mass[i];
    e += 0.5 * s.w[i].squaredNorm() / s.inv_inertia[i];
  }
  if (clumps) e += clumps->kinetic_energy();
  return e;
}

template <int D>
Real elastic_energy(const ModeInput<D>& in) {
  if (!in.law) return 0;
  const auto energy = in.law->energy;
  const auto& s = *in.store;
  const auto& pairs = *in.pairs;
  const std::size_t n = s.n_owned;
  const auto& off = in.list->offsets();
  const auto& nb = in.list->partners();
  const auto& woff = in.list->wall_offsets();
  const auto& wid = in.list->wall_ids();
  Real e = 0;
  for (std::size_t i = 0; i < n && off.size() > n; ++i)
    for (std::uint32_t q = off[i]; q < off[i + 1]; ++q) {
      const std::uint32_t j = nb[q];  // each pair once (the half list)
      const Real delta = s.radius[i] + s.radius[j] - (s.x[j] - s.x[i]).norm();
      if (delta > 0) e += (j < n ? 1.0 : 0.5) * energy(pairs(s.material[i], s.material[j]).k, delta);
    }
  for (std::size_t i = 0; i < n && woff.size() > n; ++i)
    for (std::uint32_t q = woff[i]; q < woff[i + 1]; ++q) {
      const auto& w = (*in.walls)[wid[q]];
      const Real delta = s.radius[i] - w.gap(s.x[i], in.t);
      if (delta > 0) e += energy(pairs(s.material[i], w.material).k, delta);
    }
  return e;
}

template Real kinetic_energy<2>(const particles::Store<2>&, const clumps::System<2>*);
template Real kinetic_energy<3>(const particles::Store<3>&, const clumps::System<3>*);
template Real elastic_energy<2>(const ModeInput<2>&);
template Real elastic_energy<3>(const ModeInput<3>&);

}  // namespace granula::diagnostics
