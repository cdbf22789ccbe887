// granula::geometry — motion laws of walls: a wall's offset from its rest position and its
// velocity, known at every time; optionally a rotation about an axis through a point (which
// moves with the offset), composed with it. Depends on: core.
#pragma once
#include <cmath>

#include "granula/core/types.hpp"

namespace granula::geometry {

/// A wall's placement at one time: x_world = R (x_rest - c) + c + off, and the velocity of its
/// material point at x, v(x) = vel + omega x (x - c - off). Formed once per force evaluation
/// (Motion::pose); without rotation the transforms are the translation alone (R = I, omega = 0).
template <int D>
struct Pose {
  using Mat = Eigen::Matrix<Real, D, D>;
  Vec<D> off = Vec<D>::Zero();  ///< translation from the rest position
  Vec<D> vel = Vec<D>::Zero();  ///< the translation's velocity
  bool rotating = false;
  Vec<D> c = Vec<D>::Zero();  ///< the rotation centre at rest (it moves with off)
  Mat R = Mat::Identity();
  Ang<D> omega = Ang<D>::Zero();  ///< rad/s (2D: about z)

  Vec<D> to_rest(const Vec<D>& x) const {
    if (!rotating) return x - off;
    return R.transpose() * (x - c - off) + c;
  }
  Vec<D> from_rest(const Vec<D>& p) const {
    if (!rotating) return p + off;
    return R * (p - c) + c + off;
  }
  /// A direction from the rest frame to the world.
  Vec<D> dir_from_rest(const Vec<D>& n) const { return rotating ? Vec<D>(R * n) : n; }
  /// The velocity of the wall's material point at x (world).
  Vec<D> velocity_at(const Vec<D>& x) const {
    if (!rotating) return vel;
    const Vec<D> r = x - c - off;
    if constexpr (D == 2) {
      return vel + Vec<D>(-omega(0) * r(1), omega(0) * r(0));
    } else {
      return vel + omega.cross(r);
    }
  }
};

template <int D>
struct Motion {
  enum class Kind { Static, Harmonic, Linear };
  /// The rotation's law: none, a constant angular velocity (angle = omega t + phase), or a
  /// harmonic angle (angle = amplitude sin(2 pi f t + phase)).
  enum class Spin { None, Constant, Harmonic };
  Kind kind = Kind::Static;
  Vec<D> axis = Vec<D>::Zero();      ///< unit direction of a harmonic motion
  Real amplitude = 0;                ///< m
  Real frequency = 0;                ///< Hz
  Real phase = 0;                    ///< rad
  Vec<D> velocity = Vec<D>::Zero();  ///< m/s, for Linear

  Spin spin = Spin::None;
  Vec<3> rot_axis = Vec<3>(0, 0, 1);   ///< unit axis of the rotation (2D: z)
  Vec<D> rot_center = Vec<D>::Zero();  ///< a point of the axis, at rest
  Real omega = 0;                      ///< Constant: rad/s
  Real rot_amplitude = 0;              ///< Harmonic: rad
  Real rot_frequency = 0;              ///< Harmonic: Hz
  Real rot_phase = 0;                  ///< rad
  /// The largest distance from the rotation centre at which a grain can meet the wall (m): set
  /// by the simulation from the grains at each wall-candidate build, for the speed bounds.
  Real radius = 0;

  static Motion harmonic(const Vec<D>& axis, Real amplitude, Real frequency, Real phase = 0) {
    Motion m;
    m.kind = Kind::Harmonic;
    m.axis = axis.normalized();
    m.amplitude = amplitude;
    m.frequency = frequency;
    m.phase = phase;
    return m;
  }
  static Motion linear(const Vec<D>& v) {
    Motion m;
    m.kind = Kind::Linear;
    m.velocity = v;
    return m;
  }
  /// Adds a rotation at a constant rate omega (rad/s) about axis through center.
  Motion& rotate(const Vec<D>& center, const Vec<3>& ax, Real rate, Real phase0 = 0) {
    spin = Spin::Constant;
    rot_center = center;
    rot_axis = ax.normalized();
    omega = rate;
    rot_phase = phase0;
    return *this;
  }
  /// Adds a harmonic rotation, angle = amp sin(2 pi f t + phase0).
  Motion& oscillate(const Vec<D>& center, const Vec<3>& ax, Real amp, Real f, Real phase0 = 0) {
    spin = Spin::Harmonic;
    rot_center = center;
    rot_axis = ax.normalized();
    rot_amplitude = amp;
    rot_frequency = f;
    rot_phase = phase0;
    return *this;
  }

