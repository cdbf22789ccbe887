// Output throughput: F frames of N synthetic 3D balls (id, radius, position, velocity,
// angular velocity: 8 + 10 x 8 = 88 bytes a ball) written through io::H5Writer by every rank
// of MPI_COMM_WORLD (N / P balls each), as granula run writes them. Prints one line:
//   output_bench: ranks P balls N frames F bytes B write_s W sync_s S frame_s T
// write_s: the frames (barrier to barrier) and close; sync_s: then fdatasync of the file on
// rank 0 (what dd conv=fdatasync counts); frame_s: write_s / F.
// Usage: mpirun -np P output_bench DIR N F
#include <fcntl.h>
#include <mpi.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "granula/io/h5_writer.hpp"

int main(int argc, char** argv) {
  MPI_Init(&argc, &argv);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  if (argc < 4) {
    if (rank == 0) std::fprintf(stderr, "usage: output_bench DIR N FRAMES\n");
    MPI_Finalize();
    return 2;
  }
  const std::string dir = argv[1];
  const long long n = std::atoll(argv[2]);
  const int frames = std::atoi(argv[3]);
  const long long lo = n * rank / size, hi = n * (rank + 1) / size, m = hi - lo;
  std::vector<std::int64_t> id(m);
  std::vector<double> radius(m, 5e-4), pos(3 * m), vel(3 * m), ang(3 * m);
  for (long long i = 0; i < m; ++i) {
    const long long g = lo + i;
    id[i] = g;
    pos[3 * i] = 1e-3 * (g % 100);
    pos[3 * i + 1] = 1e-3 * ((g / 10000) % 100);
    pos[3 * i + 2] = 1e-3 * ((g / 100) % 100);
    for (int d = 0; d < 3; ++d) {
      vel[3 * i + d] = 1e-3 * d + 1e-9 * g;
      ang[3 * i + d] = 0.5 * d - 1e-9 * g;
    }
  }
  double write_s = 0, sync_s = 0;
  {
    granula::io::H5Writer w(MPI_COMM_WORLD, dir, 3, "# output_bench\n");
    MPI_Barrier(MPI_COMM_WORLD);
    const double t0 = MPI_Wtime();
    for (int f = 0; f < frames; ++f) {
      granula::io::Frame fr;
      fr.time = 0.02 * f;
      fr.step = f;
      fr.n_local = static_cast<std::size_t>(m);
      fr.int_fields.push_back({"id", id.data()});
      fr.fields.push_back({"radius", 1, radius.data()});
      fr.fields.push_back({"position", 3, pos.data()});
      fr.fields.push_back({"velocity", 3, vel.data()});
      fr.fields.push_back({"angular_velocity", 3, ang.data()});
      fr.globals.emplace_back("wall_offset", std::vector<double>{0, 0, 0});
      w.write_frame(fr);
      for (auto& p : pos) p += 1e-7;
    }
    w.close();
    MPI_Barrier(MPI_COMM_WORLD);
    write_s = MPI_Wtime() - t0;
    if (rank == 0) {
      const double t1 = MPI_Wtime();
      const int fd = open(w.path().c_str(), O_RDONLY);
      if (fd >= 0) {
        fdatasync(fd);
        close(fd);
      }
      sync_s = MPI_Wtime() - t1;
    }
  }
  if (rank == 0) {
    const double bytes = static_cast<double>(n) * 88.0 * frames;
    std::printf("output_bench: ranks %d balls %lld frames %d bytes %.0f write_s %.6g sync_s %.6g frame_s %.6g\n", size,
                n, frames, bytes, write_s, sync_s, write_s / frames);
  }
  MPI_Finalize();
  return 0;
}
