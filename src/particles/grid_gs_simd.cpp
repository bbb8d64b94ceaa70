// grid_gs_simd.cpp — the grid backend's Gauss-Seidel pass with AVX-512 (see grid_gs.hpp).
//
// How it is fast
// --------------
// The scalar pass is a chain through memory: each particle's pushes are stored into its
// neighbours, and the next particle loads them back (its own position and its candidates'),
// so every particle waits for the previous one's square roots and divisions, and earlier
// vector versions lost more on loads that could not be forwarded from the stores of the
// particle before (NOTES in bench/results/) than they gained.
//
// Here nothing goes through memory inside a strip row. A row of the strip and the row above
// it are each held in three 16-lane registers (x, y, r), laid out as
//
//     lane:  0 .. nL-1 | nL ..                 | .. total-1
//            left cell | the strip's own cells | right cell
//            (last column of the strip on the left, first column of the one on the right)
//
// For a particle in own cell c, its half neighbourhood is two runs of lanes: the rest of its
// cell and the cell to its right in its own row, and the cells c-1..c+1 of the row above.
// One two-source permute packs both runs into one register, so one square root and one
// division cover all its candidates (on 8 lanes; the next 8 only for a particle with more
// candidates, which is rare); the pushes go back into the two
// row registers by masked subtractions through the inverse permutes, and the particle's own
// new position goes straight to memory, off the chain, since no later particle of the pass
// reads it. When the row is done its edge cells are stored (masked stores) and the row above
// becomes the current row; only the next row is loaded.
//
// The pass runs at the latency of that chain from one particle to the next (permute,
// offsets, square root, division, push, inverse permute, subtraction: ~60 cycles), so the
// chain carries nothing it need not: the square root and division are unmasked and their
// quotient selected afterwards (no wait for the compare), the upper half is left out for up
// to 8 candidates, and a unit response is not multiplied in (x * 1 == x). Interleaving two
// strips' chains in one thread did not help (measured; each particle's ~170 instructions
// may fill the reorder window before the other strip's chain can start), nor did summing
// a particle's pushes from memory instead of packing them (bench/results/xeon-skx-2vcpu/
// NOTES.md, session 11).
//
// Every float operation is the scalar pass's, in its order: a pair apart gets a factor of
// exactly zero and still updates its candidate by -(±0) as gs_pair does, and a particle's
// sum adds its contacts in candidate order (the zeros of the others change no bit of a sum
// that starts at +0). Coincident centres take gs_pair's rule lane by lane. Rows that do not
// fit (more than 16 particles with their edge cells, or a particle with more than 16
// candidates) and rows of fewer than 4 particles are resolved by gs_cell from memory, after
// the registers are stored; empty rows are skipped (a search of the cell starts finds the
// next non-empty one); strips wider than 13 cells take the scalar pass whole. The choice
// depends on the particles only, so the state is the same on any thread count, and the
// scalar pass's on any CPU.
#include <cstddef>
#include <cstdint>
#include <utility>

#include "avx512.hpp"
#include "grid_gs.hpp"

