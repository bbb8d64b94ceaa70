// spatia/particles/stats.hpp — measurements of a particle state for tests and benchmarks.
#pragma once

#include <cstddef>

#include "spatia/core/thread_pool.hpp"
#include "spatia/particles/world.hpp"

namespace spatia::particles {

struct OverlapStats {
  std::size_t contacts = 0;        // pairs with distance < r_i + r_j
  double mean_pen_over_d = 0.0;    // mean of (r_i + r_j - dist) / (r_i + r_j) over contacts
  double max_pen_over_d = 0.0;     // its maximum
};

/// Overlap over all contacts of the world's current state (uses the grid pair query).
OverlapStats overlap_stats(const World& world, ThreadPool& pool);

struct StateStats {
  std::size_t non_finite = 0;      // particles with a NaN/inf coordinate
  std::size_t outside = 0;         // particles not inside the container (1e-5 tolerance)
  double max_speed = 0.0;          // world units / s, from the last substep's displacement
  double kinetic_energy = 0.0;     // sum of r² |v|² / 2 (mass ∝ area)
  double mean_height = 0.0;        // mean y
  double max_height = 0.0;         // max y + r
};

StateStats state_stats(const World& world);

/// FNV-1a hash of the bit patterns of every position array, for determinism checks.
std::uint64_t state_hash(const World& world);

}  // namespace spatia::particles
