// cpu_steps.cpp — the per-particle loops of cpu_steps.hpp compiled for AVX-512 (the
// references inlined into functions built for it, so the compiler vectorises the same
// operations 16 lanes wide), and the choice between them and the references.
#include "cpu_steps.hpp"

#if defined(__x86_64__)
#include "avx512.hpp"
// 512-bit vectors preferred (GCC would otherwise pick 256 for these loops).
#if defined(__clang__)
#define SPATIA_AVX512_LOOP __attribute__((target("avx512f,avx512vl"), min_vector_width(512)))
#else
#define SPATIA_AVX512_LOOP __attribute__((target("avx512f,avx512vl,prefer-vector-width=512")))
#endif
#endif

namespace spatia::particles {

#if defined(__x86_64__)
namespace {

SPATIA_AVX512_LOOP void integrate_avx512(const SubstepParams s, std::size_t b, std::size_t e,
                                         float* __restrict x, float* __restrict y,
                                         float* __restrict px, float* __restrict py,
                                         const float* __restrict ax, const float* __restrict ay) {
  integrate_range_ref(s, b, e, x, y, px, py, ax, ay);
}

SPATIA_AVX512_LOOP void boundary_avx512(const SubstepParams s, std::size_t b, std::size_t e,
                                        float* __restrict x, float* __restrict y,
                                        float* __restrict px, float* __restrict py,
                                        const float* __restrict r) {
  boundary_range_ref(s, b, e, x, y, px, py, r);
}

SPATIA_AVX512_LOOP void contain_avx512(const SubstepParams s, std::size_t b, std::size_t e,
                                       float* __restrict x, float* __restrict y,
                                       const float* __restrict r) {
  contain_range_ref(s, b, e, x, y, r);
}

}  // namespace
#endif

bool step_loops_simd_available() {
#if defined(__x86_64__)
  static const bool yes = avx512::available(false);
  return yes;
#else
  return false;
#endif
}

void integrate_range(const SubstepParams& s, std::size_t b, std::size_t e, float* x, float* y,
                     float* px, float* py, const float* ax, const float* ay) {
#if defined(__x86_64__)
  if (!s.reference_loops && step_loops_simd_available()) {
    return integrate_avx512(s, b, e, x, y, px, py, ax, ay);
  }
#endif
  integrate_range_ref(s, b, e, x, y, px, py, ax, ay);
}

void boundary_range(const SubstepParams& s, std::size_t b, std::size_t e, float* x, float* y,
                    float* px, float* py, const float* r) {
#if defined(__x86_64__)
  if (!s.reference_loops && step_loops_simd_available()) {
    return boundary_avx512(s, b, e, x, y, px, py, r);
  }
#endif
  boundary_range_ref(s, b, e, x, y, px, py, r);
}

void contain_range(const SubstepParams& s, std::size_t b, std::size_t e, float* x, float* y,
                   const float* r) {
#if defined(__x86_64__)
  if (!s.reference_loops && step_loops_simd_available()) return contain_avx512(s, b, e, x, y, r);
#endif
  contain_range_ref(s, b, e, x, y, r);
}

}  // namespace spatia::particles
