// The grid backend's cell ids: the vectorised batch against the scalar reference
// (GridSpec::col_of / row_of through the key tables) on random positions, including NaN,
// infinities, positions far outside the grid, exactly on cell borders and on its edges,
// and batch lengths that leave a partial vector; and the reference against GridSpec::cell_id.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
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

}  // namespace
}  // namespace spatia::particles
