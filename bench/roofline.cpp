// Roofline of the contact loop (issue 8, item 4). Three measurements in one process:
//  1. a memory probe: the STREAM triad a[i] = b[i] + s c[i] over three arrays of 64 MiB
//     (far beyond the caches), best of 10; bytes counted as STREAM does (24 per element);
//  2. a flop probe: independent chains (as many as the registers hold) of x = x m + c (a multiply and an add, never fused:
//     the project builds with -ffp-contract=off), best of 5, once with the instruction set
//     this binary is built for (SSE2: 2 doubles per instruction) and once in a function built
//     for AVX2 (4 doubles) and, where the CPU has it, AVX-512 (8 doubles: the contact block's
//     build there; the machine's peak without FMA), and once one double per
//     instruction (scalar, as most of the contact loop is); the rate of square roots and
//     divisions (8 chains of x = 1 / (sqrt(x) + c));
//  3. the contact loop (ForceKernel::compute) on a dense 3D bed (linear spring, dashpot,
//     regularised friction, onset resolution on, as Verlet calls it): the time of one
//     evaluation, best of 5 blocks of 20, and its operation and traffic counts from the scene's actual pair, contact and
//     wall-candidate counts:
//     - flops (an add, multiply, divide, square root, min/max each count 1), from the code of
//       ForceLoop<3>::compute and ContactLaw::evaluate, per
//         candidate pair (half list)      10: d = x_j - x_i (3), |d|^2 (5), r_i + r_j, its square
//         candidate outside the contact    2: the onset reach test (r_s + reach)^2
//         pair contact                    97: sqrt, 1/R, n (3), delta; the approach rate (8),
//                                             the onset test (2); spring (1), dashpot (3),
//                                             normal force (3); friction: the spin sum
//                                             r_i w_i + r_j w_j (9), v_r (15), v_t (11), |v_t| (6),
//                                             the scale (2), -mu F_e scale (3), the force (3),
//                                             added (3), the moment n x F_t (9); overlap
//                                             statistic (2)
//         pair contact, its terms          6: force and moment in units (the rounding and the
//                                             fixed-point sums are integer operations)
//         grain                            9: the sums to doubles (6), r x moment (3)
//         wall candidate                   9: the plane distance (8) and the test
//         wall contact                   100: as a pair contact, one velocity with no spin
//     - bytes: every array the loop streams, read or written once per evaluation (a lower
//       bound: gathers of x, v, w of partners and the fixed-point sums of both grains of a
//       contact are assumed to hit the cache, as the grains are sorted along the cell grid):
//       per grain x, v, w, radius, material (84 read), f, tq (48 written), its fixed-point sums
//       zeroed and read (96), the list offsets (8); per half entry i, j (8; the bed is
//       monodisperse: one dashpot coefficient); per wall candidate its id and coefficient (10).
// Prints the probes, the counts, the loop's GFLOP/s and GB/s, its arithmetic intensity and
// the fractions of both roofs, and writes bench/results/roofline.csv (one row per quantity)
// for bench/plot_roofline.py.
// Usage (from the repo root): roofline [N balls = 20000] [evaluations per block = 20]
#include <immintrin.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "granula/contact/force_loop.hpp"
#include "granula/contact/pair_block.hpp"
#include "granula/io/case_file.hpp"
#include "granula/neighbor/neighbor_list.hpp"
#include "granula/sim/builder.hpp"

using namespace granula;
using Clock = std::chrono::steady_clock;

