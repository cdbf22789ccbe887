// The network's two figures for bench/scaling_model.py, measured with the same Open MPI the
// run uses: the latency of a small message (half a ping-pong round trip of 8 bytes between
// ranks 0 and 1), the bandwidth of a large one (half a round trip of 4 MiB) and the time of
// one 8-byte MPI_Allreduce over all ranks. Medians of several repetitions.
//   mpirun -np 2 build/bench/net_probe            # prints one line of key=value
#include <mpi.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <vector>

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// Half the round trip of `bytes` between ranks 0 and 1, seconds (the median of `reps` means).
double half_round_trip(int rank, std::size_t bytes, int iters, int reps) {
  std::vector<char> buf(std::max<std::size_t>(bytes, 1));
  std::vector<double> t;
  for (int r = 0; r < reps; ++r) {
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime();
    for (int i = 0; i < iters; ++i) {
      if (rank == 0) {
        MPI_Send(buf.data(), static_cast<int>(bytes), MPI_BYTE, 1, 7, MPI_COMM_WORLD);
        MPI_Recv(buf.data(), static_cast<int>(bytes), MPI_BYTE, 1, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      } else if (rank == 1) {
        MPI_Recv(buf.data(), static_cast<int>(bytes), MPI_BYTE, 0, 7, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        MPI_Send(buf.data(), static_cast<int>(bytes), MPI_BYTE, 0, 7, MPI_COMM_WORLD);
      }
    }
    t.push_back((MPI_Wtime() - t0) / (2.0 * iters));
  }
  return median(t);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "this machine's MPI latency, bandwidth and allreduce time (bench/scaling_model.py reads them); "
      "run it as mpirun -np 2 net_probe"};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {  // (--help: 0; a bad argument: 2, as granula)
    return app.exit(e) == 0 ? 0 : 2;
  }
  MPI_Init(&argc, &argv);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  if (size < 2) {
    if (rank == 0) std::fprintf(stderr, "net_probe: run it on 2 or more ranks (mpirun -np 2)\n");
    MPI_Finalize();
    return 2;
  }
  const double lat = half_round_trip(rank, 8, 2000, 7);
  constexpr std::size_t big = 4u << 20;
  const double t_big = half_round_trip(rank, big, 20, 7);
  std::vector<double> t;
  for (int r = 0; r < 7; ++r) {
    double x = rank, y = 0;
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime();
    constexpr int iters = 2000;
    for (int i = 0; i < iters; ++i) MPI_Allreduce(&x, &y, 1, MPI_DOUBLE, MPI_MAX, MPI_COMM_WORLD);
    t.push_back((MPI_Wtime() - t0) / iters);
  }
  const double ar = median(t);
  if (rank == 0)
    std::printf("ranks=%d latency_s=%.4g bandwidth_Bps=%.4g allreduce_s=%.4g\n", size, lat,
                static_cast<double>(big) / std::max(t_big - lat, 1e-12), ar);
  MPI_Finalize();
  return 0;
}
