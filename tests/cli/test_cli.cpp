// The spatia command as a user runs it: outputs, messages and exit codes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <optional>
#include <string>
#include <vector>

#include "maxn_search.hpp"
#include "spatia/particles/backend.hpp"
#include "support/run_exe.hpp"

namespace {

using ::testing::HasSubstr;

const char* kCircles = "x,y,r\n0,0,1\n1.5,0,1\n3.5,0,1\n0,0.5,0.1\n";

TEST(Cli, pairs_writes_the_sorted_pair_list_on_stdout) {
  const std::string in = write("c.csv", kCircles);
  for (const char* b : {"naive", "grid"}) {
    Outcome r = run("particles pairs --input " + in + " --backend " + b + " --threads 2");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out, "i,j\n0,1\n0,3\n") << b;
  }
}

TEST(Cli, pairs_writes_an_output_file) {
  const std::string in = write("c2.csv", kCircles);
  const std::string out = std::string(SPATIA_TEST_TMP) + "/p." + std::to_string(getpid()) + ".csv";
  fs::remove(out);
  Outcome r = run("particles pairs -i " + in + " -o " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream f(out);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(ss.str(), "i,j\n0,1\n0,3\n");
  EXPECT_FALSE(fs::exists(out + ".tmp"));
}

TEST(Cli, bad_input_exits_2_with_file_and_line) {
  const std::string in = write("bad.csv", "x,y,r\n0,0,1\n0,zz,1\n");
  Outcome r = run("particles pairs --input " + in);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("bad.csv:3: column 'y': 'zz' is not a number"));
  EXPECT_TRUE(r.out.empty());
  const std::string nan = write("nan.csv", "x,y,r\n0,nan,1\n");
  EXPECT_EQ(run("particles pairs --input " + nan).code, 2);
  const std::string empty = write("empty.csv", "");
  Outcome e = run("particles pairs --input " + empty);
  EXPECT_EQ(e.code, 2);
  EXPECT_THAT(e.err, HasSubstr("empty file"));
}

TEST(Cli, usage_errors_exit_2) {
  const std::string in = write("c3.csv", kCircles);
  Outcome r = run("particles pairs --input " + in + " --backend quantum");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("unknown backend 'quantum'"));
  r = run("particles pairs --input " + in + " --threads 0");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--threads"));
  EXPECT_EQ(run("particles pairs --input " + in + " --threads abc").code, 2);
  EXPECT_EQ(run("particles pairs").code, 2);  // --input is required
  r = run("particles pairs --input /no/such/file.csv");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("/no/such/file.csv"));
  EXPECT_EQ(run("particles pairs --input " + in + " --output " + in).code, 2);
  EXPECT_EQ(run("frobnicate").code, 2);
  EXPECT_EQ(run("").code, 2);
}

