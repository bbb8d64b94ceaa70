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

/// The first j in [from, end) with st[j] > v, or end, for st non-decreasing: a galloping
/// search from `from` (steps 1, 2, 4, ... then a binary search), so a run of k equal starts,
/// k empty cells, costs O(log k) and a non-empty neighbour one compare.
inline std::uint32_t first_start_above(const std::uint32_t* st, std::uint32_t from,
                                       std::uint32_t end, std::uint32_t v) {
  if (from >= end || st[from] > v) return from;
  std::uint32_t lo = from;  // st[lo] <= v
  std::uint32_t step = 1;
  std::uint32_t hi;
  for (;;) {
    hi = end - lo > step ? lo + step : end;
    if (hi == end || st[hi] > v) break;
    lo = hi;
    step *= 2;
  }
  // st[lo] <= v; st[hi] > v or hi == end: the answer is in (lo, hi].
  while (hi - lo > 1) {
    const std::uint32_t mid = lo + (hi - lo) / 2;
    if (st[mid] > v) {
      hi = mid;
    } else {
      lo = mid;
    }
  }
  return hi;
}

/// The first non-empty cell in [id, end) (cell c holds [st[c], st[c + 1])), or end.
inline std::uint32_t next_nonempty_cell(const std::uint32_t* st, std::uint32_t id,
                                        std::uint32_t end) {
  if (id >= end) return end;
  // The cell before the first start above id's.
  const std::uint32_t j = first_start_above(st, id + 1, end + 1, st[id]);
  return j > end ? end : j - 1;
}

/// The non-empty cells of strip `s`, bottom row first, left to right: the order in which
/// the strip's pass visits them (a pile's weight travels up it). Runs of empty cells are
/// skipped by a search of the cell starts, so a sparse strip (a pour, the air above a pile)
/// costs its particles, not its cells.
class HalfCellCursor {
 public:
  HalfCellCursor(const GridSpec& g, const std::uint32_t* start, int s)
      : rows_(g.rows), st_(start), e_(g, s), id_(e_.cell(0, 0)), end_(e_.cell(0, g.rows)) {}

  /// Fills c with the next non-empty cell; false when the strip is done.
  bool next(HalfCell& c) {
    const std::uint32_t id = next_nonempty_cell(st_, id_, end_);
    if (id >= end_) {
      id_ = end_;
      return false;
    }
    const auto local = static_cast<int>(id - e_.cell(0, 0));
    const int cy = local / e_.ws;
    fill_half_cell(e_, st_, rows_, local - cy * e_.ws, cy, c);
    id_ = id + 1;
    return true;
  }

 private:
  int rows_;
  const std::uint32_t* st_;
  StripEdges e_;
  std::uint32_t id_;   // the next cell to look at
  std::uint32_t end_;  // one past the strip's last cell
};

}  // namespace spatia::particles
