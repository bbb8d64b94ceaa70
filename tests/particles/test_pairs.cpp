// The pair query: every backend against naive on random inputs, and by-eye cases.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "spatia/particles/pairs.hpp"
#include "spatia_scenes/particles.hpp"

namespace spatia::particles {
namespace {

using scenes::Rng;

std::vector<Pair> pairs(const Circles& c, Backend b, int threads = 1) {
  ThreadPool pool(threads);
  auto r = find_pairs(c, b, pool);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().message);
  return r.ok() ? *r : std::vector<Pair>{};
}

// Brute force written as plainly as possible: the reference for the reference.
std::vector<Pair> brute(const Circles& c) {
  std::vector<Pair> out;
  for (std::size_t i = 0; i < c.size(); ++i)
    for (std::size_t j = i + 1; j < c.size(); ++j) {
      const double dx = c.x[i] - c.x[j], dy = c.y[i] - c.y[j], rr = c.r[i] + c.r[j];
      if (dx * dx + dy * dy < rr * rr)
        out.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j)});
    }
  return out;
}

void add(Circles& c, double x, double y, double r) {
  c.x.push_back(x);
  c.y.push_back(y);
  c.r.push_back(r);
}

void expect_all_backends_agree(const Circles& c, const char* what) {
  const auto ref = brute(c);
  EXPECT_EQ(pairs(c, Backend::naive), ref) << what;
  EXPECT_EQ(pairs(c, Backend::naive, 3), ref) << what;
  for (int t : {1, 2, 4}) EXPECT_EQ(pairs(c, Backend::grid, t), ref) << what << " threads=" << t;
  // The GPU backends too, where this build has them and a device is present.
  for (Backend b : {Backend::naive_gpu, Backend::grid_gpu}) {
    if (backend_available(b)) {
      EXPECT_EQ(pairs(c, b), ref) << what << " " << backend_name(b);
    }
  }
}

// ---- validity ----
TEST(Pairs, rejects_bad_circles) {
  ThreadPool pool(1);
  Circles c;
  add(c, 0, 0, 1);
  c.y.pop_back();
  EXPECT_FALSE(find_pairs(c, Backend::grid, pool).ok());
  Circles nan;
  add(nan, 0, std::nan(""), 1);
  auto r = find_pairs(nan, Backend::naive, pool);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("circle 0"), std::string::npos);
  Circles neg;
  add(neg, 0, 0, 1);
  add(neg, 0, 0, -0.5);
  r = find_pairs(neg, Backend::grid, pool);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("circle 1: radius -0.5"), std::string::npos);
}

TEST(Pairs, empty_and_single_inputs_have_no_pairs) {
  EXPECT_TRUE(pairs(Circles{}, Backend::grid).empty());
  Circles one;
  add(one, 5, 5, 1);
  EXPECT_TRUE(pairs(one, Backend::grid).empty());
}

// ---- by eye ----
TEST(Pairs, small_case_checked_by_hand) {
  Circles c;
  add(c, 0.0, 0.0, 1.0);   // 0
  add(c, 1.5, 0.0, 1.0);   // 1: overlaps 0 (1.5 < 2)
  add(c, 3.5, 0.0, 1.0);   // 2: touches 1 exactly (2 == 2): not a pair
  add(c, 0.0, 10.0, 0.1);  // 3: alone
  add(c, 0.0, 0.5, 0.1);   // 4: inside 0; 1.58 from 1 (> 1.1)
  add(c, 1.5, 0.5, 0.1);   // 5: inside 1; 1.5 from 4 (> 0.2)
  const std::vector<Pair> want{{0, 1}, {0, 4}, {1, 5}};
  EXPECT_EQ(pairs(c, Backend::naive), want);
  EXPECT_EQ(pairs(c, Backend::grid), want);
}

// ---- random inputs, every backend against the brute force ----
TEST(Pairs, uniform_random) {
  Rng rng(11);
  Circles c;
  for (int i = 0; i < 3000; ++i) add(c, rng.uniform(-1, 1), rng.uniform(-1, 1), 0.01);
  expect_all_backends_agree(c, "uniform");
}

TEST(Pairs, clustered_random) {
  Rng rng(12);
  Circles c;
  for (int k = 0; k < 5; ++k) {
    const double cx = rng.uniform(-5, 5), cy = rng.uniform(-5, 5);
    for (int i = 0; i < 400; ++i) add(c, cx + 0.05 * rng.normal(), cy + 0.05 * rng.normal(), 0.004);
  }
  expect_all_backends_agree(c, "clustered");
}

