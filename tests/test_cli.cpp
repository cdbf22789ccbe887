// The command line, end to end: runs the built executable (GRANULA_EXE) as a user would and
// checks exit codes (0 ok, 2 invalid input, 1 run failure / unstable step), messages and files.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>

#include "granula/io/h5_reader.hpp"

namespace {

namespace fs = std::filesystem;

const std::string kExe = GRANULA_EXE;
const std::string kSource = GRANULA_SOURCE_DIR;

struct Result {
  int code = -1;
  std::string out;  ///< stdout and stderr together
};

std::string quote(const std::string& s) { return "'" + s + "'"; }

/// Runs `granula ARGS` in directory `cwd` (as root: Open MPI must be told it may).
Result granula(const std::string& args, const fs::path& cwd) {
  const std::string cmd = "cd " + quote(cwd.string()) +
                          " && OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " + quote(kExe) + " " + args +
                          " 2>&1";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// A small 3D case: eight damped balls in a box open at the top.
std::string tiny_case(const std::string& dt) {
  return "[simulation]\ndimension = 3\ndt = " + dt +
         "\nduration = 0.01\n\n"
         "[[material]]\ndensity = 1000.0\nstiffness = 1e4\ndamping_ratio = 0.3\n\n"
         "[[wall]]\ntype = \"box\"\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\nopen = [\"+y\"]\n\n"
         "[[particles]]\ngenerator = \"lattice\"\ncount = 8\nradius = 0.01\n"
         "region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }\n\n"
         "[output]\nevery = 0.0001\nprogress = false\n";
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    tmp_ = fs::temp_directory_path() / ("granula_test_cli_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override { fs::remove_all(tmp_); }
  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = tmp_ / name;
    std::ofstream(p) << text;
    return p;
  }
  fs::path tmp_;
};

TEST_F(Cli, VersionPrintsTheVersion) {
  const Result r = granula("--version", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, std::string("granula ") + GRANULA_VERSION)) << r.out;
}

TEST_F(Cli, HelpListsTheSubcommands) {
  const Result r = granula("--help", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(\n\s*run\s)"))) << r.out;
  EXPECT_TRUE(std::regex_search(r.out, std::regex(R"(\n\s*check\s)"))) << r.out;
}

TEST_F(Cli, UnknownOptionsAndMissingSubcommandExit2) {
  Result r = granula("--frobnicate", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  r = granula("run --frobnicate", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--frobnicate")) << r.out;
  r = granula("", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  r = granula("run --steps -3", tmp_);  // NonNegativeNumber
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(fs::is_empty(tmp_)) << "a refused command wrote files";
}

TEST_F(Cli, CheckOnAMissingFileNamesIt) {
  const Result r = granula("check no_such_case.toml", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "no_such_case.toml")) << r.out;
}

/// The "# expect: key=K line=N" header of a bad case.
std::pair<std::string, int> expectation(const fs::path& p) {
  std::ifstream in(p);
  std::string first;
  std::getline(in, first);
  std::smatch m;
  if (!std::regex_match(first, m, std::regex(R"(^# expect: key=(\S*) line=(\d+)\s*$)"))) return {"", 0};
  return {m[1], std::stoi(m[2])};
}

TEST_F(Cli, CheckOnBadCasesNamesFileLineAndKey) {
  for (const char* name : {"value_dt_negative", "ref_wall_material", "geom_holes_overlap", "unknown_size"}) {
    SCOPED_TRACE(name);
    const fs::path f = fs::path(kSource) / "tests" / "bad_cases" / (std::string(name) + ".toml");
    ASSERT_TRUE(fs::exists(f));
    const auto [key, line] = expectation(f);
    ASSERT_GT(line, 0);
    ASSERT_FALSE(key.empty());
    const Result r = granula("check " + quote(f.string()), tmp_);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_TRUE(contains(r.out, "granula: error: " + f.string() + ":" + std::to_string(line) + ": ")) << r.out;
    EXPECT_TRUE(contains(r.out, "key '" + key)) << r.out;
    EXPECT_FALSE(contains(r.out, "verdict:")) << r.out;
  }
}

TEST_F(Cli, RunOnABadCaseWritesNothing) {
  const fs::path f = fs::path(kSource) / "tests" / "bad_cases" / "value_dt_zero.toml";
  const Result r = granula("run " + quote(f.string()) + " --out " + quote((tmp_ / "o").string()), tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "simulation.dt")) << r.out;
  EXPECT_FALSE(fs::exists(tmp_ / "o"));
  EXPECT_FALSE(fs::exists(tmp_ / "granula-out"));
  // A bad case found only when the case is built (geometry) writes nothing either.
  const fs::path g = fs::path(kSource) / "tests" / "bad_cases" / "geom_grain_in_wall.toml";
  const Result r2 = granula("run " + quote(g.string()) + " --out " + quote((tmp_ / "o").string()), tmp_);
  EXPECT_EQ(r2.code, 2) << r2.out;
  EXPECT_TRUE(contains(r2.out, "overlaps wall")) << r2.out;
  EXPECT_FALSE(fs::exists(tmp_ / "o"));
}

TEST_F(Cli, RunWritesOutputAndRefusesToOverwriteIt) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  const fs::path out = tmp_ / "o";
  const std::string run = "run " + quote(c.string()) + " --steps 20 --no-progress --out " + quote(out.string());
  Result r = granula(run, tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "20 steps")) << r.out;
  ASSERT_TRUE(fs::is_regular_file(out / "granula.h5"));
  ASSERT_TRUE(fs::is_regular_file(out / "granula.xdmf"));
  EXPECT_GT(fs::file_size(out / "granula.h5"), 0u);
  EXPECT_TRUE(contains(slurp(out / "granula.xdmf"), "granula.h5"));
  const std::string h5 = slurp(out / "granula.h5"), xdmf = slurp(out / "granula.xdmf");

  r = granula(run, tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--overwrite")) << r.out;
  EXPECT_EQ(slurp(out / "granula.h5"), h5) << "a refused run changed the output";
  EXPECT_EQ(slurp(out / "granula.xdmf"), xdmf) << "a refused run changed the output";

  r = granula(run + " --overwrite", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::is_regular_file(out / "granula.h5"));
  EXPECT_TRUE(fs::is_regular_file(out / "granula.xdmf"));
}

TEST_F(Cli, CheckTellsStableFromUnstableAndSuggestsAStep) {
  const fs::path ok = write("stable.toml", tiny_case("1e-5"));
  Result r = granula("check " + quote(ok.string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "verdict:     STABLE")) << r.out;
  EXPECT_FALSE(contains(r.out, "UNSTABLE")) << r.out;
  EXPECT_TRUE(contains(r.out, "grains:      8")) << r.out;
  EXPECT_EQ(std::distance(fs::directory_iterator(tmp_), fs::directory_iterator{}), 1) << "check wrote output";

  const fs::path bad = write("unstable.toml", tiny_case("1e-2"));
  r = granula("check " + quote(bad.string()), tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "UNSTABLE")) << r.out;
  std::smatch m;
  const std::regex crit(R"(critical step ([0-9.eE+-]+) s; suggested dt = ([0-9.eE+-]+) s)");
  ASSERT_TRUE(std::regex_search(r.out, m, crit)) << r.out;
  const double critical = std::stod(m[1]), suggested = std::stod(m[2]);
  EXPECT_GT(suggested, 0);
  EXPECT_LT(suggested, critical);
  EXPECT_LT(critical, 1e-2);
  EXPECT_FALSE(fs::exists(tmp_ / "granula-out")) << "check wrote output";

  // The suggested step is stable.
  const fs::path fixed = write("fixed.toml", tiny_case(m[2]));
  r = granula("check " + quote(fixed.string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "verdict:     STABLE")) << r.out;
}

TEST_F(Cli, StepMatchedDipolesStayBounded) {
  // match_step with RK2 reads every grain's position at the step's start; rigid-clump members
  // (moved by their bodies) once kept a stale one there, and the dipole tray blew up at step
  // 114 of this run.
  std::ifstream in(fs::path(kSource) / "cases" / "seed_tray_dipoles.toml");
  std::stringstream ss;
  ss << in.rdbuf();
  std::string text = ss.str();
  const std::string key = "[contact]\n";
  ASSERT_NE(text.find(key), std::string::npos);
  text.replace(text.find(key), key.size(), key + "match_step = true\n");
  const fs::path c = write("dipoles_matched.toml", text);
  const Result r =
      granula("run " + quote(c.string()) + " --steps 400 --quiet --out " + quote((tmp_ / "out").string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(contains(r.out, "blew up")) << r.out;
}

TEST_F(Cli, TheReferenceCasesRunAFewSteps) {
  for (const char* name : {"all_options.toml", "all_options_2d.toml"}) {
    SCOPED_TRACE(name);
    const fs::path c = fs::path(kSource) / "cases" / name;
    const fs::path out = tmp_ / (std::string(name) + ".out");
    const Result r = granula("run " + quote(c.string()) + " --steps 10 --quiet --out " + quote(out.string()), tmp_);
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_TRUE(fs::is_regular_file(out / "granula.h5"));
    const Result k = granula("check " + quote(c.string()), tmp_);
    EXPECT_EQ(k.code, 0) << k.out;
    EXPECT_TRUE(contains(k.out, "verdict:     STABLE")) << k.out;
  }
}

// The output records where the case was read (root attribute "case_file", absolute), so that
// `render` finds a mesh wall's file given relative to the case (it once looked beside the
// output's /case and drew no drum); a case not read from a file (the built-in) records none.
TEST_F(Cli, TheOutputRecordsTheCaseFileForItsRelativePaths) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  const Result r = granula("run tiny.toml --steps 1 --quiet --out o", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  const granula::io::H5In h((tmp_ / "o" / "granula.h5").string());
  EXPECT_EQ(h.root_string("case_file"), fs::absolute(c).lexically_normal().string());
  EXPECT_EQ(h.root_string("no_such_attribute"), "");
  const Result d = granula("run --steps 1 --quiet --out b", tmp_);
  ASSERT_EQ(d.code, 0) << d.out;
  EXPECT_EQ(granula::io::H5In((tmp_ / "b" / "granula.h5").string()).root_string("case_file"), "");
}

// generator = "file" on a granula output: the next run starts from the last frame's grains
// (positions, radii, velocities, spins bit for bit; the new run numbers them 0..N-1 in the
// order of their old ids, so here, where the earlier run kept all 8, each keeps its id),
// here also on two ranks; the frame is one that two ranks wrote (its rows in their order).
TEST_F(Cli, ARunStartsFromTheLastFrameOfAnother) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  {  // (two ranks write the frame: its rows in their slabs' order)
    const std::string cmd = "cd " + quote(tmp_.string()) +
                            " && OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 mpirun --allow-run-as-root "
                            "--oversubscribe -np 2 " +
                            quote(kExe) + " run " + quote(c.string()) + " --steps 30 --quiet --out o 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
  std::string next = tiny_case("1e-5");
  const std::size_t a = next.find("[[particles]]"), b = next.find("[output]");
  next.replace(a, b - a, "[[particles]]\ngenerator = \"file\"\nfile = \"o/granula.h5\"\n\n");
  const fs::path c2 = write("next.toml", next);
  for (const char* launch : {"", "mpirun --allow-run-as-root --oversubscribe -np 2 "}) {
    SCOPED_TRACE(launch);
    fs::remove_all(tmp_ / "p");
    const std::string cmd = "cd " + quote(tmp_.string()) +
                            " && OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 " + launch + quote(kExe) +
                            " run next.toml --steps 1 --quiet --out p 2>&1";
    FILE* pipe = popen(cmd.c_str(), "r");
    ASSERT_NE(pipe, nullptr);
    char buf[4096];
    std::string out;
    for (std::size_t n; (n = fread(buf, 1, sizeof buf, pipe)) > 0;) out.append(buf, n);
    ASSERT_EQ(pclose(pipe), 0) << out;
    const granula::io::H5In was((tmp_ / "o" / "granula.h5").string()), now((tmp_ / "p" / "granula.h5").string());
    const std::string last = "/frames/" + was.frames().back() + "/", first = "/frames/" + now.frames().front() + "/";
    const auto id = now.ints(first + "id"), old_id = was.ints(last + "id");
    ASSERT_EQ(id.size(), 8u);
    ASSERT_EQ(old_id.size(), 8u);
    auto row_of = [&](std::int64_t g) {  // the old frame's row of the grain of id g
      return static_cast<std::size_t>(std::find(old_id.begin(), old_id.end(), g) - old_id.begin());
    };
    for (const char* f : {"position", "velocity", "angular_velocity", "radius"}) {
      int cw = 0, cn = 0;
      const auto vw = was.doubles(last + f, &cw), vn = now.doubles(first + f, &cn);
      ASSERT_EQ(cw, cn) << f;
      ASSERT_EQ(vw.size(), vn.size()) << f;
      for (std::size_t k = 0; k < id.size(); ++k) {  // grain id[k] is the old grain id[k]
        const std::size_t row = row_of(id[k]);
        ASSERT_LT(row, old_id.size()) << "no grain " << id[k] << " in the old frame";
        for (int d = 0; d < cn; ++d) EXPECT_EQ(vn[k * cn + d], vw[row * cw + d]) << f << " of grain " << id[k];
      }
    }
  }
}

TEST_F(Cli, OverwriteRemovesTheEarlierRunsOutputsOnly) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  const fs::path out = tmp_ / "o";
  const std::string run = "run " + quote(c.string()) + " --steps 10 --no-progress --out " + quote(out.string());
  Result r = granula(run, tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  // What an earlier run of another case (with holes, checkpoints, a render) would have left.
  for (const char* f :
       {"counters.csv", "counters.png", "granula.mp4", "checkpoint.h5", "checkpoint.prev.h5", "notes.txt"})
    std::ofstream(out / f) << "old";
  fs::create_directories(out / "frames");
  std::ofstream(out / "frames" / "frame_000001.png") << "old";
  std::ofstream(out / "frames" / "mine.png") << "mine";
  r = granula(run + " --overwrite", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"counters.csv", "counters.png", "granula.mp4", "checkpoint.h5", "checkpoint.prev.h5"})
    EXPECT_FALSE(fs::exists(out / f)) << f << " of the earlier run outlived --overwrite";
  EXPECT_FALSE(fs::exists(out / "frames" / "frame_000001.png"));
  EXPECT_EQ(slurp(out / "notes.txt"), "old") << "a file granula does not write was touched";
  EXPECT_EQ(slurp(out / "frames" / "mine.png"), "mine");
  EXPECT_TRUE(fs::is_regular_file(out / "granula.h5"));
}

TEST_F(Cli, BadArgumentsAreNamedPlainly) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  struct Case {
    std::string args, says;
  };
  for (const Case& k :
       {Case{"run " + quote(c.string()) + " --steps -5", "'-5' must be >= 0"},
        Case{"run " + quote(c.string()) + " --until abc", "'abc' is not a finite number"},
        Case{"run " + quote(c.string()) + " --out ''", "--out: must not be empty"},
        Case{"check " + quote(c.string()) + " --dt 0", "'0' must be > 0"},
        Case{"frobnicate", "unknown command 'frobnicate'"},
        Case{"run " + quote(c.string()) + " --until 1e30", "option '--until': gives 1e+35 steps of dt"}}) {
    SCOPED_TRACE(k.args);
    const Result r = granula(k.args, tmp_);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_TRUE(contains(r.out, k.says)) << r.out;
    EXPECT_FALSE(contains(r.out, "1797693134862315")) << r.out;  // (the largest double, written out)
  }
  EXPECT_FALSE(fs::exists(tmp_ / "granula-out")) << "a refused run wrote output";
}

/// tiny_case with its balls replaced by a feeder of `radius` balls (none at the start), or
/// with one such ball listed beside them (place_one).
std::string fed_case(const std::string& dt, const std::string& radius, bool feeder_only, bool place_one) {
  std::string c = tiny_case(dt);
  if (feeder_only) {
    const auto a = c.find("[[particles]]"), b = c.find("[output]");
    c.replace(a, b - a, "");
  }
  if (place_one)
    c += "\n[[particles]]\npositions = [[0.05, 0.08, 0.05]]\nradius = " + radius + "\n";
  else
    c += "\n[[feeder]]\nradius = " + radius +
         "\nrate = 2000\nregion = { min = [0.01, 0.06, 0.01], max = [0.09, 0.09, 0.09] }\n";
  return c;
}

namespace {
/// check's critical RK2 step (NaN, and a failure, where the output has none).
double critical_rk2(const std::string& out) {
  static const std::regex crit(R"(critical step:  rk2 ([0-9.eE+-]+) s)");
  std::smatch m;
  if (!std::regex_search(out, m, crit)) {
    ADD_FAILURE() << "no critical step in: " << out;
    return std::nan("");
  }
  return std::stod(m[1]);
}
}  // namespace

TEST_F(Cli, CheckCountsTheFeedersGrains) {
  // Small fed balls make the stiffest mode: check judges the step as it does with one of them
  // there from the start (the same critical step), not by the large balls alone.
  Result fed = granula("check " + quote(write("fed.toml", fed_case("1e-5", "0.001", false, false)).string()), tmp_);
  Result placed =
      granula("check " + quote(write("placed.toml", fed_case("1e-5", "0.001", false, true)).string()), tmp_);
  Result big = granula("check " + quote(write("big.toml", tiny_case("1e-5")).string()), tmp_);
  const double c_fed = critical_rk2(fed.out), c_placed = critical_rk2(placed.out), c_big = critical_rk2(big.out);
  EXPECT_NEAR(c_fed, c_placed, 1e-4 * c_placed);
  EXPECT_LT(c_fed, 0.1 * c_big);  // (mass 1000 x smaller: the step sqrt(1000) x)
  EXPECT_TRUE(contains(fed.out, "feeder 0:    radius 0.001 .. 0.001 m")) << fed.out;
}

TEST_F(Cli, CheckCountsAClumpFeedersMembers) {
  // The same for a feeder of clumps (dipoles of two small balls): the critical step is the
  // one with such a dipole placed from the start (it was the large balls' alone).
  const std::string dip = "\n[[clump]]\nname = \"dip\"\ndipole = { radii = [0.001, 0.0015], distance = 0.002 }\n";
  const std::string fed =
      tiny_case("1e-5") + dip +
      "\n[[feeder]]\nclump = \"dip\"\nrate = 2000\nregion = { min = [0.01, 0.06, 0.01], max = [0.09, 0.09, 0.09] }\n";
  const std::string placed = tiny_case("1e-5") + dip +
                             "\n[[particles]]\ngenerator = \"random\"\ncount = 1\nclump = \"dip\"\n"
                             "region = { min = [0.01, 0.06, 0.01], max = [0.09, 0.09, 0.09] }\n";
  Result rf = granula("check " + quote(write("fed.toml", fed).string()), tmp_);
  Result rp = granula("check " + quote(write("placed.toml", placed).string()), tmp_);
  Result rb = granula("check " + quote(write("big.toml", tiny_case("1e-5")).string()), tmp_);
  ASSERT_EQ(rp.code, 0) << rp.out;
  const double c_fed = critical_rk2(rf.out), c_placed = critical_rk2(rp.out), c_big = critical_rk2(rb.out);
  EXPECT_NEAR(c_fed, c_placed, 1e-4 * c_placed);
  EXPECT_LT(c_fed, 0.1 * c_big);
}

TEST_F(Cli, CheckPrintsAClumpsMassAndMoments) {
  // Two touching balls (r 0.002 m, 1000 kg/m^3: members of m = 4/3 pi r^3 rho each) as a rigid
  // dipole: mass 2 m, principal moments 2 (2/5) m r^2 about its axis and 2 ((2/5) m r^2 + m r^2)
  // across it; with mass = 1e-5 kg given, the moments scale with it (as the members' masses).
  const double r = 0.002, m = 4.0 / 3.0 * 3.14159265358979323846 * r * r * r * 1000.0;
  for (const bool given : {false, true}) {
    SCOPED_TRACE(given ? "mass given" : "from the density");
    const std::string text = tiny_case("1e-5") +
                             "\n[[clump]]\nname = \"dip\"\ndipole = { radii = [0.002, 0.002], distance = 0.004 }\n" +
                             (given ? "mass = 1.0e-5\n" : "") +
                             "\n[[particles]]\ngenerator = \"random\"\ncount = 1\nclump = \"dip\"\n"
                             "region = { min = [0.01, 0.06, 0.01], max = [0.09, 0.09, 0.09] }\n";
    const Result res = granula("check " + quote(write("dip.toml", text).string()), tmp_);
    ASSERT_EQ(res.code, 0) << res.out;
    const std::smatch mt = [&] {
      std::smatch mm;
      static const std::regex re(
          "clump:       dip: 2 members, mass ([0-9.e+-]+) kg, principal moments ([0-9.e+-]+), "
          "([0-9.e+-]+), ([0-9.e+-]+) kg m\\^2");
      std::regex_search(res.out, mm, re);
      return mm;
    }();
    ASSERT_FALSE(mt.empty()) << res.out;
    const double scale = given ? 1.0e-5 / (2 * m) : 1;
    const double mass = std::stod(mt[1]), axial = std::stod(mt[2]), across = std::stod(mt[3]),
                 across2 = std::stod(mt[4]);
    EXPECT_NEAR(mass, 2 * m * scale, 1e-4 * mass);  // (five digits printed)
    EXPECT_NEAR(axial, 2 * 0.4 * m * r * r * scale, 1e-4 * axial);
    EXPECT_NEAR(across, 2 * (0.4 * m * r * r + m * r * r) * scale, 1e-4 * across);
    EXPECT_NEAR(across2, across, 1e-4 * across);
  }
}

TEST_F(Cli, AFeederOnlyCaseKeepsAnAutomaticSkin) {
  // No grains at the start: the skin comes from the fed grains (0.3 r), not a degenerate one
  // that would rebuild the lists at every step.
  const fs::path c = write("feed.toml", fed_case("2e-6", "0.005", true, false));
  Result r = granula("check " + quote(c.string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "grains:      0 at the start")) << r.out;
  EXPECT_TRUE(contains(r.out, "skin:        0.0015 m to start; automatic")) << r.out;
  r = granula("run " + quote(c.string()) + " --steps 5000 --no-progress --out o", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.out, m, std::regex(R"(done: 5000 steps .* (\d+) neighbour-list builds)"))) << r.out;
  EXPECT_LT(std::stoi(m[1]), 500) << r.out;
  EXPECT_TRUE(contains(r.out, "(automatic)")) << r.out;
}

