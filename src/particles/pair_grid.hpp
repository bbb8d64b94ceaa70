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
    Extent e;
    for (std::size_t i = 0; i < c.size(); ++i) e.add(c.x[i], c.y[i], c.r[i]);
    return layout(e);
  }

  /// The circles' bounding box of centres, largest radius and count.
  struct Extent {
    double lx = std::numeric_limits<double>::infinity(), hx = -lx, ly = lx, hy = -lx;
    double rmax = 0.0;
    std::size_t n = 0;
    void add(double x, double y, double r) {
      lx = std::min(lx, x);
      hx = std::max(hx, x);
      ly = std::min(ly, y);
      hy = std::max(hy, y);
      rmax = std::max(rmax, r);
      ++n;
    }
  };

  /// The grid over a non-empty extent.
  static PairGrid layout(const Extent& e) {
    const double w = e.hx - e.lx;
    const double h = e.hy - e.ly;
    double cell = 2.0 * e.rmax * (1.0 + 1e-6);
    const double max_cells = std::max(1024.0, 2.0 * static_cast<double>(e.n));
    auto dims = [&](double cs, double extent) { return std::floor(extent / cs) + 1.0; };
    if (!std::isfinite(w) || !std::isfinite(h)) cell = std::numeric_limits<double>::infinity();
    while (std::isfinite(cell) && dims(cell, w) * dims(cell, h) > max_cells) {
      cell *= std::sqrt(dims(cell, w) * dims(cell, h) / max_cells) * 1.01;
    }
    PairGrid g;
    g.lox = e.lx;
    g.loy = e.ly;
    g.one_cell = !std::isfinite(cell);
    g.cols = g.one_cell ? 1 : static_cast<int>(dims(cell, w));
    g.rows = g.one_cell ? 1 : static_cast<int>(dims(cell, h));
    g.inv = g.one_cell ? 0.0 : 1.0 / cell;
    return g;
  }
};

/// Size classes of the grid pair query. Where radii differ widely (one large circle among
/// many small ones), one grid sized by the largest would crowd the small circles into few
/// cells and test nearly every pair; so radii are split into classes a factor 4 apart, each
/// with its own grid: class 0 holds (rmax / 4, rmax], class 1 (rmax / 16, rmax / 4], ...,
/// the last everything smaller. One class where rmax <= 4 rmin.
constexpr int kSizeClasses = 12;
struct SizeClasses {
  double rmax = 0.0;
  bool one = true;  // every circle in class 0

  /// The rule for a non-empty, validated set of circles.
  static SizeClasses of(const Circles& c) {
    double rmin = c.r[0], rmax = c.r[0];
    for (double r : c.r) {
      rmin = std::min(rmin, r);
      rmax = std::max(rmax, r);
    }
    return SizeClasses{rmax, rmax <= 4.0 * rmin};
  }
  /// The class of radius r.
  int operator()(double r) const {
    if (one) return 0;
    const double q = std::floor(std::log2(rmax / r) / 2.0);
    return static_cast<int>(std::clamp(q, 0.0, static_cast<double>(kSizeClasses - 1)));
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
