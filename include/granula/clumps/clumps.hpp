// granula::clumps — rigid clumps: irregular grains as rigid ensembles of balls (the paper's
// Fig. 5 shapes, Fig. 6 dipoles), 2D and 3D, serial and MPI, bit-identical for any rank count.
//
// DESIGN
// * Template: the members (body-frame offsets from the centre of mass along the principal
//   axes, radii), mass and principal moments. Mass properties come from the union of the
//   members: exact sums (ball + parallel axis) when no two members overlap, otherwise a
//   volume integral that is exact along x (union of the chords of one grid column, moments
//   of each piece in closed form) and midpoint over the columns, refined (x2) until two
//   successive grids agree to a relative tolerance (1e-4 by default). 2D: the area of the
//   union with the thickness of the thickest disk covering a point (disk_thickness, or 2r
//   per disk as for single disks), so disjoint members weigh what the single disks weigh.
//   Principal axes: Eigen::SelfAdjointEigenSolver, ascending moments, right-handed.
// * Body table (Bodies): id (= the id of member 0; member k has ball id body + k), template,
//   centre of mass x, velocity v, orientation q (2D angle, 3D unit quaternion w,x,y,z, body
//   -> world), angular velocity w and angular momentum L (world frame), the last summed
//   force and torque, flags. It is owned by the rank owning x; every member ball is owned by
//   that same rank too (members travel with the body), so no reverse communication exists:
//   the member forces are all computed where the body lives.
// * Members stay in the ball store (Store::clump = body id, a migrating field) and are
//   skipped by the ball integrators; their x, v, w are set from the body at every stage:
//   x_m = X + R q_m, v_m = V + w x (R q_m), w_m = w. Pairs of one clump are left out of the
//   neighbour list when it is built (an integer compare at list build; the pair loop itself
//   is untouched, so scenes without clumps pay nothing). Walls act on members as on balls.
// * After each force evaluation the member forces and torques F = sum f_m,
//   T = sum (R q_m) x f_m + t_m are summed in member order (a fixed order: rank invariant).
// * Integration (integrate::RigidBodies hooks, called by the ball integrators at the same
//   stage points): RK2 midpoint / RK4 on (X, V, q, w) with dq/dt = 1/2 (0, w) q, renormalised,
//   and Euler's equations in the body frame dw_b/dt = I^-1 (T_b - w_b x I w_b) (3D);
//   velocity Verlet with the angular momentum as the state: half kicks of V and L, drift of X,
//   and the free rotation split along the principal axes (x h/2, y h/2, z h, y h/2, x h/2:
//   the NO_SQUISH splitting, symplectic, L conserved exactly in the absence of torques).
//   Viscosity acts on V and w (Verlet: on V and L, implicit in the second half kick).
// * MPI: at a rebuild every member is first placed at its body's centre of mass, so the
//   ordinary ball migration sends it to the body's owner; the bodies that changed owner are
//   exchanged with Domain::gather_all (few per rebuild); then the members' real positions are
//   restored from the body state. Ghosts are built from the real positions with the width
//   2 r_max + skin + the largest member offset, so every partner of every member is present.
// * Exits: a clump is counted once, when its centre of mass passes below the exit floor
//   (inside a hole widened by the clump's bounding radius); it is removed with its members.
// Depends on: particles, integrate, parallel (domain interface only).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "granula/core/types.hpp"
#include "granula/integrate/integrators.hpp"
#include "granula/parallel/domain.hpp"
#include "granula/particles/store.hpp"

namespace granula::clumps {

/// Orientation: the angle (2D) or the unit quaternion (w, x, y, z) (3D), body -> world.
template <int D>
using Ori = Eigen::Matrix<Real, D == 2 ? 1 : 4, 1>;
template <int D>
using Mat = Eigen::Matrix<Real, D, D>;

template <int D>
Ori<D> identity_orientation();
template <int D>
Mat<D> rotation(const Ori<D>& q);
/// Orientation of a rotation matrix (3D: Eigen's quaternion, w >= 0 not enforced).
template <int D>
Ori<D> orientation_of(const Mat<D>& R);

template <int D>
struct Template {
  std::string name;
  int material = 0;
  AlignedVector<Vec<D>> offset;  ///< body frame: origin at the centre of mass, principal axes
  std::vector<Real> radius;
  Real mass = 0;
  Ang<D> inertia = Ang<D>::Zero();   ///< principal moments, ascending (2D: about z)
  Real bound = 0;                    ///< largest |offset|
  Real extent = 0;                   ///< largest |offset| + radius (bounding sphere)
  Mat<D> axes = Mat<D>::Identity();  ///< principal axes in the input frame (columns, det +1)
  Vec<D> com = Vec<D>::Zero();       ///< centre of mass in the input frame
  std::vector<Real>
      member_mass;  ///< each member's mass as a single ball (dashpots, stability), scaled with a given mass
  int grid = 0;                      ///< columns per axis of the converged integral (0: exact sums)
  Real volume = 0;                   ///< of the union (2D: the mass / density)
  std::size_t size() const { return radius.size(); }
};

/// Mass, centre of mass and second moments of a union of balls (3D) or thick disks (2D).
struct MassProperties {
  Real mass = 0;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();   ///< integral of rho x
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();  ///< integral of rho x x^T
  int grid = 0;
};

/// Numerical integral on a grid of n x n (3D) or n (2D) columns, exact along x.
MassProperties integrate_union(int dim, const std::vector<Eigen::Vector3d>& c, const std::vector<Real>& r,
                               const std::vector<Real>& thickness, Real density, int n);

/// A template from members given in any frame (offsets, radii). Overlapping members: the
/// union is integrated to relative tolerance tol. mass > 0 / inertia given (all > 0)
/// override the computed values (a mass alone scales the inertia with it).
template <int D>
Template<D> make_template(const std::string& name, int material, const AlignedVector<Vec<D>>& offsets,
                          const std::vector<Real>& radii, Real density, Real disk_thickness, Real tol = 1e-4,
                          Real mass = 0, const std::vector<Real>& inertia = {});

/// The body table (owned bodies only; no ghosts).
template <int D>
struct Bodies {
  std::vector<Id> id;
  std::vector<int> tmpl;
  AlignedVector<Vec<D>> x, v;
  AlignedVector<Ori<D>> q;
  AlignedVector<Ang<D>> w, L;
  AlignedVector<Vec<D>> f;
  AlignedVector<Ang<D>> tq;
  std::vector<std::uint8_t> flags;  ///< Store::kCounted

