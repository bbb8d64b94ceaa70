// pair_grid.hpp — the cell layout of the pair query's grid, shared by the CPU query
// (pairs.cpp) and the GPU one (gpu/pairs.cu), so that both put every circle in the same cell.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "spatia/core/math.hpp"
#include "spatia/particles/pairs.hpp"

namespace spatia::particles {

/// Row-major cells over the circles' bounding box. Cells are a hair larger than the largest
/// diameter, so that rounding in the cell computation can never put two overlapping circles
/// two cells apart, and capped at a few per circle (a far outlier makes cells coarser, never
/// the grid larger), so memory is O(N). An extent beyond double range (coordinates near
/// ±1e308) falls back to one cell.
struct PairGrid {
  double lox = 0.0, loy = 0.0, inv = 0.0;
  int cols = 1, rows = 1;
  bool one_cell = true;

  SPATIA_HD int coord(double v, double lo, int count) const {
    if (one_cell) return 0;
    const double f = floor((v - lo) * inv);
    if (!(f >= 0.0)) return 0;
    return static_cast<int>(f < count - 1 ? f : static_cast<double>(count - 1));
  }
  SPATIA_HD std::uint32_t key(double x, double y) const {
    return static_cast<std::uint32_t>(coord(y, loy, rows) * cols + coord(x, lox, cols));
  }
  std::size_t cells() const { return static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows); }

  /// The grid for a non-empty, validated set of circles.
  static PairGrid make(const Circles& c) {
    const std::size_t n = c.size();
    double lx = c.x[0], hx = c.x[0], ly = c.y[0], hy = c.y[0], rmax = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      lx = std::min(lx, c.x[i]);
      hx = std::max(hx, c.x[i]);
      ly = std::min(ly, c.y[i]);
      hy = std::max(hy, c.y[i]);
      rmax = std::max(rmax, c.r[i]);
    }
    const double w = hx - lx;
    const double h = hy - ly;
    double cell = 2.0 * rmax * (1.0 + 1e-6);
    const double max_cells = std::max(1024.0, 2.0 * static_cast<double>(n));
    auto dims = [&](double cs, double extent) { return std::floor(extent / cs) + 1.0; };
    if (!std::isfinite(w) || !std::isfinite(h)) cell = std::numeric_limits<double>::infinity();
    while (std::isfinite(cell) && dims(cell, w) * dims(cell, h) > max_cells) {
      cell *= std::sqrt(dims(cell, w) * dims(cell, h) / max_cells) * 1.01;
    }
    PairGrid g;
    g.lox = lx;
    g.loy = ly;
    g.one_cell = !std::isfinite(cell);
    g.cols = g.one_cell ? 1 : static_cast<int>(dims(cell, w));
    g.rows = g.one_cell ? 1 : static_cast<int>(dims(cell, h));
    g.inv = g.one_cell ? 0.0 : 1.0 / cell;
    return g;
  }
};

/// The pair predicate: centre distance strictly less than the sum of the radii, in double.
SPATIA_HD inline bool circles_overlap(double xi, double yi, double ri, double xj, double yj,
                                      double rj) {
  const double dx = xi - xj;
  const double dy = yi - yj;
  const double rr = ri + rj;
  return dx * dx + dy * dy < rr * rr;
}

}  // namespace spatia::particles
