// Checkpoints, restarts, the blow-up guard and output safety, end to end: the real executable
// (GRANULA_EXE) in child processes, at 1 rank and (through MPIEXEC) at 2 ranks.
//  - SIGTERM ends a run after the current step with a checkpoint and exit code 0; the restart
//    ends where the uninterrupted run ends, bit for bit.
//  - SIGKILL in the middle of a checkpoint write (test hook GRANULA_TEST_KILL_IN_CHECKPOINT)
//    leaves the previous checkpoint intact; the restart from it is bit-identical.
//  - A checkpoint cut short is refused (exit 2) with a message naming checkpoint.prev.h5,
//    from which the restart works.
//  - An injected NaN (GRANULA_TEST_INJECT_NAN) and a too-large step stop the run at once
//    with exit code 1, naming the grain, the step and the stable step.
//  - Unwritable output paths and a full disk (/dev/full) are clear errors, on every rank.
//  - A byte flipped inside a grain's velocity in a checkpoint (or in its case text) fails the
//    dataset's Fletcher32 checksum, one inside a frame of granula.h5 read back as a grain file
//    its sum64 checksum: refused (exit 2) naming the file, the dataset and (checkpoints) the
//    previous checkpoint.
//  - An output directory belongs to one run at a time (DIR/.granula.lock): a second run into
//    it is refused (exit 2) and touches nothing; a killed run's lock does not block.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "checkpoint_compare.hpp"

namespace {

namespace fs = std::filesystem;
const std::string kExe = GRANULA_EXE;
const std::string kMpiexec = GRANULA_MPIEXEC;

struct Result {
  int code = -1;
  std::string out;
};

std::string quote(const std::string& s) { return "'" + s + "'"; }
bool contains(const std::string& s, const std::string& p) { return s.find(p) != std::string::npos; }

const char* kEnv =
    "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_btl=self,vader "
    "OMPI_MCA_rmaps_base_oversubscribe=1 ";

/// `granula ARGS` (ranks > 1: under mpiexec) in cwd with extra environment; stdout+stderr.
Result granula(const std::string& args, const fs::path& cwd, int ranks = 1, const std::string& env = "",
               const std::string& prefix = "") {
  std::string launcher = quote(kExe);
  if (ranks > 1) launcher = quote(kMpiexec) + " -n " + std::to_string(ranks) + " --oversubscribe " + launcher;
  const std::string cmd =
      "cd " + quote(cwd.string()) + " && " + prefix + std::string(kEnv) + env + " " + launcher + " " + args + " 2>&1";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : (WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1);
  return r;
}

/// A shell command (stdout+stderr) and its exit code.
Result shell(const std::string& cmd) {
  Result r;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

class Restart : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_ = fs::temp_directory_path() / ("granula_restart_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(tmp_);
    fs::create_directories(tmp_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(tmp_);
  }
  fs::path write_case(const std::string& name, const std::string& text) {
    const fs::path p = tmp_ / name;
    std::ofstream(p) << text;
    return p;
  }
  /// `granula run CASE --out OUT --no-progress` started in tmp_, its stdout into log; its pid.
  /// The stop signals start at their defaults (ctest itself may run under nohup), SIGHUP
  /// ignored where ignore_hup (as nohup starts a run).
  pid_t start_run(const fs::path& c, const std::string& out, const fs::path& log, bool ignore_hup = false) const {
    const pid_t pid = fork();
    if (pid == 0) {
      for (int sig : {SIGTERM, SIGINT, SIGHUP, SIGUSR1, SIGUSR2, SIGXCPU}) std::signal(sig, SIG_DFL);
      if (ignore_hup) std::signal(SIGHUP, SIG_IGN);
      ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
      ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
      ::chdir(tmp_.c_str());
      std::freopen(log.c_str(), "w", stdout);
      execl(kExe.c_str(), kExe.c_str(), "run", c.c_str(), "--out", out.c_str(), "--no-progress",
            static_cast<char*>(nullptr));
      _exit(127);
    }
    return pid;
  }
  fs::path tmp_;
};

/// Flips one byte inside the stored data of a dataset of doubles (contiguous, or chunked: then
/// `row` must lie in the first chunk): in `row`, the 4th byte of its first value. The file's
/// bytes there are first checked to be the dataset's values, so the flip is in data, not in
/// unused bytes. Returns "" or what went wrong.
std::string flip_data_byte(const fs::path& file, const std::string& dataset, std::size_t row) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return "cannot open " + file.string();
  const hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
  const hid_t sp = d >= 0 ? H5Dget_space(d) : -1;
  hsize_t dims[2] = {0, 1};
  const int nd = sp >= 0 ? H5Sget_simple_extent_dims(sp, dims, nullptr) : -1;
  std::vector<double> values(dims[0] * (nd == 2 ? dims[1] : 1));
  const std::size_t row_bytes = sizeof(double) * (nd == 2 ? dims[1] : 1);
  bool read =
      nd >= 1 && !values.empty() && H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) >= 0;
  haddr_t addr = read ? H5Dget_offset(d) : HADDR_UNDEF;  // (contiguous)
  std::size_t rows = dims[0];
  if (read && addr == HADDR_UNDEF) {  // chunked: the first chunk (Fletcher32 adds 4 bytes to it)
    hsize_t offset[2] = {1, 1}, chunk_bytes = 0;
    unsigned mask = 0;
    read = H5Dget_chunk_info(d, sp, 0, offset, &mask, &addr, &chunk_bytes) >= 0 && offset[0] == 0;
    rows = (chunk_bytes - 4) / row_bytes;
  }
  if (sp >= 0) H5Sclose(sp);
  if (d >= 0) H5Dclose(d);
  H5Fclose(f);
  if (!read || addr == HADDR_UNDEF) return dataset + ": cannot read it or find its data in the file";
  if (row >= rows) return dataset + ": row " + std::to_string(row) + " is not in the first chunk";
  std::fstream io(file, std::ios::in | std::ios::out | std::ios::binary);
  std::vector<char> bytes(rows * row_bytes);
  io.seekg(static_cast<std::streamoff>(addr));
  io.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!io || std::memcmp(bytes.data(), values.data(), bytes.size()) != 0)
    return dataset + ": the bytes at its address are not its values";
  char b = bytes[row * row_bytes + 3];
  b = static_cast<char>(b ^ 0x10);
  io.seekp(static_cast<std::streamoff>(addr + row * row_bytes + 3));
  io.write(&b, 1);
  io.close();
  return io ? "" : "cannot write " + file.string();
}

std::string with_checkpoints(const std::string& every) {
  return granula_test::small_tray_case("\n[checkpoint]\nevery = " + every + "\n");
}