TEST(Cli, bench_usage_errors_exit_2) {
  EXPECT_EQ(run("particles bench --scene nowhere --quiet").code, 2);
  EXPECT_EQ(run("particles bench --n 10,abc --quiet").code, 2);
  EXPECT_EQ(run("particles bench --threads 0 --quiet").code, 2);
  EXPECT_EQ(run("particles bench --sweep fastest --quiet").code, 2);
  EXPECT_EQ(run("particles bench --backend warp --quiet").code, 2);
  Outcome r = run("particles bench --grid 100000 --n 100 --frames 1 --warmup 0 --sweep n --csv '' --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("cells"));
  r = run("particles bench --grid 400 --n 100 --frames 1 --warmup 0 --sweep n --csv '' --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("diameter"));
}

TEST(Cli, run_simulates_a_csv_and_reports_rows_outside_the_world) {
  const std::string in = write("state.csv", "x,y,r\n0,0,0.003\n0.5,0.5,0.003\n0.5,0.503,0.003\n");
  const std::string out = std::string(SPATIA_TEST_TMP) + "/final." + std::to_string(getpid()) + ".csv";
  Outcome r = run("particles run --input " + in + " --frames 30 --json --quiet -o " + out);
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["particles"].get<int>(), 3);
  EXPECT_EQ(j["non_finite"].get<int>(), 0);
  EXPECT_EQ(j["outside"].get<int>(), 0);
  std::ifstream f(out);
  std::string header;
  std::getline(f, header);
  EXPECT_EQ(header, "x,y,r,vx,vy");
  const std::string bad = write("outside.csv", "x,y,r\n0,0,0.003\n3,0,0.003\n");
  r = run("particles run --input " + bad + " --frames 1 --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("row 2: particle at (3, 0) is outside the world"));
  const std::string big = write("big.csv", "x,y,r\n0,0,0.01\n");
  r = run("particles run --input " + big + " --frames 1 --quiet");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("row 1"));
  EXPECT_THAT(r.err, HasSubstr("diameter"));
}

// A state written by -o runs on as it was: its velocities are read back (before, a saved
// state restarted at rest).
TEST(Cli, run_reads_back_the_velocities_it_writes) {
  const std::string out = std::string(SPATIA_TEST_TMP) + "/moving." + std::to_string(getpid()) + ".csv";
  Outcome a = run("particles run --scene seed --n 2000 --frames 40 --json --quiet -o " + out);
  ASSERT_EQ(a.code, 0) << a.err;
  const double ke = nlohmann::json::parse(a.out)["kinetic_energy"].get<double>();
  ASSERT_GT(ke, 0.0);
  Outcome b = run("particles run --input " + out + " --frames 0 --json --quiet");
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_NEAR(nlohmann::json::parse(b.out)["kinetic_energy"].get<double>(), ke, 1e-6 * ke);
  const std::string half = write("half.csv", "x,y,r,vx\n0,0,0.003,1\n");
  Outcome c = run("particles run --input " + half + " --frames 1 --quiet");
  EXPECT_EQ(c.code, 2);
  EXPECT_THAT(c.err, HasSubstr("names vx but not vy"));
}

// Circles in the user's own units: --bounds sets the world box (and automatic cells).
TEST(Cli, run_bounds_set_the_world) {
  std::string text = "x,y,r\n";
  for (int i = 0; i < 40; ++i)
    text += std::to_string(5 + 2 * (i % 20)) + "," + std::to_string(10 + 3 * (i / 20)) + ",0.5\n";
  const std::string in = write("units.csv", text);
  Outcome plain = run("particles run --input " + in + " --grid 0 --frames 1 --quiet");
  EXPECT_EQ(plain.code, 2);
  EXPECT_THAT(plain.err, HasSubstr("outside the world"));
  EXPECT_THAT(plain.err, HasSubstr("--bounds"));
  Outcome r = run("particles run --input " + in + " --bounds 0,0,50,40 --frames 30 --json --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["particles"].get<int>(), 40);
  EXPECT_EQ(j["outside"].get<int>(), 0);
  EXPECT_EQ(j["non_finite"].get<int>(), 0);
  for (const char* bad : {"1,2,3", "0,0,-1,1", "a,0,1,1", "0,0,1,1,5", "0,0,nan,1"}) {
    Outcome b = run(std::string("particles run --frames 1 --quiet --bounds ") + bad);
    EXPECT_EQ(b.code, 2) << bad;
    EXPECT_THAT(b.err, HasSubstr("--bounds")) << bad;
  }
}

TEST(Cli, bench_json_prints_one_object_per_run) {
  const std::string csv = std::string(SPATIA_TEST_TMP) + "/bench." + std::to_string(getpid()) + ".csv";
  Outcome r = run("particles bench --scene lattice --backend naive,grid --threads 1,2 --n 300,600 "
              "--warmup 2 --frames 3 --sweep n --json --quiet --plot '' --csv " + csv);
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream lines(r.out);
  std::string line;
  int count = 0;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    for (const char* k : {"backend", "threads", "n", "substeps", "ms_per_frame",
                          "particle_substeps_per_s", "mean_pen_over_d", "max_pen_over_d"}) {
      EXPECT_TRUE(j.contains(k)) << k;
    }
    EXPECT_GT(j["ms_per_frame"].get<double>(), 0.0);
    EXPECT_EQ(j["substeps"].get<int>(), 8);
    ++count;
  }
  EXPECT_EQ(count, 8);  // 2 backends x 2 thread counts x 2 sizes
  std::ifstream f(csv);
  std::string header;
  std::getline(f, header);
  EXPECT_THAT(header, HasSubstr("particle_substeps_per_s"));
}

// CPU backends pour and warm up on the CPU grid unless --fill-on-gpu asks for grid-gpu,
// which it gets exactly when the GPU backend is available (else it falls back, still runs).
TEST(Cli, bench_fills_cpu_runs_on_the_gpu_only_when_asked_and_possible) {
  const std::string common = "particles bench --scene seed --backend grid --threads 1 --n 500 "
                             "--warmup 2 --frames 2 --sweep n --json --quiet --plot '' --csv ''";
  Outcome plain = run(common);
  ASSERT_EQ(plain.code, 0) << plain.err;
  EXPECT_EQ(nlohmann::json::parse(plain.out).value("warmed_on", ""), "grid");
  Outcome gpu = run(common + " --fill-on-gpu");
  ASSERT_EQ(gpu.code, 0) << gpu.err;
  const auto j = nlohmann::json::parse(gpu.out);
  EXPECT_EQ(j.value("warmed_on", ""),
            spatia::particles::backend_available(spatia::particles::Backend::grid_gpu) ? "grid-gpu"
                                                                                : "grid");
  EXPECT_EQ(j.value("backend", ""), "grid");
}

// The overlap figures describe one state, whatever the machine's speed: cutting the timed
// frames short (--max-seconds) must not change them.
TEST(Cli, bench_overlap_does_not_depend_on_how_many_frames_were_timed) {
  const std::string common = "particles bench --scene lattice --backend grid --threads 1 --n 3000 "
                             "--warmup 5 --frames 12 --sweep n --json --quiet --plot '' --csv ''";
  Outcome cut = run(common + " --max-seconds 1e-9");  // stops after the 3 frames it must time
  Outcome all = run(common + " --max-seconds 1000");
  ASSERT_EQ(cut.code, 0) << cut.err;
  ASSERT_EQ(all.code, 0) << all.err;
  const auto jc = nlohmann::json::parse(cut.out);
  const auto ja = nlohmann::json::parse(all.out);
  EXPECT_EQ(jc["frames"].get<int>(), 3);
  EXPECT_EQ(ja["frames"].get<int>(), 12);
  EXPECT_GT(ja["contacts"].get<double>(), 0.0);
  EXPECT_EQ(jc["mean_pen_over_d"].get<double>(), ja["mean_pen_over_d"].get<double>());
  EXPECT_EQ(jc["max_pen_over_d"].get<double>(), ja["max_pen_over_d"].get<double>());
  EXPECT_EQ(jc["contacts"], ja["contacts"]);
}

// A bench of several runs warms each size up once and starts every run of that size from
// that state: each run must report what it reports when it is the only one (the same
// state, so the same overlap and contacts, to the bit).
TEST(Cli, bench_runs_sharing_a_warm_start_match_the_same_runs_alone) {
  const std::string common = " --scene lattice --warmup 6 --frames 3 --sweep n "
                             "--json --quiet --plot '' --csv ''";
  Outcome all = run("particles bench --backend naive,grid --threads 1,2 --n 400,900" + common);
  ASSERT_EQ(all.code, 0) << all.err;
  std::istringstream lines(all.out);
  std::string line;
  int checked = 0;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    const std::string one = "particles bench --backend " + j["backend"].get<std::string>() +
                            " --threads " + std::to_string(j["threads"].get<int>()) + " --n " +
                            std::to_string(j["n"].get<std::size_t>()) + common;
    Outcome alone = run(one);
    ASSERT_EQ(alone.code, 0) << alone.err;
    const auto k = nlohmann::json::parse(alone.out);
    EXPECT_GT(k["contacts"].get<double>(), 0.0) << one;
    EXPECT_EQ(k["mean_pen_over_d"].get<double>(), j["mean_pen_over_d"].get<double>()) << one;
    EXPECT_EQ(k["max_pen_over_d"].get<double>(), j["max_pen_over_d"].get<double>()) << one;
    EXPECT_EQ(k["contacts"], j["contacts"]) << one;
    ++checked;
  }
  EXPECT_EQ(checked, 8);  // 2 backends x 2 thread counts x 2 sizes
}

}  // namespace