TEST_F(Cli, AGrainInFreeFallPastTheSpeedLimitIsCalledThat) {
  // One ball, no walls: it falls until the guard's limit; the message says that nothing
  // touches it (not a blow-up of the contacts) and what to do.
  const fs::path c = write("fall.toml",
                           "[simulation]\ndimension = 3\ndt = 1e-4\nduration = 5\n\n"
                           "[[material]]\ndensity = 1000.0\nstiffness = 1e4\n\n"
                           "[[particles]]\npositions = [[0.0, 0.0, 0.0]]\nradius = 0.01\n\n[output]\nevery = 0\n");
  const Result r = granula("run " + quote(c.string()) + " --no-progress --out o", tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "its contacts: none (nothing touches it: a grain in free flight")) << r.out;
  EXPECT_TRUE(contains(r.out, "simulation.max_speed")) << r.out;
}

// A step count beyond what a run may take (here beyond 64 bits) is refused, naming --steps.
TEST_F(Cli, AnAbsurdStepCountIsRefused) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  for (const std::string n : {"99999999999999999999", "2000000000000"}) {
    const Result r = granula("run " + quote(c.string()) + " --steps " + n + " --out o", tmp_);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_TRUE(contains(r.out, "--steps")) << r.out;
    EXPECT_TRUE(contains(r.out, "'" + n + "' is more steps than a run may take (at most 1e+12)")) << r.out;
  }
  const Result r = granula("run " + quote(c.string()) + " --steps 1.5 --out o", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "'1.5' is not a whole number of steps")) << r.out;
  EXPECT_FALSE(fs::exists(tmp_ / "o")) << "a refused run wrote output";
}

