// grid_jacobi.hpp — the vectorised Jacobi contact kernel of the grid backend.
//
// The grid solver hands it a block of particles (one row of one strip, contiguous in cell
// order) and the spans of sorted particles that hold every possible contact of the block
// (the strip's rows below, at and above it, and the edge cells of the neighbouring
// strips). Each particle of the block sums its pushes from all of them at the positions
// the pass started with and writes only its own output, as the scalar reference in
// grid.cpp does; the sums differ from the reference's only in their order (rounding).
#pragma once

#include <cstdint>

namespace spatia::particles {

struct SortedSpan {
  std::uint32_t begin = 0;
  std::uint32_t end = 0;
};

struct JacobiView {
  const float* x = nullptr;  // positions and radii in cell order, read only during a pass
  const float* y = nullptr;
  const float* r = nullptr;
  const std::uint32_t* id = nullptr;  // world index of each sorted particle (tie-break)
  float* out_x = nullptr;             // new positions, written for the block only
  float* out_y = nullptr;
  float response = 1.0f;
};

/// Whether this CPU runs jacobi_block_avx512 (AVX-512 F/DQ/VL).
bool jacobi_simd_available();

/// Resolves sorted particles [a0, a1) against every particle of spans[0..count) (which
/// contain the block itself; a particle is never paired with itself). AVX-512 only:
/// call it when jacobi_simd_available().
void jacobi_block_avx512(const JacobiView& v, std::uint32_t a0, std::uint32_t a1,
                         const SortedSpan* spans, int count);

}  // namespace spatia::particles
