// granula::core — an order-free sum of doubles: each term is added exactly, as an integer
// multiple of the smallest subnormal 2^-1074, into 32-bit chunks held in int64 bins (a
// "superaccumulator"). Integer addition is associative, so the sum's bins, and the double read
// from them, are the same bits whatever order the terms come in and however they are split
// over ranks (add the bins of several accumulators, or MPI-sum them, and normalise). It serves
// the totals that must not depend on the number of ranks but whose terms span many orders of
// magnitude (wall loads, energies, powers), where FixedSum's one unit would not do. About 10
// integer operations a term; 67 bins (536 bytes) an accumulator.
// Written here, not taken from a library: Debian 12 packages none (xsum, ExBLAS are not in it).
// Depends on: nothing but the standard library.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace granula {

class ExactSum {
 public:
  static constexpr int kChunk = 32;                           ///< bits a bin holds once normalised
  static constexpr int kBins = (2098 + kChunk - 1) / kChunk;  ///< 2^-1074 .. 2^1024, + carries

  /// Adds x exactly (a non-finite x makes the sum NaN).
  void add(double x) {
    if (x == 0) return;
    if (!std::isfinite(x)) {
      bad_ = true;
      return;
    }
    int e = 0;
    const double f = std::frexp(x, &e);  // x = f 2^e, 0.5 <= |f| < 1
    // x = m 2^(e - 53) with |m| < 2^53; the bit position of m's lowest bit above 2^-1074
    // (a subnormal's m has its low bits zero: exact either way).
    auto m = static_cast<std::int64_t>(std::ldexp(f, 53));
    int p = e - 53 + 1074;
    if (p < 0) {  // (subnormal: shift m down, exactly: its low bits are zero)
      m >>= -p;   // (arithmetic shift of a value whose dropped bits are zero)
      p = 0;
    }
    const bool neg = m < 0;
    const unsigned __int128 v = static_cast<unsigned __int128>(neg ? -m : m) << (p % kChunk);
    const int c = p / kChunk;
    const auto lo = static_cast<std::int64_t>(v & kMask), mid = static_cast<std::int64_t>((v >> 32) & kMask),
               hi = static_cast<std::int64_t>(v >> 64);
    if (neg) {
      bin_[c] -= lo;
      bin_[c + 1] -= mid;
      bin_[c + 2] -= hi;
    } else {
      bin_[c] += lo;
      bin_[c + 1] += mid;
      bin_[c + 2] += hi;
    }
    if (++adds_ == kNormaliseEvery) normalise();
  }

  ExactSum& operator+=(const ExactSum& o) {
    normalise();
    ExactSum b = o;
    b.normalise();
    for (int k = 0; k < kBins; ++k) bin_[k] += b.bin_[k];
    bad_ = bad_ || o.bad_;
    normalise();
    return *this;
  }

  /// The sum, rounded to a double from its normalised bins (the same bins give the same
  /// double: the order of the terms does not enter).
  double value() const {
    ExactSum s = *this;
    s.normalise();
    if (s.bad_) return std::numeric_limits<double>::quiet_NaN();
    // From the top bin down: the leading bins decide the double; the rest only round it.
    double out = 0;
    for (int k = kBins - 1; k >= 0; --k)
      if (s.bin_[k] != 0) out += std::ldexp(static_cast<double>(s.bin_[k]), kChunk * k - 1074);
    return out;
  }

  /// The bins for a reduction over ranks (normalised: each below 2^32 but the top one, so that
  /// up to 2^31 ranks can be summed without overflow), and back. Slot kBins holds the NaN flag.
  void append_to(std::vector<long long>& out) const {
    ExactSum s = *this;
    s.normalise();
    for (int k = 0; k < kBins; ++k) out.push_back(s.bin_[k]);
    out.push_back(s.bad_ ? 1 : 0);
  }
  static constexpr std::size_t kSlots = kBins + 1;
  static ExactSum from(const long long* in) {
    ExactSum s;
    for (int k = 0; k < kBins; ++k) s.bin_[k] = in[k];
    s.bad_ = in[kBins] != 0;
    s.normalise();
    return s;
  }

  void clear() { *this = ExactSum(); }

 private:
  static constexpr std::int64_t kMask = (std::int64_t{1} << kChunk) - 1;
  static constexpr int kNormaliseEvery = 1 << 30;  ///< terms below 2^32 a bin: no overflow before

  /// Carries each bin's excess into the next: every bin but the top one in [0, 2^32).
  void normalise() {
    for (int k = 0; k + 1 < kBins; ++k) {
      const std::int64_t carry = bin_[k] >> kChunk;  // (floor division: arithmetic shift)
      bin_[k] -= carry * (std::int64_t{1} << kChunk);
      bin_[k + 1] += carry;
    }
    adds_ = 0;
  }

  std::array<std::int64_t, kBins> bin_{};
  int adds_ = 0;
  bool bad_ = false;
};

}  // namespace granula