// A full disk while granula.xdmf is written: the system's reason (ENOSPC), and no .tmp left.
// The temporary file is a link to /dev/full, whose every write fails with ENOSPC.
TEST_F(Cli, AFullDiskNamesTheReasonAndLeavesNoTemporaryXdmf) {
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  fs::create_directories(tmp_ / "d");
  const fs::path tmp = tmp_ / "d" / "granula.xdmf.tmp";
  fs::create_symlink("/dev/full", tmp);
  const Result r = granula("run " + quote(c.string()) + " --out d --overwrite --quiet", tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "granula.xdmf.tmp': No space left on device")) << r.out;
  EXPECT_FALSE(fs::exists(fs::symlink_status(tmp))) << "the temporary XDMF file was left behind";
  EXPECT_FALSE(fs::exists(tmp_ / "d" / "granula.xdmf"));
}

// `render FILE` draws that output file (frames beside it), not DIR/granula.h5 next to it.
TEST_F(Cli, RenderOfAFileUsesThatFile) {
  if (!contains(granula("--help", tmp_).out, "render")) GTEST_SKIP() << "built without rendering (Cairo)";
  const fs::path c = write("tiny.toml", tiny_case("1e-5"));
  ASSERT_EQ(granula("run " + quote(c.string()) + " --out o --steps 20 --quiet", tmp_).code, 0);
  fs::rename(tmp_ / "o" / "granula.h5", tmp_ / "o" / "mine.h5");
  const Result r = granula("render o/mine.h5 --every 100", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(tmp_ / "o" / "frames" / "frame_000000.png")) << r.out;
  const Result missing = granula("render o/absent.h5", tmp_);
  EXPECT_EQ(missing.code, 2) << missing.out;
  EXPECT_TRUE(contains(missing.out, "'o/absent.h5'")) << missing.out;
}

