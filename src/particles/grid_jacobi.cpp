// grid_jacobi.cpp — AVX-512 Jacobi contacts for the grid backend (see grid_jacobi.hpp).
//
// How it is fast
// --------------
// A block's candidate spans are short (a cell holds one or two particles), so looping over
// them one by one is mostly loop exits the branch predictor cannot learn. Instead the spans
// are packed once per block into 16-lane windows with masked loads (lane L of a span
// loaded from base - L, so a span lands at any lane offset without a shuffle), and each
// particle of the block is then tested against whole windows: one compare for 16
// candidates, the square root and division only for the lanes in contact, masked sums.
// Nothing is written to the arrays the windows are read from during a pass (Jacobi), so
// no load ever waits on a store. Coincident centres (d² = 0, not the particle itself) take
// the scalar rule of contact.hpp lane by lane; they are rare.
#include "grid_jacobi.hpp"

#include <cstddef>

#include "avx512.hpp"
#include "contact.hpp"

namespace spatia::particles {

#if defined(__x86_64__)

bool jacobi_simd_available() {
  static const bool ok = avx512::available(true);
  return ok;
}

#define SPATIA_AVX512 __attribute__((target("avx512f,avx512dq,avx512vl")))

namespace {

constexpr int kLanes = 16;
constexpr int kMaxWindows = 8;  // blocks with more candidates read the spans directly

using avx512::shifted;

struct Window {
  __m512 x, y, r;
  __m512i idx;  // sorted index of each lane
  __mmask16 valid;
};

struct Sums {
  __m512 x, y;
  float extra_x, extra_y;  // coincident centres, scalar
};

SPATIA_AVX512 inline void contact_lanes(const JacobiView& v, std::uint32_t a, float ax, float ay,
                                        float ar, const Window& w, Sums& s) {
  const __m512 dx = _mm512_sub_ps(_mm512_set1_ps(ax), w.x);
  const __m512 dy = _mm512_sub_ps(_mm512_set1_ps(ay), w.y);
  const __m512 d2 = _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy));
  const __m512 rr = _mm512_add_ps(_mm512_set1_ps(ar), w.r);
  const __mmask16 zero = _mm512_mask_cmp_ps_mask(w.valid, d2, _mm512_setzero_ps(), _CMP_EQ_OQ);
  const __mmask16 hit = static_cast<__mmask16>(
      _mm512_mask_cmp_ps_mask(w.valid, d2, _mm512_mul_ps(rr, rr), _CMP_LT_OQ) & ~zero);
  if (hit) {
    // The arithmetic of contact_push_a, lane by lane, with IEEE sqrt and division (no FMA):
    // every contact's push has the reference's bits; only the sums' order differs.
    const __m512 dist = _mm512_maskz_sqrt_ps(hit, d2);
    const __m512 br2 = _mm512_mul_ps(w.r, w.r);
    const __m512 m = _mm512_add_ps(_mm512_set1_ps(ar * ar), br2);
    const __m512 num = _mm512_mul_ps(_mm512_set1_ps(v.response), _mm512_sub_ps(rr, dist));
    const __m512 f = _mm512_mul_ps(_mm512_maskz_div_ps(hit, num, _mm512_mul_ps(dist, m)), br2);
    s.x = _mm512_mask_add_ps(s.x, hit, s.x, _mm512_mul_ps(dx, f));
    s.y = _mm512_mask_add_ps(s.y, hit, s.y, _mm512_mul_ps(dy, f));
  }
  const __mmask16 coincident = static_cast<__mmask16>(
      zero & _mm512_cmpneq_epi32_mask(w.idx, _mm512_set1_epi32(static_cast<int>(a))));
  if (coincident) [[unlikely]] {
    alignas(64) std::uint32_t lane_idx[kLanes];
    _mm512_store_si512(lane_idx, w.idx);
    for (int l = 0; l < kLanes; ++l) {
      if (!((coincident >> l) & 1)) continue;
      const std::uint32_t b = lane_idx[l];
      float px, py;
      contact_push_a(ax, ay, ar, v.x[b], v.y[b], v.r[b], v.response, v.id[a] < v.id[b], px, py);
      s.extra_x += px;
      s.extra_y += py;
    }
  }
}

// Both sums' lanes added up in a fixed order: x folded into the low half and y into the
// high half of one register, then quarters, pairs and neighbours.
SPATIA_AVX512 inline void finish(const JacobiView& v, std::uint32_t a, float ax, float ay,
                                 const Sums& s) {
  __m512 u = _mm512_add_ps(_mm512_shuffle_f32x4(s.x, s.y, _MM_SHUFFLE(1, 0, 1, 0)),
                           _mm512_shuffle_f32x4(s.x, s.y, _MM_SHUFFLE(3, 2, 3, 2)));
  u = _mm512_add_ps(u, _mm512_shuffle_f32x4(u, u, _MM_SHUFFLE(2, 3, 0, 1)));
  u = _mm512_add_ps(u, _mm512_permute_ps(u, 0x4E));
  u = _mm512_add_ps(u, _mm512_permute_ps(u, 0xB1));
  const float sum_x = _mm512_cvtss_f32(u);
  const float sum_y = _mm_cvtss_f32(_mm512_extractf32x4_ps(u, 2));
  v.out_x[a] = ax + (sum_x + s.extra_x);
  v.out_y[a] = ay + (sum_y + s.extra_y);
}

