// The set-up's checks of the grains before they are added (sim/builder.cpp): their overlaps
// with each other, and the memory the case needs against what the machine has.
#include "builder_checks.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <string>
#include <unordered_map>

#include "granula/core/error.hpp"

namespace granula::sim {

namespace {

/// A number to three significant digits, for the memory message.
std::string three(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

/// The bytes a grain takes at the set-up's peak on the rank that keeps it (bench/setup_memory:
/// 264-303 a grain of lattice and file blocks at 10^5-10^6 balls, 1 rank), and those every rank
/// holds for every grain of the case while it generates them (the placements twice and the
/// positions: builder's `placed`, `blocks` and `all`).
constexpr double kKeptBytes = 270, kGeneratedBytes = 2 * sizeof(GrainSpec) + 3 * sizeof(double);

/// The memory available to each rank: MemAvailable of /proc/meminfo shared by the ranks on this
/// machine (OMPI_COMM_WORLD_LOCAL_SIZE, else 1); 0 where unknown.
double available_bytes_per_rank() {
  std::ifstream in("/proc/meminfo");
  std::string key;
  double kb = 0;
  while (in >> key) {
    if (key == "MemAvailable:") {
      in >> kb;
      break;
    }
    in.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
  }
  int local = 1;
  if (const char* e = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE")) local = std::max(1, std::atoi(e));
  return kb * 1024 / local;
}

}  // namespace

namespace detail {

std::string position(const Coords& x) {
  std::string s = "(";
  for (std::size_t d = 0; d < x.size(); ++d) s += (d ? ", " : "") + format_number(x[d]);
  return s + ")";
}

/// The overlap a block's grains may start with, as a fraction of the (smaller) radius: the
/// shell, or for a grain file (generator = "file"), which may hold the state of an earlier run
/// compressed beyond it, up to the blow-up guard's max_overlap (the state a run accepts).
Real allowed_overlap(const io::CaseConfig& c, const io::BlockCfg& b) {
  const Real shell = c.materials[c.material_index(b.material, b.origin, "material")].shell;
  return b.generator == "file" ? std::max<Real>(shell, c.max_overlap) : shell;
}

/// Grains must not overlap each other beyond the shell either (what the run reports as
/// overlap / (shell * smaller radius)): lattice blocks do not see each other, and a list is
/// taken as given (the allowance: allowed_overlap). A hash grid of cells one largest diameter
/// wide finds the candidates.
void check_grain_overlaps(const io::CaseConfig& c, const std::vector<BlockGrains>& blocks) {
  struct Tag {
    std::size_t block, index;
    Real shell;  ///< the overlap allowed, as a fraction of the smaller radius
  };
  std::vector<const GrainSpec*> g;
  std::vector<Tag> tag;
  Real rmax = 0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const Real shell = allowed_overlap(c, c.blocks[b]);
    for (std::size_t k = 0; k < blocks[b].size(); ++k) {
      g.push_back(&blocks[b].grains[k]);
      tag.push_back(Tag{b, k, shell});
      rmax = std::max<Real>(rmax, blocks[b].grains[k].radius);
    }
  }
  const Real h = 2 * rmax;
  const int dim = c.dimension;
  auto cell = [&](const GrainSpec& s, int d) { return d < dim ? static_cast<long long>(std::floor(s.x[d] / h)) : 0LL; };
  auto pack = [](long long a, long long b, long long z) {
    return (a & 0x1fffff) | ((b & 0x1fffff) << 21) | ((z & 0x1fffff) << 42);
  };
  // Periodic axes: a grain also meets the others through the faces (its images one period
  // away, where it lies within 2 r_max of a face).
  double period[3] = {0, 0, 0};
  for (const int a : c.periodic)
    period[a] = c.domain_max[static_cast<std::size_t>(a)] - c.domain_min[static_cast<std::size_t>(a)];
  std::unordered_map<long long, std::vector<std::size_t>> grid;
  for (std::size_t i = 0; i < g.size(); ++i) {
    const GrainSpec& gi0 = *g[i];
    for (int shift = 0; shift < 27; ++shift) {  // (13: no shift; the others only with periodic axes)
      if (shift != 13 && c.periodic.empty()) continue;
      bool use = true;
      for (int d = 0, code = shift; d < 3 && use; ++d, code /= 3) {
        const int sh = code % 3 - 1;
        if (sh == 0) continue;
        use = d < dim && period[d] > 0 &&
              (sh > 0 ? gi0.x[d] - c.domain_min[static_cast<std::size_t>(d)]
                      : c.domain_max[static_cast<std::size_t>(d)] - gi0.x[d]) < h;
      }
      if (!use) continue;
      Coords xi = gi0.x;  // (moved by the shift: -1, 0 or +1 period along each periodic axis)
      for (int d = 0, code = shift; d < dim; ++d, code /= 3) xi[d] += (code % 3 - 1) * period[d];
      const GrainSpec& gi = gi0;
      auto cellx = [&](int d) { return d < dim ? static_cast<long long>(std::floor(xi[d] / h)) : 0LL; };
      const long long ci[3] = {cellx(0), cellx(1), cellx(2)};
      for (long long dz = (dim == 3 ? -1 : 0); dz <= (dim == 3 ? 1 : 0); ++dz)
        for (long long dy = -1; dy <= 1; ++dy)
          for (long long dx = -1; dx <= 1; ++dx) {
            const auto it = grid.find(pack(ci[0] + dx, ci[1] + dy, ci[2] + dz));
            if (it == grid.end()) continue;
            for (std::size_t j : it->second) {
              // (two fixed grains never touch: a wall of spheres may overlap itself)
              if (c.blocks[tag[i].block].fixed && c.blocks[tag[j].block].fixed) continue;
              const GrainSpec& gj = *g[j];
              double d2 = 0;
              for (int d = 0; d < dim; ++d) d2 += (xi[d] - gj.x[d]) * (xi[d] - gj.x[d]);
              const Real delta = gi.radius + gj.radius - std::sqrt(d2);
              const Real allowed_ratio = std::min(tag[i].shell, tag[j].shell);
              const Real allowed = allowed_ratio * std::min(gi.radius, gj.radius);
              // (At the guard's max_overlap, a grain file's allowance, the first step would stop
              // the run: refused with a margin below it; the shell's allowance is inclusive.)
              const Real slack = allowed_ratio >= c.max_overlap ? 1 - 1e-6 : 1 + 1e-9;
              if (delta > allowed * slack) {
                const io::Origin& o = c.blocks[tag[i].block].origin;
                throw InputError(o.file, o.line, o.key,
                                 "grain " + std::to_string(tag[i].index) + " at " + position(gi.x) +
                                     " overlaps grain " + std::to_string(tag[j].index) + " of " +
                                     c.blocks[tag[j].block].origin.key + " at " + position(gj.x) + " by " +
                                     format_number(delta) + " m, " + (slack < 1 ? "not less than" : "more than") +
                                     " allowed (" + format_number(allowed) + " m: " + format_number(allowed_ratio) +
                                     " x the smaller radius, the shell, or for a grain file's grains the blow-up "
                                     "guard's max_overlap where larger)" +
                                     (shift == 13 ? "" : " (through a periodic face)"));
              }
            }
          }
    }
    grid[pack(cell(gi0, 0), cell(gi0, 1), cell(gi0, 2))].push_back(i);
  }
}

/// Every grain's mass, inertia and kinetic energy finite and positive (builder_checks.hpp).
void check_grain_masses(const io::CaseConfig& c, const std::vector<BlockGrains>& blocks) {
  const int dim = c.dimension;
  for (std::size_t b = 0; b < blocks.size() && b < c.blocks.size(); ++b) {
    const io::BlockCfg& blk = c.blocks[b];
    const int mat = c.material_index(blk.material, blk.origin, "material");
    const Real rho = c.materials[static_cast<std::size_t>(mat)].density;
    const BlockGrains& g = blocks[b];
    for (std::size_t k = 0; k < g.size(); ++k) {
      const Real r = g.grains[k].radius;
      const Real m = rho * grain_volume(dim, r, c.disk_thickness);
      const Real J = inertia_factor(dim) * m * r * r;
      Real v2 = 0, w2 = 0;
      const Coords &vk = g.velocity(k), &wk = g.spin(k);
      for (std::size_t d = 0; d < vk.size(); ++d) v2 += vk[d] * vk[d];
      for (std::size_t d = 0; d < wk.size(); ++d) w2 += wk[d] * wk[d];
      const Real e = 0.5 * m * v2 + 0.5 * J * w2;
      const bool mass = !(std::isfinite(m) && m > 0 && std::isfinite(1 / m) && std::isfinite(J) && J > 0);
      if (!mass && std::isfinite(e)) continue;
      const std::string what =
          "grain " + std::to_string(k) + " (radius " + format_number(r) + " m) " +
          (mass
               ? "gets a mass of " + format_number(m) + " kg and a moment of inertia of " + format_number(J) + " kg m^2"
               : "gets a kinetic energy of " + format_number(e) + " J (mass " + format_number(m) + " kg)") +
          ": not a finite positive number";
      if (mass && mat < static_cast<int>(c.material_lines.size()))
        throw InputError(c.file, c.material_lines[static_cast<std::size_t>(mat)].density,
                         "material[" + std::to_string(mat) + "].density",
                         "is " + format_number(rho) + " kg/m^3: " + blk.origin.key + "'s " + what);
      throw InputError(blk.origin.file, blk.origin.line, blk.origin.key, what + (mass ? "" : "; lower its speed"));
    }
  }
}

/// Where grains may be at the start: inside the domain box (when given), on the normal's side
/// of every plane (line), above every floor (over its extent: below it is the outside of the
/// set-up) and, with a tray, inside its column (x, and z in 3D, within the tray). A grain's
/// centre, or the box of centres a region, feeder or hopper spans, is judged.

/// A case whose grains cannot fit in memory (10^8 balls on a workstation) stops before it is
/// generated, naming the largest block's count, instead of growing until the system kills the
/// run. The estimate (kGeneratedBytes a grain on every rank, kKeptBytes on the rank that keeps
/// it) is of the set-up's peak; the check refuses only what exceeds the available memory.
/// Collective (the ranks agree: a machine short of memory stops all).
template <int D>
void require_memory(const io::CaseConfig& c, const parallel::Domain<D>& dom) {
  double n = 0;
  const io::BlockCfg* largest = nullptr;
  double most = -1;
  for (const auto& b : c.blocks) {
    double k = 0;
    if (b.generator == "lattice" || b.generator == "random") k = static_cast<double>(b.count);
    if (b.generator == "list") k = static_cast<double>(b.positions.size());
    if (b.generator == "file") k = static_cast<double>(b.file_x.size()) / D;
    if (!b.clump.empty()) k *= 4;  // (members: a clump of up to four balls, a typical template)
    n += k;
    if (k > most) {
      most = k;
      largest = &b;
    }
  }
  const double need = n * kGeneratedBytes + n / dom.size() * kKeptBytes;
  const double avail = available_bytes_per_rank();
  const bool short_of = avail > 0 && need > avail;
  if (dom.max_all(short_of ? Real(1) : Real(0)) == 0 || largest == nullptr) return;
  auto gb = [](double b) { return three(b / 1e9) + " GB"; };
  const std::string key = largest->generator == "list" ? "positions" : largest->generator == "file" ? "file" : "count";
  throw InputError(largest->origin.file, largest->origin.line, largest->origin.key + "." + key,
                   "the case's " + format_number(n) + " grains need about " + gb(need) +
                       " of memory on each rank at the set-up (" + three(kGeneratedBytes) +
                       " bytes a grain on every rank while they are generated, " + three(kKeptBytes) +
                       " on the rank that keeps it), more than the " + gb(avail) +
                       " available to each of this machine's ranks (MemAvailable): run on more machines, or "
                       "with fewer grains");
}

template void require_memory<2>(const io::CaseConfig&, const parallel::Domain<2>&);
template void require_memory<3>(const io::CaseConfig&, const parallel::Domain<3>&);

}  // namespace detail
}  // namespace granula::sim