// A feeder asked for more grains a batch than its region holds: a warning with the counts,
// and each batch cut to what fits (10 000 due, 72 fit: 0.385 of the centres' region
// 0.07 x 0.02 x 0.07 m over balls of r = 5 mm).
TEST_F(Cli, AnOverfullFeederIsCutAndWarnedAbout) {
  std::string c = fed_case("1e-5", "0.005", true, false);
  c.replace(c.find("rate = 2000"), 11, "rate = 1e6");
  const Result r = granula("run " + quote(write("feed.toml", c).string()) + " --steps 3 --no-progress --out o", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out,
                       "warning: feeder[0] is due 10000 grains a batch (rate 1e+06/s x interval 0.01 s), its "
                       "region holds at most 72: each batch inserts at most 72, a shortfall of 9928 a batch"))
      << r.out;
  const granula::io::H5In h5((tmp_ / "o" / "granula.h5").string());
  const auto frames = h5.frames();
  ASSERT_FALSE(frames.empty());
  const auto radii = h5.doubles("/frames/" + frames.back() + "/radius");
  EXPECT_GT(radii.size(), 0u);
  EXPECT_LE(radii.size(), 72u);
}

// SIGTERM inside a feeder batch that would take hours (millions of grains, each checked
// against all placed before it): the run stops within seconds, writes its checkpoint, exits 0.
TEST_F(Cli, ASignalEndsALongFeederBatch) {
  std::string c = fed_case("1e-5", "0.0002", true, false);
  c.replace(c.find("rate = 2000"), 11, "rate = 1e10");
  c.replace(c.find("min = [0.01, 0.06, 0.01]"), 24, "min = [0.01, 0.01, 0.01]");
  write("feed.toml", c);
  const std::string cmd = "cd " + quote(tmp_.string()) +
                          " && export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 && (timeout 120 " +
                          quote(kExe) +
                          " run feed.toml --no-progress --out o > run.log 2>&1 & p=$!; sleep 4; kill -TERM $p; "
                          "s=$(date +%s.%N); wait $p; echo rc=$? took=$(echo \"$(date +%s.%N) - $s\" | bc))";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[512] = {0};
  const std::size_t n = fread(buf, 1, sizeof buf - 1, p);
  pclose(p);
  const std::string out(buf, n);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(out, m, std::regex(R"(rc=(\d+) took=([0-9.]+))"))) << out << slurp(tmp_ / "run.log");
  EXPECT_EQ(m[1], "0") << slurp(tmp_ / "run.log");
  // (issue 31 item 2: within 2 s of SIGTERM, with its checkpoint; 0.2 s measured, 2026-12-24)
  std::printf("[ measured ] stopped %.3f s after SIGTERM, inside a feeder batch of rate 1e10\n", std::stod(m[2]));
  EXPECT_LT(std::stod(m[2]), 2.0) << slurp(tmp_ / "run.log");
  EXPECT_TRUE(fs::exists(tmp_ / "o" / "checkpoint.h5")) << slurp(tmp_ / "run.log");
}

}  // namespace

