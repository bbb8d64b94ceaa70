// pairs.cpp — the overlap pair query, naive and grid, in double precision.
//
// Every backend (these two and the GPU ones in gpu/pairs.cu) evaluates the same predicate,
// dx² + dy² < (r_i + r_j)², on the same doubles, so they return the same set; only the
// candidates differ. The grid layout is in pair_grid.hpp; the CPU grid keeps one grid per
// size class where radii differ widely (see pairs_grid).
#include "spatia/particles/pairs.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "gpu.hpp"
#include "pair_grid.hpp"

namespace spatia::particles {

namespace {

inline bool overlaps(const Circles& c, std::size_t i, std::size_t j) {
  return circles_overlap(c.x[i], c.y[i], c.r[i], c.x[j], c.y[j], c.r[j]);
}

inline Pair make_pair(std::size_t a, std::size_t b) {
  return a < b ? Pair{static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b)}
               : Pair{static_cast<std::uint32_t>(b), static_cast<std::uint32_t>(a)};
}

std::vector<Pair> concat(std::vector<std::vector<Pair>>& parts) {
  std::size_t total = 0;
  for (const auto& p : parts) total += p.size();
  std::vector<Pair> out;
  out.reserve(total);
  for (auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

// The pairs of all parts in (i, j) order: a counting sort by i straight from the parts (no
// concatenated copy), then each i's few partners sorted by j. Linear in the pairs where a
// comparison sort of millions of them was a tenth of a large query's time.
std::vector<Pair> sort_by_i_then_j(const std::vector<std::vector<Pair>>& parts, std::size_t n) {
  std::vector<std::size_t> start(n + 1, 0);
  for (const auto& part : parts)
    for (const Pair& p : part) ++start[p.i + 1];
  for (std::size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  std::vector<Pair> out(start[n]);
  std::vector<std::size_t> at(start.begin(), start.end() - 1);
  for (const auto& part : parts)
    for (const Pair& p : part) out[at[p.i]++] = p;
  for (std::size_t i = 0; i < n; ++i) {
    auto b = out.begin() + static_cast<std::ptrdiff_t>(start[i]);
    auto e = out.begin() + static_cast<std::ptrdiff_t>(start[i + 1]);
    std::sort(b, e, [](const Pair& x, const Pair& y) { return x.j < y.j; });
  }
  return out;
}

std::vector<Pair> pairs_naive(const Circles& c, ThreadPool& pool) {
  const std::size_t n = c.size();
  const std::size_t chunks = std::min<std::size_t>(n, static_cast<std::size_t>(pool.size()) * 8);
  std::vector<std::vector<Pair>> parts(chunks);
  // Row i has n-1-i candidates: split by equal work, not equal rows.
  auto row_at = [&](std::size_t k) {
    const double f = static_cast<double>(k) / static_cast<double>(chunks);
    return static_cast<std::size_t>(static_cast<double>(n) * (1.0 - std::sqrt(1.0 - f)));
  };
  pool.run_chunks(chunks, [&](std::size_t k) {
    const std::size_t b = k == 0 ? 0 : row_at(k);
    const std::size_t e = k + 1 == chunks ? n : row_at(k + 1);
    for (std::size_t i = b; i < e; ++i)
      for (std::size_t j = i + 1; j < n; ++j)
        if (overlaps(c, i, j)) parts[k].push_back(make_pair(i, j));
  });
  return concat(parts);  // chunks are in row order, rows in j order: already sorted
}

// One radius class of circles in its own grid (cells a hair larger than the class's
// largest diameter): members sorted by cell, start[id] where cell id begins.
struct CellIndex {
  const Circles* all = nullptr;
  std::vector<std::uint32_t> members;  // indices into *all; empty: every circle
  Circles sub;                         // the members' circles (empty when all are members)
  PairGrid g;
  std::vector<std::uint32_t> start, order;  // order[t]: a member's position in members/sub
  double rmax = 0.0;

  const Circles& circles() const { return members.empty() ? *all : sub; }
  std::uint32_t original(std::uint32_t k) const { return members.empty() ? k : members[k]; }

  void build() {
    const Circles& c = circles();
    const std::size_t n = c.size();
    g = PairGrid::make(c);
    for (double r : c.r) rmax = std::max(rmax, r);
    std::vector<std::uint32_t> key(n);
    start.assign(g.cells() + 1, 0);
    order.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      key[i] = g.key(c.x[i], c.y[i]);
      ++start[key[i] + 1];
    }
    for (std::size_t k = 0; k < g.cells(); ++k) start[k + 1] += start[k];
    std::vector<std::uint32_t> cur(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) order[cur[key[i]]++] = static_cast<std::uint32_t>(i);
  }
};

// The pairs within one class: each member against the rest of its cell, the cell to the
// right and the three above (each pair once).
void pairs_within(const CellIndex& ix, ThreadPool& pool, std::vector<std::vector<Pair>>& parts) {
  const Circles& c = ix.circles();
  const int cols = ix.g.cols;
  const int rows = ix.g.rows;
  const std::vector<std::uint32_t>& start = ix.start;
  const std::vector<std::uint32_t>& order = ix.order;
  const std::size_t chunks =
      std::min<std::size_t>(static_cast<std::size_t>(rows), static_cast<std::size_t>(pool.size()) * 8);
  const std::size_t first = parts.size();
  parts.resize(first + chunks);
  pool.run_chunks(chunks, [&](std::size_t k) {
    const int y0 = static_cast<int>(static_cast<std::size_t>(rows) * k / chunks);
    const int y1 = static_cast<int>(static_cast<std::size_t>(rows) * (k + 1) / chunks);
    auto& out = parts[first + k];
    auto scan = [&](std::uint32_t ia, std::uint32_t b0, std::uint32_t b1) {
      for (std::uint32_t t = b0; t < b1; ++t)
        if (overlaps(c, ia, order[t])) out.push_back(make_pair(ix.original(ia), ix.original(order[t])));
    };
    for (int cy = y0; cy < y1; ++cy) {
      for (int cx = 0; cx < cols; ++cx) {
        const std::size_t id = static_cast<std::size_t>(cy) * cols + cx;
        for (std::uint32_t a = start[id]; a < start[id + 1]; ++a) {
          const std::uint32_t ia = order[a];
          // Half neighbourhood: rest of this cell + right cell (contiguous), three above.
          const std::size_t right = cx + 1 < cols ? id + 1 : id;
          scan(ia, a + 1, start[right + 1]);
          if (cy + 1 < rows) {
            const std::size_t above = id + static_cast<std::size_t>(cols);
            const std::size_t lo = cx > 0 ? above - 1 : above;
            const std::size_t hi = cx + 1 < cols ? above + 1 : above;
            scan(ia, start[lo], start[hi + 1]);
          }
        }
      }
    }
  });
}

// The pairs between each member of `big` and the members of `small` (a class of smaller
// radii): the cells of small's grid that a box of half-width r + small's largest radius
// around the big circle covers. Cell coordinates are monotonic in x and y, so every circle
// that can overlap lies in that range of cells.
void pairs_across(const CellIndex& big, const CellIndex& small, ThreadPool& pool,
                  std::vector<std::vector<Pair>>& parts) {
  const Circles& bc = big.circles();
  const Circles& sc = small.circles();
  const std::size_t n = bc.size();
  const std::size_t chunks = std::min<std::size_t>(n, static_cast<std::size_t>(pool.size()) * 8);
  const std::size_t first = parts.size();
  parts.resize(first + chunks);
  const PairGrid& g = small.g;
  pool.run_chunks(chunks, [&](std::size_t k) {
    auto& out = parts[first + k];
    for (std::size_t b = n * k / chunks; b < n * (k + 1) / chunks; ++b) {
      const double reach = bc.r[b] + small.rmax;
      const int x0 = g.coord(bc.x[b] - reach, g.lox, g.cols), x1 = g.coord(bc.x[b] + reach, g.lox, g.cols);
      const int y0 = g.coord(bc.y[b] - reach, g.loy, g.rows), y1 = g.coord(bc.y[b] + reach, g.loy, g.rows);
      const std::uint32_t ib = big.original(static_cast<std::uint32_t>(b));
      for (int cy = y0; cy <= y1; ++cy) {
        const std::size_t row = static_cast<std::size_t>(cy) * static_cast<std::size_t>(g.cols);
        for (std::uint32_t t = small.start[row + static_cast<std::size_t>(x0)];
             t < small.start[row + static_cast<std::size_t>(x1) + 1]; ++t) {
          const std::uint32_t s = small.order[t];
          if (circles_overlap(bc.x[b], bc.y[b], bc.r[b], sc.x[s], sc.y[s], sc.r[s]))
            out.push_back(make_pair(ib, small.original(s)));
        }
      }
    }
  });
}

// Circles of similar size share one grid; where radii differ by more than 4x, one grid per
// size class (pair_grid.hpp), and pairs across classes found from the larger circle's side.
std::vector<Pair> pairs_grid(const Circles& c, ThreadPool& pool) {
  const std::size_t n = c.size();
  const SizeClasses class_of = SizeClasses::of(c);
  std::vector<std::vector<Pair>> parts;
  if (class_of.one) {  // the common case: one class, no copies
    CellIndex ix;
    ix.all = &c;
    ix.build();
    pairs_within(ix, pool, parts);
  } else {
    std::vector<CellIndex> classes(kSizeClasses);
    for (std::size_t i = 0; i < n; ++i) {
      CellIndex& ix = classes[static_cast<std::size_t>(class_of(c.r[i]))];
      ix.members.push_back(static_cast<std::uint32_t>(i));
      ix.sub.x.push_back(c.x[i]);
      ix.sub.y.push_back(c.y[i]);
      ix.sub.r.push_back(c.r[i]);
    }
    std::erase_if(classes, [](const CellIndex& ix) { return ix.members.empty(); });
    for (CellIndex& ix : classes) {
      ix.all = &c;
      ix.build();
    }
    for (std::size_t a = 0; a < classes.size(); ++a) {
      pairs_within(classes[a], pool, parts);
      for (std::size_t b = a + 1; b < classes.size(); ++b) pairs_across(classes[a], classes[b], pool, parts);
    }
  }
  return sort_by_i_then_j(parts, n);
}

}  // namespace

Status validate(const Circles& c) {
  const std::size_t n = c.x.size();
  if (c.y.size() != n || c.r.size() != n) {
    return invalid_input(fmt::format("circles: x, y and r have different lengths ({}, {}, {})",
                                     n, c.y.size(), c.r.size()));
  }
  if (n > std::numeric_limits<std::uint32_t>::max() / 2) {
    return invalid_input(fmt::format("circles: {} is more than the 2^31 the query indexes", n));
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(c.x[i]) || !std::isfinite(c.y[i]) || !std::isfinite(c.r[i])) {
      return invalid_input(fmt::format("circle {}: x, y and r must be finite", i));
    }
    if (!(c.r[i] > 0.0)) {
      return invalid_input(fmt::format("circle {}: radius {} must be > 0", i, c.r[i]));
    }
  }
  return {};
}

Result<std::vector<Pair>> find_pairs(const Circles& c, Backend backend, ThreadPool& pool) {
  if (Status s = validate(c); !s) return s.error();
  if (c.size() == 0) return std::vector<Pair>{};
  switch (backend) {
    case Backend::naive:
      return pairs_naive(c, pool);
    case Backend::grid:
      return pairs_grid(c, pool);
    case Backend::naive_gpu:
    case Backend::grid_gpu:
      return gpu::find_pairs(c, backend);
    default:
      return Error{ErrorCode::unsupported,
                   fmt::format("backend '{}' has no pair query (use naive, grid, naive-gpu or "
                               "grid-gpu)",
                               backend_name(backend))};
  }
}

}  // namespace spatia::particles
