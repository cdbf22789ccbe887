// H5Writer: collective frames read back bit-exactly with serial HDF5, the XDMF sidecar,
// write_global round trips and a consistent error for an unwritable directory.
// Runs under mpiexec (main in mpi_main.cpp) at any rank count.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <mpi.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/h5_reader.hpp"
#include "granula/io/h5_writer.hpp"
#include "mpi_test_util.hpp"

namespace {

using granula::io::FieldRef;
using granula::io::Frame;
using granula::io::H5Writer;
using granula::io::IntFieldRef;

int comm_rank() { return granula_test::world_rank(); }
int comm_size() { return granula_test::world_size(); }

/// A fresh directory name under /tmp, created by rank 0 and shared by every rank.
std::string shared_temp_dir(const std::string& tag) {
  std::string name;
  if (comm_rank() == 0) {
    std::string templ = "/tmp/granula_h5_" + tag + "_XXXXXX";
    if (mkdtemp(templ.data()) == nullptr) std::abort();
    name = templ;
  }
  int n = static_cast<int>(name.size());
  MPI_Bcast(&n, 1, MPI_INT, 0, MPI_COMM_WORLD);
  name.resize(n);
  MPI_Bcast(name.data(), n, MPI_CHAR, 0, MPI_COMM_WORLD);
  return name;
}

void remove_shared(const std::string& dir) {
  MPI_Barrier(MPI_COMM_WORLD);
  if (comm_rank() == 0) std::filesystem::remove_all(dir);
  MPI_Barrier(MPI_COMM_WORLD);
}

/// Particles of rank r: different counts per rank, none on rank 1 when there are several.
std::size_t count_of(int r, int size) { return (size > 1 && r == 1) ? 0 : 3 + 2 * r; }

std::int64_t id_of(int r, std::size_t i) { return 1000 * r + static_cast<std::int64_t>(i) + 7; }

/// Values with full mantissas, so a bit-exact comparison means something.
double value_of(std::int64_t id, int k) { return 1.0 / (3.0 + id) + k * 0.1 + id * 1e-3 / 7.0; }

struct Particles {
  std::vector<std::int64_t> id;
  std::vector<double> radius, position, velocity, omega;
};

Particles make_particles(int r, int size, int dim) {
  Particles p;
  const std::size_t n = count_of(r, size);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int64_t id = id_of(r, i);
    p.id.push_back(id);
    p.radius.push_back(value_of(id, 0));
    for (int k = 0; k < dim; ++k) {
      p.position.push_back(value_of(id, 1 + k));
      p.velocity.push_back(-value_of(id, 4 + k));
    }
    const int ang = dim == 2 ? 1 : 3;
    for (int k = 0; k < ang; ++k) p.omega.push_back(value_of(id, 7 + k));
  }
  return p;
}

Frame make_frame(const Particles& p, int dim, double time, long long step) {
  Frame f;
  f.time = time;
  f.step = step;
  f.n_local = p.id.size();
  f.int_fields.push_back({"id", p.id.data()});
  f.fields.push_back({"radius", 1, p.radius.data()});
  f.fields.push_back({"position", dim, p.position.data()});
  f.fields.push_back({"velocity", dim, p.velocity.data()});
  f.fields.push_back({"angular_velocity", dim == 2 ? 1 : 3, p.omega.data()});
  f.globals.push_back({"wall_offset", {0.25, -1.5, 3.0}});
  return f;
}

bool bit_equal(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// ---- serial reading (rank 0, after the writer is closed) ----------------------------------

hid_t open_serial(const std::string& path) { return H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT); }

std::vector<hsize_t> dims_of(hid_t file, const std::string& path) {
  hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  if (d < 0) return {};
  hid_t s = H5Dget_space(d);
  const int nd = H5Sget_simple_extent_ndims(s);
  std::vector<hsize_t> dims(static_cast<std::size_t>(std::max(nd, 0)));
  H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  H5Sclose(s);
  H5Dclose(d);
  return dims;
}