#ifdef SPATIA_TEST_ISO
namespace {

const char* kCh2 = "/usr/share/mricron/templates/ch2.nii.gz";

TEST(CliIso, info_and_extraction_on_a_real_volume) {
  if (!fs::exists(kCh2)) GTEST_SKIP() << "mricron-data is not installed";
  Outcome info = run(std::string("iso info ") + kCh2 + " --json");
  ASSERT_EQ(info.code, 0) << info.err;
  const auto ji = nlohmann::json::parse(info.out);
  EXPECT_EQ(ji["dims"], nlohmann::json::parse("[181,217,181]"));
  EXPECT_EQ(ji["affine_source"], "sform");
  EXPECT_EQ(ji["histogram"].size(), 16u);
  const std::string out = write("ch2.stl", "");
  Outcome r = run(std::string("iso ") + kCh2 + " --level 100 --normalized -o " + out + " --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const auto tris = j["triangles"].get<std::uint64_t>();
  EXPECT_GT(tris, 100000u);
  EXPECT_EQ(j["non_manifold_edges"], 0);
  EXPECT_EQ(j["degenerate_triangles"], 0);
  EXPECT_GT(j["area"].get<double>(), 0.0);
  EXPECT_EQ(fs::file_size(out), 84 + 50 * tris);  // binary STL
  EXPECT_FALSE(fs::exists(out + ".tmp"));
  // ch2's head is cut by the field of view at low levels: open, and closed with --close.
  for (const bool close : {false, true}) {
    Outcome c = run(std::string("iso ") + kCh2 + " --level 0.5 -o " + out + " --json" +
                    (close ? " --close" : ""));
    ASSERT_EQ(c.code, 0) << c.err;
    const auto jc = nlohmann::json::parse(c.out);
    EXPECT_EQ(jc["close_borders"], close);
    EXPECT_EQ(jc["non_manifold_edges"], 0);
    if (close) {
      EXPECT_EQ(jc["boundary_edges"], 0);
    } else {
      EXPECT_GT(jc["boundary_edges"].get<std::uint64_t>(), 0u);
    }
  }
}

TEST(CliIso, bad_input_exits_2_naming_the_file) {
  Outcome missing = run("iso /nonexistent/volume.nii --level 1 -o x.stl");
  EXPECT_EQ(missing.code, 2);
  EXPECT_THAT(missing.err, HasSubstr("/nonexistent/volume.nii"));
  EXPECT_EQ(run("iso").code, 2);
  const std::string junk = write("junk.nii", std::string(500, 'j'));
  Outcome bad = run("iso " + junk + " --level 1 -o " + write("j.stl", ""));
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr(junk));
  if (!fs::exists(kCh2)) GTEST_SKIP() << "mricron-data is not installed";
  Outcome range = run(std::string("iso ") + kCh2 + " --level 9999 -o " + write("r.stl", ""));
  EXPECT_EQ(range.code, 2);
  EXPECT_THAT(range.err, HasSubstr("outside the volume's range"));
  EXPECT_EQ(run(std::string("iso ") + kCh2 + " -o x.stl").code, 2);  // no --level
  EXPECT_EQ(run(std::string("iso ") + kCh2 + " --level 50 -o x.stl --format dxf").code, 2);
  // The input is never the output.
  const std::string copy = write("copy.nii.gz", "");
  fs::copy_file(kCh2, copy, fs::copy_options::overwrite_existing);
  Outcome same = run("iso " + copy + " --level 50 -o " + copy);
  EXPECT_EQ(same.code, 2);
  EXPECT_THAT(same.err, HasSubstr("overwrite the input"));
  EXPECT_TRUE(fs::file_size(copy) == fs::file_size(kCh2));
}

}  // namespace
#endif