namespace {

// granula check, truthful (issue 29 item 6): exit 1 only for a step that blows the run up; a
// non-finite step or stiffness is an input error (exit 2) naming the key; the friction's
// regime is reported without gravity too.
TEST_F(Cli, CheckCallsUndampedRk2StableForTheRunAtOrdinarySteps) {
  // No dashpot, no viscosity: RK2 amplifies the contact at any step, by (w dt)^4 / 8 a step.
  std::string text = tiny_case("2e-5");
  text.replace(text.find("damping_ratio = 0.3\n"), 20, "");
  const fs::path c = write("undamped.toml", text);
  const Result r = granula("check " + quote(c.string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "STABLE for this run")) << r.out;
  // At a step 30x larger the growth compounds over the run: UNSTABLE, exit 1.
  const Result big = granula("check " + quote(c.string()) + " --dt 6e-4", tmp_);
  EXPECT_EQ(big.code, 1) << big.out;
  EXPECT_TRUE(contains(big.out, "UNSTABLE")) << big.out;
}

TEST_F(Cli, CheckRefusesANonFiniteStepOrStiffness) {
  const fs::path c = write("case.toml", tiny_case("2e-5"));
  const Result r = granula("check " + quote(c.string()) + " --dt 1e150", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "option '--dt'")) << r.out;
  EXPECT_FALSE(contains(r.out, "STABLE")) << r.out;
  std::string text = tiny_case("2e-5");
  text.replace(text.find("stiffness = 1e4"), 15, "stiffness = 1e300");
  const fs::path s = write("stiff.toml", text);
  const Result rs = granula("check " + quote(s.string()), tmp_);
  EXPECT_EQ(rs.code, 2) << rs.out;
  EXPECT_TRUE(contains(rs.out, "stiff.toml:8: key 'material[0].stiffness'")) << rs.out;
  EXPECT_FALSE(contains(rs.out, "STABLE")) << rs.out;
  // run refuses what check refuses, before it writes anything
  const Result rr = granula("run " + quote(s.string()) + " --out stiff_out", tmp_);
  EXPECT_EQ(rr.code, 2) << rr.out;
  EXPECT_TRUE(contains(rr.out, "stiff.toml:8: key 'material[0].stiffness'")) << rr.out;
  EXPECT_FALSE(fs::exists(tmp_ / "stiff_out" / "granula.h5"));
  // a density far too small is named as the density, at its own line
  std::string light = tiny_case("2e-5");
  light.replace(light.find("density = 1000.0"), 16, "density = 1e-30");
  const fs::path l = write("light.toml", light);
  for (const std::string& args : {"check " + quote(l.string()), "run " + quote(l.string()) + " --out light_out"}) {
    const Result rl = granula(args, tmp_);
    EXPECT_EQ(rl.code, 2) << rl.out;
    EXPECT_TRUE(contains(rl.out, "light.toml:7: key 'material[0].density'")) << rl.out;
  }
  // --dt longer than the run is refused as the case's dt is
  const Result rd = granula("check " + quote(c.string()) + " --dt 1", tmp_);
  EXPECT_EQ(rd.code, 2) << rd.out;
  EXPECT_TRUE(contains(rd.out, "--dt")) << rd.out;
  EXPECT_TRUE(contains(rd.out, "longer than the duration")) << rd.out;
}