// A checkpoint later than its directory's frames (here one copied in from a longer run of the
// same case): the restart runs, and says that the frames between are missing.
TEST_F(Restart, ACheckpointLaterThanTheFramesSaysTheyAreMissing) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.005"));
  Result a = granula("run " + quote(c.string()) + " --out short --quiet --until 0.01", tmp_);
  ASSERT_EQ(a.code, 0) << a.out;
  Result b = granula("run " + quote(c.string()) + " --out long --quiet --until 0.03", tmp_);
  ASSERT_EQ(b.code, 0) << b.out;
  fs::copy_file(tmp_ / "long/checkpoint.h5", tmp_ / "short/checkpoint.h5", fs::copy_options::overwrite_existing);
  Result r = granula("run --restart short/checkpoint.h5 --quiet --until 0.035", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("the frames between are missing"), std::string::npos) << r.out;
  // An ordinary restart says nothing of the kind.
  Result s2 = granula("run --restart long/checkpoint.h5 --quiet --until 0.035", tmp_);
  ASSERT_EQ(s2.code, 0) << s2.out;
  EXPECT_EQ(s2.out.find("missing"), std::string::npos) << s2.out;
}

TEST_F(Restart, KillDuringACheckpointWriteRestartsFromThePreviousOne) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.005"));
  Result ref = granula("run " + quote(c.string()) + " --out ref --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  // Killed (SIGKILL, by itself) inside the third checkpoint write, after the grains.
  Result k = granula("run " + quote(c.string()) + " --out run --quiet", tmp_, 1, "GRANULA_TEST_KILL_IN_CHECKPOINT=3");
  ASSERT_EQ(k.code, 128 + SIGKILL) << k.out;
  EXPECT_TRUE(fs::exists(tmp_ / "run" / "checkpoint.h5.tmp"));
  EXPECT_TRUE(fs::exists(tmp_ / "run" / "checkpoint.prev.h5"));
  Result r = granula("run --restart run/checkpoint.h5 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(
      granula_test::compare_checkpoints((tmp_ / "run/checkpoint.h5").string(), (tmp_ / "ref/checkpoint.h5").string()),
      "");
  EXPECT_EQ(granula_test::compare_frames((tmp_ / "run/granula.h5").string(), (tmp_ / "ref/granula.h5").string()), "");
  EXPECT_EQ(granula_test::slurp_file(tmp_ / "run/counters.csv"), granula_test::slurp_file(tmp_ / "ref/counters.csv"));
}

