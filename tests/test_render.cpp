// granula render / plot: a small known 2D output written with H5Writer (one rank; this file
// has its own main, which initialises MPI), rendered in-process and read back pixel by pixel;
// the command line (exit codes, messages) through the real executable (GRANULA_EXE).
#include <cairo.h>
#include <gtest/gtest.h>
#include <mpi.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "granula/core/error.hpp"
#include "granula/io/h5_writer.hpp"
#include "granula/render/render.hpp"

namespace {

namespace fs = std::filesystem;
namespace gr = granula::render;

// A 0.2 m x 0.1 m tray with one 2 cm gap at x = 0.15; two disks of radius 1 cm and 2 cm.
const std::string kCase =
    "[simulation]\ndimension = 2\ndt = 1e-5\nduration = 0.01\n\n"
    "[[material]]\ndensity = 1000.0\nstiffness = 1e4\n\n"
    "[tray]\norigin = [0.0, 0.0]\nlength = 0.2\nheight = 0.1\n"
    "[[tray.hole]]\nx = 0.15\nwidth = 0.02\n\n"
    "[[particles]]\ngenerator = \"list\"\npositions = [[0.05, 0.03], [0.10, 0.05]]\nradii = [0.01, 0.02]\n";
constexpr int kFrames = 3;

fs::path g_dir;  // the fixture output, written once per process by main()

void write_fixture(const fs::path& dir) {
  granula::io::H5Writer w(MPI_COMM_WORLD, dir.string(), 2, kCase);
  std::vector<std::int64_t> id{0, 1};
  std::vector<double> radius{0.01, 0.02}, pos{0.05, 0.03, 0.10, 0.05}, vel{0, 0, 0.1, 0}, ang{0, 0};
  std::vector<double> times;
  for (int k = 0; k < kFrames; ++k) {
    granula::io::Frame f;
    f.time = 0.005 * k, f.step = 500 * k, f.n_local = 2;
    f.int_fields.push_back({"id", id.data()});
    f.fields = {{"radius", 1, radius.data()},
                {"position", 2, pos.data()},
                {"velocity", 2, vel.data()},
                {"angular_velocity", 1, ang.data()}};
    f.globals.emplace_back("wall_offset", std::vector<double>(6, 0.0));  // floor, left, right
    f.globals.emplace_back("hole_counts", std::vector<double>{double(k)});
    // The last frame has a contact table (as [output] contacts writes it): one line between
    // the centres, with its normal force.
    std::vector<std::int64_t> ci{0}, cj{1}, conn{0, 1};
    std::vector<double> fn{2.0}, ends{0.05, 0.03, 0.10, 0.05};
    if (k == kFrames - 1) {
      f.groups.push_back({"contacts", 1, {{"i", ci.data()}, {"j", cj.data()}, {"connectivity", conn.data(), 2}},
                          {{"normal_force", 1, fn.data()}}});
      f.groups.push_back({"contact_ends", 2, {}, {{"position", 2, ends.data()}}});
    }
    w.write_frame(f);
    times.push_back(f.time);
  }
  w.write_global("/counters/time", times);
  w.write_global("/counters/counts", {0, 1, 2});
  w.close();
}

struct Result {
  int code = -1;
  std::string out;
};

Result granula(const std::string& args) {
  const std::string cmd =
      "OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 '" + std::string(GRANULA_EXE) + "' " + args + " 2>&1";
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

bool has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// A PNG read back with Cairo; pixel(x, y) as 0..255 RGB.
class Png {
 public:
  explicit Png(const fs::path& p) : s_(cairo_image_surface_create_from_png(p.c_str())) {}
  ~Png() { cairo_surface_destroy(s_); }
  bool ok() const { return cairo_surface_status(s_) == CAIRO_STATUS_SUCCESS; }
  std::array<int, 3> pixel(double x, double y) const {
    const unsigned char* d = cairo_image_surface_get_data(s_);
    const int stride = cairo_image_surface_get_stride(s_);
    const auto v = *reinterpret_cast<const std::uint32_t*>(d + int(y) * stride + 4 * int(x));
    return {int(v >> 16 & 255), int(v >> 8 & 255), int(v & 255)};
  }
  int width() const { return cairo_image_surface_get_width(s_); }

 private:
  cairo_surface_t* s_;
};

void expect_color(std::array<int, 3> px, gr::Rgb c) {
  EXPECT_NEAR(px[0], 255 * c.r, 2);
  EXPECT_NEAR(px[1], 255 * c.g, 2);
  EXPECT_NEAR(px[2], 255 * c.b, 2);
}

class Render : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(g_dir / "granula.h5"));
    fs::remove_all(g_dir / "frames");
  }
  gr::RenderSummary render(const gr::Options& o) {
    std::ostringstream log;
    return gr::render_dir(g_dir.string(), o, log);
  }
};

TEST_F(Render, DiskCentresHaveTheirColourAndTheHoleIsBackground) {
  gr::Options o;
  o.color_by = "radius";
  const auto sum = render(o);
  Png png(g_dir / "frames" / "frame_000000.png");
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png.width(), sum.width);
  EXPECT_EQ(sum.width % 2, 0);
  EXPECT_EQ(sum.height % 2, 0);
  const auto small = sum.view.to_pixel(0.05, 0.03), large = sum.view.to_pixel(0.10, 0.05);
  expect_color(png.pixel(small[0], small[1]), gr::viridis(0));  // the smallest radius
  expect_color(png.pixel(large[0], large[1]), gr::viridis(1));  // the largest
  const auto gap = sum.view.to_pixel(0.15, 0.0), floor = sum.view.to_pixel(0.05, 0.0);
  expect_color(png.pixel(gap[0], gap[1]), {1, 1, 1});
  const auto f = png.pixel(floor[0], floor[1]);
  EXPECT_LT(f[0] + f[1] + f[2], 3 * 128) << "the floor beside the gap is drawn";
}