  /// Every field that travels with a body (migration, removal).
  template <class F>
  void for_each_field(F&& fn) {
    fn(id);
    fn(tmpl);
    fn(x);
    fn(v);
    fn(q);
    fn(w);
    fn(L);
    fn(f);
    fn(tq);
    fn(flags);
  }
  std::size_t size() const { return id.size(); }

  // Work arrays (not migrated).
  AlignedVector<Vec<D>> x0, v0, sx, sv;
  AlignedVector<Ori<D>> q0, sq;
  AlignedVector<Ang<D>> w0, sw;
  /// Members of body b: store indices mi[ms[b] .. ms[b+1]) in member order, and their
  /// world-frame offsets R q_m (set with the member states).
  std::vector<std::uint32_t> ms, mi;
  AlignedVector<Vec<D>> rel;
};

template <int D>
class System final : public integrate::RigidBodies<D> {
 public:
  std::vector<Template<D>> templates;
  Bodies<D> bodies;

  int add_template(Template<D> t);
  /// Appends body `id` (members id .. id + n - 1) to this rank's table and its members to s.
  void add(particles::Store<D>& s, Id id, int tmpl, const Vec<D>& x, const Ori<D>& q, const Vec<D>& v, const Ang<D>& w);
  Real max_bound() const;  ///< largest member offset of any template (identical on all ranks)
  Real max_extent() const;

  /// Before migration: every owned member at its body's centre of mass.
  void pin_members(particles::Store<D>& s) const;
  /// Bodies whose centre of mass another rank owns go there (collective).
  void migrate(const parallel::Domain<D>& dom);
  /// After migration, reordering or removal: the member map, bodies without members dropped,
  /// the member states from the body state.
  void attach(particles::Store<D>& s);
  /// Member x, v, w from the body states (the map of the last attach).
  void scatter(particles::Store<D>& s);
  /// Force and torque sums of the members into bodies.f, bodies.tq.
  void gather(const particles::Store<D>& s, bool ball_torques);
  /// Drop the bodies with keep[b] == 0 (their members must be removed from the store too).
  void remove(const std::vector<char>& keep);

  Real kinetic_energy() const;
  /// World angular momentum of body b about its centre of mass from (q, w): R I R^T w.
  Ang<D> angular_momentum(std::size_t b) const;
  /// Inverse mass and world inverse inertia of body b.
  Real inv_mass(std::size_t b) const { return 1 / templates[bodies.tmpl[b]].mass; }

  // integrate::RigidBodies
  void rk2_half(particles::Store<D>& s, const integrate::BodyTerms<D>& b, Real h) override;
  Real rk2_full(particles::Store<D>& s, const integrate::BodyTerms<D>& b, Real h,
                const integrate::ErrorControl* ec) override;
  void verlet_drift(particles::Store<D>& s, const integrate::BodyTerms<D>& b, Real h) override;
  void verlet_kick(particles::Store<D>& s, const integrate::BodyTerms<D>& b, Real h) override;
  void rk4_stage(particles::Store<D>& s, const integrate::BodyTerms<D>& b, int k, Real h) override;
  void restore(particles::Store<D>& s) override;

 private:
  Vec<D> accel(std::size_t b, const integrate::BodyTerms<D>& t) const;
  Ang<D> alpha(std::size_t b, const integrate::BodyTerms<D>& t) const;
  void save_start();
  void sync_L();  ///< L from (q, w) after an RK step
  void sync_w();  ///< w from (q, L) after a Verlet step
};

}  // namespace granula::clumps