// The impact estimate: from the initial velocities; one that overlaps the grains by their
// whole radius fails the check (exit 1, the run would stop at its blow-up guard), one beyond
// the shell is said; a scene of fed grains only (a feeder, no free grain at the start) has it.
TEST_F(Cli, CheckJudgesTheImpactOverlap) {
  const std::string two =
      "[simulation]\ndimension = 2\ndt = 1.0e-5\nduration = 0.01\n\n"
      "[[material]]\nname = \"m\"\ndensity = 1000.0\nstiffness = 1.0e4\n\n"
      "[[wall]]\ntype = \"box\"\nmin = [0.0, 0.0]\nmax = [0.1, 0.1]\n\n"
      "[[particles]]\ngenerator = \"list\"\npositions = [[0.05, 0.05], [0.02, 0.02]]\n"
      "radii = [0.005, 0.005]\n";
  // m = 1000 pi 0.005^2 0.01 kg... (2D: a disk of the case's thickness); impact at 100 m/s:
  // v sqrt(m / 2 / k) = 0.0198 m = 3.96 radii.
  const fs::path fast = write("fast.toml", two + "velocities = [[100.0, 0.0], [0.0, 0.0]]\n");
  const Result rf = granula("check " + quote(fast.string()), tmp_);
  EXPECT_EQ(rf.code, 1) << rf.out;
  EXPECT_TRUE(contains(rf.out, "impact at 100 m/s 0.0198 m = 396 shells")) << rf.out;
  EXPECT_TRUE(
      contains(rf.out, "verdict:     UNSTABLE: an impact at 100 m/s overlaps grains by about 3.96 x their radius"))
      << rf.out;
  const fs::path slow = write("slow.toml", two + "velocities = [[5.0, 0.0], [0.0, 0.0]]\n");
  const Result rs = granula("check " + quote(slow.string()), tmp_);
  EXPECT_EQ(rs.code, 0) << rs.out;
  EXPECT_TRUE(contains(rs.out, "impact at 5 m/s 0.000991 m = 19.8 shells")) << rs.out;
  EXPECT_TRUE(contains(rs.out, "would overlap beyond the shell")) << rs.out;
  // Only a feeder: its grains' estimate (0.005 m disks poured from 0.08 m: sqrt(2 g h) at most)
  std::string fed = two.substr(0, two.find("[[particles]]"));
  fed +=
      "[[feeder]]\nmaterial = \"m\"\nradius = 0.005\nrate = 100.0\ntotal = 10\n"
      "region = { min = [0.01, 0.07], max = [0.09, 0.09] }\n";
  const fs::path f = write("fed.toml", fed);
  const Result rr = granula("check " + quote(f.string()), tmp_);
  EXPECT_EQ(rr.code, 0) << rr.out;
  EXPECT_TRUE(contains(rr.out, "overlap estimate: static: no free grain at the start; impact at")) << rr.out;
  EXPECT_FALSE(contains(rr.out, " 0 m = 0 shells")) << rr.out;
}

// Paths that name the wrong thing are said plainly (exit 2): --out naming a file, --restart
// naming a directory or a missing file, a mesh wall's file that is a directory, recover on a
// directory that holds no output.
TEST_F(Cli, PathsThatNameTheWrongThingAreSaidPlainly) {
  const fs::path c = write("case.toml", tiny_case("2e-5"));
  std::ofstream(tmp_ / "afile") << "x";
  Result r = granula("run " + quote(c.string()) + " --out afile", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--out: 'afile' is a file, not a directory")) << r.out;
  r = granula("run " + quote(c.string()) + " --out done --until 0.0002", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  r = granula("run --restart done", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "is a directory: give its checkpoint file")) << r.out;
  r = granula("run --restart done/nothere.h5", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--restart: no such file 'done/nothere.h5'")) << r.out;
  EXPECT_FALSE(contains(r.out, "damaged")) << r.out;
  fs::create_directories(tmp_ / "meshdir");
  std::string mesh = tiny_case("2e-5");
  mesh.replace(mesh.find("[[particles]]"), 13, "[[wall]]\ntype = \"mesh\"\nfile = \"meshdir\"\n\n[[particles]]");
  const fs::path m = write("mesh.toml", mesh);
  r = granula("check " + quote(m.string()), tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "key 'wall[1].file'")) << r.out;
  EXPECT_TRUE(contains(r.out, "is a directory, not a mesh file")) << r.out;
  fs::create_directories(tmp_ / "empty");
  r = granula("recover empty", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "holds no granula.h5")) << r.out;
}

