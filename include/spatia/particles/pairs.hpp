// spatia/particles/pairs.hpp — the broad-phase pair query, a contract other tools rely on.
//
// Given circles (x, y, r), returns every pair (i, j), i < j, of zero-based indices whose
// centre distance is strictly less than r_i + r_j, i.e. dx² + dy² < (r_i + r_j)² evaluated
// in double precision, sorted by i then j. Every backend returns exactly the same set.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "spatia/core/error.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/particles/backend.hpp"

namespace spatia::particles {

struct Circles {
  std::vector<double> x, y, r;
  std::size_t size() const { return x.size(); }
};

struct Pair {
  std::uint32_t i = 0;
  std::uint32_t j = 0;
  friend bool operator==(const Pair&, const Pair&) = default;
};

/// Checks sizes agree, values are finite and radii > 0; the error names the first bad row.
Status validate(const Circles& c);

/// All overlapping pairs, sorted. `pool` parallelises the grid backend; the result does not
/// depend on its size. Fails on invalid circles or a backend that is not built here.
Result<std::vector<Pair>> find_pairs(const Circles& c, Backend backend, ThreadPool& pool);

}  // namespace spatia::particles