// --contacts: the frame with a contact table has its line (the largest force: dark red) where
// the frame without one, and the run without the flag, leave the background.
TEST_F(Render, ContactsAreDrawnBetweenTheCentres) {
  gr::Options o;
  o.contacts = true;
  const auto sum = render(o);
  const auto mid = sum.view.to_pixel(0.075, 0.04);  // between the disks, outside both
  const Png with(g_dir / "frames" / "frame_000002.png"), without(g_dir / "frames" / "frame_000000.png");
  ASSERT_TRUE(with.ok() && without.ok());
  const auto c = with.pixel(mid[0], mid[1]);
  EXPECT_GT(c[0], c[1] + 60) << "a dark red line";
  EXPECT_LT(c[2], 60);
  expect_color(without.pixel(mid[0], mid[1]), {1, 1, 1});
  render({});
  expect_color(Png(g_dir / "frames" / "frame_000002.png").pixel(mid[0], mid[1]), {1, 1, 1});
}

TEST_F(Render, OnePngPerFrameAndEverySkips) {
  auto count = [] {
    int n = 0;
    for (const auto& e : fs::directory_iterator(g_dir / "frames")) n += e.path().extension() == ".png";
    return n;
  };
  EXPECT_EQ(render({}).frames_written, kFrames);
  EXPECT_EQ(count(), kFrames);
  gr::Options o;
  o.every = 2;
  EXPECT_EQ(render(o).frames_written, 2);
  EXPECT_EQ(count(), 2) << "stale frames are removed";
}

TEST_F(Render, SizeIsHonouredAndEven) {
  gr::Options o;
  o.width = 401, o.height = 300;
  const auto sum = render(o);
  EXPECT_EQ(sum.width, 402);
  EXPECT_EQ(sum.height, 300);
}

TEST_F(Render, MissingDatasetsAreNamed) {
  for (const std::string field : {"clump", "rank"}) {
    gr::Options o;
    o.color_by = field;
    try {
      render(o);
      ADD_FAILURE() << field << ": no error";
    } catch (const granula::InputError& e) {
      EXPECT_TRUE(has(e.what(), "'" + field + "' dataset")) << e.what();
    }
  }
}

TEST(RenderCli, PlotWritesAPng) {
  const Result r = granula("plot '" + g_dir.string() + "'");
  ASSERT_EQ(r.code, 0) << r.out;
  const fs::path png = g_dir / "counters.png";
  ASSERT_TRUE(fs::exists(png));
  EXPECT_GT(fs::file_size(png), 0u);
  std::ifstream in(png, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  EXPECT_EQ(std::string(sig, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_TRUE(Png(png).ok());
}

TEST(RenderCli, RenderWritesFramesAndSaysWhenFfmpegIsMissing) {
  const Result r = granula("render '" + g_dir.string() + "' --movie");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_TRUE(fs::exists(g_dir / "frames" / "frame_000002.png"));
  if (system("command -v ffmpeg > /dev/null 2>&1") != 0)
    EXPECT_TRUE(has(r.out, "ffmpeg is not on PATH")) << r.out;
  else
    EXPECT_TRUE(fs::exists(g_dir / "granula.mp4")) << r.out;
}

TEST(RenderCli, MissingFileExits2) {
  const fs::path empty = g_dir.string() + "_empty";
  fs::create_directories(empty);
  const Result r = granula("render '" + empty.string() + "'");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(has(r.out, "granula: error: no output file")) << r.out;
  EXPECT_EQ(granula("render /nonexistent/granula-out").code, 2);
  EXPECT_EQ(granula("plot '" + empty.string() + "'").code, 2);
  fs::remove_all(empty);
}

TEST(RenderCli, TruncatedFileExits2) {
  const fs::path cut = g_dir.string() + "_cut";
  fs::create_directories(cut);
  {
    std::ifstream in(g_dir / "granula.h5", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(cut / "granula.h5", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  const Result r = granula("render '" + cut.string() + "'");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(has(r.out, "granula.h5")) << r.out;
  fs::remove_all(cut);
}

TEST(RenderCli, UnknownColourFieldAndBadSizeExit2) {
  Result r = granula("render '" + g_dir.string() + "' --color-by temperature");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(has(r.out, "unknown colour field")) << r.out;
  r = granula("render '" + g_dir.string() + "' --size 12by7");
  EXPECT_EQ(r.code, 2) << r.out;
  r = granula("render '" + g_dir.string() + "' --color-by clump");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_TRUE(has(r.out, "'clump' dataset")) << r.out;
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  MPI_Init(&argc, &argv);
  g_dir = fs::temp_directory_path() / ("granula_test_render_" + std::to_string(getpid()));
  fs::remove_all(g_dir);
  write_fixture(g_dir);
  MPI_Finalize();  // the tests read and run executables only
  const int rc = RUN_ALL_TESTS();
  fs::remove_all(g_dir);
  return rc;
}
