// grid.cpp — the uniform-grid collision backend on the CPU.
//
// Why it looks like this
// ----------------------
// The study kept a fixed-capacity list of particle indices per cell and let threads write
// the same particles at once. That drops particles in dense cells, races, and reads the
// particle arrays in random order. Here every substep does:
//
//   keys      key[i] = strip-major cell id of particle i           (parallel over particles)
//   sort      stable counting sort of indices by key -> order[], cell start[] (no capacity)
//   gather    sx/sy/sr[k] = x/y/r[order[k]]: particles of one cell, one strip, contiguous
//   resolve   Gauss-Seidel (default) or Jacobi passes over the sorted copies
//   scatter   x/y[order[k]] = sx/sy[k]
//
//      cols ->   strip 0     strip 1     strip 2      (strip_w columns each)
//             +-----------+-----------+-----------+
//   rows  ^   | 6  7  8   | 15 16 17  | ...       |   cell ids run strip by strip,
//         |   | 3  4  5   | 12 13 14  |           |   row by row from the floor up
//         |   | 0  1  2   |  9 10 11  |           |
//             +-----------+-----------+-----------+
//
// Gauss-Seidel visits each pair once: a particle against the rest of its cell, the cell to
// its right and the three cells above. A particle's new position is kept inside the
// container as soon as its neighbourhood is done, and every particle between passes:
// otherwise a pile's bottom row is pushed into the floor by the pass and lifted back into
// the row above it by the boundary only afterwards, leaving the deepest overlaps of a pile
// on the floor (max pen/d 0.45 -> 0.30 on the settled 100k lattice).
//
// On CPUs with AVX-512 the pass holds each strip row and the row above it in registers
// (grid_gs_simd.cpp), with the same float operations in the same order: the same bits.
//
// A strip's pass writes only its own particles and the nearest column of each neighbouring
// strip, so with strips >= 2 columns wide every other strip can run at once. The order
// inside a strip (bottom-up, which is also the order in which a pile's weight must travel)
// does not depend on the thread count, so the result is bitwise identical for any pool
// size. (Four colours of strips rather than two, so that two strips running at once never
// write the same strip's cache lines.) The counting sort is stable, so its output is unique.
//
// Jacobi computes each particle's push from all 8 neighbouring cells at the same
// positions and writes only that particle: the scheme a one-thread-per-particle GPU
// backend uses (issue 3), so that backend will have a CPU twin to be checked against.
#include <algorithm>
#include <cassert>
#include <cstdint>
#include <vector>

#include "contact.hpp"
#include "grid_cells.hpp"
#include "grid_gs.hpp"
#include "grid_jacobi.hpp"
#include "solver.hpp"
#include "spatia/core/timer.hpp"
#include "step_math.hpp"

namespace spatia::particles {

GridSpec GridSpec::make(const Box2& bounds, int cols, int rows) {
  GridSpec g;
  g.bounds = bounds;
  g.cols = std::max(cols, 1);
  g.rows = std::max(rows, 1);
  g.inv_w = static_cast<float>(g.cols) / bounds.width();
  g.inv_h = static_cast<float>(g.rows) / bounds.height();
  // At most 64 strips: enough parallel slack for 16 threads per colour; width >= 2 keeps
  // strips of one colour apart. The partition depends on the grid only, never on threads.
  g.strip_w = std::max(2, (g.cols + 63) / 64);
  g.strips = (g.cols + g.strip_w - 1) / g.strip_w;
  return g;
}

namespace {

class GridSolver final : public Solver {
 public:
  Backend backend() const override { return Backend::grid; }

  void collide(ParticleArrays& p, const WorldDef& def, const GridSpec& grid, ThreadPool& pool,
               StepStats& stats) override {
    const std::size_t n = p.size();
    if (n == 0) return;
    Stopwatch sw;
    build(p, grid, pool);
    stats.broad_phase_s += sw.seconds();
    sw.reset();
    const float response = def.response;
    const SubstepParams sp = make_substep_params(def);  // the container, for Gauss-Seidel
    for (int it = 0; it < def.iterations; ++it) {
      if (def.solver == SolverMode::gauss_seidel) {
        gauss_seidel_pass(grid, response, sp, def.reference_kernels, pool);
        // The walls between passes too (World applies them after the last), so that the
        // next pass starts from particles inside and pushes against the walls.
        if (it + 1 < def.iterations) {
          pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
            for (std::size_t k = b; k < e; ++k) contain_one(sp, sx_[k], sy_[k], sr_[k]);
          });
        }
      } else if (!def.reference_kernels && jacobi_simd_available()) {
        jacobi_pass_simd(grid, response, pool);
      } else {
        jacobi_pass(grid, response, pool);
      }
    }
    pool.parallel_for(n, 4096, [&](std::size_t b, std::size_t e, std::size_t) {
      for (std::size_t k = b; k < e; ++k) {
        p.x[order_[k]] = sx_[k];
        p.y[order_[k]] = sy_[k];
      }
    });
    stats.resolve_s += sw.seconds();
  }

