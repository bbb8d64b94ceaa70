// grid_keys.hpp — cell ids of positions for the grid backend: the scalar reference and a
// vectorised batch (grid_keys.cpp) that gives the same ids.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "solver.hpp"

namespace spatia::particles {

/// A grid's key tables: per column, the id of its cell in row 0 and its strip's width, so
/// that the cell at (cx, cy) is base[cx] + cy * width[cx] (strip-major ids, no division).
struct KeyTables {
  const std::uint32_t* base = nullptr;
  const std::uint32_t* width = nullptr;
};

/// Fills the tables of grid g (one entry a column each).
inline void make_key_tables(const GridSpec& g, std::vector<std::uint32_t>& base,
                            std::vector<std::uint32_t>& width) {
  base.resize(static_cast<std::size_t>(g.cols));
  width.resize(static_cast<std::size_t>(g.cols));
  for (int cx = 0; cx < g.cols; ++cx) {
    base[static_cast<std::size_t>(cx)] = g.cell_id(cx, 0);
    width[static_cast<std::size_t>(cx)] = static_cast<std::uint32_t>(g.strip_width(g.strip_of(cx)));
  }
}

/// Cell id of (x, y) in grid g (clamped into it, as GridSpec::col_of and row_of do).
inline std::uint32_t cell_key(const GridSpec& g, const KeyTables& t, float x, float y) {
  const auto cx = static_cast<std::size_t>(g.col_of(x));
  return t.base[cx] + static_cast<std::uint32_t>(g.row_of(y)) * t.width[cx];
}

/// keys[i] = cell_key(g, t, x[i], y[i]) for i < n: 16 at a time with AVX-512 (F) where the
/// CPU has it, else one by one.
void cell_keys(const GridSpec& g, const KeyTables& t, const float* x, const float* y,
               std::size_t n, std::uint32_t* keys);

/// Whether cell_keys takes its vector path on this CPU.
bool cell_keys_simd_available();

}  // namespace spatia::particles
