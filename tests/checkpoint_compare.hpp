// Test helpers: compare two runs' output bit for bit with plain (serial) HDF5 — checkpoints
// (every /grains field, rows sorted by id = field_00; the /state attributes and measures) and granula.h5
// frames (time, step; id-sorted position and velocity). Returns "" when equal, else the first
// difference.
#pragma once
#include <hdf5.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

namespace granula_test {

struct Table {
  std::size_t rows = 0, row_bytes = 0;
  std::vector<unsigned char> bytes;
};

inline Table read_table(hid_t loc, const std::string& name) {
  Table t;
  hid_t d = H5Dopen2(loc, name.c_str(), H5P_DEFAULT);
  if (d < 0) return t;
  hid_t type = H5Dget_type(d), nt = H5Tget_native_type(type, H5T_DIR_ASCEND), sp = H5Dget_space(d);
  hsize_t dims[2] = {0, 1};
  const int nd = H5Sget_simple_extent_dims(sp, dims, nullptr);
  t.rows = nd >= 1 ? dims[0] : 1;
  t.row_bytes = H5Tget_size(nt) * (nd == 2 ? dims[1] : 1);
  t.bytes.resize(t.rows * t.row_bytes);
  if (!t.bytes.empty()) H5Dread(d, nt, H5S_ALL, H5S_ALL, H5P_DEFAULT, t.bytes.data());
  H5Sclose(sp);
  H5Tclose(nt);
  H5Tclose(type);
  H5Dclose(d);
  return t;
}

/// Rows permuted by the int64 keys (ascending).
inline std::vector<std::size_t> order_by(const Table& ids) {
  std::vector<std::size_t> o(ids.rows);
  std::iota(o.begin(), o.end(), 0);
  auto key = [&](std::size_t i) {
    std::int64_t k;
    std::memcpy(&k, ids.bytes.data() + i * 8, 8);
    return k;
  };
  std::stable_sort(o.begin(), o.end(), [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
  return o;
}

/// Rows permuted by the pairs of int64 keys (a[r], b[r]), ascending.
inline std::vector<std::size_t> order_by_pair(const Table& a, const Table& b) {
  std::vector<std::size_t> o(a.rows);
  std::iota(o.begin(), o.end(), 0);
  auto key = [](const Table& t, std::size_t i) {
    std::int64_t k;
    std::memcpy(&k, t.bytes.data() + i * 8, 8);
    return k;
  };
  std::stable_sort(o.begin(), o.end(), [&](std::size_t x, std::size_t y) {
    return key(a, x) != key(a, y) ? key(a, x) < key(a, y) : key(b, x) < key(b, y);
  });
  return o;
}

inline std::string compare_sorted(const Table& a, const std::vector<std::size_t>& oa, const Table& b,
                                  const std::vector<std::size_t>& ob, const std::string& what) {
  if (a.rows != b.rows || a.row_bytes != b.row_bytes)
    return what + ": " + std::to_string(a.rows) + " vs " + std::to_string(b.rows) + " rows";
  for (std::size_t r = 0; r < a.rows; ++r)
    if (std::memcmp(a.bytes.data() + oa[r] * a.row_bytes, b.bytes.data() + ob[r] * b.row_bytes, a.row_bytes) != 0)
      return what + ": row " + std::to_string(r) + " (by id) differs";
  return "";
}

inline std::string attr_bytes(hid_t loc, const char* name) {
  hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  if (a < 0) return "<missing>";
  hid_t t = H5Aget_type(a), sp = H5Aget_space(a);
  const hssize_t n = std::max<hssize_t>(1, H5Sget_simple_extent_npoints(sp));
  std::string s(H5Tget_size(t) * static_cast<std::size_t>(n), '\0');
  H5Aread(a, t, s.data());
  H5Sclose(sp);
  H5Tclose(t);
  H5Aclose(a);
  return s;
}

/// Two checkpoints: the same grains and clump bodies (all fields, bitwise, by id), the same
/// contact history (by owner and partner id) and the same state.
inline std::string compare_checkpoints(const std::string& pa, const std::string& pb) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hid_t fa = H5Fopen(pa.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), fb = H5Fopen(pb.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  std::string diff;
  if (fa < 0 || fb < 0) diff = "cannot open " + (fa < 0 ? pa : pb);
  if (diff.empty()) {
    hid_t sa = H5Gopen2(fa, "/state", H5P_DEFAULT), sb = H5Gopen2(fb, "/state", H5P_DEFAULT);
    // Not the skin: the automatic skin follows the rebuild intervals, and a restart rebuilds
    // at its first step where the uninterrupted run did not; the results never depend on the
    // skin (SeedTray.TheSkinNeverChangesTheResult), so it is a cost, not a state.
    for (const char* k : {"time", "dt", "last_dt", "max_overlap_shell", "r_max", "step", "rejected", "removed",
                          "next_id", "grains", "hole_counts", "feeder_state"})
      if (diff.empty() && attr_bytes(sa, k) != attr_bytes(sb, k)) diff = std::string("state '") + k + "' differs";
    // The run's measures between rows (walls.csv's impulses, the energy balance's integrals):
    // reduced over the ranks and normalised, the same slots at any rank count.
    if (diff.empty()) {
      const Table ma = read_table(fa, "/state/measures"), mb = read_table(fb, "/state/measures");
      if (ma.bytes != mb.bytes) diff = "state 'measures' differs";
    }
    H5Gclose(sa);
    H5Gclose(sb);
  }
  // Every table (grains; clump bodies and contact records where the case has them), rows
  // sorted by id (field_00; the contact records by owner and partner, field_00 and field_01).
  for (const std::string group : {"/grains", "/bodies", "/contacts"}) {
    if (!diff.empty()) break;
    const bool in_a = H5Lexists(fa, group.c_str(), H5P_DEFAULT) > 0,
               in_b = H5Lexists(fb, group.c_str(), H5P_DEFAULT) > 0;
    if (in_a != in_b) diff = group + " only in " + (in_a ? pa : pb);
    if (!in_a || !in_b) {
      if (group == "/grains" && diff.empty()) diff = "no grains in " + pa;
      continue;
    }
    const Table ia = read_table(fa, group + "/field_00"), ib = read_table(fb, group + "/field_00");
    const bool pairs = group == "/contacts";
    const auto oa = pairs ? order_by_pair(ia, read_table(fa, group + "/field_01")) : order_by(ia);
    const auto ob = pairs ? order_by_pair(ib, read_table(fb, group + "/field_01")) : order_by(ib);
    for (int k = 0; diff.empty(); ++k) {
      char name[48];
      std::snprintf(name, sizeof name, "%s/field_%02d", group.c_str(), k);
      if (H5Lexists(fa, name, H5P_DEFAULT) <= 0) {
        if (H5Lexists(fb, name, H5P_DEFAULT) > 0) diff = std::string(name) + " only in " + pb;
        if (k == 0) diff = "no rows in " + group + " of " + pa;
        break;
      }
      diff = compare_sorted(read_table(fa, name), oa, read_table(fb, name), ob, name);
    }
  }
  if (fa >= 0) H5Fclose(fa);
  if (fb >= 0) H5Fclose(fb);
  return diff;
}

struct FrameList {
  std::vector<double> times;
  std::vector<long long> steps;
};

inline FrameList frame_list(hid_t f) {
  FrameList l;
  for (int i = 0;; ++i) {
    char g[32];
    std::snprintf(g, sizeof g, "/frames/%06d", i);
    if (H5Lexists(f, g, H5P_DEFAULT) <= 0) break;
    hid_t grp = H5Gopen2(f, g, H5P_DEFAULT);
    double t = 0;
    long long s = 0;
    hid_t a = H5Aopen(grp, "time", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_DOUBLE, &t);
    H5Aclose(a);
    a = H5Aopen(grp, "step", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_LLONG, &s);
    H5Aclose(a);
    H5Gclose(grp);
    l.times.push_back(t);
    l.steps.push_back(s);
  }
  return l;
}

/// Two granula.h5 files: the same frames (time, step) with the same id-sorted positions and
/// velocities.
inline std::string compare_frames(const std::string& pa, const std::string& pb) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  hid_t fa = H5Fopen(pa.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), fb = H5Fopen(pb.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  std::string diff;
  if (fa < 0 || fb < 0) diff = "cannot open " + (fa < 0 ? pa : pb);
  if (diff.empty()) {
    const FrameList la = frame_list(fa), lb = frame_list(fb);
    if (la.steps != lb.steps) {
      std::ostringstream o;
      o << "frame steps differ: " << la.steps.size() << " vs " << lb.steps.size() << " frames";
      diff = o.str();
    } else if (la.times != lb.times) {
      diff = "frame times differ";
    }
    for (std::size_t i = 0; diff.empty() && i < la.steps.size(); ++i) {
      char g[32];
      std::snprintf(g, sizeof g, "/frames/%06d/", static_cast<int>(i));
      const Table ia = read_table(fa, std::string(g) + "id"), ib = read_table(fb, std::string(g) + "id");
      const auto oa = order_by(ia), ob = order_by(ib);
      for (const char* n : {"id", "position", "velocity", "angular_velocity"})
        if (diff.empty())
          diff = compare_sorted(read_table(fa, std::string(g) + n), oa, read_table(fb, std::string(g) + n), ob,
                                std::string(g) + n);
    }
  }
  if (fa >= 0) H5Fclose(fa);
  if (fb >= 0) H5Fclose(fb);
  return diff;
}

inline std::string slurp_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A small 2D tray with two holes, a bed that drains through them, and a feeder above.
inline std::string small_tray_case(const std::string& extra = "") {
  return R"([simulation]
dimension = 2
dt = 2.0e-5
duration = 0.04
integrator = "rk2"
seed = 3

[[material]]
name = "seed"
density = 1200.0
stiffness = 1.0e4
shell = 0.01
friction = 0.5
viscosity = 0.5
damping_ratio = 0.3

[tray]
origin = [0.0, 0.0]
length = 0.06
height = 0.1
material = "seed"
motion = { type = "harmonic", axis = [1.0, 0.0], amplitude = 0.002, frequency = 9.0 }
[[tray.hole]]
x = 0.015
width = 0.012
[[tray.hole]]
x = 0.045
width = 0.012

[[particles]]
generator = "lattice"
material = "seed"
count = 60
radius = 0.002
jitter = 0.5
region = { min = [0.0005, 0.0005], max = [0.0595, 0.03] }

[[feeder]]
material = "seed"
radius = 0.002
rate = 1000.0
interval = 0.005
total = 20
region = { min = [0.005, 0.05], max = [0.055, 0.08] }

[output]
every = 0.005
progress = false
)" + extra;
}

}  // namespace granula_test
