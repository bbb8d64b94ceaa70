// grid_keys.cpp — cell ids 16 at a time (see grid_keys.hpp). The same float operations as
// GridSpec::col_of / row_of (a subtraction and a product, no FMA), the same clamps (NaN and
// anything below the grid to 0, anything at or past its end to the last cell), and the
// tables read by gathers.
#include "grid_keys.hpp"

#include "avx512.hpp"

namespace spatia::particles {

#if defined(__x86_64__)

#define SPATIA_AVX512 __attribute__((target("avx512f")))

namespace {

// GridSpec::clamp_cell, lane by lane, for cells per unit f (n cells).
SPATIA_AVX512 inline __m512i clamp_cells(__m512 f, __m512 nf, __m512i last) {
  const __mmask16 ge0 = _mm512_cmp_ps_mask(f, _mm512_setzero_ps(), _CMP_GE_OQ);  // false: NaN
  const __mmask16 inside = _mm512_mask_cmp_ps_mask(ge0, f, nf, _CMP_LT_OQ);
  // Lanes outside [0, n) convert to anything; the selects below replace them. Inside, the
  // truncation of f < n is at most n - 1.
  const __m512i c = _mm512_cvttps_epi32(f);
  const __m512i hi = _mm512_mask_mov_epi32(last, inside, c);
  return _mm512_maskz_mov_epi32(ge0, hi);
}

SPATIA_AVX512 void keys_avx512(const GridSpec& g, const KeyTables& t, const float* x,
                               const float* y, std::size_t n, std::uint32_t* keys) {
  const __m512 lox = _mm512_set1_ps(g.bounds.lo.x);
  const __m512 loy = _mm512_set1_ps(g.bounds.lo.y);
  const __m512 iw = _mm512_set1_ps(g.inv_w);
  const __m512 ih = _mm512_set1_ps(g.inv_h);
  const __m512 colsf = _mm512_set1_ps(static_cast<float>(g.cols));
  const __m512 rowsf = _mm512_set1_ps(static_cast<float>(g.rows));
  const __m512i last_col = _mm512_set1_epi32(g.cols - 1);
  const __m512i last_row = _mm512_set1_epi32(g.rows - 1);
  for (std::size_t i = 0; i < n; i += 16) {
    const std::size_t left = n - i;
    const auto m = left >= 16 ? static_cast<__mmask16>(0xFFFF)
                              : static_cast<__mmask16>((1u << left) - 1u);
    const __m512 px = _mm512_maskz_loadu_ps(m, x + i);
    const __m512 py = _mm512_maskz_loadu_ps(m, y + i);
    const __m512i cx = clamp_cells(_mm512_mul_ps(_mm512_sub_ps(px, lox), iw), colsf, last_col);
    const __m512i cy = clamp_cells(_mm512_mul_ps(_mm512_sub_ps(py, loy), ih), rowsf, last_row);
    const __m512i base = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m, cx, t.base, 4);
    const __m512i width = _mm512_mask_i32gather_epi32(_mm512_setzero_si512(), m, cx, t.width, 4);
    _mm512_mask_storeu_epi32(keys + i, m, _mm512_add_epi32(base, _mm512_mullo_epi32(cy, width)));
  }
}

}  // namespace

bool cell_keys_simd_available() {
  static const bool ok = __builtin_cpu_supports("avx512f");
  return ok;
}

#else

bool cell_keys_simd_available() { return false; }

#endif

void cell_keys(const GridSpec& g, const KeyTables& t, const float* x, const float* y,
               std::size_t n, std::uint32_t* keys) {
#if defined(__x86_64__)
  if (cell_keys_simd_available()) {
    keys_avx512(g, t, x, y, n, keys);
    return;
  }
#endif
  for (std::size_t i = 0; i < n; ++i) keys[i] = cell_key(g, t, x[i], y[i]);
}

}  // namespace spatia::particles