  std::size_t heap_bytes() const override {
    return (key_.capacity() + order_.capacity() + start_.capacity()) *
               sizeof(std::uint32_t) +
           (sx_.capacity() + sy_.capacity() + sr_.capacity() + jx_.capacity() +
            jy_.capacity()) *
               sizeof(float);
  }

 private:
  // ---- insertion: keys, stable counting sort, gather ---------------------------------
  void build(const ParticleArrays& p, const GridSpec& g, ThreadPool& pool) {
    const std::size_t n = p.size();
    const std::uint32_t cells = g.cells();
    key_.resize(n);
    order_.resize(n);
    start_.assign(static_cast<std::size_t>(cells) + 1, 0);
    // cell_id without a division: per column, its strip's base + offset and width.
    if (col_base_.size() != static_cast<std::size_t>(g.cols) || tables_rows_ != g.rows ||
        tables_strip_w_ != g.strip_w) {
      col_base_.resize(static_cast<std::size_t>(g.cols));
      col_ws_.resize(static_cast<std::size_t>(g.cols));
      for (int cx = 0; cx < g.cols; ++cx) {
        col_base_[static_cast<std::size_t>(cx)] = g.cell_id(cx, 0);
        col_ws_[static_cast<std::size_t>(cx)] =
            static_cast<std::uint32_t>(g.strip_width(cx / g.strip_w));
      }
      tables_rows_ = g.rows;
      tables_strip_w_ = g.strip_w;
    }
    pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
      const std::uint32_t* cb = col_base_.data();
      const std::uint32_t* cw = col_ws_.data();
      for (std::size_t i = b; i < e; ++i) {
        const auto cx = static_cast<std::size_t>(g.col_of(p.x[i]));
        const auto cy = static_cast<std::uint32_t>(g.row_of(p.y[i]));
        key_[i] = cb[cx] + cy * cw[cx];
      }
    });
    // One serial counting sort: measured faster here than a two-level parallel sort
    // (bucket by strip, then each strip in parallel), whose extra passes cost more than
    // the second thread saves. The other passes of the substep are parallel.
    sort_serial(cells);
    sx_.resize(n);
    sy_.resize(n);
    sr_.resize(n);
    pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
      for (std::size_t k = b; k < e; ++k) {
        const std::uint32_t i = order_[k];
        sx_[k] = p.x[i];
        sy_[k] = p.y[i];
        sr_[k] = p.r[i];
      }
    });
  }

  // Counting sort. start_[c] is first each cell's begin and serves as its write cursor,
  // which leaves it holding the cell's end; shifting by one cell restores the begins.
  void sort_serial(std::uint32_t cells) {
    const std::size_t n = key_.size();
    for (std::size_t i = 0; i < n; ++i) ++start_[key_[i] + 1];
    for (std::uint32_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
    for (std::size_t i = 0; i < n; ++i) order_[start_[key_[i]]++] = static_cast<std::uint32_t>(i);
    std::copy_backward(start_.begin(), start_.end() - 2, start_.end() - 1);
    start_[0] = 0;
  }

  // ---- Gauss-Seidel (grid_gs.hpp) ---------------------------------------------------
  static constexpr int kColours = 4;
  void gauss_seidel_pass(const GridSpec& g, float response, const SubstepParams& sp,
                         bool reference, ThreadPool& pool) {
    const GsView v{sx_.data(), sy_.data(), sr_.data(), order_.data(), start_.data(), response, sp};
    const bool simd = !reference && gs_simd_available();
    // Four colours rather than two: strips s and s+2 would both write into strip s+1,
    // whose leftmost and rightmost columns share cache lines (false sharing).
    for (int colour = 0; colour < kColours; ++colour) {
      const std::size_t count =
          static_cast<std::size_t>((g.strips - colour + kColours - 1) / kColours);
      pool.run_chunks(count, [&](std::size_t c) {
        const int s = static_cast<int>(kColours * c) + colour;
        if (simd) {
          gs_strip_avx512(g, s, v);
        } else {
          gs_strip_reference(g, s, v);
        }
      });
    }
  }

  // ---- Jacobi ------------------------------------------------------------------------
  // Range of particles in cells [c0, c1] of row cy, split where the cells change strip.
  template <class F>
  void for_row_segments(const GridSpec& g, int c0, int c1, int cy, F&& fn) const {
    while (c0 <= c1) {
      const int s = c0 / g.strip_w;
      const int last = std::min(c1, s * g.strip_w + g.strip_width(s) - 1);
      fn(start_[g.cell_id(c0, cy)], start_[g.cell_id(last, cy) + 1]);
      c0 = last + 1;
    }
  }

  void jacobi_pass(const GridSpec& g, float response, ThreadPool& pool) {
    const std::size_t n = sx_.size();
    jx_.resize(n);
    jy_.resize(n);
    pool.parallel_for(n, 2048, [&](std::size_t kb, std::size_t ke, std::size_t) {
      for (std::size_t k = kb; k < ke; ++k) {
        const std::uint32_t a = static_cast<std::uint32_t>(k);
        const std::uint32_t ia = order_[a];
        const float ax = sx_[a];
        const float ay = sy_[a];
        const float ar = sr_[a];
        int cx = 0;
        int cy = 0;
        g.cell_coords(key_[ia], cx, cy);  // the cell it was sorted into, so pairs are symmetric
        float cxs = 0.0f;
        float cys = 0.0f;
        for (int yy = std::max(cy - 1, 0); yy <= std::min(cy + 1, g.rows - 1); ++yy) {
          for_row_segments(g, std::max(cx - 1, 0), std::min(cx + 1, g.cols - 1), yy,
                           [&](std::uint32_t b0, std::uint32_t b1) {
                             for (std::uint32_t b = b0; b < b1; ++b) {
                               if (b == a) continue;
                               float px, py;
                               contact_push_a(ax, ay, ar, sx_[b], sy_[b], sr_[b], response,
                                              ia < order_[b], px, py);
                               cxs += px;
                               cys += py;
                             }
                           });
        }
        jx_[a] = ax + cxs;
        jy_[a] = ay + cys;
      }
    });
    sx_.swap(jx_);
    sy_.swap(jy_);
  }

  // The vector pass: one block per row of a strip. Its candidates are the strip's three
  // rows around it (contiguous in strip-major order) and the three edge cells on each side
  // in the neighbouring strips, a superset of every particle's 3x3 cells.
  void jacobi_pass_simd(const GridSpec& g, float response, ThreadPool& pool) {
    const std::size_t n = sx_.size();
    jx_.resize(n);
    jy_.resize(n);
    const JacobiView view{sx_.data(), sy_.data(), sr_.data(), order_.data(),
                          jx_.data(),  jy_.data(), response};
    const std::uint32_t* st = start_.data();
    pool.run_chunks(static_cast<std::size_t>(g.strips), [&](std::size_t strip) {
      const StripEdges e(g, static_cast<int>(strip));
      for (int cy = 0; cy < g.rows; ++cy) {
        const std::uint32_t a0 = st[e.cell(0, cy)];
        const std::uint32_t a1 = st[e.cell(0, cy + 1)];
        if (a0 == a1) continue;
        const int y0 = cy > 0 ? cy - 1 : 0;
        const int y1 = cy + 1 < g.rows ? cy + 1 : cy;
        SortedSpan spans[7];
        int count = 0;
        spans[count++] = {st[e.cell(0, y0)], st[e.cell(0, y1 + 1)]};
        for (int yy = y0; yy <= y1; ++yy) {
          if (e.has_left) {
            const std::uint32_t id = e.left_cell(yy);
            if (st[id] != st[id + 1]) spans[count++] = {st[id], st[id + 1]};
          }
          if (e.has_right) {
            const std::uint32_t id = e.right_cell(yy);
            if (st[id] != st[id + 1]) spans[count++] = {st[id], st[id + 1]};
          }
        }
        jacobi_block_avx512(view, a0, a1, spans, count);
      }
    });
    sx_.swap(jx_);
    sy_.swap(jy_);
  }

  std::vector<std::uint32_t> key_, order_, start_;
  std::vector<std::uint32_t> col_base_, col_ws_;
  int tables_rows_ = -1;
  int tables_strip_w_ = -1;
  std::vector<float> sx_, sy_, sr_, jx_, jy_;
};

}  // namespace

std::unique_ptr<Solver> make_grid_solver() { return std::make_unique<GridSolver>(); }

}  // namespace spatia::particles