// The headline search against a stand-in for the runs: n holds 60 FPS when n <= limit.
namespace {
struct SearchRun {
  spatia::cli::MaxnSearch s;
  std::vector<std::size_t> tried;
  std::optional<bool> result;
};
SearchRun search_below(std::size_t start, std::size_t limit, std::size_t fail_at = 0) {
  SearchRun run;
  run.result = spatia::cli::maxn_search(start, 14, [&](std::size_t n) -> std::optional<bool> {
    run.tried.push_back(n);
    if (fail_at != 0 && run.tried.size() == fail_at) return std::nullopt;
    return n <= limit;
  }, run.s);
  return run;
}
}  // namespace

TEST(Cli, maxn_search_doubles_then_bisects_to_within_five_percent) {
  const SearchRun r = search_below(1000, 37000);
  ASSERT_TRUE(r.result.has_value());
  EXPECT_LE(r.s.good, 37000u);
  EXPECT_GT(r.s.bad, 37000u);
  EXPECT_LE(r.s.bad - r.s.good, r.s.good / 20);
  EXPECT_EQ(r.tried.front(), 1000u);
  EXPECT_EQ(r.tried[1], 2000u);
}

TEST(Cli, maxn_search_halves_when_the_first_size_is_already_too_slow) {
  // The GPU backends start at 100,000; naive-gpu held 60 FPS only below 10,000.
  const SearchRun r = search_below(100000, 7000);
  ASSERT_TRUE(r.result.has_value());
  EXPECT_EQ(r.tried[1], 50000u);
  EXPECT_LE(r.s.good, 7000u);
  EXPECT_GE(r.s.good, 6600u);
  EXPECT_LE(r.s.bad - r.s.good, std::max<std::size_t>(r.s.good / 20, 100));
}

TEST(Cli, maxn_search_reports_when_nothing_holds_and_stops_on_errors) {
  const SearchRun none = search_below(1000, 10);
  ASSERT_TRUE(none.result.has_value());
  EXPECT_EQ(none.s.good, 0u);
  EXPECT_LT(none.s.bad, 200u);  // halved down to the floor of 100 particles
  const SearchRun err = search_below(1000, 37000, 3);
  EXPECT_FALSE(err.result.has_value());
  EXPECT_EQ(err.tried.size(), 3u);
}
