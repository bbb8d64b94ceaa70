// The grid backend's cell ids: the vectorised batch against the scalar reference
// (GridSpec::col_of / row_of through the key tables) on random positions, including NaN,
// infinities, positions far outside the grid, exactly on cell borders and on its edges,
// and batch lengths that leave a partial vector; and the reference against GridSpec::cell_id.
// Also the strip partition behind the ids: every cell numbered once, strips in column order
// with widths a column apart at most, and the default's strips a multiple of 16 on wide
// grids (four colours of a multiple of 4 strips each, shared evenly by 2 and 4 threads).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "particles/grid_keys.hpp"

namespace spatia::particles {
namespace {

TEST(GridKeys, batch_matches_the_scalar_reference) {
  std::mt19937 rng(5);
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const int sizes[][2] = {{1, 1}, {7, 5}, {300, 300}, {301, 17}, {2000, 3}, {64, 900}};
  std::size_t outside = 0, special = 0;
  for (const auto& sz : sizes) {
    const Box2 bounds{{-1.5f, -0.25f}, {2.0f, 3.0f}};
    const GridSpec g = GridSpec::make(bounds, sz[0], sz[1]);
    std::vector<std::uint32_t> base, width;
    make_key_tables(g, base, width);
    const KeyTables t{base.data(), width.data()};
    std::uniform_real_distribution<float> ux(-3.0f, 4.0f), uy(-2.0f, 5.0f), pick(0.0f, 1.0f);
    std::uniform_int_distribution<int> col(0, g.cols), row(0, g.rows);
    for (std::size_t n : {std::size_t{1}, std::size_t{15}, std::size_t{16}, std::size_t{17},
                          std::size_t{1000}, std::size_t{4099}}) {
      std::vector<float> x(n), y(n);
      for (std::size_t i = 0; i < n; ++i) {
        x[i] = ux(rng);
        y[i] = uy(rng);
        const float p = pick(rng);
        if (p < 0.2f) {  // exactly on a cell border (or the grid's far edge)
          x[i] = bounds.lo.x + static_cast<float>(col(rng)) / g.inv_w;
          y[i] = bounds.lo.y + static_cast<float>(row(rng)) / g.inv_h;
        } else if (p < 0.25f) {
          const float s[] = {nan, inf, -inf, 1e30f, -1e30f, -0.0f, bounds.hi.x, bounds.lo.x};
          x[i] = s[rng() % 8];
          y[i] = s[rng() % 8];
          ++special;
        }
        outside += x[i] < bounds.lo.x || x[i] >= bounds.hi.x || !(x[i] == x[i]);
      }
      std::vector<std::uint32_t> keys(n + 1, 0xDEADBEEFu);  // one past: must stay untouched
      cell_keys(g, t, x.data(), y.data(), n, keys.data());
      for (std::size_t i = 0; i < n; ++i) {
        ASSERT_EQ(keys[i], cell_key(g, t, x[i], y[i]))
            << sz[0] << "x" << sz[1] << " n " << n << " at " << i << " (" << x[i] << ", "
            << y[i] << ")";
        ASSERT_EQ(keys[i], g.cell_id(g.col_of(x[i]), g.row_of(y[i])));
      }
      EXPECT_EQ(keys[n], 0xDEADBEEFu);
    }
  }
  EXPECT_GT(outside, 100u);
  EXPECT_GT(special, 100u);
  if (!cell_keys_simd_available()) GTEST_SKIP() << "no AVX-512: only the scalar loop ran";
}

TEST(GridSpec, strips_number_every_cell_once) {
  const Box2 bounds{{-1.0f, -1.0f}, {1.0f, 1.0f}};
  const int sizes[][3] = {{1, 1, 0},    {3, 4, 0},     {7, 5, 0},     {8, 2, 0},   {127, 3, 0},
                          {128, 3, 0},  {300, 300, 0}, {301, 7, 0},   {950, 2, 0}, {4001, 1, 0},
                          {40, 30, 3},  {7, 5, 4},     {10, 2, 10},   {10, 2, 99}, {300, 5, 64}};
  for (const auto& sz : sizes) {
    const GridSpec g = GridSpec::make(bounds, sz[0], sz[1], sz[2]);
    const std::string what = std::to_string(sz[0]) + "x" + std::to_string(sz[1]) + "/" +
                             std::to_string(sz[2]);
    ASSERT_GE(g.strips, 1) << what;
    ASSERT_LE(g.strips, g.cols) << what;
    if (sz[2] > 0) {
      EXPECT_EQ(g.strips, std::min(sz[2], g.cols)) << what;
    } else if (g.cols >= 128) {
      EXPECT_EQ(g.strips % 16, 0) << what;
    }
    int lo = g.cols, hi = 0;
    for (int s = 0; s < g.strips; ++s) {
      const int w = g.strip_width(s);
      lo = std::min(lo, w);
      hi = std::max(hi, w);
      for (int cx = g.strip_col0(s); cx < g.strip_col0(s + 1); ++cx)
        ASSERT_EQ(g.strip_of(cx), s) << what << " column " << cx;
    }
    EXPECT_EQ(g.strip_col0(0), 0) << what;
    EXPECT_EQ(g.strip_col0(g.strips), g.cols) << what;
    EXPECT_EQ(hi, (g.cols + g.strips - 1) / g.strips) << what;
    EXPECT_LE(hi - lo, 1) << what;
    if (sz[2] == 0 && g.cols >= 4) {
      EXPECT_GE(lo, 2) << what;  // strips of one colour stay apart
    }
    // Strip-major: each strip's cells row by row, the strips one after another.
    std::uint32_t expect = 0;
    for (int s = 0; s < g.strips; ++s)
      for (int cy = 0; cy < g.rows; ++cy)
        for (int cx = g.strip_col0(s); cx < g.strip_col0(s + 1); ++cx) {
          const std::uint32_t id = g.cell_id(cx, cy);
          ASSERT_EQ(id, expect++) << what << " cell " << cx << "," << cy;
        }
    EXPECT_EQ(expect, g.cells()) << what;
  }
}

}  // namespace
}  // namespace spatia::particles
