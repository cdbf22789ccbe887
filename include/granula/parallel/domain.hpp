// granula::parallel — the domain: who owns which particle, ghosts and their refresh, and the
// few global reductions the run needs. SerialDomain owns everything; the MPI slab domain
// (parallel/slab_domain.hpp) implements the same interface. The simulation calls it at
// rebuilds (migrate, build_ghosts) and before every force evaluation (update_ghosts).
// Depends on: particles, geometry (never contact).
#pragma once
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/parallel/periodic.hpp"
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
  /// Refresh x, v, w of the ghosts from their owners (same lists as the last build); half: and
  /// v0, w0 (velocity Verlet's half-step velocities, which the springs integrate; the caller
  /// has sized them to the store).
  virtual void update_ghosts(particles::Store<D>& s, bool half = false) = 0;
  /// Called at every rebuild before migrate: optionally move subdomain boundaries to
  /// balance the work; returns true if they moved.
  virtual bool balance(const particles::Store<D>& /*s*/) { return false; }
  virtual Real max_all(Real v) const = 0;
  virtual long long sum_all(long long v) const = 0;
  /// Element-wise integer sums (hole counters).
  virtual void sum_all(std::vector<long long>& v) const { require_serial("sum_all"); }
  /// Element-wise maxima, in one reduction (Simulation::reduce_flags).
  virtual void max_all(std::vector<Real>& v) const { require_serial("max_all"); }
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

  /// Periodic boundaries (parallel/periodic.hpp): build_ghosts then also makes the images of
  /// the grains within `width` of a periodic face, shifted by a period, for every rank that
  /// needs them (this one included), and update_ghosts refreshes them. Set before the first
  /// build; the same box on every rank.
  void set_periodic(const PeriodicBox<D>& box) { box_ = box; }
  const PeriodicBox<D>& periodic() const { return box_; }

 protected:
  PeriodicBox<D> box_;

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
  /// Only images (periodic boundaries): copies of this rank's own grains.
  void build_ghosts(particles::Store<D>& s, Real width) override {
    s.truncate_to_owned();
    src_.clear();
    code_.clear();
    if (!this->box_.any()) return;
    for (std::size_t i = 0; i < s.n_owned; ++i)
      this->box_.for_each_image(s.x[i], width, [&](int c) {
        src_.push_back(static_cast<std::uint32_t>(i));
        code_.push_back(static_cast<std::uint8_t>(c));
      });
    const std::size_t n = s.n_owned;
    s.for_each_migrating_field([&](auto& vec) {
      vec.resize(n + src_.size());
      for (std::size_t k = 0; k < src_.size(); ++k) vec[n + k] = vec[src_[k]];
    });
    for (std::size_t k = 0; k < src_.size(); ++k) s.x[n + k] = this->box_.shifted(s.x[src_[k]], code_[k]);
  }
  void update_ghosts(particles::Store<D>& s, bool half = false) override {
    const std::size_t n = s.n_owned;
    for (std::size_t k = 0; k < src_.size(); ++k) {
      s.x[n + k] = this->box_.shifted(s.x[src_[k]], code_[k]);
      s.v[n + k] = s.v[src_[k]];
      s.w[n + k] = s.w[src_[k]];
    }
    if (half)
      for (std::size_t k = 0; k < src_.size(); ++k) {
        s.v0[n + k] = s.v0[src_[k]];
        s.w0[n + k] = s.w0[src_[k]];
      }
  }
  Real max_all(Real v) const override { return v; }
  using Domain<D>::max_all;
  using Domain<D>::sum_all;
  long long sum_all(long long v) const override { return v; }
  std::string describe() const override { return "serial"; }

 private:
  std::vector<std::uint32_t> src_;  ///< the image k's grain
  std::vector<std::uint8_t> code_;  ///< its shift (PeriodicBox)
};

}  // namespace granula::parallel
