// The viewer as a user runs it, headless under Xvfb + Mesa: it opens the particle scene,
// renders frames, writes a screenshot, and the picture is checked (particles where they
// should be, the panel drawn); a backend switch while running keeps every particle; no
// display is a clear error.
#include <gtest/gtest.h>
#include <stb_image.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "spatia/particles/backend.hpp"
#include "support/run_exe.hpp"

namespace {

// xvfb-run with its own server number (-a) and a screen of the viewer's default size. Mesa
// and X11 keep some allocations until exit, which LeakSanitizer (in the sanitizer build)
// would report as the viewer's: leak checking is off for these runs only.
const std::string kXvfb = "ASAN_OPTIONS=\"$ASAN_OPTIONS:detect_leaks=0\" " + std::string(SPATIA_XVFB_RUN) +
                          " -a -s '-screen 0 1280x720x24' ";

struct Image {
  int w = 0, h = 0;
  std::vector<unsigned char> rgb;
  const unsigned char* at(int x, int y) const { return &rgb[(static_cast<std::size_t>(y) * w + x) * 3]; }
};

Image load(const std::string& path) {
  Image im;
  int n = 0;
  unsigned char* data = stbi_load(path.c_str(), &im.w, &im.h, &n, 3);
  if (!data) return im;
  im.rgb.assign(data, data + static_cast<std::size_t>(im.w) * im.h * 3);
  stbi_image_free(data);
  return im;
}

// Fraction of pixels in [x0,x1)x[y0,y1) (y from the top) for which pred(r, g, b) holds.
template <class F>
double fraction(const Image& im, int x0, int y0, int x1, int y1, F pred) {
  long hits = 0, all = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x, ++all) {
      const unsigned char* p = im.at(x, y);
      hits += pred(p[0], p[1], p[2]) ? 1 : 0;
    }
  return all ? static_cast<double>(hits) / static_cast<double>(all) : 0.0;
}

// A particle at rest is drawn blue (colour by speed); the world background is grey.
bool particle_blue(int r, int g, int b) { return b > 120 && b > r + 40 && b > g + 20; }
bool bright_text(int r, int g, int b) { return r > 180 && g > 180 && b > 180; }

nlohmann::json summary(const Outcome& o) {
  const auto start = o.out.find('{');
  if (start == std::string::npos) return {};
  return nlohmann::json::parse(o.out.substr(start), nullptr, false);
}

TEST(Viewer, particle_scene_renders_a_settled_pile_and_the_panel) {
  const std::string png = std::string(SPATIA_TEST_TMP) + "/viewer_lattice." + std::to_string(getpid()) + ".png";
  Outcome o = run_with(kXvfb, "view particles --scene lattice --n 30000 --frames 20 --screenshot " + png);
  ASSERT_EQ(o.code, 0) << o.err;
  const nlohmann::json j = summary(o);
  EXPECT_EQ(j.value("particles", 0), 30000) << o.out;
  EXPECT_EQ(j.value("non_finite", -1), 0);
  EXPECT_EQ(j.value("outside", -1), 0);
  const Image im = load(png);
  ASSERT_EQ(im.w, 1280);
  ASSERT_EQ(im.h, 720);
  // The world [-1,1]² is fitted to the window's height and centred: x in about
  // [295, 985], y in about [15, 705]. 30,000 touching particles of r 0.003 fill its bottom
  // quarter (90 rows): particles of about 2 px cover a good part of the bottom band, and
  // none is in the top band.
  const double bottom = fraction(im, 420, 600, 940, 700, particle_blue);
  const double top = fraction(im, 420, 40, 940, 300, particle_blue);
  EXPECT_GT(bottom, 0.1) << "bottom band";
  EXPECT_LT(top, 0.001) << "top band";
  // The panel (top left) has its text drawn.
  EXPECT_GT(fraction(im, 15, 50, 370, 300, bright_text), 0.01) << "panel text";
}

TEST(Viewer, backend_switch_while_running_keeps_every_particle) {
  for (const char* to : {"naive", "grid"}) {
    Outcome o = run_with(kXvfb, std::string("view particles --scene uniform --n 3000 --backend ") +
                                    (std::string(to) == "grid" ? "naive" : "grid") +
                                    " --frames 12 --switch-at 6 --switch-backend " + to);
    ASSERT_EQ(o.code, 0) << o.err;
    const nlohmann::json j = summary(o);
    EXPECT_EQ(j.value("backend", ""), to);
    EXPECT_EQ(j.value("particles", 0), 3000);
    EXPECT_EQ(j.value("sim_frames", 0), 12);
    EXPECT_EQ(j.value("non_finite", -1), 0);
    EXPECT_EQ(j.value("outside", -1), 0);
  }
}