TEST(Pairs, duplicates_all_pair_with_each_other) {
  Circles c;
  for (int i = 0; i < 50; ++i) add(c, 0.25, -0.75, 0.003);
  for (int i = 0; i < 50; ++i) add(c, 0.9, 0.9, 0.003);
  const auto p = pairs(c, Backend::grid, 2);
  EXPECT_EQ(p.size(), 2u * 50 * 49 / 2);
  expect_all_backends_agree(c, "duplicates");
}

TEST(Pairs, circles_exactly_on_cell_borders) {
  // Radius 0.5: cells are a hair over 1 wide starting at the minimum, so integer
  // coordinates sit on or next to borders; spacing 0.999 overlaps, 1.0 only touches.
  Circles c;
  for (int i = 0; i < 30; ++i)
    for (int j = 0; j < 30; ++j) add(c, i * 1.0, j * 0.999, 0.5);
  expect_all_backends_agree(c, "borders");
  EXPECT_EQ(brute(c).size(), 30u * 29u);  // vertical neighbours only
}

TEST(Pairs, variable_radii_over_three_decades) {
  Rng rng(13);
  Circles c;
  for (int i = 0; i < 2000; ++i) {
    const double r = std::pow(10.0, rng.uniform(-3, 0)) * 0.05;
    add(c, rng.uniform(0, 2), rng.uniform(0, 2), r);
  }
  expect_all_backends_agree(c, "variable radii");
}

// Radii far apart, where the grid splits circles into size classes with a grid each: one
// large circle among many small ones, two sizes half and half, radii over thirty decades
// (more classes than it keeps: the last takes all the smallest), coincident centres of
// different sizes, and classes with a single circle.
TEST(Pairs, radii_far_apart) {
  Rng rng(16);
  Circles one_big;
  for (int i = 0; i < 3000; ++i) add(one_big, rng.uniform(0, 1), rng.uniform(0, 1), 0.002);
  add(one_big, 0.5, 0.5, 0.3);
  add(one_big, 0.02, 0.97, 0.05);
  expect_all_backends_agree(one_big, "one big");
  Circles bimodal;
  for (int i = 0; i < 3000; ++i)
    add(bimodal, rng.uniform(0, 1), rng.uniform(0, 1), i % 2 ? 0.001 : 0.05);
  expect_all_backends_agree(bimodal, "bimodal");
  Circles decades;
  for (int i = 0; i < 3000; ++i) {
    const double r = std::pow(10.0, rng.uniform(-30, -0.5));
    add(decades, rng.uniform(0, 1), rng.uniform(0, 1), r);
  }
  for (int i = 0; i < 50; ++i) {  // some tiny ones touching: the smallest class has pairs
    const double x = rng.uniform(0, 1), y = rng.uniform(0, 1);
    add(decades, x, y, 1e-25);
    add(decades, x + 1e-25, y, 1e-25);
    add(decades, x, y, 0.2);  // and a large one on the same centre
  }
  expect_all_backends_agree(decades, "thirty decades");
  EXPECT_GT(brute(decades).size(), 100u);
}

TEST(Pairs, far_outliers_and_huge_coordinates) {
  Rng rng(14);
  Circles c;
  for (int i = 0; i < 1000; ++i) add(c, rng.uniform(-1, 1), rng.uniform(-1, 1), 0.02);
  add(c, 1e9, -1e9, 0.02);
  add(c, 1e9 + 0.01, -1e9, 0.02);  // a far pair
  expect_all_backends_agree(c, "outliers");
  add(c, -1.5e308, 1.5e308, 1.0);  // extent beyond double range
  add(c, 1.5e308, -1.5e308, 1.0);
  expect_all_backends_agree(c, "huge");
  add(c, 1.5e308, -1.5e308, 1e3);  // and radii far apart there too
  add(c, 0.0, 0.0, 50.0);
  expect_all_backends_agree(c, "huge, radii far apart");
}

TEST(Pairs, result_does_not_depend_on_threads) {
  Rng rng(15);
  Circles c;
  for (int i = 0; i < 5000; ++i) add(c, rng.uniform(-1, 1), rng.uniform(-1, 1), 0.008);
  const auto one = pairs(c, Backend::grid, 1);
  for (int t : {2, 3, 5, 8}) EXPECT_EQ(pairs(c, Backend::grid, t), one) << t;
}

TEST(Pairs, gpu_backends_fail_cleanly_when_not_built) {
  if (backend_available(Backend::grid_gpu)) GTEST_SKIP() << "CUDA build";
  ThreadPool pool(1);
  Circles c;
  add(c, 0, 0, 1);
  auto r = find_pairs(c, Backend::grid_gpu, pool);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::unsupported);
}

}  // namespace
}  // namespace spatia::particles