namespace spatia::particles {

#if defined(__x86_64__)

bool gs_simd_available() {
  static const bool ok = avx512::available(false);
  return ok;
}

#define SPATIA_AVX512 __attribute__((target("avx512f,avx512vl")))

namespace {

constexpr int kLanes = 16;
constexpr int kRun = 8;        // candidates a ymm register takes
constexpr int kMaxWidth = 13;  // strips wider than this take the scalar pass
constexpr std::uint32_t kMinInRegisters = 4;  // rows with fewer particles take the scalar loop

__mmask16 lanes_below(int n) { return static_cast<__mmask16>((1u << n) - 1u); }
__mmask16 lanes_between(int b, int e) {
  return static_cast<__mmask16>(lanes_below(e) & ~lanes_below(b));
}

using avx512::shifted;

// One strip row: where its particles are in the sorted arrays and in the lanes.
struct Row {
  alignas(64) std::int32_t slot[kLanes];  // first lane of: left cell, own cells, right cell, end
  std::uint32_t left, own, right;          // first sorted index of each part
  int n_left, own_end, last;               // lanes: left cell, first of the right cell, in use
};

SPATIA_AVX512 inline void describe(Row& r, const StripEdges& e, const std::uint32_t* st, int cy) {
  r.n_left = 0;
  r.left = 0;
  if (e.has_left) {
    const std::uint32_t id = e.left_cell(cy);
    r.left = st[id];
    r.n_left = static_cast<int>(st[id + 1] - r.left);
  }
  const std::uint32_t first = e.cell(0, cy);
  r.own = st[first];
  r.own_end = r.n_left + static_cast<int>(st[first + static_cast<std::uint32_t>(e.ws)] - r.own);
  r.last = r.own_end;
  r.right = 0;
  if (e.has_right) {
    const std::uint32_t id = e.right_cell(cy);
    r.right = st[id];
    r.last += static_cast<int>(st[id + 1] - r.right);
  }
  // slot[1 + lx] = n_left + st[first + lx] - own for lx = 0..ws, then the end: lanes 1..ws+1
  // loaded from st + first - 1.
  const __mmask16 own_slots = lanes_between(1, e.ws + 2);
  const __m512i starts = _mm512_maskz_loadu_epi32(
      own_slots, shifted(st + first, -1));
  __m512i sl = _mm512_maskz_sub_epi32(own_slots, starts,
                                      _mm512_set1_epi32(static_cast<int>(r.own) - r.n_left));
  sl = _mm512_mask_mov_epi32(sl, static_cast<__mmask16>(~lanes_below(e.ws + 2)),
                             _mm512_set1_epi32(r.last));
  _mm512_store_si512(r.slot, sl);
}

struct Regs {
  __m512 x, y, r;
};

SPATIA_AVX512 inline __m512 load_part(__m512 into, const float* a, std::uint32_t first, int b,
                                      int e) {
  return _mm512_mask_loadu_ps(into, lanes_between(b, e), shifted(a + first, -b));
}

SPATIA_AVX512 inline Regs load_row(const GsView& v, const Row& w) {
  Regs q{_mm512_setzero_ps(), _mm512_setzero_ps(), _mm512_setzero_ps()};
  const int parts[3][2] = {{0, w.n_left}, {w.n_left, w.own_end}, {w.own_end, w.last}};
  const std::uint32_t firsts[3] = {w.left, w.own, w.right};
  for (int i = 0; i < 3; ++i) {
    q.x = load_part(q.x, v.x, firsts[i], parts[i][0], parts[i][1]);
    q.y = load_part(q.y, v.y, firsts[i], parts[i][0], parts[i][1]);
    q.r = load_part(q.r, v.r, firsts[i], parts[i][0], parts[i][1]);
  }
  return q;
}

// Stores the edge cells of row w (the neighbouring strips' columns) from (x, y).
SPATIA_AVX512 inline void store_edges(const GsView& v, const Row& w, __m512 x, __m512 y) {
  const __mmask16 ml = lanes_below(w.n_left);
  const __mmask16 mr = lanes_between(w.own_end, w.last);
  _mm512_mask_storeu_ps(v.x + w.left, ml, x);
  _mm512_mask_storeu_ps(v.y + w.left, ml, y);
  _mm512_mask_storeu_ps(shifted(v.x + w.right, -w.own_end), mr, x);
  _mm512_mask_storeu_ps(shifted(v.y + w.right, -w.own_end), mr, y);
}

// Stores all of row w from (x, y): a held row left before its particles were resolved.
SPATIA_AVX512 inline void store_row(const GsView& v, const Row& w, __m512 x, __m512 y) {
  store_edges(v, w, x, y);
  const __mmask16 mo = lanes_between(w.n_left, w.own_end);
  _mm512_mask_storeu_ps(shifted(v.x + w.own, -w.n_left), mo, x);
  _mm512_mask_storeu_ps(shifted(v.y + w.own, -w.n_left), mo, y);
}

// Sorted index of lane q of row r.
std::uint32_t sorted_index(const Row& r, int q) {
  if (q < r.n_left) return r.left + static_cast<std::uint32_t>(q);
  if (q < r.own_end) return r.own + static_cast<std::uint32_t>(q - r.n_left);
  return r.right + static_cast<std::uint32_t>(q - r.own_end);
}

// Per own lane of a row: the candidates in its row (n0, from the next lane on), the first
// candidate lane in the row above and their number (n1).
struct LaneRuns {
  alignas(64) std::int32_t n0[kLanes];
  alignas(64) std::int32_t up_first[kLanes];
  alignas(64) std::int32_t n1[kLanes];
};

// Fills the runs of row `cur` below `up` (none when top); false if the row does not fit
// the registers (more than 16 lanes in either row or 16 candidates for a particle).
SPATIA_AVX512 inline bool lane_runs(const StripEdges& e, const Row& cur, const Row& up, bool top,
                                    const __m512i iota, LaneRuns& out) {
  if (cur.last > kLanes || (!top && up.last > kLanes)) return false;
  // cell of each own lane: lx = number of own cells 1..ws-1 starting at or before it
  __m512i cell = _mm512_setzero_si512();
  for (int lx = 1; lx < e.ws; ++lx) {
    const __mmask16 ge = _mm512_cmpge_epi32_mask(iota, _mm512_set1_epi32(cur.slot[lx + 1]));
    cell = _mm512_mask_add_epi32(cell, ge, cell, _mm512_set1_epi32(1));
  }
  const __m512i three = _mm512_set1_epi32(3);
  const __m512i cur_slots = _mm512_load_si512(cur.slot);
  const __m512i n0 = _mm512_sub_epi32(
      _mm512_permutexvar_epi32(_mm512_add_epi32(cell, three), cur_slots),
      _mm512_add_epi32(iota, _mm512_set1_epi32(1)));
  __m512i first = _mm512_setzero_si512();
  __m512i n1 = _mm512_setzero_si512();
  if (!top) {
    const __m512i up_slots = _mm512_load_si512(up.slot);
    first = _mm512_permutexvar_epi32(cell, up_slots);
    n1 = _mm512_sub_epi32(_mm512_permutexvar_epi32(_mm512_add_epi32(cell, three), up_slots),
                          first);
  }
  const __mmask16 own = lanes_between(cur.n_left, cur.own_end);
  if (_mm512_mask_cmpgt_epi32_mask(own, _mm512_add_epi32(n0, n1), _mm512_set1_epi32(kLanes)) != 0)
    return false;
  _mm512_store_si512(out.n0, n0);
  _mm512_store_si512(out.up_first, first);
  _mm512_store_si512(out.n1, n1);
  return true;
}

// gs_pair's rule for coincident centres, for the candidates of `mz`.
void coincident_lanes(const GsView& v, std::uint32_t a, float ar, float ar2, unsigned mz,
                      const Row& cur, int p, int n0, const Row& up, int up_first, float* fx,
                      float* fy) {
  for (unsigned m = mz; m != 0; m &= m - 1) {
    const int l = __builtin_ctz(m);
    const std::uint32_t b =
        l < n0 ? sorted_index(cur, p + 1 + l) : sorted_index(up, up_first + l - n0);
    const float br = v.r[b];
    const float br2 = br * br;
    fx[l] = coincident_scale(ar + br, ar2 + br2, v.response, v.order[a] < v.order[b]);
    fy[l] = 0.0f;
  }
}

// The candidates of one particle, packed: both runs one after the other.
struct Cand {
  __m512 x, y, r;
};

SPATIA_AVX512 inline Cand upper_half(const Cand& c) {
  return {_mm512_shuffle_f32x4(c.x, c.x, 0xEE), _mm512_shuffle_f32x4(c.y, c.y, 0xEE),
          _mm512_shuffle_f32x4(c.r, c.r, 0xEE)};
}

SPATIA_AVX512 inline __m512 join(__m256 lo, __m256 hi) {
  return _mm512_castpd_ps(
      _mm512_insertf64x4(_mm512_castps_pd(_mm512_castps256_ps512(lo)), _mm256_castps_pd(hi), 1));
}

// Eight candidates' pushes on a (gs_pair's arithmetic, lane by lane): (x, y) is the factor
// times the offset, zero for a pair apart; hit the lanes in contact, coincident the lanes
// at d2 = 0 (or NaN), whose pushes the caller sets.
struct Pushes {
  __m256 x, y, br2;
  __mmask8 hit, coincident;
};

// kUnit: response == 1, whose product changes no bit (x * 1 == x), left out of the chain.
template <bool kUnit>
SPATIA_AVX512 inline Pushes contacts(__m256 ax, __m256 ay, float ar, float ar2, __m256 response,
                                     const Cand& c, int n) {
  const __mmask8 mc = static_cast<__mmask8>((1u << n) - 1u);
  const __m256 cx = _mm512_castps512_ps256(c.x);
  const __m256 cy = _mm512_castps512_ps256(c.y);
  const __m256 cr = _mm512_castps512_ps256(c.r);
  Pushes o;
  const __m256 dx = _mm256_sub_ps(ax, cx);
  const __m256 dy = _mm256_sub_ps(ay, cy);
  o.br2 = _mm256_mul_ps(cr, cr);
  const __m256 d2 = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
  const __m256 rr = _mm256_add_ps(_mm256_set1_ps(ar), cr);
  const __m256 mass = _mm256_add_ps(_mm256_set1_ps(ar2), o.br2);
  o.coincident = _mm256_mask_cmp_ps_mask(mc, d2, _mm256_setzero_ps(), _CMP_NGT_UQ);
  o.hit = _mm256_mask_cmp_ps_mask(static_cast<__mmask8>(mc & ~o.coincident), d2,
                                  _mm256_mul_ps(rr, rr), _CMP_LT_OQ);
  // Unmasked square root and division (lanes apart or coincident may give inf or NaN; the
  // select drops them), so that neither waits for the compare.
  const __m256 dist = _mm256_sqrt_ps(d2);
  const __m256 sc = _mm256_maskz_mov_ps(
      o.hit, _mm256_div_ps(kUnit ? _mm256_sub_ps(rr, dist)
                                 : _mm256_mul_ps(response, _mm256_sub_ps(rr, dist)),
                           _mm256_mul_ps(dist, mass)));
  // Candidates only: lanes past n hold other lanes' values, which must add nothing.
  o.x = _mm256_maskz_mul_ps(mc, dx, sc);
  o.y = _mm256_maskz_mul_ps(mc, dy, sc);
  return o;
}

// ((((+0 + v0) + v1) + v2) + v3) + ... over the first `count` lanes, which hold a particle's
// pushes in candidate order (gs_cell's sum; the lanes past count are zero).
SPATIA_AVX512 inline float ordered_sum(__m512 v, int count) {
  const __m128 q = _mm512_castps512_ps128(v);
  float s = 0.0f + _mm_cvtss_f32(q);
  s += _mm_cvtss_f32(_mm_movehdup_ps(q));
  s += _mm_cvtss_f32(_mm_permute_ps(q, 2));
  s += _mm_cvtss_f32(_mm_permute_ps(q, 3));
  if (count > 4) [[unlikely]] {
    alignas(64) float t[kLanes];
    _mm512_store_ps(t, v);
    for (int l = 4; l < count; ++l) s += t[l];
  }
  return s;
}

// Row cy of the strip through the scalar loop, from memory: HalfCellCursor's walk for one
// row. Out of line or inlined into strip() measured the same (a sparse seed scene with
// every row sent here: 14.5-14.9 against 15-16 ms a frame, the scalar pass 7.3): the cost
// there was walking rows one by one, which sparse strips now skip.
[[gnu::noinline]] void scalar_strip_row(const StripEdges& e, int rows, int cy, const GsView& v) {
  HalfCell c;
  for (int lx = 0; lx < e.ws; ++lx) {
    const std::uint32_t id = e.cell(lx, cy);
    if (v.start[id] == v.start[id + 1]) continue;
    fill_half_cell(e, v.start, rows, lx, cy, c);
    gs_cell(v, c);
  }
}

template <bool kUnit>
SPATIA_AVX512 std::size_t strip(const GridSpec& g, int s, const GsView& v) {
  const StripEdges e(g, s);
  const std::uint32_t* st = v.start;
  const SubstepParams sp = v.sp;
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m256 response8 = _mm256_set1_ps(v.response);
  Row rows[2];
  Row* cur = &rows[0];
  Row* up = &rows[1];
  LaneRuns runs;
  Regs r0{}, r1{};
  bool held = false;       // r0 holds row cy (with the pushes of the row below)
  bool described = false;  // *cur describes row cy
  std::size_t in_registers = 0;
  auto scalar_row = [&](int cy) { scalar_strip_row(e, g.rows, cy, v); };
  const std::uint32_t strip_end = e.cell(0, g.rows);
  for (int cy = 0; cy < g.rows; ++cy, std::swap(cur, up)) {
    const bool top = cy + 1 >= g.rows;
    const std::uint32_t first = e.cell(0, cy);
    const std::uint32_t in_row = st[first + static_cast<std::uint32_t>(e.ws)] - st[first];
    if (in_row < kMinInRegisters) {
      // An empty or sparse row: loading and storing two rows would cost more than it saves.
      if (held) store_row(v, *cur, r0.x, r0.y);
      held = false;
      described = false;
      if (in_row > 0) {
        scalar_row(cy);
      } else {
        // An empty row: on to the row of the next non-empty cell (the air above a pile, a
        // pour's gaps), found by a search of the cell starts rather than row by row.
        const std::uint32_t next = next_nonempty_cell(st, first, strip_end);
        if (next >= strip_end) break;
        cy = static_cast<int>((next - e.cell(0, 0)) / static_cast<std::uint32_t>(e.ws)) - 1;
      }
      continue;
    }
    if (!described) describe(*cur, e, st, cy);
    if (!top) describe(*up, e, st, cy + 1);
    described = !top;  // the swap makes up the next row's cur
    if (!lane_runs(e, *cur, *up, top, iota, runs)) {
      if (held) store_row(v, *cur, r0.x, r0.y);
      held = false;
      scalar_row(cy);
      continue;
    }
    if (!held) r0 = load_row(v, *cur);
    r1 = top ? Regs{_mm512_setzero_ps(), _mm512_setzero_ps(), _mm512_setzero_ps()}
             : load_row(v, *up);
    for (int p = cur->n_left; p < cur->own_end; ++p) {
      const std::uint32_t a = cur->own + static_cast<std::uint32_t>(p - cur->n_left);
      const int n0 = runs.n0[p];
      const int up_first = runs.up_first[p];
      const int n1 = runs.n1[p];
      const int n = n0 + n1;
      // Candidate i is lane p + 1 + i of the row (i < n0), else lane up_first + i - n0 of
      // the row above (the permute's second source, lanes 16..31).
      const __m512i idx = _mm512_mask_add_epi32(
          _mm512_add_epi32(iota, _mm512_set1_epi32(p + 1)),
          static_cast<__mmask16>(~lanes_below(n0)), iota,
          _mm512_set1_epi32(kLanes + up_first - n0));
      const __m512i self = _mm512_set1_epi32(p);
      const __m512 ax = _mm512_permutexvar_ps(self, r0.x);
      const __m512 ay = _mm512_permutexvar_ps(self, r0.y);
      const float ar = v.r[a];
      const float ar2 = ar * ar;
      const Cand c{_mm512_permutex2var_ps(r0.x, idx, r1.x),
                   _mm512_permutex2var_ps(r0.y, idx, r1.y),
                   _mm512_permutex2var_ps(r0.r, idx, r1.r)};
      const __m256 ax8 = _mm512_castps512_ps256(ax);
      const __m256 ay8 = _mm512_castps512_ps256(ay);
      const Pushes lo = contacts<kUnit>(ax8, ay8, ar, ar2, response8, c, n < kRun ? n : kRun);
      // Up to 8 candidates (nearly always): the pushes stay in the low half, zero above, with
      // no insert on the chain to the next particle.
      __mmask16 mz = lo.coincident, hit = lo.hit;
      __m512 px = _mm512_zextps256_ps512(lo.x);
      __m512 py = _mm512_zextps256_ps512(lo.y);
      __m512 br2 = _mm512_zextps256_ps512(lo.br2);
      if (n > kRun) [[unlikely]] {
        const Pushes hi = contacts<kUnit>(ax8, ay8, ar, ar2, response8, upper_half(c), n - kRun);
        mz = static_cast<__mmask16>(mz | (hi.coincident << kRun));
        hit = static_cast<__mmask16>(hit | (hi.hit << kRun));
        px = join(lo.x, hi.x);
        py = join(lo.y, hi.y);
        br2 = join(lo.br2, hi.br2);
      }
      if (mz != 0) [[unlikely]] {
        alignas(64) float tx[kLanes];
        alignas(64) float ty[kLanes];
        _mm512_store_ps(tx, px);
        _mm512_store_ps(ty, py);
        coincident_lanes(v, a, ar, ar2, mz, *cur, p, n0, *up, up_first, tx, ty);
        px = _mm512_load_ps(tx);
        py = _mm512_load_ps(ty);
      }
      // The candidates' pushes first (the chain to the next particle), then a's own sum.
      const __m512 ar2v = _mm512_set1_ps(ar2);
      const __m512 qx = _mm512_mul_ps(px, ar2v);
      const __m512 qy = _mm512_mul_ps(py, ar2v);
      const auto u0 = static_cast<__mmask16>(lanes_below(n0) << (p + 1));
      const __m512i back0 = _mm512_sub_epi32(iota, _mm512_set1_epi32(p + 1));
      r0.x = _mm512_mask_sub_ps(r0.x, u0, r0.x, _mm512_permutexvar_ps(back0, qx));
      r0.y = _mm512_mask_sub_ps(r0.y, u0, r0.y, _mm512_permutexvar_ps(back0, qy));
      const auto u1 = static_cast<__mmask16>(lanes_below(n1) << up_first);
      const __m512i back1 = _mm512_sub_epi32(iota, _mm512_set1_epi32(up_first - n0));
      r1.x = _mm512_mask_sub_ps(r1.x, u1, r1.x, _mm512_permutexvar_ps(back1, qx));
      r1.y = _mm512_mask_sub_ps(r1.y, u1, r1.y, _mm512_permutexvar_ps(back1, qy));
      // a's sum over its contacts in candidate order: packed to the front, the rest zero.
      const auto touched = static_cast<__mmask16>(hit | mz);
      const int count = __builtin_popcount(touched);
      float nx = _mm512_cvtss_f32(ax) +
                 ordered_sum(_mm512_maskz_compress_ps(touched, _mm512_mul_ps(px, br2)), count);
      float ny = _mm512_cvtss_f32(ay) +
                 ordered_sum(_mm512_maskz_compress_ps(touched, _mm512_mul_ps(py, br2)), count);
      contain_one(sp, nx, ny, ar);
      // No later particle of the pass reads a: its new place goes straight to memory (the
      // row's store below leaves its own cells alone).
      v.x[a] = nx;
      v.y[a] = ny;
    }
    store_edges(v, *cur, r0.x, r0.y);
    r0 = r1;
    held = !top;
    ++in_registers;
  }
  return in_registers;
}

}  // namespace

std::size_t gs_strip_avx512(const GridSpec& g, int s, const GsView& v) {
  // Sparse strips (a pour, the air above a pile) stay here too: their empty rows are
  // skipped by a search of the cell starts, and their dense rows (the pile at the bottom of
  // a pour) are worth the registers. (Sent to the scalar pass whole below 0.6 particles a
  // cell until session 13, when the rows were still walked one by one: seed 7,500 on 2
  // threads 13.7 -> 8.0-8.5 ms a frame with the row search.)
  if (g.strip_width(s) > kMaxWidth) {
    gs_strip_reference(g, s, v);
    return 0;
  }
  return v.response == 1.0f ? strip<true>(g, s, v) : strip<false>(g, s, v);
}

#else

bool gs_simd_available() { return false; }
std::size_t gs_strip_avx512(const GridSpec& g, int s, const GsView& v) {
  gs_strip_reference(g, s, v);
  return 0;
}

#endif

}  // namespace spatia::particles