  /// Displacement from the rest position at time t.
  Vec<D> offset(Real t) const {
    switch (kind) {
      case Kind::Harmonic:
        return axis * (amplitude * std::sin(2 * kPi * frequency * t + phase));
      case Kind::Linear:
        return velocity * t;
      default:
        return Vec<D>::Zero();
    }
  }
  Vec<D> vel(Real t) const {
    switch (kind) {
      case Kind::Harmonic:
        return axis * (amplitude * 2 * kPi * frequency * std::cos(2 * kPi * frequency * t + phase));
      case Kind::Linear:
        return velocity;
      default:
        return Vec<D>::Zero();
    }
  }
  bool rotating() const { return spin != Spin::None; }
  /// The rotation angle at time t (rad).
  Real angle(Real t) const {
    switch (spin) {
      case Spin::Constant:
        return omega * t + rot_phase;
      case Spin::Harmonic:
        return rot_amplitude * std::sin(2 * kPi * rot_frequency * t + rot_phase);
      default:
        return 0;
    }
  }
  /// d angle / dt at time t (rad/s).
  Real rate(Real t) const {
    switch (spin) {
      case Spin::Constant:
        return omega;
      case Spin::Harmonic:
        return rot_amplitude * 2 * kPi * rot_frequency * std::cos(2 * kPi * rot_frequency * t + rot_phase);
      default:
        return 0;
    }
  }
  /// The largest |rate| the rotation ever has.
  Real max_rate() const {
    switch (spin) {
      case Spin::Constant:
        return std::abs(omega);
      case Spin::Harmonic:
        return std::abs(rot_amplitude) * 2 * kPi * rot_frequency;
      default:
        return 0;
    }
  }

  /// The placement at time t (the translation and, if any, the rotation's matrix).
  Pose<D> pose(Real t) const {
    Pose<D> p;
    p.off = offset(t);
    p.vel = vel(t);
    if (spin == Spin::None) return p;
    p.rotating = true;
    p.c = rot_center;
    const Real a = angle(t), w = rate(t);
    if constexpr (D == 2) {
      const Real cs = std::cos(a), sn = std::sin(a);
      p.R << cs, -sn, sn, cs;
      p.omega(0) = w;
    } else {
      p.R = Eigen::AngleAxis<Real>(a, rot_axis).toRotationMatrix();
      p.omega = rot_axis * w;
    }
    return p;
  }

  /// Largest speed of the wall's points that grains can meet (for the neighbour-list skin
  /// check): the translation's, plus the rotation's at `radius`.
  Real max_speed() const {
    Real s = 0;
    switch (kind) {
      case Kind::Harmonic:
        s = std::abs(amplitude) * 2 * kPi * frequency;
        break;
      case Kind::Linear:
        s = velocity.norm();
        break;
      default:
        break;
    }
    return spin == Spin::None ? s : s + max_rate() * radius;
  }
  /// The same bound at time t.
  Real speed_at(Real t) const {
    const Real s = vel(t).norm();
    return spin == Spin::None ? s : s + std::abs(rate(t)) * radius;
  }
  /// An upper bound of how far a wall point within `radius` of the centre moved between t0
  /// and t1 (the translation's distance plus the rotation's arc).
  Real displacement(Real t0, Real t1) const {
    const Real d = (offset(t1) - offset(t0)).norm();
    return spin == Spin::None ? d : d + std::abs(angle(t1) - angle(t0)) * radius;
  }
  bool moving() const { return kind != Kind::Static || spin != Spin::None; }
};

}  // namespace granula::geometry
