// grid_gs.hpp — the grid backend's Gauss-Seidel pass over one strip: the scalar reference
// (here, inline, shared with the vector pass for the rows that do not fit its registers) and
// the AVX-512 pass (grid_gs_simd.cpp), which gives the same bits.
#pragma once

#include <cstddef>
#include <cstdint>

#include "contact.hpp"
#include "grid_cells.hpp"
#include "step_math.hpp"

namespace spatia::particles {

/// The sorted copies one pass reads and writes.
struct GsView {
  float* x = nullptr;  // positions in cell order, updated in place
  float* y = nullptr;
  const float* r = nullptr;
  const std::uint32_t* order = nullptr;  // world index of each sorted particle (tie-break)
  const std::uint32_t* start = nullptr;  // cell starts (cells + 1 entries)
  float response = 1.0f;
  SubstepParams sp{};  // the container: a particle is kept inside once its pushes are in
};

/// a against b: b is updated at once; a's pushes are summed into (sum_x, sum_y) and applied
/// when a's neighbourhood is done, so the candidates of one particle are independent (no
/// sqrt->div->add chain through a). A pair apart contributes exactly zero (the factor is 0,
/// not skipped).
inline void gs_pair(const GsView& v, float ax, float ay, float ar, float ar2, float& sum_x,
                    float& sum_y, std::uint32_t a, std::uint32_t b) {
  const float dx = ax - v.x[b];
  const float dy = ay - v.y[b];
  const float br = v.r[b];
  const float br2 = br * br;
  const float d2 = dx * dx + dy * dy;
  float fx, fy;
  if (d2 > 0.0f) [[likely]] {
    const float s = contact_scale(d2, ar + br, ar2 + br2, v.response);
    fx = dx * s;
    fy = dy * s;
  } else {
    fx = coincident_scale(ar + br, ar2 + br2, v.response, v.order[a] < v.order[b]);
    fy = 0.0f;
  }
  sum_x += fx * br2;
  sum_y += fy * br2;
  v.x[b] -= fx * ar2;
  v.y[b] -= fy * ar2;
}

/// One cell's particles against their half neighbourhood, in the reference order.
inline void gs_cell(const GsView& v, const HalfCell& c) {
  for (std::uint32_t a = c.a_begin; a < c.a_end; ++a) {
    const float ax = v.x[a];
    const float ay = v.y[a];
    const float ar = v.r[a];
    const float ar2 = ar * ar;
    float sum_x = 0.0f;
    float sum_y = 0.0f;
    for (std::uint32_t b = a + 1; b < c.same_end; ++b)
      gs_pair(v, ax, ay, ar, ar2, sum_x, sum_y, a, b);
    for (const auto& r : c.other)
      for (std::uint32_t b = r[0]; b < r[1]; ++b) gs_pair(v, ax, ay, ar, ar2, sum_x, sum_y, a, b);
    float nx = ax + sum_x;
    float ny = ay + sum_y;
    contain_one(v.sp, nx, ny, ar);
    v.x[a] = nx;
    v.y[a] = ny;
  }
}

/// The reference pass over strip s: every non-empty cell, bottom row first, left to right.
inline void gs_strip_reference(const GridSpec& g, int s, const GsView& v) {
  HalfCellCursor cells(g, v.start, s);
  HalfCell c;
  while (cells.next(c)) gs_cell(v, c);
}

/// Whether this CPU runs gs_strip_avx512 (AVX-512 F and VL).
bool gs_simd_available();

/// The same pass as gs_strip_reference, bit for bit, with each strip row and the row above
/// it held in 16-lane registers while the row's particles are resolved one after another
/// (rows that do not fit, and strips wider than 13 cells, go through gs_cell). Returns the
/// number of rows resolved in registers. AVX-512 only: call it when gs_simd_available().
std::size_t gs_strip_avx512(const GridSpec& g, int s, const GsView& v);

}  // namespace spatia::particles
