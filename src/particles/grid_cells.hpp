// grid_cells.hpp — walking one strip of the grid backend's cells in Gauss-Seidel order.
#pragma once

#include <cstdint>

#include "solver.hpp"

namespace spatia::particles {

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

/// The non-empty cells of strip `s`, bottom row first, left to right: the order in which
/// the strip's pass visits them (a pile's weight travels up it).
class HalfCellCursor {
 public:
  HalfCellCursor(const GridSpec& g, const std::uint32_t* start, int s)
      : g_(g), st_(start), ws_(g.strip_width(s)), base_(g.strip_base(s)), has_left_(s > 0),
        has_right_(s + 1 < g.strips), left_base_(has_left_ ? g.strip_base(s - 1) : 0),
        right_base_(has_right_ ? g.strip_base(s + 1) : 0),
        right_ws_(has_right_ ? g.strip_width(s + 1) : 0) {}

  /// Fills c with the next non-empty cell; false when the strip is done.
  bool next(HalfCell& c) {
    for (; cy_ < g_.rows; ++cy_, lx_ = 0) {
      const std::uint32_t row = base_ + static_cast<std::uint32_t>(cy_ * ws_);
      for (; lx_ < ws_; ++lx_) {
        const std::uint32_t id = row + static_cast<std::uint32_t>(lx_);
        if (st_[id] == st_[id + 1]) continue;
        fill(c, row, id);
        ++lx_;
        return true;
      }
    }
    return false;
  }

 private:
  void fill(HalfCell& c, std::uint32_t row, std::uint32_t id) const {
    const int lx = lx_;
    const int cy = cy_;
    c.a_begin = st_[id];
    c.a_end = st_[id + 1];
    const bool right_inside = lx + 1 < ws_;
    c.same_end = right_inside ? st_[id + 2] : c.a_end;
    for (auto& r : c.other) r[0] = r[1] = 0;
    if (!right_inside && has_right_) {  // right neighbour in the next strip, same row
      const std::uint32_t rid = right_base_ + static_cast<std::uint32_t>(cy * right_ws_);
      c.other[0][0] = st_[rid];
      c.other[0][1] = st_[rid + 1];
    }
    if (cy + 1 >= g_.rows) return;
    if (lx == 0 && has_left_) {  // upper left, in the previous strip
      const std::uint32_t lid =
          left_base_ + static_cast<std::uint32_t>((cy + 1) * g_.strip_w + g_.strip_w - 1);
      c.other[1][0] = st_[lid];
      c.other[1][1] = st_[lid + 1];
    }
    const std::uint32_t row_up = row + static_cast<std::uint32_t>(ws_);
    const int lo = lx > 0 ? lx - 1 : 0;  // the row above, inside the strip
    const int hi = lx + 1 < ws_ ? lx + 1 : ws_ - 1;
    c.other[2][0] = st_[row_up + static_cast<std::uint32_t>(lo)];
    c.other[2][1] = st_[row_up + static_cast<std::uint32_t>(hi) + 1];
    if (lx + 1 == ws_ && has_right_) {  // upper right, in the next strip
      const std::uint32_t rid = right_base_ + static_cast<std::uint32_t>((cy + 1) * right_ws_);
      c.other[3][0] = st_[rid];
      c.other[3][1] = st_[rid + 1];
    }
  }

  const GridSpec& g_;
  const std::uint32_t* st_;
  int ws_;
  std::uint32_t base_;
  bool has_left_, has_right_;
  std::uint32_t left_base_, right_base_;
  int right_ws_;
  int cy_ = 0;
  int lx_ = 0;
};

}  // namespace spatia::particles
