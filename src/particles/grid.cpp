// grid.cpp — the uniform-grid collision backend on the CPU.
//
// Why it looks like this
// ----------------------
// The study kept a fixed-capacity list of particle indices per cell and let threads write
// the same particles at once. That drops particles in dense cells, races, and reads the
// particle arrays in random order. Here the solver keeps the particle state itself, in cell
// order (World hands it over and asks for it back, as with the GPU backends), so that one
// cell's particles, and one strip's, are contiguous in memory. Every substep does:
//
//   integrate  Verlet on the sorted arrays; each particle's new cell is checked against the
//              cell it sits in, and the few that left it are listed            (parallel)
//   reorder    the listed particles are taken out and put back at their new cells' places,
//              moving only the runs of particles between them                (per array)
//   resolve    Gauss-Seidel (default) or Jacobi passes over the sorted arrays
//   boundary   clamp into the container, speed limit                          (parallel)
//
// The order is always (cell, world index): the order a stable counting sort of the world's
// arrays gives, which is what the reference (WorldDef::reference_kernels) does every
// substep, and what the solver falls back to when more than one particle in 16 changed
// cell, the grid changed, or the world replaced the particles. So the fast path and the
// reference give the same bits.
//
//      cols ->   strip 0     strip 1     strip 2      (cols / strips columns each)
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
// write the same strip's cache lines.)
//
// Jacobi computes each particle's push from all 8 neighbouring cells at the same
// positions and writes only that particle: the scheme a one-thread-per-particle GPU
// backend uses (issue 3), so that backend has a CPU twin to be checked against.
#include <fmt/format.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "contact.hpp"
#include "cpu_steps.hpp"
#include "grid_cells.hpp"
#include "grid_gs.hpp"
#include "grid_jacobi.hpp"
#include "grid_keys.hpp"
#include "nearly_sorted.hpp"
#include "solver.hpp"
#include "spatia/core/timer.hpp"
#include "step_math.hpp"

namespace spatia::particles {

GridSpec GridSpec::make(const Box2& bounds, int cols, int rows, int strips) {
  GridSpec g;
  g.bounds = bounds;
  g.cols = std::max(cols, 1);
  g.rows = std::max(rows, 1);
  g.inv_w = static_cast<float>(g.cols) / bounds.width();
  g.inv_h = static_cast<float>(g.rows) / bounds.height();
  // The partition depends on the grid only, never on the thread count (so the result does
  // not either). Strips about 5 columns wide (the widest whose rows, with an edge cell on
  // each side, fit the vector pass's 16 lanes in a dense pile), at least 2 (so strips of one
  // colour stay apart), and their number a multiple of 16 where the grid is wide enough:
  // each of the four colours then has a multiple of 4 strips, which 2 and 4 threads share
  // evenly (15 strips a colour, as 300 columns cut into 5-wide strips gave, split 8/7).
  int s = 1;
  if (strips > 0) {
    s = std::min(strips, g.cols);
  } else if (g.cols >= 128) {
    s = 16 * std::max(4, (g.cols + 40) / 80);
  } else if (g.cols >= 8) {
    s = 4 * (g.cols / 8);
  } else {
    s = std::max(1, g.cols / 2);
  }
  g.strips = s;
  return g;
}

namespace {

bool same_grid(const GridSpec& a, const GridSpec& b) {
  return a.bounds.lo.x == b.bounds.lo.x && a.bounds.lo.y == b.bounds.lo.y &&
         a.bounds.hi.x == b.bounds.hi.x && a.bounds.hi.y == b.bounds.hi.y && a.cols == b.cols &&
         a.rows == b.rows && a.strips == b.strips;
}

// A particle that left its cell in the last integration (or was added since): where it
// sits in cell order, and the cell it goes to.
struct Move {
  std::uint32_t key;   // new cell
  std::uint32_t id;    // world index
  std::uint32_t pos;   // position in cell order before the reorder
  std::uint32_t from;  // the cell it was in (the cell count for one added since)
};

bool move_before(const Move& a, const Move& b) {
  return a.key != b.key ? a.key < b.key : a.id < b.id;
}

// A run of particles that stay, moved from src to dst by the reorder.
struct Shift {
  std::uint32_t src, dst, len;
};

// Resizes v to n, growing its capacity to n exactly (not doubling): the reorder's lists
// are bounded by the fallback threshold, and count in the bytes a particle.
template <class T>
void resize_exact(std::vector<T>& v, std::size_t n) {
  if (v.capacity() < n) v.reserve(n);
  v.resize(n);
}

// Marks a listed particle's id while the reorder looks for insertion places.
constexpr std::uint32_t kListed = 0x80000000u;

class GridSolver final : public Solver {
 public:
  Backend backend() const override { return Backend::grid; }
  bool owns_state() const override { return true; }

