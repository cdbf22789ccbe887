// granula::contact — order-free force sums. A grain's contact force is a sum over its
// contacts, and floating-point addition is not associative: summed in whatever order a rank's
// lists hold them, the same grain gets different bits on different rank counts. Instead each
// term is rounded once to an integer multiple of a unit u and the integers are added: integer
// addition is exact and associative, so a grain's sum has the same bits whatever the order, and
// the contact loop adds each pair's force to both of its grains as it evaluates it (no
// per-contact storage, no second pass over the grains' lists in partner order).
//
// The unit is a power of two, 2^-47 of the reference force F_ref, the force of the stiffest
// pair of grain materials (walls are summed apart) at an overlap of the largest radius
// (ForceLoop::force_unit); where materials differ enough in stiffness for their units to
// differ, each grain's sums are in its own material's unit (F_ref of the stiffest pair that
// material is part of), and a pair's force is rounded once for each grain: 7e-15 F_ref, or 7e-13 of a
// contact force at a shell-thick overlap (1 % of the radius), far below every discretisation
// error of the scheme (and the same on every rank: from the pair table and the run's largest
// radius). A term must be below 2^51 units (16 F_ref: an overlap of 16 radii, or a dashpot
// force that only a blown-up state reaches, since c v ~ 2 zeta k (v / omega) and v / omega is
// an impact's peak overlap); the contact loop turns a larger or non-finite one into NaN forces
// (the blow-up guard's business). A grain's sum wraps only beyond 2^63 units (2^16 F_ref).
//
// Rounding: y + 1.5 2^52 has unit spacing for |y| < 2^51, so its bits minus those of
// 1.5 2^52 are y rounded to the nearest integer, ties to even (vectorises with AVX2, which has
// no packed double -> int64 conversion). Symmetric, round(-y) = -round(y), so a pair's two
// terms cancel exactly. Depends on: core.
#pragma once
#include <bit>
#include <cmath>
#include <cstdint>

#include "granula/core/types.hpp"

namespace granula::contact {

struct FixedSum {
  static constexpr int kUnitBits = 47;    ///< the reference force is below 2^47 units
  static constexpr Real kLimit = 0x1p51;  ///< a term's bound, in units (16 reference forces)

  /// The unit for a reference force fref > 0 (a power of two: scaling by it is exact).
  static Real unit_for(Real fref) {
    if (!(fref > 0) || !std::isfinite(fref)) fref = 1;
    return std::ldexp(Real(1), std::ilogb(fref) + 1 - kUnitBits);
  }

  /// y in units, |y| < kLimit: y rounded to an integer (nearest, ties to even), as the bits
  /// of a two's-complement int64 (summed as unsigned: wrap-around, never undefined).
  [[gnu::always_inline]] static std::uint64_t round(Real y) {
    constexpr Real kMagic = 0x1.8p52;
    return std::bit_cast<std::uint64_t>(y + kMagic) - std::bit_cast<std::uint64_t>(kMagic);
  }

  /// A sum of rounded terms times the unit (one rounding).
  static Real value(std::uint64_t sum, Real unit) { return static_cast<Real>(static_cast<std::int64_t>(sum)) * unit; }
};

}  // namespace granula::contact