// [tray] keep_counted keeps counted grains below the floor: check warns for each hole that no
// wall catches below (the run would stop when a grain leaves the domain box), and not once a
// catch line lies below the floor.
TEST_F(Cli, CheckWarnsOfKeptGrainsNothingCatches) {
  const std::string tray =
      "[simulation]\ndimension = 2\ndt = 2.0e-5\nduration = 0.04\n\n"
      "[[material]]\nname = \"seed\"\ndensity = 1200.0\nstiffness = 1.0e4\ndamping_ratio = 0.3\n\n"
      "[tray]\norigin = [0.0, 0.0]\nlength = 0.06\nheight = 0.1\nmaterial = \"seed\"\nkeep_counted = true\n"
      "[[tray.hole]]\nx = 0.015\nwidth = 0.012\n[[tray.hole]]\nx = 0.045\nwidth = 0.012\n\n"
      "[[particles]]\ngenerator = \"lattice\"\nmaterial = \"seed\"\ncount = 20\nradius = 0.002\n"
      "region = { min = [0.0005, 0.0005], max = [0.0595, 0.03] }\n";
  const fs::path bare = write("bare.toml", tray);
  const Result rb = granula("check " + quote(bare.string()), tmp_);
  EXPECT_EQ(rb.code, 0) << rb.out;
  EXPECT_TRUE(contains(rb.out, "nothing below hole 1 catches a counted grain")) << rb.out;
  EXPECT_TRUE(contains(rb.out, "nothing below hole 2 catches a counted grain")) << rb.out;
  const fs::path caught = write("caught.toml", tray +
                                                   "\n[[wall]]\ntype = \"line\"\nname = \"catch\"\n"
                                                   "point = [0.0, -0.02]\nnormal = [0.0, 1.0]\n");
  const Result rc = granula("check " + quote(caught.string()), tmp_);
  EXPECT_EQ(rc.code, 0) << rc.out;
  EXPECT_FALSE(contains(rc.out, "catches a counted grain")) << rc.out;
}

// Frames (and series rows) every `every` of simulated time land on the step nearest each
// multiple of it, however every / dt falls: 0.02 s at dt = 1.5e-5 s (1 333.3 steps) gives
// frames within half a step of 0.02 k, not a stride of 1 333 steps drifting 5e-6 s a frame.
TEST_F(Cli, FramesStayOnTheirTimeGridWhateverTheStep) {
  std::string text = tiny_case("1.5e-5");
  text.replace(text.find("duration = 0.01"), 15, "duration = 0.2");
  text.replace(text.find("every = 0.0001"), 14, "every = 0.02");
  const fs::path c = write("grid.toml", text);
  const Result r = granula("run " + quote(c.string()) + " --out o --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  const granula::io::H5In h((tmp_ / "o" / "granula.h5").string());
  const auto frames = h.frames();
  ASSERT_EQ(frames.size(), 11u);  // t = 0, 0.02, ..., 0.2
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const double t = h.attr("/frames/" + frames[k], "time");
    EXPECT_LE(std::abs(t - 0.02 * static_cast<double>(k)), 0.5 * 1.5e-5 + 1e-12) << "frame " << k << " at " << t;
  }
  // series.csv (a row at each frame by default): the same grid, a header and 11 rows
  std::istringstream series(slurp(tmp_ / "o" / "series.csv"));
  std::string line;
  std::getline(series, line);
  int rows = 0;
  while (std::getline(series, line)) {
    const double t = std::stod(line.substr(0, line.find(',')));
    EXPECT_LE(std::abs(t - 0.02 * rows), 0.5 * 1.5e-5 + 1e-12) << line;
    ++rows;
  }
  EXPECT_EQ(rows, 11);
}

// series.csv has a row at every frame by default: with every = 0 the first and the last, and
// at an end off the frame grid, where walls.csv and the frames have one too.
TEST_F(Cli, SeriesRowsFollowTheFramesByDefault) {
  std::string text = tiny_case("2e-5");
  text.replace(text.find("every = 0.0001"), 14, "every = 0.0");
  const fs::path c0 = write("every0.toml", text);
  Result r = granula("run " + quote(c0.string()) + " --out e0 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string s0 = slurp(tmp_ / "e0" / "series.csv");
  EXPECT_EQ(std::count(s0.begin(), s0.end(), '\n'), 3) << s0;  // a header, t = 0 and t = 0.01
  text.replace(text.find("every = 0.0"), 11, "every = 0.004");
  const fs::path c1 = write("every4.toml", text);
  r = granula("run " + quote(c1.string()) + " --out e4 --quiet", tmp_);  // frames at 0, 0.004, 0.008, 0.01
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string s4 = slurp(tmp_ / "e4" / "series.csv");
  EXPECT_EQ(std::count(s4.begin(), s4.end(), '\n'), 5) << s4;
  EXPECT_NE(s4.find("\n0.01"), std::string::npos) << s4;
}

// A required key spelt wrong: the message names the missing key and the near miss's line.
TEST_F(Cli, AMisspeltRequiredKeyIsNamedWithItsNearMiss) {
  std::string text = tiny_case("2e-5");
  text.replace(text.find("stiffness = 1e4"), 15, "stifness = 1e4");
  const fs::path c = write("typo.toml", text);
  const Result r = granula("check " + quote(c.string()), tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "key 'material[0].stiffness': required key is missing")) << r.out;
  EXPECT_TRUE(contains(r.out, "(line 8 has 'stifness': a typo of 'stiffness'?)")) << r.out;
}

TEST_F(Cli, CheckReportsTheFrictionRegimeWithoutGravity) {
  std::string text = tiny_case("2e-5");
  text.replace(text.find("[[material]]"), 12,
               "gravity = [0.0, 0.0, 0.0]\n[contact]\nfriction = \"regularized\"\n[[material]]");
  // (gravity belongs to [simulation]: move it there)
  text.replace(text.find("gravity = [0.0, 0.0, 0.0]\n"), 26, "");
  text.replace(text.find("duration = 0.01\n"), 16, "duration = 0.01\ngravity = [0.0, 0.0, 0.0]\n");
  const fs::path c = write("nog.toml", text);
  const Result r = granula("check " + quote(c.string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "friction:")) << r.out;
  EXPECT_TRUE(contains(r.out, "chatter")) << r.out;
}

