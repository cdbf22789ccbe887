// granula::particles — per-grain contact records: the variable-length data that travels with a
// grain (migration, checkpoints), keyed by grain ids so that no store order matters. A record
// (owner, partner, state[width]) is one contact's state held for the grain `owner`; a contact
// between two grains has a record under each of them (equal copies, whichever ranks hold them),
// so either grain can carry it to a new rank. contact::ContactHistory writes them before the
// store changes (a rebuild) and reads them back into its half-list alignment after.
// Depends on: core.
#pragma once
#include <cstddef>
#include <vector>

#include "granula/core/types.hpp"

namespace granula::particles {

struct ContactRecords {
  int width = 0;            ///< doubles of state per record
  std::vector<Id> owner;    ///< the grain that carries the record
  std::vector<Id> partner;  ///< the other grain of the contact
  std::vector<Real> state;  ///< width per record, record-major

  std::size_t size() const { return owner.size(); }
  bool empty() const { return owner.empty(); }
  void clear() {
    owner.clear();
    partner.clear();
    state.clear();
  }
  void push_back(Id own, Id other, const Real* s) {
    owner.push_back(own);
    partner.push_back(other);
    state.insert(state.end(), s, s + width);
  }
  const Real* state_of(std::size_t r) const { return state.data() + r * static_cast<std::size_t>(width); }
  /// Keep the records r with keep[r] != 0, in order.
  void compact(const std::vector<char>& keep) {
    std::size_t k = 0;
    const auto w = static_cast<std::size_t>(width);
    for (std::size_t r = 0; r < size(); ++r) {
      if (!keep[r]) continue;
      if (k != r) {
        owner[k] = owner[r];
        partner[k] = partner[r];
        for (std::size_t c = 0; c < w; ++c) state[k * w + c] = state[r * w + c];
      }
      ++k;
    }
    owner.resize(k);
    partner.resize(k);
    state.resize(k * w);
  }
};

}  // namespace granula::particles