  Status upload(const ParticleArrays& p, std::size_t first) override {
    if (p.size() >= kListed) {
      return invalid_input(fmt::format("grid backend: {} particles; at most {} are supported",
                                       p.size(), kListed - 1));
    }
    const std::size_t held = x_.size();
    if (first == 0 || stale_) {
      // Rebuilt from p (the world's arrays, current now) before the next substep.
      stale_ = true;
      return {};
    }
    if (first != held) {
      return Error{ErrorCode::internal, "grid backend: upload must append after the last particle"};
    }
    const bool forces = any_force(p, first);
    if (forces && !forces_) {
      ax_.assign(held, 0.0f);
      ay_.assign(held, 0.0f);
      forces_ = true;
    }
    if (x_.capacity() < p.size()) {  // grow by an eighth: appends come a few at a time
      const std::size_t cap = std::max(p.size(), x_.capacity() + x_.capacity() / 8);
      for (auto* v : {&x_, &y_, &px_, &py_, &r_}) v->reserve(cap);
      id_.reserve(cap);
      if (forces_) {
        ax_.reserve(cap);
        ay_.reserve(cap);
      }
    }
    for (std::size_t i = first; i < p.size(); ++i) {  // listed as moves by the next substep
      x_.push_back(p.x[i]);
      y_.push_back(p.y[i]);
      px_.push_back(p.px[i]);
      py_.push_back(p.py[i]);
      r_.push_back(p.r[i]);
      id_.push_back(static_cast<std::uint32_t>(i));
      if (forces_) {
        ax_.push_back(p.ax[i]);
        ay_.push_back(p.ay[i]);
      }
    }
    return {};
  }

  Status download(ParticleArrays& p) override {
    if (stale_) return {};  // p is the newer state
    const std::size_t n = x_.size();
    if (p.size() < n) return Error{ErrorCode::internal, "grid backend: host arrays too small"};
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t i = id_[k];
      p.x[i] = x_[k];
      p.y[i] = y_[k];
      p.px[i] = px_[k];
      p.py[i] = py_[k];
    }
    return {};
  }

  Status run_substeps(const WorldDef& def, const GridSpec& grid, int count, bool, StepStats& stats,
                      ThreadPool& pool, ParticleArrays& host) override {
    const SubstepParams sp = make_substep_params(def);
    for (int s = 0; s < count; ++s) {
      if (stale_ && host.size() == 0) {
        clear_state();
        return {};
      }
      if (x_.empty() && !stale_) return {};
      if (Status st = substep(def, sp, grid, pool, host, stats); !st) return st;
    }
    return {};
  }

  std::size_t heap_bytes() const override {
    std::size_t b = 0;
    for (const auto* v : {&x_, &y_, &px_, &py_, &r_, &ax_, &ay_, &tmp_})
      b += v->capacity() * sizeof(float);
    for (const auto* v : {&id_, &start_, &removed_, &removed_from_, &ins_, &col_base_, &col_ws_})
      b += v->capacity() * sizeof(std::uint32_t);
    b += moves_.capacity() * sizeof(Move) + shifts_.capacity() * sizeof(Shift);
    b += (listed_.capacity() + slice_.capacity()) * sizeof(std::size_t) + over_.capacity();
    return b;
  }

 private:
  void clear_state() {
    for (auto* v : {&x_, &y_, &px_, &py_, &r_, &ax_, &ay_}) v->clear();
    id_.clear();
    start_.clear();
    sorted_ = 0;
    forces_ = false;
    stale_ = false;
    have_spec_ = false;
  }

