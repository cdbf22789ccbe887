// granula::contact — ContactHistory: per-contact state that persists from step to step (the
// memory of a law: a tangential spring, an accumulated impulse), aligned with the half list.
//
// * Alignment: entry h of the neighbour list (the pair (i, partners[h]), listed under the owned
//   grain i) has `width` doubles of committed state at [h width, (h + 1) width).
// * Across rebuilds: before the store changes (Simulation::rebuild) detach() writes each entry
//   with a state other than zero as records keyed by the grains' ids (particles::
//   ContactRecords), one under each grain of the pair this rank owns; the records migrate with
//   their owner grain (parallel::Domain::migrate) and are checkpointed with the grains; after
//   the new list is built attach() reads them back by key. A contact no record holds starts
//   from zero.
// * Stages: a force evaluation of a step reads the committed state of the step's start and adds
//   its share to the proposal of the step's end (weight: the scheme's quadrature weight of that
//   stage times the step; the first stage starts the proposal from the committed state). A
//   contact that is not acting at the step's last stage has opened: its proposal is zero. The
//   step commits the proposal (commit); a rejected adaptive step simply starts again from the
//   committed state. Force evaluations outside a step (the first forces, diagnostics) leave it.
//   In place (set_in_place: a scheme of one force evaluation a step that never rejects one,
//   velocity Verlet) the proposal is the committed state itself: each entry is read, then
//   written, once in the step's one evaluation (the law's columns by the law, the surface
//   pass's by it), so the bits are those of the two arrays, less 8 bytes a double of state.
// * Rank invariance: a pair with a ghost is evaluated on both ranks, each from its owned side,
//   with the same operations on the same bits, so both copies are equal; ids, not indices, key
//   the records, so the rank count and the store's order do not matter.
// A memoryless law keeps no ContactHistory (Simulation holds none): nothing is paid.
// Depends on: neighbor, particles.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/neighbor/neighbor_list.hpp"
#include "granula/particles/contact_records.hpp"
#include "granula/particles/store.hpp"

namespace granula::contact {

class ContactHistory {
 public:
  /// odd: the state changes sign from the other grain's side (a tangential displacement); a
  /// record under the partner then holds it negated.
  explicit ContactHistory(int width, bool odd = false) : width_(width), odd_(odd) {}
  int width() const { return width_; }
  std::size_t entries() const { return key_i_.size(); }

  /// Appends to out the records of every entry whose committed state is not all zero: under
  /// its owned grain i, and under j too where j is owned here (out.width is set).
  void detach(particles::ContactRecords& out) const;
  /// Aligns with the list just built: each entry's committed state from the records with its
  /// key (owner = the grain it is listed under, partner = the other), else zero. Consumes the
  /// records (cleared).
  template <int D>
  void attach(const particles::Store<D>& s, const neighbor::NeighborList<D>& nl, particles::ContactRecords& in,
              bool consume = true);
  /// The same, aligned with the wall candidates (NeighborList::wall_ids) instead: entry k is
  /// grain i's contact with wall w, keyed (id_i, -1 - w).
  template <int D>
  void attach_walls(const particles::Store<D>& s, const neighbor::NeighborList<D>& nl, particles::ContactRecords& in,
                    bool consume = true);

  // ---- a step's stages (ContactHistory's header comment) ----
  /// first: the proposal starts from the committed state; last: the stage that decides which
  /// contacts are still closed (every entry unseen until the force loop marks it).
  void begin_stage(bool first, bool last);
  /// last: the entries the stage did not mark acting have opened; their proposal is zero.
  void end_stage(bool last);
  /// The step is taken: its proposal becomes the committed state.
  void commit() {
    if (!in_place_) state_.swap(next_);
  }
  /// One array for the committed state and the proposal (the header's comment). Set before the
  /// first attach.
  void set_in_place(bool on) {
    in_place_ = on;
    if (on) std::vector<Real>().swap(next_);
  }

  const Real* committed() const { return state_.data(); }
  Real* proposal() { return in_place_ ? state_.data() : next_.data(); }
  /// In this stage an entry's proposal holds its committed state until the stage writes it (in
  /// place, or the step's first stage, which starts the proposal from it): a law that read the
  /// committed state may take that instead of reading the proposal again.
  bool proposal_is_committed() const { return in_place_ || first_stage_; }
  std::vector<char>& acting() { return seen_; }  ///< per entry, set by the force loop at the last stage

  /// The ids of entry h's grains (listed under key_i).
  Id key_i(std::size_t h) const { return key_i_[h]; }
  Id key_j(std::size_t h) const { return key_j_[h]; }

 private:
  void restore_from(particles::ContactRecords& in, bool consume);
  int width_;
  bool odd_;
  bool in_place_ = false;
  bool first_stage_ = false;  ///< between begin_stage(first) and its end_stage
  std::vector<Id> key_i_, key_j_;
  std::vector<char> j_owned_;
  std::vector<Real> state_, next_;
  std::vector<char> seen_;
};

/// The state kinds a case can keep ([contact] history): "none", "impulse" (one double a
/// contact: the elastic normal impulse, the time integral of the normal law's force, since the
/// contact closed; a diagnostic and the test of the machinery) or "spring" (SpringFriction's
/// tangential displacement, 3 doubles, 2D using the first; pairs and walls), "rolling" (the EPSD
/// rolling spring of contact/rolling_cohesion.hpp, 3 doubles, 2D the first), "jkr" (whether a JKR
/// contact has formed: 1 double, kept as +-1) and their joins in that order ("spring+rolling":
/// the spring in 0-2, the rolling spring in 3-5; "spring+rolling+jkr", "rolling+jkr", ...).
int history_width(const std::string& kind);
/// Whether a kind holds that part ("spring", "rolling", "jkr").
bool history_has(const std::string& kind, const std::string& part);

}  // namespace granula::contact
