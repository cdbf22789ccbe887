// Helpers of the MPI tests: the world's rank and size, and rows of plain structs (with an
// int64 `id` member) gathered from every rank onto rank 0, sorted by id.
#pragma once
#include <mpi.h>

#include <algorithm>
#include <vector>

namespace granula_test {

inline int world_rank() {
  int r = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &r);
  return r;
}

inline int world_size() {
  int s = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &s);
  return s;
}

/// Every rank's rows on rank 0, sorted by id (empty elsewhere). Row must be trivially
/// copyable (sent as bytes).
template <class Row>
std::vector<Row> gather_by_id(const std::vector<Row>& mine) {
  const int P = world_size();
  int bytes = static_cast<int>(mine.size() * sizeof(Row));
  std::vector<int> counts(P), displs(P, 0);
  MPI_Gather(&bytes, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  for (int r = 1; r < P; ++r) displs[r] = displs[r - 1] + counts[r - 1];
  std::vector<Row> all(world_rank() == 0 ? static_cast<std::size_t>(displs[P - 1] + counts[P - 1]) / sizeof(Row) : 0);
  MPI_Gatherv(mine.data(), bytes, MPI_BYTE, all.data(), counts.data(), displs.data(), MPI_BYTE, 0, MPI_COMM_WORLD);
  std::sort(all.begin(), all.end(), [](const Row& a, const Row& b) { return a.id < b.id; });
  return all;
}

}  // namespace granula_test