namespace {

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

double triad_gbs() {
  const std::size_t n = std::size_t(1) << 23;  // 64 MiB per array
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  double best = 1e30;
  for (int rep = 0; rep < 10; ++rep) {
    const double s = 1.0 + rep * 1e-3;
    const auto t0 = Clock::now();
    for (std::size_t i = 0; i < n; ++i) a[i] = b[i] + s * c[i];
    best = std::min(best, seconds_since(t0));
    if (a[n / 2] < 0) std::puts("");  // keep the stores
  }
  return 24.0 * static_cast<double>(n) / best / 1e9;
}

constexpr int kChains = 32;
constexpr long kIters = 20000000;

template <class Body>
double flops_probe(Body body, int chains = kChains) {
  double best = 1e30, sink = 0;
  for (int rep = 0; rep < 5; ++rep) {
    const auto t0 = Clock::now();
    sink += body();
    best = std::min(best, seconds_since(t0));
  }
  if (sink == 12345.678) std::puts("");
  return 2.0 * chains * static_cast<double>(kIters) / best / 1e9;
}

/// N independent chains of x = x m + c, summed at the end.
template <int N>
[[gnu::always_inline]] inline double chains() {
  double x[N];
  for (int k = 0; k < N; ++k) x[k] = 1.0 + k * 1e-9;
  const double m = 0.999999999, c = 1e-12;
  for (long it = 0; it < kIters; ++it)
    for (int k = 0; k < N; ++k) x[k] = x[k] * m + c;
  double s = 0;
  for (int k = 0; k < N; ++k) s += x[k];
  return s;
}

/// 24 chains: 12 SSE2 registers, with room for the two constants (32 would spill).
constexpr int kSse2Chains = 24;
double chains_baseline() { return chains<kSse2Chains>(); }

/// The same, one double per instruction (the contact loop's code is mostly scalar): 12
/// chains, so that they stay in the 16 registers.
constexpr int kScalarChains = 12;
__attribute__((optimize("no-tree-vectorize"))) double chains_scalar() { return chains<kScalarChains>(); }

/// Square roots and divisions per second (8 independent chains x = 1 / (sqrt(x) + c): the
/// throughput of the unit that serves the contact loop's 2 square roots and 2 divisions).
double sqrt_div_per_s() {
  constexpr int kC = 8;
  constexpr long kN = 20000000;
  double best = 1e30, sink = 0;
  for (int rep = 0; rep < 3; ++rep) {
    double x[kC];
    for (int k = 0; k < kC; ++k) x[k] = 1.5 + k * 1e-3;
    const auto t0 = Clock::now();
    for (long it = 0; it < kN; ++it)
      for (int k = 0; k < kC; ++k) x[k] = 1.0 / (std::sqrt(x[k]) + 0.5);
    best = std::min(best, seconds_since(t0));
    for (int k = 0; k < kC; ++k) sink += x[k];
  }
  if (sink == 12345.678) std::puts("");
  return 2.0 * kC * static_cast<double>(kN) / best;  // one sqrt and one division each
}

__attribute__((target("avx2"))) double chains_avx2() {
  __m256d x[kChains / 4];
  for (int k = 0; k < kChains / 4; ++k) x[k] = _mm256_set_pd(1.0, 1.0 + 1e-9, 1.0 + 2e-9, 1.0 + 3e-9 + k * 1e-9);
  const __m256d m = _mm256_set1_pd(0.999999999), c = _mm256_set1_pd(1e-12);
  for (long it = 0; it < kIters; ++it)
    for (int k = 0; k < kChains / 4; ++k) x[k] = _mm256_add_pd(_mm256_mul_pd(x[k], m), c);
  double s = 0, out[4];
  for (int k = 0; k < kChains / 4; ++k) {
    _mm256_storeu_pd(out, x[k]);
    s += out[0] + out[1] + out[2] + out[3];
  }
  return s;
}

/// The same with AVX-512 (8 doubles an instruction), 32 registers: 24 chains of 8.
constexpr int kAvx512Chains = 24 * 8;
__attribute__((target("avx512f"))) double chains_avx512() {
  __m512d x[kAvx512Chains / 8];
  for (int k = 0; k < kAvx512Chains / 8; ++k)
    x[k] = _mm512_set_pd(1.0, 1.0 + 1e-9, 1.0 + 2e-9, 1.0 + 3e-9, 1.0 + 4e-9, 1.0 + 5e-9, 1.0 + 6e-9,
                         1.0 + 7e-9 + k * 1e-9);
  const __m512d m = _mm512_set1_pd(0.999999999), c = _mm512_set1_pd(1e-12);
  for (long it = 0; it < kIters; ++it)
    for (int k = 0; k < kAvx512Chains / 8; ++k) x[k] = _mm512_add_pd(_mm512_mul_pd(x[k], m), c);
  double s = 0, out[8];
  for (int k = 0; k < kAvx512Chains / 8; ++k) {
    _mm512_storeu_pd(out, x[k]);
    for (double o : out) s += o;
  }
  return s;
}

std::string bed_case(int n) {
  // A lattice of d = 1 mm balls, spacing 0.999 mm (every ball overlaps its neighbours by
  // 1 um, a 0.2 % shell), glass as in bench/_bedlib.py, in a box open at the top.
  const int side = std::max(2, static_cast<int>(std::cbrt(n / 1.6)));
  const double L = side * 0.999e-3 + 1e-6;
  char buf[2048];
  std::snprintf(buf, sizeof buf, R"([simulation]
dimension = 3
dt = 5.08e-7
duration = 1.0
integrator = "verlet"
[contact]
normal = "linear"
friction = "regularized"
[[material]]
name = "glass"
density = 2500.0
stiffness = 1.0e4
friction = 0.5
viscosity = 0.0
damping_ratio = 0.3
[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [%.9g, 1.0, %.9g]
open = ["+y"]
[[particles]]
generator = "lattice"
count = %d
radius = 0.0005
spacing = 0.000999
region = { min = [0.0, 0.0, 0.0], max = [%.9g, 1.0, %.9g] }
)",
                L, L, n, L, L);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "the STREAM triad, the mul+add peaks and the contact loop on a bed, into bench/results/roofline.csv "
      "(run from the repository root)"};
  int n = 20000, per_block = 20;
  app.add_option("balls", n, "balls in the bed")->check(CLI::Range(8, 100000000));
  app.add_option("evaluations_per_block", per_block, "contact-loop evaluations a timed block")
      ->check(CLI::PositiveNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {  // (--help: 0; a bad argument: 2, as granula)
    return app.exit(e) == 0 ? 0 : 2;
  }

  const double bw = triad_gbs();
  const double peak_sse2 = flops_probe(chains_baseline, kSse2Chains);
  const double peak_scalar = flops_probe(chains_scalar, kScalarChains);
  const double peak_avx2 = __builtin_cpu_supports("avx2") ? flops_probe(chains_avx2) : 0;
  const double peak_avx512 = __builtin_cpu_supports("avx512f") ? flops_probe(chains_avx512, kAvx512Chains) : 0;
  const double sqdiv = sqrt_div_per_s();
  std::printf(
      "probe: STREAM triad %.2f GB/s; mul+add peak %.2f GFLOP/s scalar, %.2f (SSE2, this build), %.2f (AVX2), "
      "%.2f (AVX-512; 0: the CPU has none); %.3g square roots + divisions per second\n",
      bw, peak_scalar, peak_sse2, peak_avx2, peak_avx512, sqdiv);

  io::CaseConfig c = io::parse_case_string(bed_case(n), "roofline");
  auto sim = sim::build_simulation<3>(c);
  sim->initialize();
  sim->run_steps(50);  // past the first contacts' transients
  const auto& s = sim->store();

  // The scene's counts, from a list built as the simulation builds its own.
  neighbor::NeighborList<3> nl;
  nl.build(s, sim->time(), sim->skin());
  nl.build_walls(s, sim->walls(), sim->time(), sim->skin());
  const std::size_t grains = s.n_owned, half = nl.pair_count(), wcand = nl.wall_ids().size();
  std::size_t contacts = 0, wcontacts = 0;
  for (std::size_t i = 0; i < grains; ++i) {
    for (std::uint32_t k = nl.offsets()[i]; k < nl.offsets()[i + 1]; ++k) {
      const std::uint32_t j = nl.partners()[k];
      const Real rs = s.radius[i] + s.radius[j];
      if ((s.x[j] - s.x[i]).squaredNorm() < rs * rs) ++contacts;
    }
    for (std::uint32_t k = nl.wall_offsets()[i]; k < nl.wall_offsets()[i + 1]; ++k)
      if (sim->walls()[nl.wall_ids()[k]].gap(s.x[i], sim->time()) < s.radius[i]) ++wcontacts;
  }
  const double flops = 10.0 * half + 2.0 * (half - contacts) + 97.0 * contacts + 6.0 * contacts + 9.0 * grains +
                       9.0 * wcand + 100.0 * wcontacts;
  const double bytes = (84.0 + 48 + 96 + 8) * grains + 8.0 * half + 10.0 * wcand;

  // The contact loop alone (ForceKernel::compute) on that list, with the window Verlet gives
  // it (dt: the onset resolution is on).
  const particles::PairTable pairs(sim->materials());
  auto kernel = contact::make_force_kernel<3>(sim->options().contact);
  Real v2 = 0;
  for (std::size_t i = 0; i < grains; ++i) v2 = std::max(v2, s.v[i].squaredNorm());
  contact::ForceInput<3> in{&s, &nl, &sim->walls(), &pairs, sim->time()};
  in.window = sim->dt();
  in.vmax = std::sqrt(v2);
  kernel->prepare_pairs(in);
  kernel->prepare_walls(in);
  AlignedVector<Vec<3>> f(grains);
  AlignedVector<Ang<3>> tq(grains);
  kernel->compute(in, f, tq);
  double best = 1e30;
  for (int b = 0; b < 5; ++b) {
    const auto t0 = Clock::now();
    for (int k = 0; k < per_block; ++k) kernel->compute(in, f, tq);
    best = std::min(best, seconds_since(t0) / per_block);
  }
  const double gflops = flops / best / 1e9, gbs = bytes / best / 1e9, ai = flops / bytes;
  // The peak of the instruction set the contact block runs in here (simd::detected).
  const simd::Isa isa = simd::detected();
  const double peak = isa == simd::Isa::Avx512 && peak_avx512 > 0   ? peak_avx512
                      : isa != simd::Isa::Baseline && peak_avx2 > 0 ? peak_avx2
                                                                    : peak_sse2;
  const double roof = std::min(peak, ai * bw);
  std::printf(
      "scene: %zu balls, %zu half-list pairs (%.2f per ball), %zu contacts (%.2f per ball), %zu wall candidates, %zu "
      "wall contacts\n",
      grains, half, double(half) / grains, contacts, 2.0 * contacts / grains, wcand, wcontacts);
  std::printf("force evaluation: %.3f ms (%.1f ns per ball); %.3g flops, %.3g bytes per evaluation\n", 1e3 * best,
              1e9 * best / grains, flops, bytes);
  std::printf("loop: %.2f GFLOP/s, %.2f GB/s, arithmetic intensity %.2f flop/byte\n", gflops, gbs, ai);
  // Each pair contact takes 2 square roots and 2 divisions, a wall contact 1 + 1 (planes):
  // the time the square-root/divide unit alone needs at its measured rate.
  const double sqdiv_s = (4.0 * contacts + 2.0 * wcontacts) / sqdiv;
  std::printf("square roots + divisions: %.3g per evaluation, %.1f %% of its time at the probe's rate\n",
              4.0 * contacts + 2.0 * wcontacts, 100 * sqdiv_s / best);
  if (peak_avx512 > 0) std::printf("fractions: %.1f %% of the AVX-512 mul+add peak\n", 100 * gflops / peak_avx512);
  std::printf(
      "fractions: %.1f %% of the scalar mul+add peak, %.1f %% of SSE2, %.1f %% of AVX2, %.1f %% of the triad "
      "bandwidth; "
      "roof at this intensity min(peak of the block's %s, AI x bandwidth) = %.2f GFLOP/s (%s-bound), reached %.1f %%\n",
      100 * gflops / peak_scalar, 100 * gflops / peak_sse2, peak_avx2 > 0 ? 100 * gflops / peak_avx2 : 0.0,
      100 * gbs / bw, simd::name(isa), roof, ai * bw < peak ? "memory" : "compute", 100 * gflops / roof);

  const char* path = "bench/results/roofline.csv";
  if (FILE* csv = std::fopen(path, "w")) {
    std::fprintf(csv, "quantity,value\n");
    std::fprintf(csv, "triad_GBs,%.6g\npeak_scalar_GFLOPs,%.6g\npeak_sse2_GFLOPs,%.6g\npeak_avx2_GFLOPs,%.6g\n", bw,
                 peak_scalar, peak_sse2, peak_avx2);
    std::fprintf(csv, "peak_avx512_GFLOPs,%.6g\nroof_peak_GFLOPs,%.6g\n", peak_avx512, peak);
    std::fprintf(csv, "sqrt_div_per_s,%.6g\nsqrt_div_share,%.6g\n", sqdiv, sqdiv_s / best);
    std::fprintf(csv, "balls,%zu\nhalf_pairs,%zu\ncontacts,%zu\nwall_candidates,%zu\nwall_contacts,%zu\n", grains, half,
                 contacts, wcand, wcontacts);
    std::fprintf(csv, "eval_s,%.6g\nflops,%.6g\nbytes,%.6g\nloop_GFLOPs,%.6g\nloop_GBs,%.6g\nintensity,%.6g\n", best,
                 flops, bytes, gflops, gbs, ai);
    std::fclose(csv);
    std::printf("csv: %s\n", path);
  } else {
    std::fprintf(stderr, "roofline: cannot write %s (run from the repo root)\n", path);
    return 1;
  }
  return 0;
}