SPATIA_AVX512 inline __m512i lane_iota() {
  return _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
}

// Many candidates (dense cells, small particles among large ones): 16 at a time straight
// from the spans, per particle.
SPATIA_AVX512 void block_direct(const JacobiView& v, std::uint32_t a0, std::uint32_t a1,
                                const SortedSpan* spans, int count) {
  const __m512i iota = lane_iota();
  for (std::uint32_t a = a0; a < a1; ++a) {
    const float ax = v.x[a], ay = v.y[a], ar = v.r[a];
    Sums s{_mm512_setzero_ps(), _mm512_setzero_ps(), 0.0f, 0.0f};
    for (int k = 0; k < count; ++k) {
      for (std::uint32_t b = spans[k].begin; b < spans[k].end; b += kLanes) {
        const std::uint32_t left = spans[k].end - b;
        Window w;
        w.valid = left >= kLanes ? static_cast<__mmask16>(0xFFFF)
                                 : static_cast<__mmask16>((1u << left) - 1u);
        w.x = _mm512_maskz_loadu_ps(w.valid, v.x + b);
        w.y = _mm512_maskz_loadu_ps(w.valid, v.y + b);
        w.r = _mm512_maskz_loadu_ps(w.valid, v.r + b);
        w.idx = _mm512_add_epi32(_mm512_set1_epi32(static_cast<int>(b)), iota);
        contact_lanes(v, a, ax, ay, ar, w, s);
      }
    }
    finish(v, a, ax, ay, s);
  }
}

}  // namespace

SPATIA_AVX512 void jacobi_block_avx512(const JacobiView& v, std::uint32_t a0, std::uint32_t a1,
                                       const SortedSpan* spans, int count) {
  std::uint32_t total = 0;
  for (int k = 0; k < count; ++k) total += spans[k].end - spans[k].begin;
  if (total > static_cast<std::uint32_t>(kLanes * kMaxWindows)) {
    block_direct(v, a0, a1, spans, count);
    return;
  }
  // Pack the spans into windows, lane after lane.
  Window win[kMaxWindows];
  const int windows = static_cast<int>((total + kLanes - 1) / kLanes);
  const __m512i iota = lane_iota();
  for (int k = 0; k < windows; ++k) {
    win[k].x = _mm512_setzero_ps();
    win[k].y = _mm512_setzero_ps();
    win[k].r = _mm512_setzero_ps();
    win[k].idx = _mm512_setzero_si512();
    win[k].valid = 0;
  }
  std::uint32_t lane_pos = 0;
  for (int k = 0; k < count; ++k) {
    std::uint32_t b = spans[k].begin;
    std::uint32_t len = spans[k].end - b;
    while (len > 0) {
      const std::uint32_t wi = lane_pos / kLanes;
      const std::uint32_t lane = lane_pos % kLanes;
      const std::uint32_t take = len < kLanes - lane ? len : kLanes - lane;
      const auto mask = static_cast<__mmask16>(((1u << take) - 1u) << lane);
      const std::ptrdiff_t from = static_cast<std::ptrdiff_t>(b) - static_cast<std::ptrdiff_t>(lane);
      Window& w = win[wi];
      w.x = _mm512_mask_loadu_ps(w.x, mask, shifted(v.x, from));
      w.y = _mm512_mask_loadu_ps(w.y, mask, shifted(v.y, from));
      w.r = _mm512_mask_loadu_ps(w.r, mask, shifted(v.r, from));
      w.idx = _mm512_mask_mov_epi32(
          w.idx, mask, _mm512_add_epi32(_mm512_set1_epi32(static_cast<int>(from)), iota));
      w.valid = static_cast<__mmask16>(w.valid | mask);
      lane_pos += take;
      b += take;
      len -= take;
    }
  }
  for (std::uint32_t a = a0; a < a1; ++a) {
    const float ax = v.x[a], ay = v.y[a], ar = v.r[a];
    Sums s{_mm512_setzero_ps(), _mm512_setzero_ps(), 0.0f, 0.0f};
    for (int k = 0; k < windows; ++k) contact_lanes(v, a, ax, ay, ar, win[k], s);
    finish(v, a, ax, ay, s);
  }
}

#else  // not x86-64: the grid backend uses its scalar loop

bool jacobi_simd_available() { return false; }

void jacobi_block_avx512(const JacobiView&, std::uint32_t, std::uint32_t, const SortedSpan*, int) {
  __builtin_trap();  // never called: jacobi_simd_available() is false
}

#endif

}  // namespace spatia::particles
