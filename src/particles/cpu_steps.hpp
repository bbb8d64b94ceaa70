// cpu_steps.hpp — the per-particle parts of a substep (step_math.hpp) as parallel loops
// over arrays, for the CPU backends: World's loops for the naive backend, and the grid
// solver's, which keeps its own arrays. Each loop is here twice: the reference (*_ref,
// inline, vectorised by the compiler for the build's baseline ISA, SSE2 on x86-64) and the
// same loop compiled for AVX-512 (cpu_steps.cpp), taken where the CPU has it. The
// per-particle operations are the same IEEE operations in the same order (no contraction
// into FMA: the library builds with -ffp-contract=off), so both give the same bits.
#pragma once

#include <cstddef>

#include "spatia/core/thread_pool.hpp"
#include "step_math.hpp"

namespace spatia::particles {

/// integrate_one for particles [b, e); ax/ay may be null (no user forces). The arrays
/// must not overlap; the parameters are taken by value so that stores through the arrays
/// cannot alias them (the loop vectorises).
[[gnu::always_inline]] inline void integrate_range_ref(const SubstepParams s, std::size_t b,
                                                       std::size_t e, float* __restrict x,
                                                       float* __restrict y, float* __restrict px,
                                                       float* __restrict py,
                                                       const float* __restrict ax,
                                                       const float* __restrict ay) {
  if (ax != nullptr) {
    for (std::size_t i = b; i < e; ++i) integrate_one(s, x[i], y[i], px[i], py[i], ax[i], ay[i]);
  } else {
    for (std::size_t i = b; i < e; ++i) integrate_one(s, x[i], y[i], px[i], py[i], 0.0f, 0.0f);
  }
}

/// boundary_one for particles [b, e), on arrays that do not overlap.
[[gnu::always_inline]] inline void boundary_range_ref(const SubstepParams s, std::size_t b,
                                                      std::size_t e, float* __restrict x,
                                                      float* __restrict y, float* __restrict px,
                                                      float* __restrict py,
                                                      const float* __restrict r) {
  // One loop per container, so that neither keeps the container test as a branch.
  if (s.circle) {
    for (std::size_t i = b; i < e; ++i) boundary_one(s, x[i], y[i], px[i], py[i], r[i]);
  } else {
    for (std::size_t i = b; i < e; ++i) boundary_one(s, x[i], y[i], px[i], py[i], r[i]);
  }
}

/// contain_one for particles [b, e), on arrays that do not overlap.
[[gnu::always_inline]] inline void contain_range_ref(const SubstepParams s, std::size_t b,
                                                     std::size_t e, float* __restrict x,
                                                     float* __restrict y,
                                                     const float* __restrict r) {
  for (std::size_t i = b; i < e; ++i) contain_one(s, x[i], y[i], r[i]);
}

/// The loops above, by AVX-512 where this CPU has it (F and VL) unless s.reference_loops
/// (WorldDef::reference_kernels) asks for the references.
void integrate_range(const SubstepParams& s, std::size_t b, std::size_t e, float* x, float* y,
                     float* px, float* py, const float* ax, const float* ay);
void boundary_range(const SubstepParams& s, std::size_t b, std::size_t e, float* x, float* y,
                    float* px, float* py, const float* r);
void contain_range(const SubstepParams& s, std::size_t b, std::size_t e, float* x, float* y,
                   const float* r);
/// Whether the three above take their AVX-512 versions on this CPU.
bool step_loops_simd_available();

/// integrate_range over [0, n) in parallel index ranges.
inline void integrate_all(std::size_t n, float* x, float* y, float* px, float* py, const float* ax,
                          const float* ay, const SubstepParams& sp, ThreadPool& pool) {
  pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
    integrate_range(sp, b, e, x, y, px, py, ax, ay);
  });
}

/// boundary_range over [0, n) in parallel index ranges.
inline void boundary_all(std::size_t n, float* x, float* y, float* px, float* py, const float* r,
                         const SubstepParams& sp, ThreadPool& pool) {
  pool.parallel_for(n, 8192, [&](std::size_t b, std::size_t e, std::size_t) {
    boundary_range(sp, b, e, x, y, px, py, r);
  });
}

inline void integrate_all(ParticleArrays& p, const SubstepParams& sp, ThreadPool& pool) {
  integrate_all(p.size(), p.x.data(), p.y.data(), p.px.data(), p.py.data(), p.ax.data(),
                p.ay.data(), sp, pool);
}

inline void boundary_all(ParticleArrays& p, const SubstepParams& sp, ThreadPool& pool) {
  boundary_all(p.size(), p.x.data(), p.y.data(), p.px.data(), p.py.data(), p.r.data(), sp, pool);
}

}  // namespace spatia::particles
