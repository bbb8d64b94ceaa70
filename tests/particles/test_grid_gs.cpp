// The grid backend's Gauss-Seidel pass: the AVX-512 version (rows held in registers)
// against the scalar reference on random sorted grids, bit for bit. The cases cover strips
// of 1 to 15 cells, uneven widths in one grid (13 and 14 side by side: strips wider than 13
// take the scalar pass), the default partition, rows too full for the registers
// (dense clumps), exact duplicates (coincident centres), variable radii, particles on cell
// borders and outside the grid's bounds, and both containers.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "particles/grid_gs.hpp"

namespace spatia::particles {
namespace {

// Particles sorted into the grid as the backend sorts them (stable counting sort by cell).
struct Sorted {
  std::vector<float> x, y, r;
  std::vector<std::uint32_t> order, start;
};

Sorted sort_into(const GridSpec& g, const std::vector<float>& x, const std::vector<float>& y,
                 const std::vector<float>& r) {
  const std::size_t n = x.size();
  std::vector<std::uint32_t> key(n);
  Sorted s;
  s.start.assign(static_cast<std::size_t>(g.cells()) + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    key[i] = g.cell_id(g.col_of(x[i]), g.row_of(y[i]));
    ++s.start[key[i] + 1];
  }
  for (std::uint32_t c = 0; c < g.cells(); ++c) s.start[c + 1] += s.start[c];
  std::vector<std::uint32_t> cursor(s.start.begin(), s.start.end() - 1);
  s.order.resize(n);
  for (std::size_t i = 0; i < n; ++i) s.order[cursor[key[i]]++] = static_cast<std::uint32_t>(i);
  for (std::uint32_t i : s.order) {
    s.x.push_back(x[i]);
    s.y.push_back(y[i]);
    s.r.push_back(r[i]);
  }
  return s;
}

struct Case {
  int cols, rows;
  float per_cell;  // particles a cell on average
  bool clumps, circle;
  int strips;  // 0: the default partition
};

// `passes` passes over every strip of s, with the vector pass or the reference; returns the
// rows the vector pass held in registers.
std::size_t run(const GridSpec& g, Sorted& s, bool simd, bool circle, int passes,
                float response) {
  WorldDef d = default_world_def();
  if (circle) d.container = Container::circle;
  const GsView v{s.x.data(), s.y.data(), s.r.data(), s.order.data(), s.start.data(), response,
                 make_substep_params(d)};
  std::size_t in_registers = 0;
  for (int p = 0; p < passes; ++p)
    for (int strip = 0; strip < g.strips; ++strip) {
      if (simd) {
        in_registers += gs_strip_avx512(g, strip, v);
      } else {
        gs_strip_reference(g, strip, v);
      }
    }
  return in_registers;
}

TEST(GridGaussSeidel, vector_pass_matches_the_reference_bitwise) {
  if (!gs_simd_available()) GTEST_SKIP() << "this CPU has no AVX-512 (F, VL)";
  // Dense enough for the vector pass (it sends strips of fewer than 0.6 particles a cell on
  // average to the scalar pass whole), and one sparse grid that takes that route.
  const Case cases[] = {
      {7, 5, 1.5f, false, false, 4},      {16, 16, 1.2f, false, false, 0},
      {40, 30, 1.5f, true, false, 3},     {300, 40, 1.5f, true, true, 0},
      {130, 60, 1.0f, false, true, 0},    {257, 9, 1.5f, true, false, 20},
      {520, 50, 1.5f, true, false, 60},   {900, 20, 0.5f, true, false, 60},
      {3, 1, 4.0f, false, false, 0},      {1, 200, 3.0f, true, true, 0},
      {300, 300, 0.05f, false, false, 0}, {60, 40, 1.5f, false, false, 6},
  };
  std::mt19937 rng(17);
  for (const Case& c : cases) {
    const Box2 bounds{{-1.0f, -1.0f}, {1.0f, 1.0f}};
    const GridSpec g = GridSpec::make(bounds, c.cols, c.rows, c.strips);
    const float cw = 2.0f / static_cast<float>(c.cols), ch = 2.0f / static_cast<float>(c.rows);
    const float rmax = 0.5f * std::min(cw, ch);  // cells at least one diameter
    std::uniform_real_distribution<float> u(-1.0f, 1.0f), rad(0.3f * rmax, rmax);
    std::vector<float> x, y, r;
    const auto n = static_cast<std::size_t>(c.per_cell * static_cast<float>(c.cols * c.rows));
    while (x.size() < n) {
      const std::size_t k = x.size();
      float px = u(rng), py = u(rng);
      if (c.clumps && k % 3 == 0) {  // a third in a clump of about 3x3 cells: full rows
        px = 0.3f + 1.5f * cw * u(rng);
        py = -0.2f + 1.5f * ch * u(rng);
      }
      if (k % 17 == 0) px = -1.0f + cw * static_cast<float>(rng() % static_cast<unsigned>(c.cols));
      if (k % 29 == 0) py = 1.0f + 0.01f * u(rng) + 0.02f;  // above the grid: the top row
      x.push_back(px);
      y.push_back(py);
      r.push_back(rad(rng));
      if (k % 41 == 0) {  // an exact duplicate
        x.push_back(px);
        y.push_back(py);
        r.push_back(r.back());
      }
    }
    Sorted ref = sort_into(g, x, y, r);
    Sorted fast = ref;
    const std::vector<float> x0 = ref.x;
    // Response 1 (the default, whose product the vector pass leaves out) and another.
    const float response = (&c - cases) % 2 == 0 ? 1.0f : 0.75f;
    run(g, ref, false, c.circle, 3, response);
    const std::size_t in_registers = run(g, fast, true, c.circle, 3, response);
    // Which way each strip went: in registers where it is narrow enough and dense enough
    // (the clumps' rows, too full, still through the scalar loop); else never.
    std::size_t narrow_rows = 0;
    for (int strip = 0; strip < g.strips; ++strip)
      if (g.strip_width(strip) <= 13) narrow_rows += static_cast<std::size_t>(3 * g.rows);
    if (narrow_rows > 0 && c.per_cell >= 1.0f) {
      EXPECT_GT(in_registers, narrow_rows / 10) << c.cols << "x" << c.rows;
      EXPECT_LE(in_registers, narrow_rows) << c.cols << "x" << c.rows;
      if (c.clumps) {
        EXPECT_LT(in_registers, narrow_rows) << c.cols << "x" << c.rows;
      }
    } else if (narrow_rows == 0) {
      EXPECT_EQ(in_registers, 0u) << c.cols << "x" << c.rows;
    } else {  // sparse: the rows of 4 or more particles, if any
      EXPECT_LE(in_registers, narrow_rows) << c.cols << "x" << c.rows;
    }
    const std::size_t bytes = ref.x.size() * sizeof(float);
    EXPECT_EQ(std::memcmp(ref.x.data(), fast.x.data(), bytes), 0) << c.cols << "x" << c.rows;
    EXPECT_EQ(std::memcmp(ref.y.data(), fast.y.data(), bytes), 0) << c.cols << "x" << c.rows;
    std::size_t moved = 0;  // the passes did something
    for (std::size_t i = 0; i < x0.size(); ++i) moved += ref.x[i] != x0[i];
    EXPECT_GT(moved, x0.size() / 20) << c.cols << "x" << c.rows;
  }
}

// A pour: a dense pile in the bottom rows, a few particles scattered in the air above and
// whole runs of empty rows between them, which the vector pass skips by searching the cell
// starts. The pile's rows go through the registers; the bits are the reference's.
TEST(GridGaussSeidel, vector_pass_skips_empty_rows_with_the_same_bits) {
  if (!gs_simd_available()) GTEST_SKIP() << "this CPU has no AVX-512 (F, VL)";
  const Box2 bounds{{-1.0f, -1.0f}, {1.0f, 1.0f}};
  for (const int cols : {300, 600}) {
    const GridSpec g = GridSpec::make(bounds, cols, 300);
    const float cw = 2.0f / static_cast<float>(cols);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f), pile(-1.0f, -0.8f);
    const float rmax = 0.5f * std::min(cw, 2.0f / 300.0f);  // cells at least one diameter
    std::uniform_real_distribution<float> rad(0.5f * rmax, rmax);
    std::vector<float> x, y, r;
    for (int k = 0; k < cols * 30 * 5 / 4; ++k) {  // 1.25 a cell in the bottom 30 rows
      x.push_back(u(rng));
      y.push_back(pile(rng));
      r.push_back(rad(rng));
    }
    for (int k = 0; k < cols; ++k) {  // one a column in the 270 rows above, on average
      x.push_back(u(rng));
      y.push_back(-0.8f + 1.8f * (0.5f + 0.5f * u(rng)));
      r.push_back(rad(rng));
    }
    Sorted ref = sort_into(g, x, y, r);
    Sorted fast = ref;
    const std::vector<float> y0 = ref.y;
    run(g, ref, false, false, 3, 1.0f);
    const std::size_t in_registers = run(g, fast, true, false, 3, 1.0f);
    // At least half the pile's rows of every strip, three passes; never an empty row.
    EXPECT_GE(in_registers, static_cast<std::size_t>(g.strips) * 3 * 15) << cols;
    EXPECT_LE(in_registers, static_cast<std::size_t>(g.strips) * 3 * 300) << cols;
    const std::size_t bytes = ref.x.size() * sizeof(float);
    EXPECT_EQ(std::memcmp(ref.x.data(), fast.x.data(), bytes), 0) << cols;
    EXPECT_EQ(std::memcmp(ref.y.data(), fast.y.data(), bytes), 0) << cols;
    std::size_t moved = 0;
    for (std::size_t i = 0; i < y0.size(); ++i) moved += ref.y[i] != y0[i];
    EXPECT_GT(moved, y0.size() / 4) << cols;
  }
}

}  // namespace
}  // namespace spatia::particles
