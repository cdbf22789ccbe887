// core/exact_sum.hpp: each term added exactly, so the sum is the same bits in any order and any
// split (the property the run's totals rely on for rank invariance), and its value is the
// exact sum rounded: checked against sums whose exact value is known.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "granula/core/exact_sum.hpp"

namespace {

using granula::ExactSum;

double sum_of(const std::vector<double>& xs) {
  ExactSum s;
  for (double x : xs) s.add(x);
  return s.value();
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Terms over 600 orders of magnitude, both signs: the same bits in 20 shuffled orders and when
// split into 7 partial sums added together (as ranks would), where the plain double sum varies.
TEST(ExactSum, OrderAndSplitDoNotChangeTheBits) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> mant(-1, 1);
  std::uniform_int_distribution<int> ex(-300, 300);
  std::vector<double> xs(20000);
  for (double& x : xs) x = std::ldexp(mant(rng), ex(rng));
  const double ref = sum_of(xs);
  bool naive_varied = false;
  double naive0 = 0;
  for (double x : xs) naive0 += x;
  for (int k = 0; k < 20; ++k) {
    std::shuffle(xs.begin(), xs.end(), rng);
    EXPECT_TRUE(same_bits(sum_of(xs), ref));
    double naive = 0;
    for (double x : xs) naive += x;
    naive_varied = naive_varied || !same_bits(naive, naive0);
    // Split into 7 parts, reduced through the bins (ExactSum::append_to / from, as sum_all).
    std::vector<long long> total(ExactSum::kSlots, 0);
    for (int p = 0; p < 7; ++p) {
      ExactSum part;
      for (std::size_t i = p; i < xs.size(); i += 7) part.add(xs[i]);
      std::vector<long long> b;
      part.append_to(b);
      for (std::size_t q = 0; q < b.size(); ++q) total[q] += b[q];
    }
    EXPECT_TRUE(same_bits(ExactSum::from(total.data()).value(), ref));
  }
  EXPECT_TRUE(naive_varied) << "the test's terms should defeat a plain double sum";
}

// Exact values: cancellation that a double sum loses entirely, a subnormal, the extremes.
TEST(ExactSum, ValuesAreExact) {
  EXPECT_EQ(sum_of({1e300, 1.0, -1e300}), 1.0);
  EXPECT_EQ(sum_of({1.0, 1e-300, -1.0}), 1e-300);
  EXPECT_EQ(sum_of({0x1p-1074, 0x1p-1074, 0x1p-1074}), 3 * 0x1p-1074);
  EXPECT_EQ(sum_of({std::numeric_limits<double>::max(), -std::numeric_limits<double>::max() / 2}),
            std::numeric_limits<double>::max() / 2);
  EXPECT_EQ(sum_of({-2.5, -0.25, 0.125}), -2.625);
  EXPECT_EQ(sum_of({}), 0.0);
  // 10^6 copies of 0.1 (a double slightly above 1/10): exactly 10^6 times that double,
  // rounded once: the sum of 1e6 terms of 0.1's bits.
  std::vector<double> tenth(1000000, 0.1);
  const long double exact = 1000000.0L * 0.1L;  // (64-bit mantissa: exact for 0.1's 53 bits x 1e6)
  EXPECT_EQ(sum_of(tenth), static_cast<double>(exact));
  EXPECT_TRUE(std::isnan(sum_of({1.0, std::numeric_limits<double>::infinity()})));
}

// scaled_half_negated: -x / 2 exactly (the trapezoidal rule's end corrections); a subnormal
// with its lowest bit set halves to the nearest multiple of 2^-1074 towards zero.
TEST(ExactSum, HalvingIsExact) {
  for (double x : {3.0, -7.5, 0x1p-1073, 123456.789, -1e300, 2.2250738585072014e-308}) {
    ExactSum s;
    s.add(x);
    EXPECT_EQ(s.scaled_half_negated().value(), -x / 2) << x;
  }
  ExactSum odd;
  odd.add(3 * 0x1p-1074);
  EXPECT_EQ(odd.scaled_half_negated().value(), -0x1p-1074);
  // A sum no double holds (2^60 + 3): less its half twice is exactly zero.
  ExactSum s;
  s.add(0x1p60);
  s.add(3.0);
  ExactSum h = s.scaled_half_negated();
  ExactSum z = s;
  z += h;
  z += h;
  EXPECT_EQ(z.value(), 0.0);
  ExactSum half = s;
  half += h;  // (2^60 + 3) / 2 = 2^59 + 1.5, less 2^59: 1.5 exactly
  half.add(-0x1p59);
  EXPECT_EQ(half.value(), 1.5);
}

}  // namespace
