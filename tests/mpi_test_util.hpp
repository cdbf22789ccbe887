// Helpers of the MPI tests: the world's rank and size, rows of plain structs (with an int64
// `id` member) gathered from every rank onto rank 0, sorted by id, and the owned grains' state
// as such rows.
#pragma once
#include <mpi.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "granula/particles/store.hpp"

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

/// One grain's state (id, periodic image, x, v, w, f, tq); unused components stay zero, so
/// memcmp compares exactly the values.
struct StateRow {
  std::int64_t id;
  std::int32_t image[3];
  std::int32_t pad;
  double x[3], v[3], w[3], f[3], tq[3];
};

/// This rank's owned grains as rows (unsorted).
template <int D>
std::vector<StateRow> state_rows(const granula::particles::Store<D>& s) {
  constexpr int A = granula::kAngDim<D>;
  std::vector<StateRow> rows(s.n_owned);
  for (std::size_t i = 0; i < s.n_owned; ++i) {
    StateRow& r = rows[i];
    std::memset(&r, 0, sizeof r);
    r.id = s.id[i];
    for (int d = 0; d < D; ++d) {
      r.x[d] = s.x[i](d);
      r.v[d] = s.v[i](d);
      r.f[d] = s.f[i](d);
      r.image[d] = s.with_images ? s.image[i](d) : 0;
    }
    for (int a = 0; a < A; ++a) {
      r.w[a] = s.w[i](a);
      r.tq[a] = s.tq[i](a);
    }
  }
  return rows;
}

}  // namespace granula_test
