// granula::geometry — motion laws of walls: a wall's offset from its rest position and its
// velocity, known at every time. Depends on: core.
#pragma once
#include <cmath>

#include "granula/core/types.hpp"

namespace granula::geometry {

template <int D>
struct Motion {
  enum class Kind { Static, Harmonic, Linear };
  Kind kind = Kind::Static;
  Vec<D> axis = Vec<D>::Zero();      ///< unit direction of a harmonic motion
  Real amplitude = 0;                ///< m
  Real frequency = 0;                ///< Hz
  Real phase = 0;                    ///< rad
  Vec<D> velocity = Vec<D>::Zero();  ///< m/s, for Linear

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
  /// Largest speed the wall ever has (for the neighbour-list skin check).
  Real max_speed() const {
    switch (kind) {
      case Kind::Harmonic:
        return std::abs(amplitude) * 2 * kPi * frequency;
      case Kind::Linear:
        return velocity.norm();
      default:
        return 0;
    }
  }
  bool moving() const { return kind != Kind::Static; }
};

}  // namespace granula::geometry