// walls.csv (each wall's mean load between frames) and series.csv's energy balance integrate
// over the steps between their rows; a checkpoint carries those sums (/state/measures). A run
// that ends off the frame grid (its last checkpoint between frames, with an end frame there
// that the restart drops with its rows), restarted at 2 ranks and then at 1, writes the
// uninterrupted run's rows byte for byte.
TEST_F(Restart, WallLoadsAndTheEnergyBalanceContinueAcrossARestartOffTheFrameGrid) {
  std::string text = with_checkpoints("0.003");
  text.replace(text.find("[output]\n"), 9, "[output]\nenergy = true\n");
  const fs::path c = write_case("tray.toml", text);
  Result ref = granula("run " + quote(c.string()) + " --out ref --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  // Steps of 2e-5 s: frames every 250, checkpoints every 150; 675 and 1 375 are on neither.
  Result a = granula("run " + quote(c.string()) + " --out run --quiet --until 0.0135", tmp_);
  ASSERT_EQ(a.code, 0) << a.out;
  Result b = granula("run --restart run/checkpoint.h5 --quiet --until 0.0275", tmp_, 2);
  ASSERT_EQ(b.code, 0) << b.out;
  Result d = granula("run --restart run/checkpoint.h5 --quiet", tmp_);
  ASSERT_EQ(d.code, 0) << d.out;
  for (const char* f : {"walls.csv", "series.csv", "counters.csv"})
    EXPECT_EQ(granula_test::slurp_file(tmp_ / "run" / f), granula_test::slurp_file(tmp_ / "ref" / f)) << f;
  // 9 frames (0 .. 0.04 s), 3 walls (floor, left, right): a header and 8 rows of 3 (none at t = 0)
  const std::string walls = granula_test::slurp_file(tmp_ / "ref/walls.csv");
  EXPECT_EQ(std::count(walls.begin(), walls.end(), '\n'), 1 + 8 * 3) << walls;
  EXPECT_NE(granula_test::slurp_file(tmp_ / "ref/series.csv").find("wall_work,dissipated,balance"), std::string::npos);
  // The same run at 2 ranks ends with the same checkpoint, its measures included (the ranks'
  // sums normalised after their reduction: the same slots as one rank's).
  Result two = granula("run " + quote(c.string()) + " --out ref2 --quiet", tmp_, 2);
  ASSERT_EQ(two.code, 0) << two.out;
  EXPECT_EQ(
      granula_test::compare_checkpoints((tmp_ / "ref2/checkpoint.h5").string(), (tmp_ / "ref/checkpoint.h5").string()),
      "");
}

// Fixed grains (a held disk, one on a harmonic law) in the tray: killed inside the third
// checkpoint write at 1 rank, restarted at 2 ranks from the previous checkpoint, the run ends
// bit for bit where the uninterrupted 1-rank run ends (checkpoint and frames).
TEST_F(Restart, FixedGrainsRestartBitForBitAtAnotherRankCount) {
  const std::string fixed = R"(
[[particles]]
fixed = true
radius = 0.004
positions = [[0.03, 0.04]]

[[particles]]
radius = 0.003
positions = [[0.015, 0.045]]
[particles.motion]
type = "harmonic"
axis = [0.0, 1.0]
amplitude = 0.003
frequency = 12.0
)";
  const fs::path c = write_case("tray.toml", with_checkpoints("0.005") + fixed);
  Result ref = granula("run " + quote(c.string()) + " --out ref --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  Result k = granula("run " + quote(c.string()) + " --out run --quiet", tmp_, 1, "GRANULA_TEST_KILL_IN_CHECKPOINT=3");
  ASSERT_EQ(k.code, 128 + SIGKILL) << k.out;
  Result r = granula("run --restart run/checkpoint.h5 --quiet", tmp_, 2);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(
      granula_test::compare_checkpoints((tmp_ / "run/checkpoint.h5").string(), (tmp_ / "ref/checkpoint.h5").string()),
      "");
  EXPECT_EQ(granula_test::compare_frames((tmp_ / "run/granula.h5").string(), (tmp_ / "ref/granula.h5").string()), "");
  // In every frame of the restarted run the held disk (id 60) is where the case put it, bit for
  // bit, at rest.
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen((tmp_ / "run/granula.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  int frames = 0, held_ok = 0;
  for (int i = 0;; ++i) {
    char g[32];
    std::snprintf(g, sizeof g, "/frames/%06d/", i);
    if (H5Lexists(f, std::string(g, 7).c_str(), H5P_DEFAULT) <= 0 ||
        H5Lexists(f, std::string(g).substr(0, 14).c_str(), H5P_DEFAULT) <= 0)
      break;
    const auto ids = granula_test::read_table(f, std::string(g) + "id");
    const auto x = granula_test::read_table(f, std::string(g) + "position");
    const auto v = granula_test::read_table(f, std::string(g) + "velocity");
    ++frames;
    for (std::size_t row = 0; row < ids.rows; ++row) {
      std::int64_t id;
      std::memcpy(&id, ids.bytes.data() + 8 * row, 8);
      if (id != 60) continue;
      double xy[2], vv[2];
      std::memcpy(xy, x.bytes.data() + x.row_bytes * row, 16);
      std::memcpy(vv, v.bytes.data() + v.row_bytes * row, 16);
      held_ok += xy[0] == 0.03 && xy[1] == 0.04 && vv[0] == 0.0 && vv[1] == 0.0;
    }
  }
  H5Fclose(f);
  std::printf("[ measured ] %d frames, the held disk at (0.03, 0.04) at rest in %d\n", frames, held_ok);
  EXPECT_GT(frames, 2);
  EXPECT_EQ(held_ok, frames);
}

TEST_F(Restart, KillAtARandomMomentLeavesARestartableCheckpoint) {
  // Checkpoints at every 10th step; killed from outside at some moment of the run.
  std::string text = with_checkpoints("0.0002");
  text.replace(text.find("duration = 0.04"), 15, "duration = 0.2");
  const fs::path c = write_case("tray.toml", text);
  const pid_t pid = fork();
  if (pid == 0) {
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    ::chdir(tmp_.c_str());
    std::freopen("/dev/null", "w", stdout);
    execl(kExe.c_str(), kExe.c_str(), "run", c.c_str(), "--out", "run", "--quiet", static_cast<char*>(nullptr));
    _exit(127);
  }
  ASSERT_GT(pid, 0);
  for (int i = 0; i < 200 && !fs::exists(tmp_ / "run" / "checkpoint.prev.h5"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(137));
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run ended before the kill";
  // A number of steps past the checkpoint, whatever its time: an --until the killed run had
  // already passed would be refused as nothing to run (exit 2), which is not what this tests.
  Result r = granula("run --restart run/checkpoint.h5 --steps 20 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(Restart, AHangupOrABatchSystemsSignalWritesACheckpointToo) {
  // A closed terminal or a dropped ssh connection (SIGHUP), the signals batch systems send ahead of a
  // time limit (Slurm's --signal: SIGUSR1 by default) and the CPU-time limit end the run as
  // SIGTERM does: a checkpoint after the step, exit 0. (SIGHUP once killed it, rc 129, its
  // last flush's undo journal left behind.)
  std::string text = granula_test::small_tray_case();
  text.replace(text.find("duration = 0.04"), 15, "duration = 500.0");  // (it cannot end before the signal)
  const fs::path c = write_case("tray.toml", text);
  for (const auto& [sig, name] :
       {std::pair{SIGHUP, "SIGHUP"}, std::pair{SIGUSR1, "SIGUSR1"}, std::pair{SIGXCPU, "SIGXCPU"}}) {
    const std::string dir = std::string("run_") + name;
    const fs::path log = tmp_ / (dir + ".log");
    const pid_t pid = start_run(c, dir, log);
    ASSERT_GT(pid, 0);
    for (int i = 0; i < 400 && !fs::exists(tmp_ / dir / "granula.xdmf"); ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    kill(pid, sig);
    int st = 0;
    waitpid(pid, &st, 0);
    ASSERT_TRUE(WIFEXITED(st)) << name << ": killed by signal " << (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
    EXPECT_EQ(WEXITSTATUS(st), 0) << name;
    const std::string out = granula_test::slurp_file(log);
    EXPECT_TRUE(contains(out, std::string("stopped by ") + name + " at step")) << out;
    EXPECT_TRUE(fs::exists(tmp_ / dir / "checkpoint.h5")) << name << "\n" << out;
    EXPECT_FALSE(fs::exists(tmp_ / dir / "granula.h5.undo.0")) << name;
  }
}

TEST_F(Restart, ARunUnderNohupOutlivesAHangup) {
  // nohup starts a run with SIGHUP ignored so that it outlives its terminal: the run leaves it
  // ignored (a hangup does nothing) and still stops, with a checkpoint, on SIGTERM.
  std::string text = granula_test::small_tray_case();
  text.replace(text.find("duration = 0.04"), 15, "duration = 500.0");  // (it cannot end before the signal)
  const fs::path c = write_case("tray.toml", text);
  const fs::path log = tmp_ / "nohup.log";
  const pid_t pid = start_run(c, "run", log, true);
  ASSERT_GT(pid, 0);
  for (int i = 0; i < 400 && !fs::exists(tmp_ / "run" / "granula.xdmf"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(pid, SIGHUP);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  int st = 0;
  EXPECT_EQ(waitpid(pid, &st, WNOHANG), 0) << "the run ended on a hangup it was started to ignore";
  kill(pid, SIGTERM);
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st)) << "killed by signal " << (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  EXPECT_EQ(WEXITSTATUS(st), 0);
  const std::string out = granula_test::slurp_file(log);
  EXPECT_TRUE(contains(out, "stopped by SIGTERM at step")) << out;
  EXPECT_FALSE(contains(out, "SIGHUP at step")) << out;
}

TEST_F(Restart, SigtermWritesACheckpointAndExitsZero) {
  std::string text = granula_test::small_tray_case();
  text.replace(text.find("duration = 0.04"), 15, "duration = 500.0");  // (it cannot end before the signal)
  const fs::path c = write_case("tray.toml", text);
  const fs::path log = tmp_ / "run.log";
  const pid_t pid = start_run(c, "run", log);
  ASSERT_GT(pid, 0);
  // Wait for a few frames, then ask it to stop.
  for (int i = 0; i < 400 && !fs::exists(tmp_ / "run" / "granula.xdmf"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  kill(pid, SIGTERM);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFEXITED(st)) << "killed by signal " << (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  EXPECT_EQ(WEXITSTATUS(st), 0);
  const std::string out = granula_test::slurp_file(log);
  EXPECT_TRUE(contains(out, "stopped by SIGTERM at step")) << out;
  ASSERT_TRUE(fs::exists(tmp_ / "run" / "checkpoint.h5")) << out;
  // Continue to t = 0.1 (2 ranks), and compare with a straight run to 0.1.
  const std::smatch m = [&] {
    std::smatch mm;
    static const std::regex re("at step ([0-9]+) \\(t = ([0-9.e+-]+) s\\)");
    std::regex_search(out, mm, re);
    return mm;
  }();
  ASSERT_FALSE(m.empty()) << out;
  const double t_stop = std::stod(m[2].str());
  const double t_end = t_stop + 0.02;
  std::ostringstream until;
  until << std::setprecision(17) << 0.005 * std::ceil(t_end / 0.005);
  Result r = granula("run --restart run/checkpoint.h5 --until " + until.str() + " --quiet", tmp_, 2);
  ASSERT_EQ(r.code, 0) << r.out;
  // The reference writes a checkpoint at its end too (any [checkpoint] every does).
  const fs::path c2 = write_case("tray_ck.toml", text + "\n[checkpoint]\nevery = 100.0\n");
  Result ref = granula("run " + quote(c2.string()) + " --out ref --until " + until.str() + " --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  (void)r;
  EXPECT_EQ(granula_test::compare_frames((tmp_ / "run/granula.h5").string(), (tmp_ / "ref/granula.h5").string()), "");
}

TEST_F(Restart, ACheckpointCutShortNamesThePreviousOne) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.01"));
  Result ref = granula("run " + quote(c.string()) + " --out run --until 0.02 --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  const fs::path ck = tmp_ / "run" / "checkpoint.h5";
  ASSERT_TRUE(fs::exists(tmp_ / "run" / "checkpoint.prev.h5"));
  fs::resize_file(ck, fs::file_size(ck) / 2);
  Result r = granula("run --restart run/checkpoint.h5 --quiet", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "damaged or incomplete")) << r.out;
  EXPECT_TRUE(contains(r.out, "checkpoint.prev.h5")) << r.out;
  r = granula("run --restart run/checkpoint.prev.h5 --until 0.03 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(Restart, AnInjectedNaNStopsTheRunAtThatStep) {
  const fs::path c = write_case("tray.toml", granula_test::small_tray_case());
  for (int ranks : {1, 2}) {
    SCOPED_TRACE(std::to_string(ranks) + " ranks");
    const std::string out = "nan" + std::to_string(ranks);
    Result r =
        granula("run " + quote(c.string()) + " --out " + out + " --quiet", tmp_, ranks, "GRANULA_TEST_INJECT_NAN=37");
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_TRUE(contains(r.out, "blew up at step 37 ")) << r.out;
    EXPECT_TRUE(contains(r.out, "grain 0 at")) << r.out;
    EXPECT_TRUE(contains(r.out, "non-finite")) << r.out;
    EXPECT_TRUE(contains(r.out, "granula check")) << r.out;
    EXPECT_TRUE(contains(r.out, "the last frame")) << r.out;
  }
}

TEST_F(Restart, ATooLargeStepStopsTheRunWithTheStableStep) {
  std::string text = granula_test::small_tray_case();
  text.replace(text.find("dt = 2.0e-5"), 11, "dt = 3.0e-3");
  const fs::path c = write_case("tray.toml", text);
  for (int ranks : {1, 2}) {
    SCOPED_TRACE(std::to_string(ranks) + " ranks");
    Result r = granula("run " + quote(c.string()) + " --out big" + std::to_string(ranks) + " --quiet", tmp_, ranks);
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_TRUE(contains(r.out, "blew up at step")) << r.out;
    EXPECT_TRUE(contains(r.out, "The step is above the stable one for rk2, ")) << r.out;
    EXPECT_FALSE(contains(r.out, "free flight")) << r.out;  // (the contacts threw it, not a fall)
  }
}

std::string slurp_bytes(const fs::path& p) { return granula_test::slurp_file(p); }

TEST_F(Restart, ARestartWithNothingLeftToRunIsRefusedAndTouchesNothing) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.01"));
  Result r = granula("run " + quote(c.string()) + " --out run --until 0.02 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string ck = slurp_bytes(tmp_ / "run/checkpoint.h5"), h5 = slurp_bytes(tmp_ / "run/granula.h5"),
                    prev = slurp_bytes(tmp_ / "run/checkpoint.prev.h5");
  ASSERT_FALSE(ck.empty());
  ASSERT_FALSE(prev.empty());
  for (const char* args : {"--until 0.01", "--until 0.02", "--until 0.03 --steps 0"}) {
    r = granula("run --restart run/checkpoint.h5 " + std::string(args) + " --quiet", tmp_);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_TRUE(contains(r.out, "nothing to run")) << r.out;
  }
  EXPECT_EQ(slurp_bytes(tmp_ / "run/checkpoint.h5"), ck) << "a refused restart rewrote the checkpoint";
  EXPECT_EQ(slurp_bytes(tmp_ / "run/granula.h5"), h5) << "a refused restart changed granula.h5";
  EXPECT_EQ(slurp_bytes(tmp_ / "run/checkpoint.prev.h5"), prev) << "a refused restart rotated the checkpoints";
  r = granula("run --restart run/checkpoint.h5 --until 0.03 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(Restart, ARestartIntoAnotherCasesOutputIsRefused) {
  // A checkpoint of case B beside case A's granula.h5 (copied there, or left by an old run):
  // the restart would continue B's frames in A's file.
  std::string b = with_checkpoints("0.01");
  b.replace(b.find("seed = 3"), 8, "seed = 4");
  const fs::path ca = write_case("a.toml", granula_test::small_tray_case()), cb = write_case("b.toml", b);
  ASSERT_EQ(granula("run " + quote(ca.string()) + " --out a --steps 50 --quiet", tmp_).code, 0);
  ASSERT_EQ(granula("run " + quote(cb.string()) + " --out b --until 0.01 --quiet", tmp_).code, 0);
  fs::copy_file(tmp_ / "b/checkpoint.h5", tmp_ / "a/checkpoint.h5");
  const std::string h5 = slurp_bytes(tmp_ / "a/granula.h5");
  Result r = granula("run --restart a/checkpoint.h5 --until 0.02 --quiet", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "is not the output of the run that wrote the checkpoint")) << r.out;
  EXPECT_EQ(slurp_bytes(tmp_ / "a/granula.h5"), h5);
  // Its own directory: continues.
  r = granula("run --restart b/checkpoint.h5 --until 0.02 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(Restart, TheGuardKeepsItsSpeedLimitAcrossARestart) {
  // The limit follows from the state at the start (the bed's height, its speeds); a restart
  // takes the limit of the run that wrote the checkpoint, not one from the state there.
  std::string text = with_checkpoints("0.01");
  text.replace(text.find("jitter = 0.5\n"), 13, "jitter = 0.5\nvelocity = [0.0, -3.0]\n");  // (a limit of 30 m/s)
  const fs::path c = write_case("tray.toml", text);
  Result a = granula("run " + quote(c.string()) + " --out run --until 0.02 --no-progress", tmp_);
  ASSERT_EQ(a.code, 0) << a.out;
  Result b = granula("run --restart run/checkpoint.h5 --until 0.04 --no-progress", tmp_);
  ASSERT_EQ(b.code, 0) << b.out;
  const std::regex re("blow-up guard: max speed ([0-9.e+-]+) m/s");
  std::smatch ma, mb;
  ASSERT_TRUE(std::regex_search(a.out, ma, re)) << a.out;
  ASSERT_TRUE(std::regex_search(b.out, mb, re)) << b.out;
  EXPECT_EQ(ma[1].str(), mb[1].str());
}

TEST_F(Restart, OutputDirectoriesAreNeverSilentlyReused) {
  const fs::path c = write_case("tray.toml", granula_test::small_tray_case());
  Result r = granula("run " + quote(c.string()) + " --steps 5 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  r = granula("run " + quote(c.string()) + " --steps 5 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(tmp_ / "granula-out" / "granula.h5"));
  EXPECT_TRUE(fs::exists(tmp_ / "granula-out-2" / "granula.h5"));
  r = granula("run " + quote(c.string()) + " --steps 5 --quiet --out granula-out", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "already holds files")) << r.out;
}

TEST_F(Restart, AnUnwritableOutputPathIsAClearError) {
  const fs::path c = write_case("tray.toml", granula_test::small_tray_case());
  std::ofstream(tmp_ / "a_file") << "x";
  Result r = granula("run " + quote(c.string()) + " --steps 5 --quiet --out a_file/sub", tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "cannot create output directory 'a_file/sub'")) << r.out;
  r = granula("run " + quote(c.string()) + " --steps 5 --quiet --out /proc/granula-out", tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "/proc/granula-out")) << r.out;
}

TEST_F(Restart, AFullDiskIsAClearError) {
  // A full disk, simulated with /dev/full (every write fails with ENOSPC): granula.h5, and in
  // a second run the checkpoint's temporary file, are links to it.
  const fs::path c = write_case("tray.toml", with_checkpoints("0.01"));
  fs::create_directories(tmp_ / "full");
  fs::create_symlink("/dev/full", tmp_ / "full" / "granula.h5");
  Result r = granula("run " + quote(c.string()) + " --out full --overwrite --quiet", tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "granula: run failed: HDF5 output 'full/granula.h5'")) << r.out;
  fs::create_directories(tmp_ / "full2");
  fs::create_symlink("/dev/full", tmp_ / "full2" / "checkpoint.h5.tmp");
  r = granula("run " + quote(c.string()) + " --out full2 --overwrite --quiet", tmp_);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(contains(r.out, "granula: run failed: checkpoint 'full2/checkpoint.h5.tmp'")) << r.out;
}

// contacts.xdmf on a full disk: rank 0's error is every rank's (at 2 ranks the others waited
// in the next collective for ever, until 2026-12-24), a clear message and exit code 1.
TEST_F(Restart, AFullDiskForTheContactsXdmfStopsEveryRank) {
  const fs::path c = write_case("tray.toml", granula_test::small_tray_case("contacts = true\n"));
  for (int ranks : {1, 2}) {
    SCOPED_TRACE(std::to_string(ranks) + " ranks");
    const std::string out = "fullc" + std::to_string(ranks);
    fs::create_directories(tmp_ / out);
    fs::create_symlink("/dev/full", tmp_ / out / "contacts.xdmf.tmp");
    const Result r = granula("run " + quote(c.string()) + " --out " + out + " --overwrite --quiet", tmp_, ranks, "",
                             "timeout 120 env ");
    EXPECT_EQ(r.code, 1) << r.out;  // (124: a rank left waiting)
    EXPECT_TRUE(contains(r.out, "granula: run failed: cannot write " + out + "/contacts.xdmf.tmp")) << r.out;
  }
}

TEST_F(Restart, AByteFlippedInACheckpointIsRefusedNamingTheDataset) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.01"));
  Result r = granula("run " + quote(c.string()) + " --out run --until 0.02 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_TRUE(fs::exists(tmp_ / "run" / "checkpoint.prev.h5"));
  // /grains/field_06 is the velocity (the 7th of Store::for_each_migrating_field); grain row 5.
  ASSERT_EQ(flip_data_byte(tmp_ / "run" / "checkpoint.h5", "/grains/field_06", 5), "");
  r = granula("run --restart run/checkpoint.h5 --until 0.03 --quiet", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "checkpoint 'run/checkpoint.h5'")) << r.out;
  EXPECT_TRUE(contains(r.out, "dataset /grains/field_06 fails its Fletcher32 checksum")) << r.out;
  EXPECT_TRUE(contains(r.out, "granula run --restart run/checkpoint.prev.h5")) << r.out;
  // At 2 ranks the same refusal, on every rank together.
  r = granula("run --restart run/checkpoint.h5 --until 0.03 --quiet", tmp_, 2);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "dataset /grains/field_06 fails its Fletcher32 checksum")) << r.out;
  // The previous checkpoint is sound.
  r = granula("run --restart run/checkpoint.prev.h5 --until 0.03 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(Restart, AByteFlippedInTheCaseTextOfACheckpointIsRefused) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.01"));
  ASSERT_EQ(granula("run " + quote(c.string()) + " --out run --until 0.01 --quiet", tmp_).code, 0);
  // /case is bytes, not doubles: find "dimension = 2" in the file and change the digit.
  const fs::path ck = tmp_ / "run" / "checkpoint.h5";
  std::string bytes = slurp_bytes(ck);
  const std::size_t at = bytes.find("dimension = 2");
  ASSERT_NE(at, std::string::npos);
  bytes[at + 12] = '3';
  std::ofstream(ck, std::ios::binary | std::ios::trunc) << bytes;
  Result r = granula("run --restart run/checkpoint.h5 --until 0.02 --quiet", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "dataset /case fails its Fletcher32 checksum")) << r.out;
}

TEST_F(Restart, AByteFlippedInAFrameReadAsAGrainFileIsRefused) {
  const fs::path c = write_case("tray.toml", granula_test::small_tray_case());
  Result r = granula("run " + quote(c.string()) + " --out bed --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  // A case whose grains are the last frame of that run.
  std::string text = granula_test::small_tray_case();
  const std::size_t a = text.find("generator = \"lattice\""), b = text.find("[[feeder]]");
  ASSERT_NE(a, std::string::npos);
  ASSERT_NE(b, std::string::npos);
  const fs::path h5 = tmp_ / "bed" / "granula.h5";
  text.replace(a, b - a, "generator = \"file\"\nmaterial = \"seed\"\nfile = \"" + h5.string() + "\"\n\n");
  const fs::path c2 = write_case("from_file.toml", text);
  r = granula("run " + quote(c2.string()) + " --out a --steps 2 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  ASSERT_EQ(flip_data_byte(h5, "/frames/000008/velocity", 3), "");
  r = granula("run " + quote(c2.string()) + " --out b --steps 2 --quiet", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "HDF5 file '" + h5.string() + "'")) << r.out;
  EXPECT_TRUE(contains(r.out, "dataset '/frames/000008/velocity' fails its checksum")) << r.out;
  EXPECT_FALSE(fs::exists(tmp_ / "b" / "granula.h5"));
}

/// The number of frames in a granula.h5.
std::size_t frame_count(const fs::path& h5) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(h5.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return 0;
  const std::size_t n = granula_test::frame_list(f).steps.size();
  H5Fclose(f);
  return n;
}

/// Starts `granula ARGS` in cwd in the background (stdout and stderr to log); its pid.
pid_t start_granula(const std::vector<std::string>& args, const fs::path& cwd, const fs::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    if (::chdir(cwd.c_str()) != 0) _exit(126);
    std::freopen(log.c_str(), "w", stdout);
    std::freopen(log.c_str(), "a", stderr);
    std::vector<char*> argv{const_cast<char*>(kExe.c_str())};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(kExe.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

/// Waits (up to 20 s) for a file to exist.
bool wait_for(const fs::path& p) {
  for (int i = 0; i < 800 && !fs::exists(p); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(25));
  return fs::exists(p);
}

/// What DIR/granula.xdmf lists, read by an XML parser (python3's xml.etree), checked against
/// DIR/granula.h5: its Uniform grids are frames 0, 1, ... in order, each with the time of that
/// frame of granula.h5 (bit for bit) and DataItems naming datasets of granula.h5 whose first
/// dimension is the frame's count. steps: the listed frames' steps. "" or what is wrong.
std::string check_xdmf(const fs::path& dir, std::vector<long long>& steps) {
  steps.clear();
  const fs::path script = dir.parent_path() / "xdmf_list.py";
  std::ofstream(script)
      << "import sys, xml.etree.ElementTree as E\n"
         "for g in E.parse(sys.argv[1]).getroot().iter('Grid'):\n"
         "    if g.get('GridType') != 'Uniform': continue\n"
         "    print('F', g.get('Name'), g.find('Time').get('Value'))\n"
         "    for d in g.iter('DataItem'): print('D', d.text.strip(), d.get('Dimensions').split()[0])\n";
  const Result r = shell("python3 " + quote(script.string()) + " " + quote((dir / "granula.xdmf").string()));
  if (r.code != 0) return "the XDMF does not parse: " + r.out;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen((dir / "granula.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return "granula.h5 does not open";
  const granula_test::FrameList frames = granula_test::frame_list(f);
  std::istringstream in(r.out);
  std::string what, error;
  std::size_t listed = 0;
  while (error.empty() && in >> what) {
    std::string a, b;
    in >> a >> b;
    char name[32];
    if (what == "F") {
      std::snprintf(name, sizeof name, "frame_%06d", static_cast<int>(listed));
      if (a != name)
        error = "grid " + a + " where " + name + " was due";
      else if (listed >= frames.times.size())
        error = a + " is not in granula.h5";
      else if (std::strtod(b.c_str(), nullptr) != frames.times[listed])
        error = a + ": time " + b + " differs";
      else
        steps.push_back(frames.steps[listed]);
      ++listed;
    } else {
      const std::string path = a.substr(a.find(':') + 1);
      const hid_t d = a.rfind("granula.h5:/frames/", 0) == 0 ? H5Dopen2(f, path.c_str(), H5P_DEFAULT) : -1;
      hsize_t dims[2] = {0, 0};
      if (d < 0) {
        error = "DataItem " + a + " is not a dataset of granula.h5";
      } else {
        const hid_t sp = H5Dget_space(d);
        H5Sget_simple_extent_dims(sp, dims, nullptr);
        H5Sclose(sp);
        H5Dclose(d);
        if (std::to_string(dims[0]) != b)
          error = "DataItem " + a + ": " + b + " rows, the dataset has " + std::to_string(dims[0]);
      }
    }
  }
  H5Fclose(f);
  return error;
}

// granula.xdmf is brought up to date at every checkpoint (and granula.h5 flushed), not at every
// frame: a run killed (SIGKILL) after a checkpoint leaves an XDMF that opens and lists, frame
// by frame, the frames of granula.h5 up to that checkpoint at least, once `granula recover`
// has undone a flush the kill cut short (a kill lands inside a flush in some 1 run in 15 here:
// "frame_000336 is not in granula.h5" before the undo journal). The restart from it drops the
// later frames, and its XDMF ends equal to that of a run never killed.
TEST_F(Restart, AKillAfterACheckpointLeavesAnXdmfOfTheFramesUpToIt) {
  if (shell("python3 -c 'import xml.etree.ElementTree'").code != 0) GTEST_SKIP() << "no python3";
  // A frame every 10 steps, a checkpoint every 50 frames; 5 s (250 000 steps) to run.
  std::string text = with_checkpoints("0.01");
  text.replace(text.find("duration = 0.04"), 15, "duration = 5.0");
  text.replace(text.find("every = 0.005"), 13, "every = 0.0002");
  const fs::path c = write_case("tray.toml", text);
  const pid_t pid = start_granula({"run", c.string(), "--out", "run", "--quiet"}, tmp_, tmp_ / "killed.log");
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(wait_for(tmp_ / "run" / "checkpoint.prev.h5"));  // (two checkpoints written)
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run ended before the kill";
  long long ck_step = -1;
  double ck_time = 0;
  {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    const hid_t f = H5Fopen((tmp_ / "run" / "checkpoint.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hid_t g = H5Gopen2(f, "/state", H5P_DEFAULT);
    hid_t a = H5Aopen(g, "step", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_LLONG, &ck_step);
    H5Aclose(a);
    a = H5Aopen(g, "time", H5P_DEFAULT);
    H5Aread(a, H5T_NATIVE_DOUBLE, &ck_time);
    H5Aclose(a);
    H5Gclose(g);
    H5Fclose(f);
  }
  ASSERT_GE(ck_step, 1000);  // (the second checkpoint, at step 1000, or a later one)
  const Result rec = granula("recover run", tmp_);
  ASSERT_EQ(rec.code, 0) << rec.out;
  std::vector<long long> steps;
  ASSERT_EQ(check_xdmf(tmp_ / "run", steps), "") << rec.out;
  ASSERT_FALSE(steps.empty());
  EXPECT_GE(steps.back(), ck_step) << "the XDMF lacks frames up to the checkpoint";
  for (std::size_t i = 0; i < steps.size(); ++i) ASSERT_EQ(steps[i], 10 * static_cast<long long>(i));

  // The restart to the next checkpoint but one, and a run never killed to the same time.
  std::ostringstream until;
  until << std::setprecision(17) << 0.01 * (std::round(ck_time / 0.01) + 2);
  Result r = granula("run --restart run/checkpoint.h5 --until " + until.str() + " --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  Result ref = granula("run " + quote(c.string()) + " --out ref --until " + until.str() + " --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  ASSERT_EQ(check_xdmf(tmp_ / "run", steps), "");
  EXPECT_EQ(steps.size(), frame_count(tmp_ / "run" / "granula.h5")) << "the XDMF lists not every frame";
  EXPECT_EQ(steps.back(), std::llround(std::round(ck_time / 0.01) + 2) * 500);
  EXPECT_EQ(granula_test::slurp_file(tmp_ / "run" / "granula.xdmf"),
            granula_test::slurp_file(tmp_ / "ref" / "granula.xdmf"));
  EXPECT_EQ(granula_test::compare_frames((tmp_ / "run/granula.h5").string(), (tmp_ / "ref/granula.h5").string()), "");
}

// A kill anywhere inside a flush (GRANULA_TEST_KILL_IN_FLUSH=C:S: SIGKILL when the S-th write
// below the flushed end of granula.h5 is journaled, in the flush after the C-th) leaves a
// granula.h5 that `granula recover` rolls back to the flush before: the frames up to the
// checkpoint of that flush, as its XDMF lists them, and no journal left. Every kill point of
// the flush's last journaled writes (where HDF5 rewrites the group's B-tree and the
// superblock: "addr overflow" before the journal; 12 on 1 rank, 6 on 2) and some spread over
// the rest. The restart from the last of them ends as a run never killed.
TEST_F(Restart, AKillAnywhereInAFlushIsRolledBackToTheFlushBefore) {
  if (shell("python3 -c 'import xml.etree.ElementTree'").code != 0) GTEST_SKIP() << "no python3";
  std::string text = with_checkpoints("0.01");
  text.replace(text.find("every = 0.005"), 13, "every = 0.0002");  // (a frame every 10 steps)
  const fs::path c = write_case("tray.toml", text);
  const Result ref = granula("run " + quote(c.string()) + " --out ref --quiet", tmp_);
  ASSERT_EQ(ref.code, 0) << ref.out;
  for (const int ranks : {1, 2}) {
    SCOPED_TRACE(std::to_string(ranks) + " ranks");
    const auto killed_at = [&](long s) {
      fs::remove_all(tmp_ / "k");
      return granula("run " + quote(c.string()) + " --out k --quiet", tmp_, ranks,
                     "GRANULA_TEST_KILL_IN_FLUSH=3:" + std::to_string(s))
                 .code != 0;
    };
    // The journaled writes of that flush (the checkpoint at t = 0.03 s), counted by a run.
    fs::remove_all(tmp_ / "k");
    const Result count =
        granula("run " + quote(c.string()) + " --out k --quiet", tmp_, ranks, "GRANULA_TEST_KILL_IN_FLUSH=3:0");
    ASSERT_EQ(count.code, 0) << count.out;
    long writes = 0;
    for (std::size_t at = 0; (at = count.out.find("KILL_IN_FLUSH: ", at)) != std::string::npos; at += 15)
      writes = std::max(writes, std::strtol(count.out.c_str() + at + 15, nullptr, 10));
    ASSERT_GE(writes, 2) << count.out;
    // (2 ranks: a run costs 4 times as much; fewer kill points)
    const long last = ranks == 1 ? 12 : 6;
    std::vector<long> points =
        ranks == 1 ? std::vector<long>{1, writes / 5, 2 * writes / 5, 3 * writes / 5} : std::vector<long>{1};
    for (long s = std::max(2L, writes - last + 1); s <= writes; ++s) points.push_back(s);
    int damaged = 0;
    for (const long s : points) {
      SCOPED_TRACE("killed at journaled write " + std::to_string(s) + " of " + std::to_string(writes));
      ASSERT_TRUE(killed_at(s));
      ASSERT_TRUE(fs::exists(tmp_ / "k" / "granula.h5.undo.0"));
      std::vector<long long> steps;
      if (!check_xdmf(tmp_ / "k", steps).empty()) ++damaged;
      const Result rec = granula("recover k", tmp_);
      ASSERT_EQ(rec.code, 0) << rec.out;
      EXPECT_TRUE(contains(rec.out, "rolled back to its last completed flush")) << rec.out;
      ASSERT_EQ(check_xdmf(tmp_ / "k", steps), "");
      ASSERT_EQ(steps.size(), frame_count(tmp_ / "k" / "granula.h5")) << "granula.h5 holds frames the XDMF lacks";
      EXPECT_EQ(steps.back(), 1000) << "not the frames up to the checkpoint at t = 0.02 s";
      for (const auto& e : fs::directory_iterator(tmp_ / "k"))
        EXPECT_EQ(e.path().filename().string().find(".undo."), std::string::npos) << e.path();
    }
    std::cout << "[ kill in a flush ] " << ranks << " ranks: " << writes << " journaled writes in the flush, "
              << points.size() << " kill points, " << damaged << " left granula.h5 unreadable before the roll-back\n";
    const Result r = granula("run --restart k/checkpoint.h5 --quiet", tmp_, ranks);
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_EQ(granula_test::compare_frames((tmp_ / "k/granula.h5").string(), (tmp_ / "ref/granula.h5").string()), "");
    EXPECT_EQ(granula_test::slurp_file(tmp_ / "k" / "granula.xdmf"),
              granula_test::slurp_file(tmp_ / "ref" / "granula.xdmf"));
  }
}

// A mesh wall's frames (DIR/meshes.xdmf: the moving, rotating bin of all_options_mesh with its
// pressure map): a run killed inside a flush and restarted ends with the meshes.xdmf and the
// frames of a run never killed.
TEST_F(Restart, AMeshRunKilledInAFlushRestartsToTheSameMeshes) {
  std::ifstream in(std::string(GRANULA_SOURCE_DIR) + "/cases/all_options_mesh.toml");
  std::stringstream text;
  text << in.rdbuf();
  std::string t = text.str();
  const std::string rel = "file = \"meshes/unit_cube.stl\"";
  ASSERT_NE(t.find(rel), std::string::npos);
  t.replace(t.find(rel), rel.size(), "file = \"" + std::string(GRANULA_SOURCE_DIR) + "/cases/meshes/unit_cube.stl\"");
  const fs::path c = write_case("mesh.toml", t + "\n[checkpoint]\nevery = 0.02\n");
  Result r = granula("run " + quote(c.string()) + " --out ref --until 0.1 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  r = granula("run " + quote(c.string()) + " --out k --until 0.1 --quiet", tmp_, 1, "GRANULA_TEST_KILL_IN_FLUSH=3:2");
  ASSERT_EQ(r.code, 128 + SIGKILL) << r.out;
  r = granula("run --restart k/checkpoint.h5 --until 0.1 --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string meshes = granula_test::slurp_file(tmp_ / "k" / "meshes.xdmf");
  EXPECT_NE(meshes.find("meshes_000010"), std::string::npos) << "the frames of 0 .. 0.1 s";
  EXPECT_EQ(meshes, granula_test::slurp_file(tmp_ / "ref" / "meshes.xdmf"));
  EXPECT_EQ(granula_test::compare_frames((tmp_ / "k/granula.h5").string(), (tmp_ / "ref/granula.h5").string()), "");
}

// `granula recover` refuses a directory a run is writing to (it would roll back a live file),
// and says when there is nothing to undo.
TEST_F(Restart, RecoverRefusesADirectoryInUseAndSaysWhenThereIsNothingToUndo) {
  const fs::path c = write_case("tray.toml", with_checkpoints("0.01"));
  Result r = granula("run " + quote(c.string()) + " --out run --quiet", tmp_);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_FALSE(fs::exists(tmp_ / "run" / "granula.h5.undo.0")) << "a run that ended leaves no journal";
  r = granula("recover run", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(contains(r.out, "nothing to roll back")) << r.out;
  r = granula("recover nowhere", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "'nowhere' is not a directory")) << r.out;
  std::string text = with_checkpoints("1.0");
  text.replace(text.find("duration = 0.04"), 15, "duration = 45.0");
  const fs::path c2 = write_case("long.toml", text);
  const pid_t pid = start_granula({"run", c2.string(), "--out", "live", "--no-progress"}, tmp_, tmp_ / "live.log");
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(wait_for(tmp_ / "live" / "granula.xdmf"));
  r = granula("recover live", tmp_);
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "is in use by")) << r.out;
}

TEST_F(Restart, ADirectoryInUseIsRefusedToASecondRun) {
  // A run of some seconds (10-14 s here): the tray without its holes (the grains stay), 45 s
  // simulated.
  std::string text = granula_test::small_tray_case();
  text.replace(text.find("duration = 0.04"), 15, "duration = 45.0");
  text.replace(text.find("every = 0.005"), 13, "every = 2.25");
  const std::size_t holes = text.find("[[tray.hole]]");
  text.erase(holes, text.find("[[particles]]") - holes);
  const fs::path c = write_case("tray.toml", text + "\n[checkpoint]\nevery = 1.0\n");
  const pid_t first = start_granula({"run", c.string(), "--out", "run", "--no-progress"}, tmp_, tmp_ / "first.log");
  ASSERT_GT(first, 0);
  ASSERT_TRUE(wait_for(tmp_ / "run" / ".granula.lock"));
  ASSERT_TRUE(wait_for(tmp_ / "run" / "granula.xdmf"));  // (it is past its first frame)
  const auto inode = [&](const fs::path& p) {
    struct stat st {};
    return ::stat(p.c_str(), &st) == 0 ? static_cast<long long>(st.st_ino) : -1LL;
  };
  const long long h5_inode = inode(tmp_ / "run" / "granula.h5");
  ASSERT_GT(h5_inode, 0);
  const std::string in_use = "output directory run is in use by process " + std::to_string(first) + " ";
  for (int ranks : {1, 2}) {
    SCOPED_TRACE(std::to_string(ranks) + " ranks");
    Result r = granula("run " + quote(c.string()) + " --out run --overwrite --steps 5 --quiet", tmp_, ranks);
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_TRUE(contains(r.out, in_use)) << r.out;
  }
  Result r = granula("run " + quote(c.string()) + " --out run --steps 5 --quiet", tmp_);  // without --overwrite
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, in_use)) << r.out;
  ASSERT_TRUE(wait_for(tmp_ / "run" / "checkpoint.h5"));  // a restart from its checkpoint
  r = granula("run --restart run/checkpoint.h5 --until 60 --quiet", tmp_);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(contains(r.out, "--restart: " + in_use)) << r.out;
  int st = 0;
  ASSERT_EQ(waitpid(first, &st, WNOHANG), 0) << "the first run ended before the second ones were refused";
  ASSERT_EQ(waitpid(first, &st, 0), first);
  ASSERT_TRUE(WIFEXITED(st)) << "killed by signal " << (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  EXPECT_EQ(WEXITSTATUS(st), 0) << granula_test::slurp_file(tmp_ / "first.log");
  // The first run's output is whole: the same granula.h5 (not removed under it), every frame.
  EXPECT_EQ(inode(tmp_ / "run" / "granula.h5"), h5_inode);
  EXPECT_TRUE(fs::exists(tmp_ / "run" / "granula.xdmf"));
  EXPECT_EQ(frame_count(tmp_ / "run" / "granula.h5"), 21);
  // Once it has ended, the directory is free again.
  r = granula("run " + quote(c.string()) + " --out run --overwrite --steps 5 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
}

TEST_F(Restart, AKilledRunsLockDoesNotBlock) {
  std::string text = granula_test::small_tray_case();
  text.replace(text.find("duration = 0.04"), 15, "duration = 5.0");
  const fs::path c = write_case("tray.toml", text);
  const pid_t pid = start_granula({"run", c.string(), "--out", "run", "--quiet"}, tmp_, tmp_ / "killed.log");
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(wait_for(tmp_ / "run" / ".granula.lock"));
  ASSERT_TRUE(wait_for(tmp_ / "run" / "granula.xdmf"));
  kill(pid, SIGKILL);
  int st = 0;
  waitpid(pid, &st, 0);
  ASSERT_TRUE(WIFSIGNALED(st)) << "the run ended before the kill";
  EXPECT_EQ(granula_test::slurp_file(tmp_ / "run" / ".granula.lock"), std::to_string(pid) + "\n");
  Result r = granula("run " + quote(c.string()) + " --out run --overwrite --steps 5 --quiet", tmp_);
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(frame_count(tmp_ / "run" / "granula.h5"), 2);
}

}  // namespace
