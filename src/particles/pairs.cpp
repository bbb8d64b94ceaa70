// pairs.cpp — the overlap pair query, naive and grid, in double precision.
//
// Every backend (these two and the GPU ones in gpu/pairs.cu) evaluates the same predicate,
// dx² + dy² < (r_i + r_j)², on the same doubles, so they return the same set; only the
// candidates differ. The grid layout is in pair_grid.hpp.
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

std::vector<Pair> pairs_grid(const Circles& c, ThreadPool& pool) {
  const std::size_t n = c.size();
  const PairGrid g = PairGrid::make(c);
  const int cols = g.cols;
  const int rows = g.rows;
  const std::size_t cells = static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows);
  std::vector<std::uint32_t> key(n), start(cells + 1, 0), order(n);
  for (std::size_t i = 0; i < n; ++i) {
    key[i] = g.key(c.x[i], c.y[i]);
    ++start[key[i] + 1];
  }
  for (std::size_t k = 0; k < cells; ++k) start[k + 1] += start[k];
  {
    std::vector<std::uint32_t> cur(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < n; ++i) order[cur[key[i]]++] = static_cast<std::uint32_t>(i);
  }
  const std::size_t chunks =
      std::min<std::size_t>(static_cast<std::size_t>(rows), static_cast<std::size_t>(pool.size()) * 8);
  std::vector<std::vector<Pair>> parts(chunks);
  pool.run_chunks(chunks, [&](std::size_t k) {
    const int y0 = static_cast<int>(static_cast<std::size_t>(rows) * k / chunks);
    const int y1 = static_cast<int>(static_cast<std::size_t>(rows) * (k + 1) / chunks);
    auto& out = parts[k];
    auto scan = [&](std::uint32_t ia, std::uint32_t b0, std::uint32_t b1) {
      for (std::uint32_t t = b0; t < b1; ++t)
        if (overlaps(c, ia, order[t])) out.push_back(make_pair(ia, order[t]));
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
  std::vector<Pair> all = concat(parts);
  std::sort(all.begin(), all.end(),
            [](const Pair& a, const Pair& b) { return a.i != b.i ? a.i < b.i : a.j < b.j; });
  return all;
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
