// granula::diagnostics — the energies of this rank's owned grains (no reduction): the kinetic
// energy (translation and rotation; a clump's members with their body) and the elastic energy
// stored in their contacts at the current positions (the normal law's energy: pairs of owned
// grains once, a pair with a ghost half, walls whole; from the current lists).
// Depends on: clumps, contact.
#pragma once
#include "granula/clumps/clumps.hpp"
#include "granula/diagnostics/stiffest_mode.hpp"
#include "granula/particles/store.hpp"

namespace granula::diagnostics {

template <int D>
Real kinetic_energy(const particles::Store<D>& s, const clumps::System<D>* clumps);

/// (in.law null: no contact kernel yet, 0.)
template <int D>
Real elastic_energy(const ModeInput<D>& in);

}  // namespace granula::diagnostics
