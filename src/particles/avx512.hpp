// avx512.hpp — what the grid backend's AVX-512 kernels (grid_jacobi.cpp, grid_gs_simd.cpp)
// share: the intrinsics, the CPU check, and addresses of masked-off lanes.
#pragma once

#if defined(__x86_64__)
#include <immintrin.h>

#include <cstddef>
#include <cstdint>

// GCC 12 reports the _mm*_undefined_*() placeholders inside its own intrinsic headers as
// "may be used uninitialized" once they are inlined; they are don't-care inputs.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace spatia::particles::avx512 {

/// Whether this CPU has AVX-512 F and VL (and DQ when asked).
inline bool available(bool with_dq) {
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
         (!with_dq || __builtin_cpu_supports("avx512dq"));
}

/// base + offset elements, as an address only: offset may reach before the array for
/// lanes that a mask leaves off, which AVX-512 masked loads and stores never touch.
template <class T>
T* shifted(T* base, std::ptrdiff_t offset) {
  return reinterpret_cast<T*>(reinterpret_cast<std::uintptr_t>(base) +
                              static_cast<std::uintptr_t>(offset *
                                                          static_cast<std::ptrdiff_t>(sizeof(T))));
}

}  // namespace spatia::particles::avx512

#endif
