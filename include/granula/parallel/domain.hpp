// granula::parallel — the domain: who owns which particle, ghosts and their refresh, and the
// few global reductions the run needs. SerialDomain owns everything; the MPI slab domain
// (parallel/slab_domain.hpp) implements the same interface. The simulation calls it at
// rebuilds (migrate, build_ghosts) and before every force evaluation (update_ghosts).
// Depends on: particles, geometry (never contact).
#pragma once
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/particles/contact_records.hpp"
#include "granula/particles/store.hpp"

namespace granula::parallel {

template <int D>
class Domain {
 public:
  virtual ~Domain() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  /// Called once before the first particle is added, with every initial grain position
  /// (identical on all ranks): choose the initial subdomains.
  virtual void decompose(const AlignedVector<Vec<D>>& /*all_positions*/) {}
  /// Does this rank own a particle whose centre is at x (insertion)?
  virtual bool owns(const Vec<D>& x) const = 0;
  /// Send owned particles that left this rank's subdomain to their owners (ghosts dropped),
  /// with the contact records they carry (records: null where the run keeps none; a record
  /// goes where its owner grain goes, the others stay, received ones are appended).
  virtual void migrate(particles::Store<D>& s, particles::ContactRecords* records = nullptr) = 0;
  /// Append ghosts: copies of the other ranks' particles within `width` of this subdomain.
  virtual void build_ghosts(particles::Store<D>& s, Real width) = 0;
  /// Refresh x, v, w of the ghosts from their owners (same lists as the last build).
  virtual void update_ghosts(particles::Store<D>& s) = 0;
  /// Called at every rebuild before migrate: optionally move subdomain boundaries to
  /// balance the work; returns true if they moved.
  virtual bool balance(const particles::Store<D>& /*s*/) { return false; }
  virtual Real max_all(Real v) const = 0;
  virtual long long sum_all(long long v) const = 0;
  /// Element-wise integer sums (hole counters).
  virtual void sum_all(std::vector<long long>& v) const { require_serial("sum_all"); }
  /// Concatenation of every rank's values in rank order (identical result on all ranks).
  virtual std::vector<double> gather_all(const std::vector<double>& local) const {
    require_serial("gather_all");
    return local;
  }
  /// The message of the lowest rank whose message is not empty, on every rank ("" if none):
  /// one rank's failure becomes every rank's error, never a hang.
  virtual std::string first_message(const std::string& local) const {
    require_serial("first_message");
    return local;
  }

  virtual std::string describe() const = 0;

 protected:
  void require_serial(const char* what) const {
    if (size() > 1)
      throw std::logic_error(std::string("parallel::Domain::") + what + " has no parallel implementation");
  }
};

template <int D>
class SerialDomain final : public Domain<D> {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  bool owns(const Vec<D>&) const override { return true; }
  void migrate(particles::Store<D>& s, particles::ContactRecords* /*records*/ = nullptr) override {
    s.truncate_to_owned();
  }
  void build_ghosts(particles::Store<D>&, Real) override {}
  void update_ghosts(particles::Store<D>&) override {}
  Real max_all(Real v) const override { return v; }
  using Domain<D>::sum_all;
  long long sum_all(long long v) const override { return v; }
  std::string describe() const override { return "serial"; }
};

}  // namespace granula::parallel
