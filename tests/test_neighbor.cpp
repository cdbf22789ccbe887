// The cell-grid Verlet list against a brute-force O(N^2) search on random polydisperse
// packings, in 2D and 3D, owned + ghost particles.
#include <gtest/gtest.h>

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
  std::size_t total = 0;
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    std::vector<std::uint32_t> got(nl.partners().begin() + nl.offsets()[i], nl.partners().begin() + nl.offsets()[i + 1]);
    ASSERT_EQ(got, ref[i]) << "particle " << i;
    total += got.size();
  }
  EXPECT_GT(total, s.n_owned / 2) << "the test must exercise real pairs";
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

TEST(NeighborList, SortedByPartnerId) {
  particles::Store<2> s;
  for (int i = 0; i < 5; ++i)
    s.push_back(10 - i, 0, 0.6, 1, 1, Vec<2>(i * 1.0, 0), Vec<2>::Zero(), Ang<2>::Zero());
  s.n_owned = 5;
  neighbor::NeighborList<2> nl;
  nl.build(s, 0, 0.1);
  // Particle 2 (id 8) touches 1 (id 9) and 3 (id 7): listed as 3 then 1.
  std::vector<std::uint32_t> got(nl.partners().begin() + nl.offsets()[2], nl.partners().begin() + nl.offsets()[3]);
  EXPECT_EQ(got, (std::vector<std::uint32_t>{3, 1}));
}