TEST(Viewer, iso_scene_draws_the_lit_surface_of_a_real_volume) {
  const std::string ch2 = "/usr/share/mricron/templates/ch2.nii.gz";
  if (!fs::exists(ch2)) GTEST_SKIP() << "mricron-data is not installed";
  const std::string png = std::string(SPATIA_TEST_TMP) + "/viewer_iso." + std::to_string(getpid()) + ".png";
  Outcome o = run_with(kXvfb, "view iso " + ch2 + " --level 100 --frames 3 --screenshot " + png);
  ASSERT_EQ(o.code, 0) << o.err;
  const nlohmann::json j = summary(o);
  EXPECT_GT(j.value("triangles", 0), 100000) << o.out;
  const Image im = load(png);
  ASSERT_EQ(im.w, 1280);
  // The head fills the middle of the view, lit (light grey-beige); the corners stay dark.
  auto lit = [](int r, int g, int b) { return r > 90 && g > 80 && b > 60; };
  EXPECT_GT(fraction(im, 540, 260, 740, 460, lit), 0.8) << "centre";
  EXPECT_LT(fraction(im, 1000, 100, 1270, 300, lit), 0.01) << "corner";
  // --close (key C): the surface capped where the field of view cuts the head at this level.
  Outcome closed = run_with(kXvfb, "view iso " + ch2 + " --level 1 --close --frames 2");
  ASSERT_EQ(closed.code, 0) << closed.err;
  Outcome open = run_with(kXvfb, "view iso " + ch2 + " --level 1 --frames 2");
  ASSERT_EQ(open.code, 0) << open.err;
  EXPECT_TRUE(summary(closed).value("close_borders", false));
  EXPECT_GT(summary(closed).value("triangles", 0), summary(open).value("triangles", 0));
  // File -> Open lists the directory's volumes (and sub-directories).
  Outcome browse = run_with(kXvfb, "view iso --browse /usr/share/mricron/templates --frames 2");
  ASSERT_EQ(browse.code, 0) << browse.err;
  EXPECT_GE(summary(browse).value("browser_entries", 0), 10) << browse.out;
  // A file that is not a volume: a clear error, exit 2.
  Outcome bad = run_with(kXvfb, "view iso /etc/hostname --frames 2");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("/etc/hostname"), std::string::npos) << bad.err;
}

// bench_draw draws with the viewer's renderer in an EGL context, no display (here Mesa's
// software device): the picture holds the particles inside the world's box, nothing
// outside it, and the table its row.
TEST(Viewer, bench_draw_renders_headless_through_egl) {
  const std::string png = std::string(SPATIA_TEST_TMP) + "/bench_draw." + std::to_string(getpid()) + ".png";
  const std::string draw = "ASAN_OPTIONS=\"$ASAN_OPTIONS:detect_leaks=0\" env -u DISPLAY -u WAYLAND_DISPLAY " +
                           std::string(SPATIA_BENCH_DRAW);
  Outcome o = run_command(draw, "--scene lattice --n 20000 --frames 3 --size 320x240 --png " + png);
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_NE(o.out.find("GL_RENDERER"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("     20000 "), std::string::npos) << o.out;
  const Image im = load(png);
  ASSERT_EQ(im.w, 320);
  ASSERT_EQ(im.h, 240);
  // The world's square fits the height, centred: x in about [45, 275], y in [5, 235]. The
  // lattice of 20,000 touching particles at rest (blue) fills its bottom 60 rows, about 35
  // px; the top and the margins left and right stay empty.
  // Particles of 0.4 px are drawn at the smallest radius (0.7 px) and blend with the
  // background (26, 26, 31) to a darker blue than in the window test.
  auto bluish = [](int r, int, int b) { return b > 70 && b > r + 40; };
  EXPECT_GT(fraction(im, 60, 205, 260, 230, bluish), 0.8) << "bottom band";
  EXPECT_EQ(fraction(im, 60, 20, 260, 150, bluish), 0.0) << "top";
  EXPECT_EQ(fraction(im, 0, 0, 35, 240, bluish), 0.0) << "left margin";
  EXPECT_EQ(fraction(im, 285, 0, 320, 240, bluish), 0.0) << "right margin";
  // Bad arguments: usage errors.
  EXPECT_EQ(run_command(draw, "--size 10x10 --frames 1").code, 2);
  EXPECT_EQ(run_command(draw, "--frames 0").code, 2);
  EXPECT_EQ(run_command(draw, "--n 1000 --step --backend warp").code, 2);
  EXPECT_EQ(run_command(draw, "--n 1000 --scene nowhere").code, 2);
  if (!spatia::particles::backend_available(spatia::particles::Backend::grid_gpu)) {
    Outcome gpu = run_command(draw, "--n 1000 --frames 1 --backend grid-gpu");
    EXPECT_EQ(gpu.code, 2);
    EXPECT_NE(gpu.err.find("grid-gpu"), std::string::npos) << gpu.err;
  }
}

TEST(Viewer, no_display_is_a_clear_error) {
  Outcome o = run_with("env -u DISPLAY -u WAYLAND_DISPLAY ", "view particles --frames 2");
  EXPECT_EQ(o.code, 2);
  EXPECT_NE(o.err.find("no display"), std::string::npos) << o.err;
}

TEST(Viewer, bad_options_are_usage_errors) {
  EXPECT_EQ(run_with(kXvfb, "view particles --backend warp --frames 2").code, 2);
  EXPECT_EQ(run_with(kXvfb, "view particles --scene nowhere --frames 2").code, 2);
  EXPECT_EQ(run("view particles --screenshot x.png").code, 2);  // needs --frames
  EXPECT_EQ(run("view particles --frames -3").code, 2);
  EXPECT_EQ(run("view nosuchscene").code, 2);
}

}  // namespace