  Status substep(const WorldDef& def, const SubstepParams& sp, const GridSpec& grid,
                 ThreadPool& pool, ParticleArrays& host, StepStats& stats) {
    Stopwatch sw;
    const bool rebuild = stale_ || !have_spec_ || !same_grid(grid, spec_) || def.reference_kernels;
    if (rebuild) {
      // The reference: the world's arrays integrated in index order, then sorted afresh.
      if (Status s = download(host); !s) return s;
      integrate_all(host, sp, pool);
      stats.integrate_s += sw.seconds();
      sw.reset();
      build(host, grid, pool);
      ++stats.grid_sorts;
    } else {
      const bool too_many = integrate_and_list_moves(sp, pool);  // the cell order stays valid
      stats.integrate_s += sw.seconds();
      sw.reset();
      if (too_many) {
        if (Status s = download(host); !s) return s;
        build(host, grid, pool);
        ++stats.grid_sorts;
      } else {
        stats.grid_moved += reorder(pool);
      }
    }
    stats.broad_phase_s += sw.seconds();
    sw.reset();
    if (def.solver == SolverMode::jacobi && host.size() < x_.size()) {
      return Error{ErrorCode::internal, "grid backend: host arrays too small"};
    }
    resolve(def, grid, sp, pool, host);
    stats.resolve_s += sw.seconds();
    sw.reset();
    boundary_all(x_.size(), x_.data(), y_.data(), px_.data(), py_.data(), r_.data(), sp, pool);
    stats.boundary_s += sw.seconds();
    return {};
  }

  // ---- cell keys ---------------------------------------------------------------------
  void set_grid(const GridSpec& g) {
    if (!have_spec_ || !same_grid(g, spec_)) make_key_tables(g, col_base_, col_ws_);
    spec_ = g;
    have_spec_ = true;
  }
  KeyTables key_tables() const { return {col_base_.data(), col_ws_.data()}; }
  static constexpr std::size_t kKeyBlock = 1024;  // keys worked out at a time, on the stack