/// A 2D stack: a column of ten disks (r = 1 cm) on a floor, and three disks beside it.
std::string stack_case(const std::string& extra) {
  std::string pos;
  for (int i = 0; i < 10; ++i) pos += "[0.05, " + std::to_string(0.01 + 0.02 * i) + "], ";
  pos += "[0.2, 0.01], [0.25, 0.01], [0.3, 0.01]";
  return "[simulation]\ndimension = 2\ndt = 1e-5\nduration = 0.05\n\n"
         "[[material]]\ndensity = 1000.0\nstiffness = 1e4\ndamping_ratio = 0.3\n" +
         extra +
         "\n[[wall]]\ntype = \"line\"\npoint = [0.0, 0.0]\nnormal = [0.0, 1.0]\n\n"
         "[[particles]]\nradius = 0.01\npositions = [" +
         pos + "]\n\n[output]\nevery = 0.01\nprogress = false\n";
}

TEST_F(Cli, CheckTakesTheStaticLoadFromTheHeaviestColumn) {
  // The column of ten disks rests on one contact: 10 m g / k, m = rho pi r^2 2r (a disk weighs
  // as a cylinder as long as it is wide), against the shell 0.01 r.
  const fs::path c = write("stack.toml", stack_case(""));
  const Result r = granula("check " + quote(c.string()), tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  std::smatch m;
  const std::regex re(R"(static \(the heaviest column, (\d+) grains [^)]*\) ([0-9.eE+-]+) m = ([0-9.eE+-]+) shells)");
  ASSERT_TRUE(std::regex_search(r.out, m, re)) << r.out;
  const double mass = 1000.0 * M_PI * 0.01 * 0.01 * 0.02;
  EXPECT_EQ(std::stoi(m[1]), 10);
  EXPECT_NEAR(std::stod(m[2]), 10 * mass * 9.81 / 1e4, 5e-3 * 10 * mass * 9.81 / 1e4);  // (3 digits)
  EXPECT_NEAR(std::stod(m[3]), 10 * mass * 9.81 / 1e4 / 1e-4, 1e-3);
  EXPECT_FALSE(contains(r.out, "static load alone")) << r.out;  // (0.62 shells)
}

TEST_F(Cli, CheckCountsTheStepsPerContactAndJudgesAccuracyByThem) {
  // Two balls of 1 cm, 1000 kg/m^3, k = 1e4, apart: the stiffest mode is the binary contact,
  // which lasts pi sqrt(m / (2 k)); at least 20 steps in it is accurate. (The eight of
  // tiny_case touch: their network's highest mode is 1.33 x the pair's.)
  const double mass = 1000.0 * 4.0 / 3.0 * M_PI * 1e-6;
  const double tc = M_PI * std::sqrt(mass / 2 / 1e4);
  const std::regex re(
      R"(; ([0-9.eE+-]+) steps per contact time of the stiffest mode, ([0-9.eE+-]+) per binary contact)");
  std::string text = tiny_case("1e-5");
  text.replace(text.find("generator = \"lattice\"\ncount = 8\n"), 32, "");
  text.replace(text.find("region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }\n"), 58,
               "positions = [[0.03, 0.05, 0.05], [0.07, 0.05, 0.05]]\n");
  const fs::path c = write("acc.toml", text);
  for (const double dt : {1e-5, 5e-5, 1e-4}) {
    std::ostringstream a;
    a << "check " << quote(c.string()) << " --dt " << dt;
    const Result r = granula(a.str(), tmp_);
    EXPECT_EQ(r.code, 0) << r.out;
    std::smatch m;
    ASSERT_TRUE(std::regex_search(r.out, m, re)) << r.out;
    EXPECT_NEAR(std::stod(m[1]), tc / dt, 0.01 * tc / dt) << dt;
    EXPECT_NEAR(std::stod(m[2]), tc / dt, 0.01 * tc / dt) << dt;
    const bool accurate = tc / dt >= 20;  // 144, 29 and 14 steps
    EXPECT_EQ(contains(r.out, "fewer than 20, inaccurate"), !accurate) << r.out;
    EXPECT_EQ(contains(r.out, ": accurate"), accurate) << r.out;
  }
}

TEST_F(Cli, OverlapsBeyondTheShellWarnUnlessTheCaseDeclaresTheSoftRegime) {
  // k = 100 N/m: the column's weight overlaps the lowest disk by ~6 shells.
  std::string soft = stack_case("");
  soft.replace(soft.find("stiffness = 1e4"), 15, "stiffness = 1e2");
  const fs::path plain = write("plain.toml", soft);
  Result r = granula("run " + quote(plain.string()) + " --out a --no-progress", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "WARNING: grains overlapped more than their shell")) << r.out;
  EXPECT_FALSE(contains(r.out, "departures")) << r.out;

  const fs::path declared = write(
      "declared.toml", soft + "\n[departures]\nsoft_contacts = \"bench/notes/soft.md\"\ndashpot = \"docs/x.md#y\"\n");
  r = granula("run " + quote(declared.string()) + " --out b --no-progress", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(contains(r.out, "WARNING")) << r.out;
  EXPECT_FALSE(contains(r.out, "warning")) << r.out;
  EXPECT_TRUE(contains(r.out,
                       "departures from the paper's model (the case's [departures]): a normal dashpot "
                       "(damping_ratio up to 0.3; evidence: docs/x.md#y); soft contacts, overlaps beyond the "
                       "shell (evidence: bench/notes/soft.md)"))
      << r.out;
  EXPECT_TRUE(contains(r.out, "(the soft-contact regime, the case's choice")) << r.out;
  r = granula("check " + quote(declared.string()), tmp_);
  EXPECT_TRUE(contains(r.out, "beyond the shell: the soft-contact regime, the case's choice")) << r.out;
  EXPECT_FALSE(contains(r.out, "warning")) << r.out;
}

TEST_F(Cli, TheDefaultJobWarnsOfNothingAndNamesItsDepartures) {
  const Result r = granula("run --until 0.1 --out d --no-progress", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(contains(r.out, "WARNING")) << r.out;
  EXPECT_FALSE(contains(r.out, "warning")) << r.out;
  EXPECT_TRUE(contains(r.out, "departures from the paper's model")) << r.out;
  const Result c = granula("check " + quote(kSource + "/cases/seed_tray.toml"), tmp_);
  EXPECT_EQ(c.code, 0) << c.out;
  EXPECT_TRUE(contains(c.out, ": accurate")) << c.out;
  EXPECT_FALSE(contains(c.out, "warning")) << c.out;
  EXPECT_FALSE(contains(c.out, "inaccurate")) << c.out;
}

}  // namespace
