// granula::diagnostics — the stiffest contact mode of a scene, for the stability analysis
// (integrate::analyse, the blow-up guard's critical step, granula check): the pair rule (the
// largest pair stiffness between the two lightest grains) raised to the highest mode of the
// scene's own contact network where that is stiffer (a Lanczos estimate of the top eigenvalue
// of M^-1/2 K M^-1/2, and that mode's damping by the Rayleigh quotient of the dashpots).
// Functions of what they read (the store, the lists, the walls, the pair table, the normal law,
// the domain's reductions), not of the Simulation that holds them.
// Depends on: contact, integrate, parallel.
#pragma once
#include <limits>
#include <vector>

#include "granula/contact/law_registry.hpp"
#include "granula/geometry/wall.hpp"
#include "granula/integrate/stability.hpp"
#include "granula/neighbor/neighbor_list.hpp"
#include "granula/parallel/domain.hpp"
#include "granula/particles/material.hpp"
#include "granula/particles/store.hpp"

namespace granula::diagnostics {

/// What the estimates read.
template <int D>
struct ModeInput {
  const particles::Store<D>* store;
  const neighbor::NeighborList<D>* list;
  const std::vector<geometry::Wall<D>>* walls;
  const particles::PairTable* pairs;
  const std::vector<particles::Material>* materials;
  const contact::NormalLaw* law;  ///< the normal law in use (null: no contact kernel yet)
  const parallel::Domain<D>* domain;
  Real t = 0;                  ///< the walls' time
  Real r_max = 0;              ///< the run's largest radius
  long long global_count = 0;  ///< grains in the run (all ranks)
  /// The lightest and the smallest grain to come (Simulation::expect_grains; the largest
  /// double if none).
  Real expected_mmin = std::numeric_limits<Real>::max();
  Real expected_rmin = std::numeric_limits<Real>::max();
  /// Per material, whether grains have (or can have) it (Simulation::set_grain_materials);
  /// null or empty: every material. A pair of two materials no grain has (a wall's with
  /// itself) is no contact.
  const std::vector<char>* grain_materials = nullptr;
};

/// The highest mode of this rank's owned contact network: omega and its damping rate (both 0
/// for an empty network). No reduction.
struct NetworkMode {
  Real omega = 0, gd = 0;
};
template <int D>
NetworkMode network_mode(const ModeInput<D>& in);

/// The stiffest mode (collective: every rank the same).
template <int D>
integrate::Mode stiffest_mode(const ModeInput<D>& in);

}  // namespace granula::diagnostics