  // ---- the full sort (reference, and fallback) ----------------------------------------
  // A stable counting sort of the world's arrays by cell, then a gather. The key is worked
  // out twice rather than stored (4 bytes a particle less).
  void build(const ParticleArrays& p, const GridSpec& g, ThreadPool& pool) {
    const std::size_t n = p.size();
    set_grid(g);
    const std::uint32_t cells = g.cells();
    start_.assign(static_cast<std::size_t>(cells) + 1, 0);
    // fn(i, key of particle i) for every particle, the keys a block at a time.
    auto for_each_key = [&](auto&& fn) {
      std::uint32_t keys[kKeyBlock];
      const KeyTables t = key_tables();
      for (std::size_t b = 0; b < n; b += kKeyBlock) {
        const std::size_t len = std::min(kKeyBlock, n - b);
        cell_keys(g, t, p.x.data() + b, p.y.data() + b, len, keys);
        for (std::size_t j = 0; j < len; ++j) fn(b + j, keys[j]);
      }
    };
    for_each_key([&](std::size_t, std::uint32_t key) { ++start_[key + 1]; });
    for (std::uint32_t c = 0; c < cells; ++c) start_[c + 1] += start_[c];
    id_.resize(n);
    // start_[c] serves as cell c's write cursor, which leaves it at the cell's end;
    // shifting by one cell restores the begins.
    for_each_key([&](std::size_t i, std::uint32_t key) {
      id_[start_[key]++] = static_cast<std::uint32_t>(i);
    });
    std::copy_backward(start_.begin(), start_.end() - 2, start_.end() - 1);
    start_[0] = 0;
    forces_ = any_force(p, 0);
    for (auto* v : {&x_, &y_, &px_, &py_, &r_}) v->resize(n);
    ax_.resize(forces_ ? n : 0);
    ay_.resize(forces_ ? n : 0);
    pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
      for (std::size_t k = b; k < e; ++k) {
        const std::uint32_t i = id_[k];
        x_[k] = p.x[i];
        y_[k] = p.y[i];
        px_[k] = p.px[i];
        py_[k] = p.py[i];
        r_[k] = p.r[i];
        if (forces_) {
          ax_[k] = p.ax[i];
          ay_[k] = p.ay[i];
        }
      }
    });
    sorted_ = n;
    stale_ = false;
  }

  // ---- the fast path: integrate, list the particles that changed cell, reorder ----------
  // Returns true when more than one particle in 16 must move: a full sort then, which
  // needs no lists (the reorder's lists take about 72 bytes a listed particle, 80 with user
  // forces, so this bounds them at 4.5-5 bytes a particle).
  bool integrate_and_list_moves(const SubstepParams& sp, ThreadPool& pool) {
    const std::size_t n = x_.size();
    const auto parts = static_cast<std::size_t>(pool.size());
    // Each part lists into its own slice of moves_: part [b, e) holds at most (e-b)/16 + 16
    // and starts at b/16 + 16 c, so the slices never overlap.
    const std::size_t cap = n / 16 + 16 * (parts + 1);
    if (moves_.size() < cap) resize_exact(moves_, cap);
    listed_.assign(parts, 0);
    slice_.assign(parts, 0);
    over_.assign(parts, 0);
    pool.parallel_for(n, 1024, [&](std::size_t b, std::size_t e, std::size_t c) {
      slice_[c] = b / 16 + 16 * c;
      over_[c] = list_moves(sp, b, e, moves_.data() + slice_[c], listed_[c]) ? 0 : 1;
    });
    for (char o : over_)
      if (o) return true;
    // The slices one after another, in position order.
    listed_count_ = 0;
    for (std::size_t c = 0; c < parts; ++c) {
      if (listed_[c] == 0) continue;
      std::memmove(moves_.data() + listed_count_, moves_.data() + slice_[c], listed_[c] * sizeof(Move));
      listed_count_ += listed_[c];
    }
    return false;
  }

  // Sorted particles [b, e): integrated, and those whose cell changed listed in mv (false
  // when there are too many, more than one in 16).
  bool list_moves(const SubstepParams& sp, std::size_t b, std::size_t e, Move* mv,
                  std::size_t& count) {
    count = 0;
    const std::size_t limit = (e - b) / 16 + 16;
    float *x = x_.data(), *y = y_.data(), *px = px_.data(), *py = py_.data();
    const float* ax = forces_ ? ax_.data() : nullptr;
    const float* ay = forces_ ? ay_.data() : nullptr;
    const std::uint32_t* st = start_.data();
    const std::uint32_t* ids = id_.data();
    const KeyTables tables = key_tables();
    const GridSpec g = spec_;
    const std::size_t sorted = sorted_;
    // The cell holding sorted position b: the last one that starts at or before it.
    std::uint32_t cell = 0;
    if (b < sorted) {
      cell = static_cast<std::uint32_t>(
          std::upper_bound(start_.begin(), start_.end(), static_cast<std::uint32_t>(b)) -
          start_.begin() - 1);
    }
    std::uint32_t next = cell + 1;  // the first cell whose start is not yet counted
    bool fits = true;
    // A block at a time: integrate it, work out its particles' cells (keys) and the cell
    // each sits in (from the cell starts inside the block: no branch per particle on how
    // many cells are empty), then compare.
    constexpr std::size_t kBlock = kKeyBlock;
    std::uint32_t keys[kBlock];
    std::uint32_t owner[kBlock];  // the last cell that starts at each position, else 0
    const auto no_cell = static_cast<std::uint32_t>(start_.size() - 1);
    for (std::size_t b0 = b; b0 < e; b0 += kBlock) {
      const std::size_t e0 = std::min(e, b0 + kBlock);
      const std::size_t len = e0 - b0;
      integrate_range(sp, b0, e0, x, y, px, py, ax, ay);
      cell_keys(g, tables, x + b0, y + b0, len, keys);
      const std::size_t in_order = b0 < sorted ? std::min(e0, sorted) - b0 : 0;
      if (in_order > 0) {
        // Stores only (empty cells share a start: the last one written is the cell there),
        // then a running maximum: the cell of position k is the last that starts at or
        // before it.
        std::fill(owner, owner + in_order, 0u);
        const std::size_t end = b0 + in_order;
        // Of a run of cells with one start (empty ones, then the cell there), only the last
        // writes what counts: found by a search, so empty cells cost O(log) a run.
        while (st[next] < end) {
          const std::uint32_t after = first_start_above(st, next + 1, no_cell + 1, st[next]);
          owner[st[next] - b0] = after - 1;
          next = after;
        }
      }
      for (std::size_t j = 0; j < len; ++j) {
        std::uint32_t from = no_cell;
        if (j < in_order) {
          cell = std::max(cell, owner[j]);
          if (keys[j] == cell) continue;
          from = cell;
        }
        if (count == limit) {
          fits = false;
          continue;
        }
        mv[count++] = Move{keys[j], ids[b0 + j], static_cast<std::uint32_t>(b0 + j), from};
      }
    }
    return fits;
  }

  // Takes the listed particles out of the cell order and puts them back at their new
  // cells' places, by (cell, world index). Only the runs of staying particles whose place
  // changes are moved: between a particle's old and new place, for one that moved to a
  // nearby cell.
  // Returns how many were moved.
  std::size_t reorder(ThreadPool& pool) {
    const std::size_t m = listed_count_;
    const std::size_t n = x_.size();
    if (m == 0) {
      sorted_ = n;
      return 0;
    }
    // Old positions, ascending (the lists come in position order); mark them in id_.
    resize_exact(removed_, m);
    resize_exact(removed_from_, m);
    for (std::size_t t = 0; t < m; ++t) {
      removed_[t] = moves_[t].pos;
      removed_from_[t] = moves_[t].from;
      id_[moves_[t].pos] |= kListed;
    }
    // In (new cell, world index) order. They come in their old order, and most new cells
    // are next to the old ones, so each passes only the few listed particles in between
    // (a strip's worth for one that crossed into the next strip).
    sort_nearly_sorted(moves_.data(), m, move_before);
    // Where each one goes among the particles that stay (their order, with the listed
    // ones left out): after the staying particles of earlier cells and those of its own
    // cell with a smaller world index. The listed particles before a cell's old start are
    // those from earlier cells (removed_from_ ascending, like the keys: one merge).
    resize_exact(ins_, m);
    for (std::size_t t = 0, r = 0; t < m; ++t) {
      const std::uint32_t key = moves_[t].key;
      while (r < m && removed_from_[r] < key) ++r;
      const std::uint32_t s0 = start_[key];
      const std::uint32_t s1 = start_[key + 1];
      auto at = static_cast<std::uint32_t>(s0 - r);
      for (std::uint32_t j = s0; j < s1; ++j) at += id_[j] < moves_[t].id;  // listed: >= kListed
      ins_[t] = at;
    }
    // Runs of staying particles with the same displacement. A staying particle with index
    // c among them is at c + (listed particles before it) and goes to c + (insertions at
    // or before c).
    shifts_.clear();
    if (shifts_.capacity() < 2 * m + 1) shifts_.reserve(2 * m + 1);  // one a listed particle's either side
    const std::size_t kept = n - m;
    std::size_t r = 0, t = 0;
    for (std::size_t c = 0; c < kept;) {
      while (r < m && removed_[r] - r <= c) ++r;
      while (t < m && ins_[t] <= c) ++t;
      std::size_t next = kept;
      if (r < m) next = std::min<std::size_t>(next, removed_[r] - r);
      if (t < m) next = std::min<std::size_t>(next, ins_[t]);
      if (r != t) {
        shifts_.push_back(Shift{static_cast<std::uint32_t>(c + r), static_cast<std::uint32_t>(c + t),
                                static_cast<std::uint32_t>(next - c)});
      }
      c = next;
    }
    // Each array on its own: the listed values saved, runs moving right from the right
    // end, runs moving left from the left end (neither overwrites a run not yet moved;
    // places are a permutation), then the listed values at their new places. All arrays at
    // once, and the cell starts beside them (which need neither).
    std::vector<float>* floats[] = {&x_, &y_, &px_, &py_, &r_, &ax_, &ay_};
    const std::size_t n_floats = forces_ ? 7 : 5;
    resize_exact(tmp_, m * n_floats);
    pool.run_chunks(n_floats + 2, [&](std::size_t c) {
      if (c == n_floats) {
        move_runs(id_.data());
        for (std::size_t u = 0; u < m; ++u) id_[ins_[u] + u] = moves_[u].id;
      } else if (c == n_floats + 1) {
        update_starts(m);
      } else {
        float* d = floats[c]->data();
        float* saved = tmp_.data() + m * c;
        for (std::size_t u = 0; u < m; ++u) saved[u] = d[moves_[u].pos];
        move_runs(d);
        for (std::size_t u = 0; u < m; ++u) d[ins_[u] + u] = saved[u];
      }
    });
    sorted_ = n;
    return m;
  }

  // The reorder's m listed particles (removed_from_ ascending, moves_ in key order) taken
  // out of and put back into the cell starts.
  void update_starts(std::size_t m) {
    // New cell starts: start[c] - (listed particles that were in cells before c) +
    // (listed particles going to cells before c). The difference changes only at the
    // listed particles' old and new cells, and is zero over most of the grid, which is
    // skipped.
    const auto cells = static_cast<std::uint32_t>(start_.size() - 1);
    std::uint32_t* st = start_.data();
    std::size_t rr = 0, tt = 0;
    std::int64_t delta = 0;
    std::uint32_t c = 0;
    while (c <= cells) {
      // Next cell where delta changes: one past a listed particle's old or new cell.
      std::uint64_t e = std::uint64_t{cells} + 1;
      if (rr < m) e = std::min<std::uint64_t>(e, std::uint64_t{removed_from_[rr]} + 1);
      if (tt < m) e = std::min<std::uint64_t>(e, std::uint64_t{moves_[tt].key} + 1);
      if (delta != 0) {
        const auto add = static_cast<std::uint32_t>(delta);  // modulo 2^32: the same sums
        for (std::uint32_t q = c; q < e; ++q) st[q] += add;
      }
      if (e > cells) break;
      c = static_cast<std::uint32_t>(e);
      while (rr < m && removed_from_[rr] + 1 == c) --delta, ++rr;
      while (tt < m && moves_[tt].key + 1 == c) ++delta, ++tt;
    }
  }

  // Each run by memmove, short ones too: glibc's beats a plain loop on runs of a few
  // particles that overlap their destination by a place or two (about 2x in a probe of the
  // lattice's runs, 26 particles long on average).
  template <class T>
  void move_runs(T* d) const {
    for (auto it = shifts_.rbegin(); it != shifts_.rend(); ++it)
      if (it->dst > it->src) std::memmove(d + it->dst, d + it->src, it->len * sizeof(T));
    for (const Shift& s : shifts_)
      if (s.dst < s.src) std::memmove(d + s.dst, d + s.src, s.len * sizeof(T));
  }

  // ---- the passes ------------------------------------------------------------------------
  // Jacobi reads one pair of position arrays and writes another: the second pair is the
  // world's x and y (its copy of the state, stale while the solver holds it, and rewritten
  // by download() before anyone reads it), so that Jacobi needs no arrays of its own (8
  // bytes a particle, which took it past 64).
  void resolve(const WorldDef& def, const GridSpec& g, const SubstepParams& sp, ThreadPool& pool,
               ParticleArrays& host) {
    const std::size_t n = x_.size();
    float* in_x = x_.data();
    float* in_y = y_.data();
    float* out_x = host.x.data();
    float* out_y = host.y.data();
    for (int it = 0; it < def.iterations; ++it) {
      if (def.solver == SolverMode::gauss_seidel) {
        gauss_seidel_pass(g, def.response, sp, def.reference_kernels, pool);
        // The walls between passes too (the boundary comes after the last), so that the
        // next pass starts from particles inside and pushes against the walls.
        if (it + 1 < def.iterations) {
          pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
            contain_range(sp, b, e, x_.data(), y_.data(), r_.data());
          });
        }
      } else {
        if (!def.reference_kernels && jacobi_simd_available()) {
          jacobi_pass_simd(g, def.response, in_x, in_y, out_x, out_y, pool);
        } else {
          jacobi_pass(g, def.response, in_x, in_y, out_x, out_y, pool);
        }
        std::swap(in_x, out_x);
        std::swap(in_y, out_y);
      }
    }
    if (in_x != x_.data()) {  // an odd number of Jacobi passes: the state ends in the world's
      std::memcpy(x_.data(), in_x, n * sizeof(float));
      std::memcpy(y_.data(), in_y, n * sizeof(float));
    }
  }

  // Gauss-Seidel (grid_gs.hpp).
  static constexpr int kColours = 4;
  void gauss_seidel_pass(const GridSpec& g, float response, const SubstepParams& sp,
                         bool reference, ThreadPool& pool) {
    const GsView v{x_.data(), y_.data(), r_.data(), id_.data(), start_.data(), response, sp};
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

  // Jacobi. Range of particles in cells [c0, c1] of row cy, split where the cells change
  // strip.
  template <class F>
  void for_row_segments(const GridSpec& g, int c0, int c1, int cy, F&& fn) const {
    while (c0 <= c1) {
      const int s = g.strip_of(c0);
      const int last = std::min(c1, g.strip_col0(s + 1) - 1);
      fn(start_[g.cell_id(c0, cy)], start_[g.cell_id(last, cy) + 1]);
      c0 = last + 1;
    }
  }

  // The scalar reference: each particle against its cell's 3x3 neighbourhood, strip by
  // strip, cell by cell.
  void jacobi_pass(const GridSpec& g, float response, const float* x, const float* y,
                   float* out_x, float* out_y, ThreadPool& pool) const {
    pool.run_chunks(static_cast<std::size_t>(g.strips), [&](std::size_t strip) {
      const int s = static_cast<int>(strip);
      const StripEdges e(g, s);
      for (int cy = 0; cy < g.rows; ++cy) {
        for (int lx = 0; lx < e.ws; ++lx) {
          const int cx = g.strip_col0(s) + lx;
          const std::uint32_t id = e.cell(lx, cy);
          for (std::uint32_t a = start_[id]; a < start_[id + 1]; ++a) {
            const std::uint32_t ia = id_[a];
            const float ax = x[a];
            const float ay = y[a];
            const float ar = r_[a];
            float cxs = 0.0f;
            float cys = 0.0f;
            for (int yy = std::max(cy - 1, 0); yy <= std::min(cy + 1, g.rows - 1); ++yy) {
              for_row_segments(g, std::max(cx - 1, 0), std::min(cx + 1, g.cols - 1), yy,
                               [&](std::uint32_t b0, std::uint32_t b1) {
                                 for (std::uint32_t b = b0; b < b1; ++b) {
                                   if (b == a) continue;
                                   float px, py;
                                   contact_push_a(ax, ay, ar, x[b], y[b], r_[b], response,
                                                  ia < id_[b], px, py);
                                   cxs += px;
                                   cys += py;
                                 }
                               });
            }
            out_x[a] = ax + cxs;
            out_y[a] = ay + cys;
          }
        }
      }
    });
  }

  // The vector pass: one block per row of a strip. Its candidates are the strip's three
  // rows around it (contiguous in strip-major order) and the three edge cells on each side
  // in the neighbouring strips, a superset of every particle's 3x3 cells.
  void jacobi_pass_simd(const GridSpec& g, float response, const float* x, const float* y,
                        float* out_x, float* out_y, ThreadPool& pool) const {
    const JacobiView view{x, y, r_.data(), id_.data(), out_x, out_y, response};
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
  }

  // The particles in cell order: world index id_[k]. [0, sorted_) are sorted by (cell,
  // world index) with cell starts start_ for spec_; [sorted_, size) were added since.
  std::vector<float> x_, y_, px_, py_, r_;
  std::vector<float> ax_, ay_;  // user forces, only while some particle has one (forces_)
  std::vector<std::uint32_t> id_, start_;
  std::size_t sorted_ = 0;
  bool forces_ = false;
  bool stale_ = false;  // the world's arrays hold the state (after upload from 0)
  GridSpec spec_{};
  bool have_spec_ = false;
  std::vector<std::uint32_t> col_base_, col_ws_;  // key tables of spec_
  // The reorder's lists (kept between substeps for their capacity).
  std::vector<std::size_t> listed_, slice_;  // per part: how many it listed, where
  std::vector<char> over_;                    // per part: it had more than it may list
  std::size_t listed_count_ = 0;
  std::vector<Move> moves_;
  std::vector<std::uint32_t> removed_, removed_from_, ins_;
  std::vector<Shift> shifts_;
  std::vector<float> tmp_;
};

}  // namespace

std::unique_ptr<Solver> make_grid_solver() { return std::make_unique<GridSolver>(); }

}  // namespace spatia::particles
