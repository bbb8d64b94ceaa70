// grid_cells.hpp — walking one strip of the grid backend's cells in Gauss-Seidel order.
#pragma once

#include <cstdint>

#include "solver.hpp"

namespace spatia::particles {

/// Strip s and the cells of its neighbouring strips that touch it: the last column of the
/// strip on the left and the first column of the strip on the right.
struct StripEdges {
  StripEdges(const GridSpec& g, int s)
      : left_ws(s > 0 ? g.strip_width(s - 1) : 0), ws(g.strip_width(s)), base(g.strip_base(s)),
        has_left(s > 0),
        has_right(s + 1 < g.strips), left_base(has_left ? g.strip_base(s - 1) : 0),
        right_base(has_right ? g.strip_base(s + 1) : 0),
        right_ws(has_right ? g.strip_width(s + 1) : 0) {}
  /// Cell id of the left strip's last column in row cy (has_left only).
  std::uint32_t left_cell(int cy) const {
    return left_base + static_cast<std::uint32_t>(cy * left_ws + left_ws - 1);
  }
  /// Cell id of the right strip's first column in row cy (has_right only).
  std::uint32_t right_cell(int cy) const {
    return right_base + static_cast<std::uint32_t>(cy * right_ws);
  }
  /// Cell id of column lx of this strip in row cy.
  std::uint32_t cell(int lx, int cy) const {
    return base + static_cast<std::uint32_t>(cy * ws + lx);
  }
  int left_ws, ws;
  std::uint32_t base;
  bool has_left, has_right;
  std::uint32_t left_base, right_base;
  int right_ws;
};

/// One non-empty cell of a strip and its Gauss-Seidel neighbourhood in sorted order: the
/// cell's particles [a_begin, a_end) are paired with the rest of their cell and the cell to
/// the right ([a + 1, same_end), one range inside the strip), and with the four ranges of
/// `other`: the right cell in the next strip, the upper-left cell in the previous strip,
/// the three cells above inside the strip, the upper-right cell in the next strip (empty
/// where there is none).
struct HalfCell {
  std::uint32_t a_begin = 0, a_end = 0, same_end = 0;
  std::uint32_t other[4][2] = {};
};

/// Fills c with the neighbourhood of the cell in column lx of strip e, row cy, of a grid of
/// `rows` rows whose cell starts are `st`.
inline void fill_half_cell(const StripEdges& e, const std::uint32_t* st, int rows, int lx, int cy,
                           HalfCell& c) {
  const std::uint32_t id = e.cell(lx, cy);
  c.a_begin = st[id];
  c.a_end = st[id + 1];
  const bool right_inside = lx + 1 < e.ws;
  c.same_end = right_inside ? st[id + 2] : c.a_end;
  for (auto& r : c.other) r[0] = r[1] = 0;
  auto range = [&](std::uint32_t cell, std::uint32_t* r) {
    r[0] = st[cell];
    r[1] = st[cell + 1];
  };
  if (!right_inside && e.has_right) range(e.right_cell(cy), c.other[0]);  // same row
  if (cy + 1 >= rows) return;
  if (lx == 0 && e.has_left) range(e.left_cell(cy + 1), c.other[1]);  // upper left
  const int lo = lx > 0 ? lx - 1 : 0;  // the row above, inside the strip
  const int hi = lx + 1 < e.ws ? lx + 1 : e.ws - 1;
  c.other[2][0] = st[e.cell(lo, cy + 1)];
  c.other[2][1] = st[e.cell(hi, cy + 1) + 1];
  if (lx + 1 == e.ws && e.has_right) range(e.right_cell(cy + 1), c.other[3]);  // upper right
}

/// The non-empty cells of strip `s`, bottom row first, left to right: the order in which
/// the strip's pass visits them (a pile's weight travels up it).
class HalfCellCursor {
 public:
  HalfCellCursor(const GridSpec& g, const std::uint32_t* start, int s)
      : rows_(g.rows), st_(start), e_(g, s) {}

  /// Fills c with the next non-empty cell; false when the strip is done.
  bool next(HalfCell& c) {
    for (; cy_ < rows_; ++cy_, lx_ = 0) {
      for (; lx_ < e_.ws; ++lx_) {
        const std::uint32_t id = e_.cell(lx_, cy_);
        if (st_[id] == st_[id + 1]) continue;
        fill_half_cell(e_, st_, rows_, lx_, cy_, c);
        ++lx_;
        return true;
      }
    }
    return false;
  }

 private:
  int rows_;
  const std::uint32_t* st_;
  StripEdges e_;
  int cy_ = 0;
  int lx_ = 0;
};

}  // namespace spatia::particles
