// granula::diagnostics — what users measure, from the observed contacts of a state
// (contact::ForceKernel::observe): per-grain contact force, torque, contact count and stress
// (the contact virial over the grain's volume); each frame's contacts; the load on each wall;
// the elastic energy, the power the contacts dissipate and the power the walls put in; the
// coordination and the bulk stress of a region. Every total is the same bits on any rank
// count: a grain's sums are taken over its contacts sorted by partner, the run's totals are
// ExactSums of each contact counted once (the rank owning a pair's lower id; a wall contact's
// grain), reduced over the ranks. Depends on: contact, parallel.
#pragma once
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "granula/contact/force_loop.hpp"
#include "granula/core/exact_sum.hpp"
#include "granula/parallel/domain.hpp"
#include "granula/particles/material.hpp"

namespace granula::diagnostics {

/// What to compute (the rest is left empty / zero).
template <int D>
struct MeasureRequest {
  bool grain_fields = false;  ///< force, torque, contact_count, stress per owned grain
  bool contacts = false;      ///< this rank's rows of the contact table
  bool stress_region = false; ///< the bulk stress of the box [lo, hi]
  Vec<D> lo = Vec<D>::Zero(), hi = Vec<D>::Zero();
  /// > 0: each floor's pressure map, its sheet cut into this many cells along u (3D: along u
  /// and along v, cells^2 in all).
  int floor_cells = 0;
  /// Each mesh wall's pressure map: the normal load on each triangle over its area (3D).
  bool mesh_pressure = false;
};

/// The contact table's rows this rank writes (each contact once over the ranks).
template <int D>
struct ContactRows {
  std::vector<Id> i, j;  ///< grain ids; a wall contact's j = -1 - the wall's index
  std::vector<double> point, normal, force_normal, force_tangential;  ///< D a row
  std::vector<double> overlap;
  std::vector<Id> sliding;  ///< 1 where |F_t| has reached mu |F_e| (to 1e-9 relative)
  /// For drawing: the segment between the two centres (a wall contact: from the grain's centre
  /// to the contact point), 2 D a row, and |F_n|.
  std::vector<double> segment, normal_force;
  std::size_t size() const { return i.size(); }
};

template <int D>
struct Measures {
  // Per owned grain, store order (MeasureRequest::grain_fields).
  AlignedVector<Vec<D>> force;   ///< the contact force (grains and walls)
  AlignedVector<Ang<D>> torque;  ///< the contact torque
  std::vector<Id> contact_count;
  std::vector<double> stress;    ///< D x D a grain, row-major: (1 / V) sum (x_c - x) (x) f_c
  ContactRows<D> rows;
  // The run's (every rank the same).
  std::vector<Vec<D>> wall_force;   ///< on each wall, by the grains
  std::vector<Ang<D>> wall_torque;  ///< on each wall about its centre (geometry::wall_centre)
  long long pair_contacts = 0, wall_contacts = 0;
  Real elastic = 0;           ///< the normal laws' stored energy
  Real dissipation = 0;       ///< power the contacts dissipate, -(F + |F_e| n) . v_r summed (W)
  Real wall_power = 0;        ///< power the walls put into the grains, F . v_wall summed (W)
  Real max_overlap_shells = 0;  ///< the largest overlap over the thinner shell of the pair
  Eigen::Matrix<Real, D, D> region_stress = Eigen::Matrix<Real, D, D>::Zero();
  /// MeasureRequest::floor_cells: per wall (empty but for floors), the normal load on each cell
  /// of the sheet (cell k along u, 3D k_u cells + k_v... row-major, u first) over its size: Pa in
  /// 3D, N/m in 2D (a load per length). The contacts are binned by their contact point.
  std::vector<std::vector<double>> floor_pressure;
  /// MeasureRequest::mesh_pressure: per wall (empty but for meshes), the normal load on each
  /// triangle (the mesh's order) over its area, Pa. A contact counts on the triangle nearest its
  /// contact point (the lowest index of equals: an edge's or a vertex's contact on one of them);
  /// each triangle's loads summed in grain-id order over all ranks' contacts.
  std::vector<std::vector<double>> mesh_pressure;
  long long region_grains = 0;
};

/// The measures of a state's contacts taken as ForceKernel::observe hands them on, a block at
/// a time: what is summed over the contacts is summed as they pass; only the per-grain sums
/// (MeasureRequest::grain_fields or stress_region, whose order per grain is fixed by sorting)
/// and the requested contact rows keep a record of each contact.
template <int D>
class Measurer {
 public:
  /// The store s at time t (walls at their position then); the references must outlive this.
  Measurer(const particles::Store<D>& s, const std::vector<geometry::Wall<D>>& walls,
           const std::vector<particles::Material>& materials, Real disk_thickness, Real t,
           const MeasureRequest<D>& req);
  /// A block of this rank's observed contacts (ForceKernel::observe's order).
  void add(std::span<const contact::ObservedContact<D>> block);
  /// The measures of every contact added. Collective (one reduction, and a gather with mesh
  /// pressure). Call once.
  Measures<D> finish(const parallel::Domain<D>& domain);

 private:
  std::vector<double> grain_sums(Measures<D>& m);                              ///< (finish's parts)
  void mesh_pressure_maps(Measures<D>& m, const parallel::Domain<D>& domain);  ///< collective
  /// What a grain's sums read of a contact.
  struct GrainContact {
    std::uint32_t a;
    std::int64_t b;
    Vec<D> n;
    Real delta;
    Vec<D> force;
    Ang<D> moment;
    Ang<D> couple;  ///< ObservedContact::couple
  };
  template <class C>
  Vec<D> contact_point(const C& o) const;
  Real shell(std::size_t i) const;

  const particles::Store<D>& s_;
  const std::vector<geometry::Wall<D>>& walls_;
  const std::vector<particles::Material>& materials_;
  Real disk_thickness_;
  MeasureRequest<D> req_;
  bool per_grain_, meshes_ = false;
  Measures<D> m_;
  std::vector<ExactSum> wf_, wt_;
  ExactSum el_, diss_, wpow_;
  long long npair_ = 0, nwall_ = 0;
  Real max_shells_ = 0;
  std::vector<Vec<D>> woff_;
  std::vector<geometry::Pose<D>> pose_;
  std::vector<std::vector<ExactSum>> fp_;
  std::vector<GrainContact> grain_contacts_;
  std::vector<double> mesh_rows_;
  std::vector<std::uint32_t> cand_;
};

/// The measures of the observed contacts obs (this rank's, from ForceKernel::observe) of the
/// store s at time t (walls at their position then): a Measurer given them all. Collective.
template <int D>
Measures<D> measure(const std::vector<contact::ObservedContact<D>>& obs, const particles::Store<D>& s,
                    const std::vector<geometry::Wall<D>>& walls, const std::vector<particles::Material>& materials,
                    Real disk_thickness, Real t, const parallel::Domain<D>& domain, const MeasureRequest<D>& req);

}  // namespace granula::diagnostics

