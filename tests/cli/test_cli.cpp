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
#include <string>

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

}  // namespace
