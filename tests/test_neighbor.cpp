// The cell-grid Verlet list (a half list) against a brute-force O(N^2) search on random
// polydisperse packings, in 2D and 3D, owned + ghost particles: every pair once, under the
// side the rule names.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "granula/neighbor/neighbor_list.hpp"

using namespace granula;

namespace {
template <int D>
void compare(int n, Real rmin, Real rmax, Real skin, unsigned seed, std::size_t n_owned_frac_div) {
  particles::Store<D> s;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<Real> ux(0, 1), ur(rmin, rmax);
  for (int i = 0; i < n; ++i) {
    Vec<D> x;
    for (int d = 0; d < D; ++d) x(d) = ux(rng);
    s.push_back(1000 + (i * 7919) % n, 0, ur(rng), 1, 1, x, Vec<D>::Zero(), Ang<D>::Zero());
  }
  s.n_owned = static_cast<std::size_t>(n) / n_owned_frac_div;  // the rest act as ghosts
  neighbor::NeighborList<D> nl;
  nl.build(s, 0, skin);
  const auto ref = neighbor::brute_force_pairs(s, skin);
  std::size_t total = 0, owned_pairs = 0, ghost_pairs = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    std::vector<std::uint32_t> got(nl.partners().begin() + nl.offsets()[i],
                                   nl.partners().begin() + nl.offsets()[i + 1]);
    std::vector<std::uint32_t> want;
    for (std::uint32_t j : ref[i])
      if (j >= s.n_owned || s.id[i] < s.id[j]) want.push_back(j);
    std::sort(got.begin(), got.end());
    std::sort(want.begin(), want.end());
    ASSERT_EQ(got, want) << "particle " << i;
    total += got.size();
    for (std::uint32_t j : ref[i]) (j < s.n_owned ? owned_pairs : ghost_pairs) += 1;
  }
  // Each owned pair once (the brute force has it from both sides), each ghost pair once.
  EXPECT_EQ(total, owned_pairs / 2 + ghost_pairs);
  EXPECT_EQ(nl.pair_count(), total);
  EXPECT_GT(owned_pairs + ghost_pairs, s.n_owned / 2)
      << "the test must exercise real pairs (counted from both sides, as before)";
}
}  // namespace

TEST(NeighborList, MatchesBruteForce2D) {
  compare<2>(2000, 0.002, 0.008, 0.001, 1, 1);
  compare<2>(1500, 0.001, 0.01, 0.002, 2, 2);  // radius ratio 10, half of them ghosts
}

TEST(NeighborList, MatchesBruteForce3D) {
  compare<3>(3000, 0.01, 0.03, 0.003, 3, 1);
  compare<3>(2000, 0.005, 0.05, 0.005, 4, 3);
}

TEST(NeighborList, EachPairUnderTheSmallerId) {
  particles::Store<2> s;
  for (int i = 0; i < 5; ++i) s.push_back(10 - i, 0, 0.6, 1, 1, Vec<2>(i * 1.0, 0), Vec<2>::Zero(), Ang<2>::Zero());
  s.n_owned = 5;
  neighbor::NeighborList<2> nl;
  nl.build(s, 0, 0.1);
  // A chain: particle k (id 10 - k) touches k - 1 and k + 1; the pair (k, k + 1) is listed
  // under k + 1, the smaller id. Particle 0 (id 10) lists nothing, particle 2 (id 8) lists 1.
  auto of = [&](int i) {
    return std::vector<std::uint32_t>(nl.partners().begin() + nl.offsets()[i],
                                      nl.partners().begin() + nl.offsets()[i + 1]);
  };
  EXPECT_TRUE(of(0).empty());
  EXPECT_EQ(of(2), (std::vector<std::uint32_t>{1}));
  EXPECT_EQ(of(4), (std::vector<std::uint32_t>{3}));
  // With particles 3 and 4 as ghosts: the pair (2, 3) is listed under 2 (the owned side) and
  // 2 keeps (2, 1).
  s.n_owned = 3;
  nl.build(s, 0, 0.1);
  EXPECT_EQ(of(2), (std::vector<std::uint32_t>{1, 3}));
}