template <class T>
std::vector<T> read_all(hid_t file, const std::string& path, hid_t mem_type) {
  std::vector<hsize_t> dims = dims_of(file, path);
  hsize_t n = 1;
  for (hsize_t x : dims) n *= x;
  std::vector<T> v(dims.empty() ? 0 : n);
  hid_t d = H5Dopen2(file, path.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0) << path;
  if (d < 0) return {};
  if (!v.empty()) {
    EXPECT_GE(H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  }
  H5Dclose(d);
  return v;
}

template <class T>
T read_attr(hid_t loc, const char* name, hid_t mem_type) {
  T v{};
  hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  EXPECT_GE(a, 0) << name;
  if (a < 0) return v;
  EXPECT_GE(H5Aread(a, mem_type, &v), 0);
  H5Aclose(a);
  return v;
}

std::string read_string_dataset(hid_t file, const char* path) {
  hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  if (d < 0) return "<missing>";
  hid_t t = H5Dget_type(d);
  std::string s(H5Tget_size(t), '\0');
  H5Dread(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.data());
  H5Tclose(t);
  H5Dclose(d);
  return s;
}

std::string read_string_attr(hid_t loc, const char* name) {
  hid_t a = H5Aopen(loc, name, H5P_DEFAULT);
  if (a < 0) return "<missing>";
  hid_t t = H5Aget_type(a);
  std::string s(H5Tget_size(t), '\0');
  H5Aread(a, t, s.data());
  H5Tclose(t);
  H5Aclose(a);
  return s.substr(0, s.find('\0'));
}

int occurrences(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// gtest failures on any rank make the test fail on rank 0 (which prints).
void expect_all_ranks_passed() {
  int bad = ::testing::Test::HasFailure() ? 1 : 0, any = 0;
  MPI_Allreduce(&bad, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
  if (!bad) {
    EXPECT_EQ(any, 0) << "a test assertion failed on another rank";
  }
}

/// Checks one frame written by make_particles/make_frame for every rank.
void check_frame(hid_t file, int frame, int dim, double time, long long step, int size) {
  char g[32];
  std::snprintf(g, sizeof g, "/frames/%06d", frame);
  const std::string group = g;
  hid_t gid = H5Gopen2(file, g, H5P_DEFAULT);
  ASSERT_GE(gid, 0) << group;
  std::uint64_t expected_total = 0;
  for (int r = 0; r < size; ++r) expected_total += count_of(r, size);
  EXPECT_EQ(read_attr<std::uint64_t>(gid, "count", H5T_NATIVE_UINT64), expected_total);
  EXPECT_TRUE(bit_equal(read_attr<double>(gid, "time", H5T_NATIVE_DOUBLE), time));
  EXPECT_EQ(read_attr<std::int64_t>(gid, "step", H5T_NATIVE_INT64), step);
  H5Gclose(gid);

  const int ang = dim == 2 ? 1 : 3;
  EXPECT_EQ(dims_of(file, group + "/id"), std::vector<hsize_t>{expected_total});
  EXPECT_EQ(dims_of(file, group + "/radius"), std::vector<hsize_t>{expected_total});
  EXPECT_EQ(dims_of(file, group + "/position"), (std::vector<hsize_t>{expected_total, hsize_t(dim)}));
  EXPECT_EQ(dims_of(file, group + "/velocity"), (std::vector<hsize_t>{expected_total, hsize_t(dim)}));
  if (ang == 1)
    EXPECT_EQ(dims_of(file, group + "/angular_velocity"), std::vector<hsize_t>{expected_total});
  else
    EXPECT_EQ(dims_of(file, group + "/angular_velocity"), (std::vector<hsize_t>{expected_total, 3}));

  const auto ids = read_all<std::int64_t>(file, group + "/id", H5T_NATIVE_INT64);
  const auto rad = read_all<double>(file, group + "/radius", H5T_NATIVE_DOUBLE);
  const auto pos = read_all<double>(file, group + "/position", H5T_NATIVE_DOUBLE);
  const auto vel = read_all<double>(file, group + "/velocity", H5T_NATIVE_DOUBLE);
  const auto omg = read_all<double>(file, group + "/angular_velocity", H5T_NATIVE_DOUBLE);
  ASSERT_EQ(ids.size(), expected_total);
  ASSERT_EQ(pos.size(), expected_total * dim);

  std::map<std::int64_t, int> seen;
  for (std::size_t j = 0; j < ids.size(); ++j) {
    const std::int64_t id = ids[j];
    ++seen[id];
    EXPECT_TRUE(bit_equal(rad[j], value_of(id, 0))) << "radius of id " << id;
    for (int k = 0; k < dim; ++k) {
      EXPECT_TRUE(bit_equal(pos[j * dim + k], value_of(id, 1 + k))) << "position of id " << id;
      EXPECT_TRUE(bit_equal(vel[j * dim + k], -value_of(id, 4 + k))) << "velocity of id " << id;
    }
    for (int k = 0; k < ang; ++k) EXPECT_TRUE(bit_equal(omg[j * ang + k], value_of(id, 7 + k))) << "omega of id " << id;
  }
  for (int r = 0; r < size; ++r)
    for (std::size_t i = 0; i < count_of(r, size); ++i) EXPECT_EQ(seen[id_of(r, i)], 1) << "id " << id_of(r, i);
  EXPECT_EQ(seen.size(), expected_total);

  const auto wall = read_all<double>(file, group + "/wall_offset", H5T_NATIVE_DOUBLE);
  EXPECT_EQ(wall, (std::vector<double>{0.25, -1.5, 3.0}));
}

// ---- tests -------------------------------------------------------------------------------

TEST(H5Writer, FrameRoundTripIsBitExact) {
  const int rank = comm_rank(), size = comm_size();
  const std::string dir = shared_temp_dir("frame") + "/nested/out";  // created by the writer
  // A case text beyond the 64 KiB attribute limit.
  std::string case_text = "# granula case\n[domain]\n";
  while (case_text.size() < 100000) case_text += "key_" + std::to_string(case_text.size()) + " = 1.5\n";

  for (int dim : {3, 2}) {
    const std::string sub = dir + "/d" + std::to_string(dim);
    const Particles p = make_particles(rank, size, dim);
    std::string path;
    {
      H5Writer w(MPI_COMM_WORLD, sub, dim, case_text);
      path = w.path();
      EXPECT_EQ(path, sub + "/granula.h5");
      w.write_frame(make_frame(p, dim, 0.0, 0));
      w.write_frame(make_frame(p, dim, 0.125 + 1e-17 * 3, 1234567890123LL));
      EXPECT_EQ(w.frames(), 2);
      w.flush();
      w.close();
      w.close();  // idempotent
      EXPECT_THROW(w.flush(), granula::RunError);
    }
    if (rank == 0) {
      hid_t file = open_serial(path);
      ASSERT_GE(file, 0);
      EXPECT_EQ(read_attr<int>(file, "dimension", H5T_NATIVE_INT), dim);
      EXPECT_EQ(read_string_attr(file, "granula_version"), std::string(GRANULA_VERSION));
      EXPECT_EQ(read_string_dataset(file, "/case"), case_text);
      check_frame(file, 0, dim, 0.0, 0, size);
      check_frame(file, 1, dim, 0.125 + 1e-17 * 3, 1234567890123LL, size);
      EXPECT_LE(H5Lexists(file, "/frames/000002", H5P_DEFAULT), 0);
      H5Fclose(file);
    }
  }
  expect_all_ranks_passed();
  remove_shared(std::filesystem::path(dir).parent_path().parent_path().string());
}

// A filled field (IntFieldRef::filled: no data, every row of a rank one value, as the owning
// rank of `granula run`'s frames) is written piece by piece from a 64 Ki-row buffer: rows
// beyond one piece, a rank with none and a rank with fewer pieces than another all read back
// as the value, and the checksum that H5In verifies on every read holds.
TEST(H5Writer, AFilledFieldReadsBackAsItsValueBeyondOnePiece) {
  const int rank = comm_rank(), size = comm_size();
  const std::string dir = shared_temp_dir("filled");
  // 150 000 rows on rank 0 (3 pieces), none on rank 1, 70 000 (2 pieces) on the others.
  const std::size_t n = rank == 0 ? 150000 : (rank == 1 ? 0 : 70000);
  std::vector<std::int64_t> id(n);
  for (std::size_t i = 0; i < n; ++i) id[i] = static_cast<std::int64_t>(1000000 * rank + i);
  std::vector<double> radius(n, 0.5);
  std::string path;
  {
    H5Writer w(MPI_COMM_WORLD, dir, 3, "# filled\n");
    path = w.path();
    Frame f;
    f.n_local = n;
    f.int_fields.push_back({"id", id.data()});
    f.int_fields.push_back({"rank", nullptr, 1, true, 40 + rank});
    f.fields.push_back({"radius", 1, radius.data()});
    w.write_frame(f);
    w.close();
  }
  auto check = [&] {
    granula::io::H5In in(path);
    const std::vector<std::int64_t> ids = in.ints("/frames/000000/id");
    const std::vector<std::int64_t> ranks = in.ints("/frames/000000/rank");  // (its sum64 verified)
    ASSERT_EQ(ranks.size(), ids.size());
    std::size_t total = 0;
    for (int r = 0; r < size; ++r) total += r == 0 ? 150000 : (r == 1 ? 0 : 70000);
    ASSERT_EQ(ranks.size(), total);
    std::size_t wrong = 0;
    for (std::size_t k = 0; k < ranks.size(); ++k) wrong += ranks[k] != 40 + ids[k] / 1000000;
    EXPECT_EQ(wrong, 0u);
  };
  if (rank == 0) {
    try {  // (a failed checksum throws: a failure, not a hang of the other ranks)
      check();
    } catch (const std::exception& e) {
      ADD_FAILURE() << e.what();
    }
  }
  expect_all_ranks_passed();
  remove_shared(dir);
}

TEST(H5Writer, XdmfListsEveryNonEmptyFrameWithValidPaths) {
  const int rank = comm_rank(), size = comm_size();
  const std::string dir = shared_temp_dir("xdmf");
  const Particles p = make_particles(rank, size, 3);
  {
    H5Writer w(MPI_COMM_WORLD, dir, 3, "case = 1\n");
    w.write_frame(make_frame(p, 3, 0.5, 10));
    w.write_frame(make_frame(p, 3, 1.5, 30));
    // An empty frame: in granula.h5, left out of the XDMF.
    Particles none;
    Frame empty = make_frame(none, 3, 2.5, 50);
    w.write_frame(empty);
    EXPECT_EQ(w.frames(), 3);
  }
  if (rank == 0) {
    const std::string xdmf = slurp(dir + "/granula.xdmf");
    EXPECT_FALSE(std::filesystem::exists(dir + "/granula.xdmf.tmp"));
    EXPECT_NE(xdmf.find("<Xdmf Version=\"3.0\""), std::string::npos);
    EXPECT_NE(xdmf.find("CollectionType=\"Temporal\""), std::string::npos);
    EXPECT_EQ(occurrences(xdmf, "GridType=\"Uniform\""), 2);
    EXPECT_NE(xdmf.find("<Time Value=\"0.5\"/>"), std::string::npos);
    EXPECT_NE(xdmf.find("<Time Value=\"1.5\"/>"), std::string::npos);
    EXPECT_EQ(xdmf.find("<Time Value=\"2.5\"/>"), std::string::npos);
    EXPECT_NE(xdmf.find("GeometryType=\"XYZ\""), std::string::npos);

    hid_t file = open_serial(dir + "/granula.h5");
    ASSERT_GE(file, 0);
    hid_t empty_group = H5Gopen2(file, "/frames/000002", H5P_DEFAULT);
    ASSERT_GE(empty_group, 0);
    EXPECT_EQ(read_attr<std::uint64_t>(empty_group, "count", H5T_NATIVE_UINT64), 0u);
    H5Gclose(empty_group);
    EXPECT_EQ(dims_of(file, "/frames/000002/position"), (std::vector<hsize_t>{0, 3}));
    std::uint64_t total = 0;
    for (int r = 0; r < size; ++r) total += count_of(r, size);
    // Every DataItem names granula.h5 (relative) and a dataset of the stated dimensions.
    int items = 0;
    const std::string tag = "<DataItem Dimensions=\"";
    for (std::size_t at = xdmf.find(tag); at != std::string::npos; at = xdmf.find(tag, at + 1)) {
      ++items;
      const std::size_t d0 = at + tag.size(), d1 = xdmf.find('"', d0);
      const std::size_t r0 = xdmf.find('>', d1) + 1, r1 = xdmf.find("</DataItem>", r0);
      ASSERT_NE(r1, std::string::npos);
      const std::string dims_text = xdmf.substr(d0, d1 - d0), ref = xdmf.substr(r0, r1 - r0);
      ASSERT_EQ(ref.rfind("granula.h5:/frames/", 0), 0u) << ref;
      const std::string h5path = ref.substr(std::string("granula.h5:").size());
      EXPECT_GT(H5Lexists(file, h5path.c_str(), H5P_DEFAULT), 0) << h5path;
      std::stringstream ds(dims_text);
      std::vector<hsize_t> dims;
      for (hsize_t x; ds >> x;) dims.push_back(x);
      EXPECT_EQ(dims, dims_of(file, h5path)) << h5path;
      EXPECT_EQ(dims.at(0), total);
    }
    EXPECT_EQ(items, 2 * 5);  // position, id, radius, velocity, angular_velocity per grid
    H5Fclose(file);
  }
  expect_all_ranks_passed();
  remove_shared(dir);
}

/// The times of the <Grid GridType="Uniform"> elements of an XDMF text, in order.
std::vector<std::string> xdmf_times(const std::string& xdmf) {
  std::vector<std::string> out;
  const std::string tag = "<Time Value=\"";
  for (std::size_t at = xdmf.find(tag); at != std::string::npos; at = xdmf.find(tag, at + 1)) {
    const std::size_t v0 = at + tag.size();
    out.push_back(xdmf.substr(v0, xdmf.find('"', v0) - v0));
  }
  return out;
}

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

// granula.xdmf grows in place at each flush (the file's first frame at once, the frames since
// at flush() and close()), is a whole document at every stage, and ends equal to the XDMF
// that a restart's reopen writes whole from granula.h5's frames.
TEST(H5Writer, XdmfGrowsAtEachFlushAndEqualsAWholeRewrite) {
  const int rank = comm_rank();
  const std::string dir = shared_temp_dir("xdmf_append");
  const Particles p = make_particles(rank, comm_size(), 3);
  const std::string tail = "    </Grid>\n  </Domain>\n</Xdmf>\n";
  auto listed = [&] { return rank == 0 ? xdmf_times(slurp(dir + "/granula.xdmf")) : std::vector<std::string>{}; };
  std::string incremental;
  {
    H5Writer w(MPI_COMM_WORLD, dir, 3, "case = 1\n");
    w.write_frame(make_frame(p, 3, 0.5, 10));
    if (rank == 0) {
      EXPECT_EQ(listed(), std::vector<std::string>{"0.5"});
    }
    w.write_frame(make_frame(p, 3, 1.25, 20));
    w.write_frame(make_frame(p, 3, 2.0, 30));
    if (rank == 0) {
      EXPECT_EQ(listed(), std::vector<std::string>{"0.5"}) << "frames before a flush are listed";
      EXPECT_TRUE(ends_with(slurp(dir + "/granula.xdmf"), tail));
    }
    w.flush();
    if (rank == 0) {
      EXPECT_EQ(listed(), (std::vector<std::string>{"0.5", "1.25", "2"}));
    }
    w.write_frame(make_frame(p, 3, 2.75, 40));
    w.write_frame(make_frame(p, 3, 3.5, 50));
    w.close();
    if (rank == 0) {
      EXPECT_EQ(listed(), (std::vector<std::string>{"0.5", "1.25", "2", "2.75", "3.5"}));
      incremental = slurp(dir + "/granula.xdmf");
      EXPECT_TRUE(ends_with(incremental, tail));
      EXPECT_EQ(occurrences(incremental, "<Xdmf "), 1);
      EXPECT_FALSE(std::filesystem::exists(dir + "/granula.xdmf.tmp"));
    }
  }
  {
    H5Writer again(MPI_COMM_WORLD, dir, 3, 1000LL);  // keeps every frame, rewrites the XDMF whole
    EXPECT_EQ(again.frames(), 5);
  }
  if (rank == 0) {
    EXPECT_EQ(slurp(dir + "/granula.xdmf"), incremental);
  }
  expect_all_ranks_passed();
  remove_shared(dir);
}

// flush_every_frame(true) ([output] flush = "frame"): every frame is listed once written.
TEST(H5Writer, FlushEveryFrameListsEachFrameAtOnce) {
  const int rank = comm_rank();
  const std::string dir = shared_temp_dir("xdmf_every");
  const Particles p = make_particles(rank, comm_size(), 3);
  {
    H5Writer w(MPI_COMM_WORLD, dir, 3, "case = 1\n");
    w.flush_every_frame(true);
    for (int i = 0; i < 4; ++i) {
      w.write_frame(make_frame(p, 3, 0.25 * (i + 1), 10 * (i + 1)));
      if (rank == 0) {
        EXPECT_EQ(xdmf_times(slurp(dir + "/granula.xdmf")).size(), static_cast<std::size_t>(i + 1));
      }
    }
  }
  if (rank == 0) {
    EXPECT_EQ(xdmf_times(slurp(dir + "/granula.xdmf")), (std::vector<std::string>{"0.25", "0.5", "0.75", "1"}));
    hid_t file = open_serial(dir + "/granula.h5");
    ASSERT_GE(file, 0);
    for (int i = 0; i < 4; ++i) check_frame(file, i, 3, 0.25 * (i + 1), 10 * (i + 1), comm_size());
    H5Fclose(file);
  }
  expect_all_ranks_passed();
  remove_shared(dir);
}

// A full disk when a flush adds frames to granula.xdmf in place (granula.xdmf a link to
// /dev/full, whose writes fail with ENOSPC): a RunError with the system's reason on every rank;
// the close after it does not try the XDMF again.
TEST(H5Writer, AFullDiskAtAnXdmfAppendIsARunErrorOnEveryRank) {
  const int rank = comm_rank();
  const std::string dir = shared_temp_dir("xdmf_full");
  const Particles p = make_particles(rank, comm_size(), 3);
  int threw = 0;
  {
    H5Writer w(MPI_COMM_WORLD, dir, 3, "case = 1\n");
    w.write_frame(make_frame(p, 3, 0.5, 10));  // (granula.xdmf written whole)
    if (rank == 0) {
      std::filesystem::remove(dir + "/granula.xdmf");
      std::filesystem::create_symlink("/dev/full", dir + "/granula.xdmf");
    }
    MPI_Barrier(MPI_COMM_WORLD);
    w.write_frame(make_frame(p, 3, 1.5, 30));
    try {
      w.flush();
    } catch (const granula::RunError& e) {
      threw = 1;
      EXPECT_NE(std::string(e.what()).find("granula.xdmf': No space left on device"), std::string::npos) << e.what();
    }
    EXPECT_NO_THROW(w.close());
  }
  int all = 0;
  MPI_Allreduce(&threw, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  EXPECT_EQ(all, 1);
  if (rank == 0) {
    hid_t file = open_serial(dir + "/granula.h5");  // the frames themselves are whole
    ASSERT_GE(file, 0);
    check_frame(file, 1, 3, 1.5, 30, comm_size());
    H5Fclose(file);
    std::filesystem::remove(dir + "/granula.xdmf");
  }
  expect_all_ranks_passed();
  remove_shared(dir);
}

TEST(H5Writer, WriteGlobalRoundTripAndOverwrite) {
  const int rank = comm_rank();
  const std::string dir = shared_temp_dir("global");
  {
    H5Writer w(MPI_COMM_WORLD, dir, 2, "");
    w.write_global("/counters/time", {0.0, 0.1, 0.2});
    w.write_global("/counters/energy", {1, 2, 3, 4, 5, 6}, 2);
    w.write_global("/counters/time", {9.5, 8.5});  // overwrite, different size
    w.write_global("a/b/c/deep", {});              // relative path, empty
    EXPECT_THROW(w.write_global("/counters/bad", {1, 2, 3}, 2), granula::RunError);
    EXPECT_THROW(w.write_global("/counters", {1.0}), granula::RunError);  // a group
  }
  if (rank == 0) {
    hid_t file = open_serial(dir + "/granula.h5");
    ASSERT_GE(file, 0);
    EXPECT_EQ(dims_of(file, "/counters/time"), std::vector<hsize_t>{2});
    EXPECT_EQ(read_all<double>(file, "/counters/time", H5T_NATIVE_DOUBLE), (std::vector<double>{9.5, 8.5}));
    EXPECT_EQ(dims_of(file, "/counters/energy"), (std::vector<hsize_t>{3, 2}));
    EXPECT_EQ(read_all<double>(file, "/counters/energy", H5T_NATIVE_DOUBLE), (std::vector<double>{1, 2, 3, 4, 5, 6}));
    EXPECT_EQ(dims_of(file, "/a/b/c/deep"), std::vector<hsize_t>{0});
    EXPECT_EQ(read_string_dataset(file, "/case"), std::string(1, '\0'));
    H5Fclose(file);
  }
  expect_all_ranks_passed();
  remove_shared(dir);
}

TEST(H5Writer, UnwritableDirectoryThrowsOnEveryRank) {
  const std::string bad = "/proc/granula_no_such/out";
  int threw = 0;
  try {
    H5Writer w(MPI_COMM_WORLD, bad, 3, "x");
  } catch (const granula::RunError& e) {
    threw = 1;
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
  EXPECT_EQ(threw, 1);
  int all = 0;
  MPI_Allreduce(&threw, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  EXPECT_EQ(all, 1);

  // An existing directory the file cannot be created in also fails everywhere.
  const std::string dir = shared_temp_dir("ro");
  if (comm_rank() == 0) std::filesystem::create_directory(dir + "/granula.h5");  // blocks the file
  MPI_Barrier(MPI_COMM_WORLD);
  threw = 0;
  try {
    H5Writer w(MPI_COMM_WORLD, dir, 3, "x");
  } catch (const granula::RunError& e) {
    threw = 1;
    EXPECT_NE(std::string(e.what()).find(dir + "/granula.h5"), std::string::npos) << e.what();
  }
  MPI_Allreduce(&threw, &all, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  EXPECT_EQ(all, 1);
  expect_all_ranks_passed();
  remove_shared(dir);
}

}  // namespace
