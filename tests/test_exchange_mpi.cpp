// parallel::SparseExchange (the nonblocking-consensus exchange of migration and ghost building)
// against MPI_Alltoallv: random message sizes, empty ones and this rank's own part included,
// over many exchanges made back to back with ranks delayed at random, which its alternating
// tags must keep apart. Every rank's result must be the all-to-all's, byte for byte, and its
// received sizes the all-to-all's counts. Runs under mpiexec at 2, 3 and 4 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <chrono>
#include <cstdint>
#include <random>
#include <thread>
#include <vector>

#include "granula/parallel/mpi_domain.hpp"

namespace {

struct Round {
  std::vector<char> send;
  std::vector<int> bytes;
};

/// Round k of this rank: sizes 0 (a third of them), up to 40 or (every 7th round) up to 5 000
/// bytes to each rank, the bytes a function of (sender, receiver, k, position).
Round make_round(int rank, int size, int k) {
  std::mt19937 rng(static_cast<std::uint32_t>(1000003 * k + 7919 * rank + 17));
  Round r;
  r.bytes.resize(static_cast<std::size_t>(size));
  for (int q = 0; q < size; ++q) {
    const bool empty = rng() % 3 == 0;
    r.bytes[q] = empty ? 0 : static_cast<int>(rng() % (k % 7 == 0 ? 5000 : 40)) + 1;
    for (int b = 0; b < r.bytes[q]; ++b) r.send.push_back(static_cast<char>((rank * 31 + q * 7 + k * 3 + b) & 0xff));
  }
  return r;
}

std::vector<char> alltoallv(const Round& r, int size, std::vector<int>& recv_bytes) {
  recv_bytes.assign(static_cast<std::size_t>(size), 0);
  MPI_Alltoall(r.bytes.data(), 1, MPI_INT, recv_bytes.data(), 1, MPI_INT, MPI_COMM_WORLD);
  std::vector<int> sd(size, 0), rd(size, 0);
  for (int q = 1; q < size; ++q) {
    sd[q] = sd[q - 1] + r.bytes[q - 1];
    rd[q] = rd[q - 1] + recv_bytes[q - 1];
  }
  std::vector<char> out(static_cast<std::size_t>(rd[size - 1] + recv_bytes[size - 1]));
  MPI_Alltoallv(r.send.data(), r.bytes.data(), sd.data(), MPI_BYTE, out.data(), recv_bytes.data(), rd.data(), MPI_BYTE,
                MPI_COMM_WORLD);
  return out;
}

TEST(SparseExchange, EqualsAlltoallvOverManyRoundsBackToBack) {
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  constexpr int kRounds = 400;
  granula::parallel::SparseExchange exchange(MPI_COMM_WORLD, 500);
  std::mt19937 delay(static_cast<std::uint32_t>(rank + 1));
  std::vector<std::vector<char>> got(kRounds);
  std::vector<std::vector<int>> got_bytes(kRounds);
  for (int k = 0; k < kRounds; ++k) {
    // (a rank held back now and then, so that the others race into the next exchanges)
    if (delay() % 5 == 0) std::this_thread::sleep_for(std::chrono::microseconds(delay() % 300));
    const Round r = make_round(rank, size, k);
    got[k] = exchange(r.send, r.bytes, got_bytes[k]);
  }
  int bad_rounds = 0;
  for (int k = 0; k < kRounds; ++k) {
    std::vector<int> want_bytes;
    const std::vector<char> want = alltoallv(make_round(rank, size, k), size, want_bytes);
    if (got[k] != want || got_bytes[k] != want_bytes) ++bad_rounds;
  }
  EXPECT_EQ(bad_rounds, 0) << "of " << kRounds << " exchanges differ from MPI_Alltoallv on rank " << rank;
  // (the test's own check: it compared something)
  long long received = 0;
  for (const auto& g : got) received += static_cast<long long>(g.size());
  EXPECT_GT(received, 0);
}

}  // namespace
