// Checkpoint cost: a checkpoint of N synthetic 3D balls (every migrating field of
// particles::Store<3>, 165 bytes a ball, as granula run writes it) written through
// io::write_checkpoint by every rank of MPI_COMM_WORLD (N / P balls each), then read back as
// a restart reads it (io::read_checkpoint_grains: every rank reads every grain). R repeats,
// write and read alternating; prints one line with the medians:
//   checkpoint_bench: ranks P balls N bytes B write_s W read_s R
// write_s: write_checkpoint (temporary file, flush, close, fsync, rotation), barrier to
// barrier; read_s: read_checkpoint_grains (from the page cache after the write).
// Usage: mpirun -np P checkpoint_bench DIR N [REPEATS]
#include <mpi.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "granula/io/checkpoint.hpp"

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  if (argc < 3) {
    if (rank == 0) std::fprintf(stderr, "usage: checkpoint_bench DIR N [REPEATS]\n");
    MPI_Finalize();
    return 2;
  }
  const std::string dir = argv[1];
  const long long n = std::atoll(argv[2]);
  const int repeats = argc > 3 ? std::max(1, std::atoi(argv[3])) : 3;
  if (rank == 0) std::filesystem::create_directories(dir);
  MPI_Barrier(MPI_COMM_WORLD);
  const long long lo = n * rank / size, hi = n * (rank + 1) / size;
  granula::particles::Store<3> s;
  s.reserve(static_cast<std::size_t>(hi - lo));
  for (long long g = lo; g < hi; ++g) {  // distinct values in every field (no constant runs)
    const double u = 1e-9 * static_cast<double>(g);
    const granula::Vec<3> x(1e-3 * (g % 100) + u, 1e-3 * ((g / 10000) % 100), 1e-3 * ((g / 100) % 100) - u);
    s.push_back(g, static_cast<int>(g % 3), 5e-4 + u, 1.0 / (1 + u), 2.0 / (1 + u), x, granula::Vec<3>(u, -u, 2 * u),
                granula::Vec<3>(0.5 - u, u, -u));
    s.f.back() = granula::Vec<3>(u, 3 * u, -u);
    s.tq.back() = granula::Vec<3>(-u, u, 7 * u);
  }
  s.n_owned = s.size();
  granula::io::CheckpointState st;
  st.dimension = 3;
  st.case_file = "<checkpoint_bench>";
  st.case_text = "# checkpoint_bench\n";
  std::vector<double> write_s, read_s;
  for (int r = 0; r < repeats; ++r) {
    MPI_Barrier(MPI_COMM_WORLD);
    double t0 = MPI_Wtime();
    granula::io::write_checkpoint<3>(MPI_COMM_WORLD, dir, st, s);
    MPI_Barrier(MPI_COMM_WORLD);
    write_s.push_back(MPI_Wtime() - t0);
    granula::particles::Store<3> all;
    t0 = MPI_Wtime();
    granula::io::read_checkpoint_grains<3>(MPI_COMM_WORLD, (std::filesystem::path(dir) / "checkpoint.h5").string(),
                                           all);
    MPI_Barrier(MPI_COMM_WORLD);
    read_s.push_back(MPI_Wtime() - t0);
    if (all.size() != static_cast<std::size_t>(n)) {
      if (rank == 0) std::fprintf(stderr, "checkpoint_bench: read %zu balls, wrote %lld\n", all.size(), n);
      MPI_Abort(MPI_COMM_WORLD, 1);
    }
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  if (rank == 0) {
    const auto bytes = std::filesystem::file_size(std::filesystem::path(dir) / "checkpoint.h5");
    std::printf("checkpoint_bench: ranks %d balls %lld bytes %llu write_s %.4f read_s %.4f\n", size, n,
                static_cast<unsigned long long>(bytes), median(write_s), median(read_s));
  }
  MPI_Finalize();
  return 0;
}
