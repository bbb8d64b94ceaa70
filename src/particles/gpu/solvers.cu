// solvers.cu — the CUDA collision backends. Each keeps the particle state on the device
// across substeps and frames; World copies particles in (upload) and out (download) only
// when they change on the host or someone reads them. No allocation in the frame loop:
// buffers grow on upload, by doubling.
//
//   naive-gpu       every pair. A warp per particle (or per 2 or 4), its lanes taking the
//                   others 32 at a time; Jacobi, pushes summed in index order, so it gives
//                   the CPU naive backend's result bit for bit (both compile without FMA
//                   contraction, and sqrt and division are IEEE-rounded on both). The
//                   reference kernel: one thread a particle, the others streamed through
//                   shared memory in tiles.
//   grid-gpu-slots  the study's method, kept for comparison: each substep the cells' fixed
//                   slots (25 by default) are filled with atomicCAS, and one thread per cell
//                   resolves its particles against the 3×3 neighbourhood. A particle that
//                   finds its cell full skips that substep's collisions and is counted,
//                   never dropped. Slot order depends on the atomics, so the last bits vary
//                   from run to run.
//   grid-gpu        the real one. The state lives sorted by cell: each substep integrates,
//                   computes cell keys and counts each cell's particles (one kernel), scans
//                   the counts into cell starts, scatters, then gathers the state into the
//                   new order (one kernel), then runs the Jacobi passes one thread per
//                   particle over the 3×3 neighbourhood, whose rows are contiguous in
//                   memory. The boundary is fused into the last pass, and so is the next
//                   substep's integration and keys (all but a step's first substep). No
//                   cell capacity; deterministic: within a cell particles keep their
//                   previous order (what a stable sort gives), and sums run in a fixed
//                   order. It is the twin of the CPU grid's Jacobi mode. With
//                   reference_kernels the order comes from CUB's stable radix sort of
//                   (key, index) instead, and the kernels are kept apart with one-phase
//                   passes: the simple references the counting sort, the two-phase pass
//                   and the fusion are tested against (bit for bit).
#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "../contact.hpp"
#include "../gpu.hpp"
#include "../solver.hpp"
#include "../step_math.hpp"
#include "cuda_util.cuh"
#include "spatia/core/timer.hpp"

namespace spatia::particles {
namespace gpu {

DeviceInfo device_info() {
  static const DeviceInfo info = [] {
    DeviceInfo d;
    d.built = true;
    int count = 0;
    const cudaError_t e = cudaGetDeviceCount(&count);
    if (e != cudaSuccess || count == 0) {
      (void)cudaGetLastError();
      d.text = e != cudaSuccess ? cat("no CUDA device (", cudaGetErrorString(e), ")")
                                : std::string("no CUDA device");
      return d;
    }
    cudaDeviceProp prop{};
    if (cudaGetDeviceProperties(&prop, 0) != cudaSuccess) {
      (void)cudaGetLastError();
      d.text = "no CUDA device (cudaGetDeviceProperties failed)";
      return d;
    }
    d.present = true;
    d.text = cat(prop.name, " (sm_", prop.major, prop.minor, ", ", prop.multiProcessorCount,
                 " SMs, ", static_cast<long long>(prop.totalGlobalMem >> 20), " MiB)");
    return d;
  }();
  return info;
}

namespace {

constexpr std::uint32_t kEmptySlot = 0xffffffffu;

// The grid as the kernels see it (GridSpec's row-major counterpart).
struct DevGrid {
  float lox, loy, inv_w, inv_h;
  int cols, rows;
};

DevGrid dev_grid(const GridSpec& g) {
  return DevGrid{g.bounds.lo.x, g.bounds.lo.y, g.inv_w, g.inv_h, g.cols, g.rows};
}

// As GridSpec::col_of / row_of: the same float arithmetic, so a particle lands in the same
// cell as on the CPU.
__device__ inline int clamp_cell(float f, int n) {
  if (!(f >= 0.0f)) return 0;
  if (f >= static_cast<float>(n)) return n - 1;
  const int c = static_cast<int>(f);
  return c < n ? c : n - 1;
}
__device__ inline int col_of(const DevGrid& g, float x) { return clamp_cell((x - g.lox) * g.inv_w, g.cols); }
__device__ inline int row_of(const DevGrid& g, float y) { return clamp_cell((y - g.loy) * g.inv_h, g.rows); }

// ---- kernels shared by the backends that keep particles in index order -----------------

__global__ void k_integrate(SubstepParams sp, std::uint32_t n, float* __restrict__ x,
                            float* __restrict__ y, float* __restrict__ px, float* __restrict__ py,
                            const float* __restrict__ ax, const float* __restrict__ ay) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  float xi = x[i], yi = y[i], pxi = px[i], pyi = py[i];
  integrate_one(sp, xi, yi, pxi, pyi, ax ? ax[i] : 0.0f, ay ? ay[i] : 0.0f);
  x[i] = xi;
  y[i] = yi;
  px[i] = pxi;
  py[i] = pyi;
}

__global__ void k_boundary(SubstepParams sp, std::uint32_t n, float* __restrict__ x,
                           float* __restrict__ y, float* __restrict__ px, float* __restrict__ py,
                           const float* __restrict__ r) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  float xi = x[i], yi = y[i], pxi = px[i], pyi = py[i];
  boundary_one(sp, xi, yi, pxi, pyi, r[i]);
  x[i] = xi;
  y[i] = yi;
  px[i] = pxi;
  py[i] = pyi;
}

// ---- naive-gpu ------------------------------------------------------------------------
// The reference pass (reference_kernels): thread i sums its pushes from every j (ascending,
// as the CPU does) at positions (x, y), and writes (ox, oy). Tiles of blockDim.x particles
// go through shared memory. With `last`, the boundary is applied too (px, py updated).
__global__ void k_naive_pass(SubstepParams sp, std::uint32_t n, const float* __restrict__ x,
                             const float* __restrict__ y, const float* __restrict__ r,
                             float* __restrict__ ox, float* __restrict__ oy,
                             float* __restrict__ px, float* __restrict__ py, bool last) {
  extern __shared__ float tile[];
  float* tx = tile;
  float* ty = tile + blockDim.x;
  float* tr = tile + 2 * blockDim.x;
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  const bool active = i < n;
  const float xi = active ? x[i] : 0.0f;
  const float yi = active ? y[i] : 0.0f;
  const float ri = active ? r[i] : 0.0f;
  float cx = 0.0f, cy = 0.0f;
  for (std::uint32_t base = 0; base < n; base += blockDim.x) {
    const std::uint32_t j = base + threadIdx.x;
    if (j < n) {
      tx[threadIdx.x] = x[j];
      ty[threadIdx.x] = y[j];
      tr[threadIdx.x] = r[j];
    }
    __syncthreads();
    const std::uint32_t m = min(static_cast<std::uint32_t>(blockDim.x), n - base);
    if (active) {
      for (std::uint32_t t = 0; t < m; ++t) {
        const std::uint32_t jj = base + t;
        if (jj == i) continue;
        float pxa, pya;
        contact_push_a(xi, yi, ri, tx[t], ty[t], tr[t], sp.response, i < jj, pxa, pya);
        cx += pxa;
        cy += pya;
      }
    }
    __syncthreads();
  }
  if (!active) return;
  float nx = xi + cx, ny = yi + cy;
  if (last) {
    float pxi = px[i], pyi = py[i];
    boundary_one(sp, nx, ny, pxi, pyi, ri);
    px[i] = pxi;
    py[i] = pyi;
  }
  ox[i] = nx;
  oy[i] = ny;
}

// The default naive pass: one warp per P particles, its 32 lanes taking the other
// particles 32 at a time, so that at a few thousand particles the card is full (one thread
// a particle leaves it mostly idle there). Each lane first tests its candidate for overlap
// alone (a hair wide, like the CPU's block test); only then do the lanes that hit compute
// the push, and the warp adds the pushes in candidate order, one lane after the other
// through shuffles. A pair apart adds exactly nothing, so the sum is the reference
// kernel's and the CPU's, bit for bit, and every lane holds it.
template <int P>
__global__ void k_naive_warp(SubstepParams sp, std::uint32_t n, const float* __restrict__ x,
                             const float* __restrict__ y, const float* __restrict__ r,
                             float* __restrict__ ox, float* __restrict__ oy,
                             float* __restrict__ px, float* __restrict__ py, bool last) {
  constexpr unsigned kAll = 0xffffffffu;
  const unsigned lane = threadIdx.x & 31u;
  const std::uint32_t i0 =
      static_cast<std::uint32_t>((blockIdx.x * blockDim.x + threadIdx.x) >> 5) * P;
  if (i0 >= n) return;  // the whole warp
  float xi[P], yi[P], ri[P], cx[P], cy[P];
#pragma unroll
  for (int q = 0; q < P; ++q) {
    const std::uint32_t i = i0 + q < n ? i0 + q : i0;  // a missing one repeats the first
    xi[q] = x[i];
    yi[q] = y[i];
    ri[q] = r[i];
    cx[q] = 0.0f;
    cy[q] = 0.0f;
  }
  for (std::uint32_t base = 0; base < n; base += 32u) {
    const std::uint32_t j = base + lane;
    const bool valid = j < n;
    const float bx = valid ? x[j] : 0.0f;
    const float by = valid ? y[j] : 0.0f;
    const float br = valid ? r[j] : 0.0f;
#pragma unroll
    for (int q = 0; q < P; ++q) {
      const float dx = xi[q] - bx;
      const float dy = yi[q] - by;
      const float rr = (ri[q] + br) * 1.0001f;
      const bool hit = valid && j != i0 + q && dx * dx + dy * dy < rr * rr;
      unsigned m = __ballot_sync(kAll, hit);
      if (m == 0u) continue;  // the warp's common case
      float pxa = 0.0f, pya = 0.0f;
      if (hit) contact_push_a(xi[q], yi[q], ri[q], bx, by, br, sp.response, i0 + q < j, pxa, pya);
      while (m != 0u) {
        const int l = __ffs(static_cast<int>(m)) - 1;
        m &= m - 1u;
        cx[q] += __shfl_sync(kAll, pxa, l);
        cy[q] += __shfl_sync(kAll, pya, l);
      }
    }
  }
#pragma unroll
  for (int q = 0; q < P; ++q) {
    const std::uint32_t i = i0 + q;
    if (lane != static_cast<unsigned>(q) || i >= n) continue;
    float nx = xi[q] + cx[q], ny = yi[q] + cy[q];
    if (last) {
      float pxi = px[i], pyi = py[i];
      boundary_one(sp, nx, ny, pxi, pyi, ri[q]);
      px[i] = pxi;
      py[i] = pyi;
    }
    ox[i] = nx;
    oy[i] = ny;
  }
}

// ---- grid-gpu-slots --------------------------------------------------------------------
__global__ void k_slots_insert(DevGrid g, std::uint32_t n, int cap, const float* __restrict__ x,
                               const float* __restrict__ y, std::uint32_t* __restrict__ slots,
                               unsigned int* __restrict__ overflow) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const std::size_t cell = static_cast<std::size_t>(row_of(g, y[i])) * g.cols + col_of(g, x[i]);
  std::uint32_t* s = slots + cell * cap;
  for (int k = 0; k < cap; ++k) {
    if (atomicCAS(s + k, kEmptySlot, i) == kEmptySlot) return;
  }
  atomicAdd(overflow, 1u);
}

// One thread per cell: each particle in its slots against the slots of the 3×3 cells, at
// positions (x, y); writes (ox, oy) of its own particles only. Filled slots are a prefix
// (an inserter tries slot k only after finding k-1 taken).
__global__ void k_slots_pass(SubstepParams sp, DevGrid g, int cap, const std::uint32_t* __restrict__ slots,
                             const float* __restrict__ x, const float* __restrict__ y,
                             const float* __restrict__ r, float* __restrict__ ox,
                             float* __restrict__ oy) {
  const std::uint32_t cell = blockIdx.x * blockDim.x + threadIdx.x;
  const std::uint32_t cells = static_cast<std::uint32_t>(g.cols) * static_cast<std::uint32_t>(g.rows);
  if (cell >= cells) return;
  const int cx = static_cast<int>(cell % static_cast<std::uint32_t>(g.cols));
  const int cy = static_cast<int>(cell / static_cast<std::uint32_t>(g.cols));
  const std::uint32_t* own = slots + static_cast<std::size_t>(cell) * cap;
  for (int a = 0; a < cap; ++a) {
    const std::uint32_t i = own[a];
    if (i == kEmptySlot) break;
    const float xi = x[i], yi = y[i], ri = r[i];
    float sx = 0.0f, sy = 0.0f;
    for (int yy = max(cy - 1, 0); yy <= min(cy + 1, g.rows - 1); ++yy) {
      for (int xx = max(cx - 1, 0); xx <= min(cx + 1, g.cols - 1); ++xx) {
        const std::uint32_t* other = slots + (static_cast<std::size_t>(yy) * g.cols + xx) * cap;
        for (int b = 0; b < cap; ++b) {
          const std::uint32_t j = other[b];
          if (j == kEmptySlot) break;
          if (j == i) continue;
          float pxa, pya;
          contact_push_a(xi, yi, ri, x[j], y[j], r[j], sp.response, i < j, pxa, pya);
          sx += pxa;
          sy += pya;
        }
      }
    }
    ox[i] = xi + sx;
    oy[i] = yi + sy;
  }
}

// ---- grid-gpu --------------------------------------------------------------------------
// Integrates particle k of the sorted state and computes its cell key. With `count` (the
// counting sort), idx[k] = k's arrival rank in its cell, counted there; else idx[k] = k
// (the radix sort's values).
__device__ inline void integrate_key_one(const SubstepParams& sp, const DevGrid& g,
                                         std::uint32_t k, float& xk, float& yk, float& pxk,
                                         float& pyk, const float* __restrict__ ax,
                                         const float* __restrict__ ay,
                                         std::uint32_t* __restrict__ key,
                                         std::uint32_t* __restrict__ idx,
                                         std::uint32_t* __restrict__ count) {
  integrate_one(sp, xk, yk, pxk, pyk, ax ? ax[k] : 0.0f, ay ? ay[k] : 0.0f);
  const std::uint32_t c =
      static_cast<std::uint32_t>(row_of(g, yk)) * static_cast<std::uint32_t>(g.cols) +
      static_cast<std::uint32_t>(col_of(g, xk));
  key[k] = c;
  idx[k] = count ? atomicAdd(count + c, 1u) : k;
}

__global__ void k_integrate_key(SubstepParams sp, DevGrid g, std::uint32_t n, float* __restrict__ x,
                                float* __restrict__ y, float* __restrict__ px,
                                float* __restrict__ py, const float* __restrict__ ax,
                                const float* __restrict__ ay, std::uint32_t* __restrict__ key,
                                std::uint32_t* __restrict__ idx,
                                std::uint32_t* __restrict__ count) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  float xk = x[k], yk = y[k], pxk = px[k], pyk = py[k];
  integrate_key_one(sp, g, k, xk, yk, pxk, pyk, ax, ay, key, idx, count);
  x[k] = xk;
  y[k] = yk;
  px[k] = pxk;
  py[k] = pyk;
}

struct StatePtrs {
  float *x, *y, *px, *py, *ax, *ay, *r;
  std::uint32_t* id;
};

// The counting sort's scatter: k goes to its cell's start + its arrival rank. Arrival
// order is the atomics' and varies; k_place restores the previous order within the cell.
__global__ void k_scatter(std::uint32_t n, const std::uint32_t* __restrict__ key,
                          const std::uint32_t* __restrict__ rank,
                          const std::uint32_t* __restrict__ start, std::uint32_t* __restrict__ slot) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  slot[start[key[k]] + rank[k]] = k;
}

// dst[p] = src[s]: one particle into its place in the new order. Position, radius and
// index go into one float4 (`pack`), which is what the passes read for every candidate:
// one 16-byte load instead of four. dst.x and dst.y are left to the last pass to write.
__device__ inline void gather_one(std::uint32_t p, std::uint32_t s, const StatePtrs& src,
                                  const StatePtrs& dst, float4* __restrict__ pack) {
  const float r = src.r[s];
  const std::uint32_t id = src.id[s];
  pack[p] = make_float4(src.x[s], src.y[s], r, __uint_as_float(id));
  dst.px[p] = src.px[s];
  dst.py[p] = src.py[s];
  dst.r[p] = r;
  dst.id[p] = id;
  if (src.ax) {
    dst.ax[p] = src.ax[s];
    dst.ay[p] = src.ay[s];
  }
}

// The counting sort's last step, fused with the gather. Slot m of cell c holds some particle
// s of c; s's place is c's start + the number of c's particles that came before s in the old
// order, so the new order is the one a stable sort gives, whatever the atomics did.
__global__ void k_place(std::uint32_t n, const std::uint32_t* __restrict__ key,
                        const std::uint32_t* __restrict__ start,
                        const std::uint32_t* __restrict__ slot, StatePtrs src, StatePtrs dst,
                        float4* __restrict__ pack, std::uint32_t* __restrict__ key_sorted) {
  const std::uint32_t m = blockIdx.x * blockDim.x + threadIdx.x;
  if (m >= n) return;
  const std::uint32_t s = slot[m];
  const std::uint32_t c = key[s];
  const std::uint32_t b = start[c], e = start[c + 1];
  std::uint32_t p = b;
  for (std::uint32_t j = b; j < e; ++j) p += slot[j] < s ? 1u : 0u;
  key_sorted[p] = c;
  gather_one(p, s, src, dst, pack);
}

// The reference order (CUB's radix sort): dst[k] = src[idx[k]], and each cell's start
// (start[c] = the first k with key[k] >= c, start[cells] = n) from the sorted keys.
__global__ void k_reorder(std::uint32_t n, std::uint32_t cells,
                          const std::uint32_t* __restrict__ key,
                          const std::uint32_t* __restrict__ idx, StatePtrs src, StatePtrs dst,
                          float4* __restrict__ pack, std::uint32_t* __restrict__ start) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  gather_one(k, idx[k], src, dst, pack);
  const std::uint32_t c = key[k];
  if (k == 0 || key[k - 1] != c) {  // k starts c and the empty cells before it
    for (std::uint32_t q = k == 0 ? 0u : key[k - 1] + 1u; q <= c; ++q) start[q] = k;
  }
  if (k + 1 == n)
    for (std::uint32_t q = c + 1; q <= cells; ++q) start[q] = n;
}

// One Jacobi pass over the sorted state (the reference): particle k against the 3×3 cells around the cell
// it was sorted into, rows bottom-up, cells left to right (the CPU grid's Jacobi order).
// A row's three cells are consecutive keys, so their particles are one range: one loop a
// row. Reads `in`; writes `out` (the next pass's input), or with kLast the state's x, y and,
// after the boundary, px, py.
template <bool kLast>
__global__ void __launch_bounds__(1024) k_grid_pass(SubstepParams sp, DevGrid g, std::uint32_t n,
                            const std::uint32_t* __restrict__ key,
                            const std::uint32_t* __restrict__ start,
                            const float4* __restrict__ in, float4* __restrict__ out,
                            float* __restrict__ ox, float* __restrict__ oy,
                            float* __restrict__ px, float* __restrict__ py) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  const float4 me = in[k];
  const std::uint32_t ik = __float_as_uint(me.w);
  const std::uint32_t c = key[k];
  const int cx = static_cast<int>(c % static_cast<std::uint32_t>(g.cols));
  const int cy = static_cast<int>(c / static_cast<std::uint32_t>(g.cols));
  const int x0 = max(cx - 1, 0), x1 = min(cx + 1, g.cols - 1);
  float sx = 0.0f, sy = 0.0f;
  for (int yy = max(cy - 1, 0); yy <= min(cy + 1, g.rows - 1); ++yy) {
    const std::uint32_t row = static_cast<std::uint32_t>(yy) * static_cast<std::uint32_t>(g.cols);
    const std::uint32_t j1 = start[row + static_cast<std::uint32_t>(x1) + 1u];
    for (std::uint32_t j = start[row + static_cast<std::uint32_t>(x0)]; j < j1; ++j) {
      if (j == k) continue;
      const float4 o = in[j];
      float pxa, pya;
      contact_push_a(me.x, me.y, me.z, o.x, o.y, o.z, sp.response, ik < __float_as_uint(o.w),
                     pxa, pya);
      sx += pxa;
      sy += pya;
    }
  }
  float nx = me.x + sx, ny = me.y + sy;
  if (kLast) {
    float pxk = px[k], pyk = py[k];
    boundary_one(sp, nx, ny, pxk, pyk, me.z);
    px[k] = pxk;
    py[k] = pyk;
    ox[k] = nx;
    oy[k] = ny;
  } else {
    out[k] = make_float4(nx, ny, me.z, me.w);
  }
}

// The default pass: the same sums as k_grid_pass (the reference), in two phases a row.
// First each candidate gets only the overlap test (a hair wide, as the CPU naive block
// test), 32 candidates at a time into a bit mask; then the square root and division run for
// the marked ones alone, in candidate order. A pair apart adds exactly nothing, so the
// result is the reference pass's bit for bit; but a warp no longer pays the contact's
// arithmetic for every candidate of its longest-listed lane, only for its most-touched.
// kOut: kToPack writes the next pass's input; kToState, the last pass, the state's x, y and,
// after the boundary, px, py; kToStateThenIntegrate goes on into the next substep's
// integration and cell key (k_integrate_key's work, the same arithmetic), saving that
// kernel's pass over the state in every substep but a call's first.
enum PassOut { kToPack, kToState, kToStateThenIntegrate };
struct PassState {
  float *x, *y, *px, *py;
  const float *ax, *ay;              // kToStateThenIntegrate: user forces, or null
  std::uint32_t *key, *idx, *count;  // kToStateThenIntegrate: the next substep's keys
};
template <int kOut>
__global__ void __launch_bounds__(1024) k_grid_pass_split(SubstepParams sp, DevGrid g,
                            std::uint32_t n, const std::uint32_t* __restrict__ key,
                            const std::uint32_t* __restrict__ start,
                            const float4* __restrict__ in, float4* __restrict__ out,
                            PassState st) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  const float4 me = in[k];
  const std::uint32_t ik = __float_as_uint(me.w);
  const std::uint32_t c = key[k];
  const int cx = static_cast<int>(c % static_cast<std::uint32_t>(g.cols));
  const int cy = static_cast<int>(c / static_cast<std::uint32_t>(g.cols));
  const int x0 = max(cx - 1, 0), x1 = min(cx + 1, g.cols - 1);
  float sx = 0.0f, sy = 0.0f;
  for (int yy = max(cy - 1, 0); yy <= min(cy + 1, g.rows - 1); ++yy) {
    const std::uint32_t row = static_cast<std::uint32_t>(yy) * static_cast<std::uint32_t>(g.cols);
    const std::uint32_t j1 = start[row + static_cast<std::uint32_t>(x1) + 1u];
    for (std::uint32_t j = start[row + static_cast<std::uint32_t>(x0)]; j < j1; j += 32u) {
      const std::uint32_t e = min(j1, j + 32u);
      unsigned hits = 0u;
      for (std::uint32_t t = j; t < e; ++t) {
        const float4 o = in[t];
        const float dx = me.x - o.x;
        const float dy = me.y - o.y;
        const float rr = (me.z + o.z) * 1.0001f;
        hits |= (t != k && dx * dx + dy * dy < rr * rr ? 1u : 0u) << (t - j);
      }
      while (hits != 0u) {
        const std::uint32_t t = j + static_cast<std::uint32_t>(__ffs(static_cast<int>(hits)) - 1);
        hits &= hits - 1u;
        const float4 o = in[t];
        float pxa, pya;
        contact_push_a(me.x, me.y, me.z, o.x, o.y, o.z, sp.response,
                       ik < __float_as_uint(o.w), pxa, pya);
        sx += pxa;
        sy += pya;
      }
    }
  }
  float nx = me.x + sx, ny = me.y + sy;
  if constexpr (kOut == kToPack) {
    out[k] = make_float4(nx, ny, me.z, me.w);
  } else {
    float pxk = st.px[k], pyk = st.py[k];
    boundary_one(sp, nx, ny, pxk, pyk, me.z);
    if constexpr (kOut == kToStateThenIntegrate)
      integrate_key_one(sp, g, k, nx, ny, pxk, pyk, st.ax, st.ay, st.key, st.idx, st.count);
    st.px[k] = pxk;
    st.py[k] = pyk;
    st.x[k] = nx;
    st.y[k] = ny;
  }
}

// dst[id[k]] = src[k]: the sorted state back in index order, for download.
__global__ void k_unsort(std::uint32_t n, const std::uint32_t* __restrict__ id, StatePtrs src,
                         StatePtrs dst) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  const std::uint32_t i = id[k];
  dst.x[i] = src.x[k];
  dst.y[i] = src.y[k];
  dst.px[i] = src.px[k];
  dst.py[i] = src.py[k];
}

__global__ void k_iota(std::uint32_t first, std::uint32_t n, std::uint32_t* __restrict__ id) {
  const std::uint32_t k = first + blockIdx.x * blockDim.x + threadIdx.x;
  if (k < n) id[k] = k;
}

// ---- host side -------------------------------------------------------------------------

// Per-particle device arrays. ax/ay are kept only while some particle has a user force.
struct DevState {
  DeviceBuffer<float> x, y, px, py, ax, ay, r;
  DeviceBuffer<std::uint32_t> id;
  std::size_t bytes() const {
    return x.bytes() + y.bytes() + px.bytes() + py.bytes() + ax.bytes() + ay.bytes() + r.bytes() +
           id.bytes();
  }
  // Keeps the first `keep` of each array in use: ax/ay only with forces (otherwise nothing
  // ever wrote them, and copying them would read uninitialised memory), id only with_id.
  Status reserve(std::size_t cap, std::size_t keep, bool with_id, bool forces) {
    for (auto* b : {&x, &y, &px, &py, &r})
      if (Status s = b->reserve(cap, keep); !s) return s;
    for (auto* b : {&ax, &ay})
      if (Status s = b->reserve(cap, forces ? keep : 0); !s) return s;
    if (with_id)
      if (Status s = id.reserve(cap, keep); !s) return s;
    return {};
  }
  StatePtrs ptrs(bool forces) {
    return StatePtrs{x.data(), y.data(), px.data(), py.data(), forces ? ax.data() : nullptr,
                     forces ? ay.data() : nullptr, r.data(), id.data()};
  }
};

// Events around kernel groups, read after the step when profiling.
class Profiler {
 public:
  ~Profiler() {
    for (auto& e : events_) cudaEventDestroy(e);
  }
  // Starts group `g` (0..StepStats::kMaxKernels-1), which moves at least `bytes`.
  void begin(bool on, int g, double bytes) {
    if (!on) return;
    mark(on);
    group_.push_back(g);
    bytes_.push_back(bytes);
  }
  void end(bool on) { mark(on); }
  // Adds the time and bytes of each group since the first begin() to stats.
  Status collect(StepStats& st, const char* const* names) {
    if (events_used_ == 0) return {};
    SPATIA_CUDA_TRY(cudaEventSynchronize(events_[events_used_ - 1]));
    for (std::size_t k = 0; k < group_.size(); ++k) {
      float ms = 0.0f;
      SPATIA_CUDA_TRY(cudaEventElapsedTime(&ms, events_[2 * k], events_[2 * k + 1]));
      KernelStat& ks = st.kernels[group_[k]];
      ks.name = names[group_[k]];
      ks.seconds += ms * 1e-3;
      ks.bytes += bytes_[k];
      st.kernel_count = std::max(st.kernel_count, group_[k] + 1);
    }
    group_.clear();
    bytes_.clear();
    events_used_ = 0;
    return {};
  }

 private:
  void mark(bool on) {
    if (!on) return;
    if (events_used_ == events_.size()) {
      cudaEvent_t e;
      if (cudaEventCreate(&e) != cudaSuccess) return;  // timing only; not worth failing the step
      events_.push_back(e);
    }
    cudaEventRecord(events_[events_used_++]);
  }
  std::vector<cudaEvent_t> events_;
  std::size_t events_used_ = 0;
  std::vector<int> group_;
  std::vector<double> bytes_;
};

// Common parts of the three backends: state in device memory, upload/download.
class GpuSolverBase : public Solver {
 public:
  explicit GpuSolverBase(bool with_id) : with_id_(with_id) {}
  bool owns_state() const override { return true; }
  std::size_t heap_bytes() const override { return 0; }

  Status upload(const ParticleArrays& p, std::size_t first) override {
    const std::size_t n = p.size();
    if (first > n_) first = n_;
    if (first == 0) forces_ = false;
    const bool need_forces = forces_ || any_force(p, first);
    if (n > cap_) {
      const std::size_t cap = std::max(n, cap_ * 2);
      if (Status s = state_.reserve(cap, first, with_id_, forces_); !s) return s;
      if (Status s = grow(cap, first); !s) return s;
      cap_ = cap;
    }
    if (need_forces && !forces_ && first > 0) {  // forces appear: earlier particles have none
      SPATIA_CUDA_TRY(cudaMemset(state_.ax.data(), 0, first * sizeof(float)));
      SPATIA_CUDA_TRY(cudaMemset(state_.ay.data(), 0, first * sizeof(float)));
    }
    forces_ = need_forces;
    const std::size_t m = n - first;
    if (m > 0) {
      struct Pair {
        float* dst;
        const std::vector<float>* src;
      };
      std::vector<Pair> arrays{{state_.x.data(), &p.x},  {state_.y.data(), &p.y},
                               {state_.px.data(), &p.px}, {state_.py.data(), &p.py},
                               {state_.r.data(), &p.r}};
      if (forces_) {
        arrays.push_back({state_.ax.data(), &p.ax});
        arrays.push_back({state_.ay.data(), &p.ay});
      }
      for (const Pair& a : arrays) {
        SPATIA_CUDA_TRY(cudaMemcpy(a.dst + first, a.src->data() + first, m * sizeof(float),
                                   cudaMemcpyHostToDevice));
      }
      if (with_id_) {
        k_iota<<<blocks_for(m, 256), 256>>>(static_cast<std::uint32_t>(first),
                                            static_cast<std::uint32_t>(n), state_.id.data());
        SPATIA_CUDA_LAUNCHED("k_iota");
      }
    }
    n_ = n;
    return {};
  }

  Status download(ParticleArrays& p) override {
    if (n_ == 0) return {};
    if (p.size() < n_) return Error{ErrorCode::internal, "GPU download: host arrays too small"};
    DevState* from = &state_;
    if (with_id_) {
      // The state is in cell order: put it back in index order first (into spare buffers).
      k_unsort<<<blocks_for(n_, 256), 256>>>(static_cast<std::uint32_t>(n_), state_.id.data(),
                                            state_.ptrs(false), spare()->ptrs(false));
      SPATIA_CUDA_LAUNCHED("k_unsort");
      from = spare();
    }
    const std::pair<std::vector<float>*, const float*> arrays[] = {
        {&p.x, from->x.data()}, {&p.y, from->y.data()}, {&p.px, from->px.data()},
        {&p.py, from->py.data()}};
    for (const auto& a : arrays) {
      SPATIA_CUDA_TRY(cudaMemcpy(a.first->data(), a.second, n_ * sizeof(float),
                                 cudaMemcpyDeviceToHost));
    }
    return {};
  }

  std::size_t device_bytes() const override { return state_.bytes() + extra_bytes(); }

 protected:
  // Makes the backend's own buffers fit `cap` particles (keeping the first `keep`).
  virtual Status grow(std::size_t cap, std::size_t keep) = 0;
  virtual std::size_t extra_bytes() const = 0;
  // grid-gpu: a second state of the same capacity.
  virtual DevState* spare() { return nullptr; }

  DevState state_;
  std::size_t n_ = 0;    // particles on the device
  std::size_t cap_ = 0;  // their capacity
  bool forces_ = false;  // ax/ay are in use
  bool with_id_;
  Profiler prof_;
};

unsigned grid_blocks(std::size_t n, int block) { return blocks_for(n, block); }

// ---- naive-gpu ----
class NaiveGpu final : public GpuSolverBase {
 public:
  NaiveGpu() : GpuSolverBase(false) {}
  Backend backend() const override { return Backend::naive_gpu; }

  Status run_substeps(const WorldDef& def, const GridSpec&, int count, bool profile,
                      StepStats& st, ThreadPool&, ParticleArrays&) override {
    if (n_ == 0) return {};
    Stopwatch sw;
    const SubstepParams sp = make_substep_params(def);
    const auto n = static_cast<std::uint32_t>(n_);
    const int bs = def.gpu_block_size;
    const unsigned nb = grid_blocks(n_, bs);
    const std::size_t smem = 3 * sizeof(float) * static_cast<std::size_t>(bs);
    const double nd = static_cast<double>(n_);
    // integrate: x,y,px,py read+written (+ax,ay); a pass: copy + read 3, write 4 (last).
    const double bytes[] = {nd * (32.0 + (forces_ ? 8.0 : 0.0)),
                            nd * def.iterations * (16.0 + 12.0 + 8.0) + nd * 16.0};
    for (int s = 0; s < count; ++s) {
      prof_.begin(profile, 0, bytes[0]);
      k_integrate<<<nb, bs>>>(sp, n, state_.x.data(), state_.y.data(), state_.px.data(),
                              state_.py.data(), forces_ ? state_.ax.data() : nullptr,
                              forces_ ? state_.ay.data() : nullptr);
      SPATIA_CUDA_LAUNCHED("k_integrate");
      prof_.end(profile);
      prof_.begin(profile, 1, bytes[1]);
      for (int it = 0; it < def.iterations; ++it) {
        // Snapshot the positions, then pass from the snapshot into the state.
        SPATIA_CUDA_TRY(cudaMemcpyAsync(jx_.data(), state_.x.data(), n_ * sizeof(float),
                                        cudaMemcpyDeviceToDevice));
        SPATIA_CUDA_TRY(cudaMemcpyAsync(jy_.data(), state_.y.data(), n_ * sizeof(float),
                                        cudaMemcpyDeviceToDevice));
        const bool last = it + 1 == def.iterations;
        if (def.reference_kernels) {
          k_naive_pass<<<nb, bs, smem>>>(sp, n, jx_.data(), jy_.data(), state_.r.data(),
                                         state_.x.data(), state_.y.data(), state_.px.data(),
                                         state_.py.data(), last);
          SPATIA_CUDA_LAUNCHED("k_naive_pass");
        } else {
          if (Status e = naive_warp_pass(sp, n, bs, last); !e) return e;
        }
      }
      prof_.end(profile);
    }
    SPATIA_CUDA_TRY(cudaDeviceSynchronize());
    st.resolve_s += sw.seconds();
    static const char* const names[] = {"integrate", "naive_pass"};
    return prof_.collect(st, names);
  }

 private:
  Status grow(std::size_t cap, std::size_t) override {
    if (Status s = jx_.reserve(cap); !s) return s;
    return jy_.reserve(cap);
  }
  std::size_t extra_bytes() const override { return jx_.bytes() + jy_.bytes(); }

  // The warp kernel with P particles a warp: one while a warp each fills the card (about
  // 4,000 warps on an H100), more as n grows, for fewer loads a pair. Blocks are whole
  // warps (block sizes under 32 become 32).
  Status naive_warp_pass(const SubstepParams& sp, std::uint32_t n, int block, bool last) {
    const int bs = std::max(32, block / 32 * 32);
    const int per_warp = n >= 65536u ? 4 : n >= 16384u ? 2 : 1;
    const std::size_t warps = (static_cast<std::size_t>(n) + per_warp - 1) / per_warp;
    const unsigned nb = blocks_for(warps * 32, bs);
    auto kernel = per_warp == 4 ? k_naive_warp<4> : per_warp == 2 ? k_naive_warp<2> : k_naive_warp<1>;
    kernel<<<nb, bs>>>(sp, n, jx_.data(), jy_.data(), state_.r.data(), state_.x.data(),
                       state_.y.data(), state_.px.data(), state_.py.data(), last);
    SPATIA_CUDA_LAUNCHED("k_naive_warp");
    return {};
  }
  DeviceBuffer<float> jx_, jy_;
};

// ---- grid-gpu-slots ----
class SlotsGpu final : public GpuSolverBase {
 public:
  SlotsGpu() : GpuSolverBase(false) {}
  Backend backend() const override { return Backend::grid_gpu_slots; }

  Status run_substeps(const WorldDef& def, const GridSpec& grid, int count, bool profile,
                      StepStats& st, ThreadPool&, ParticleArrays&) override {
    if (n_ == 0) return {};
    Stopwatch sw;
    const SubstepParams sp = make_substep_params(def);
    const DevGrid g = dev_grid(grid);
    const auto n = static_cast<std::uint32_t>(n_);
    const int cap = def.slot_capacity;
    const std::size_t cells = grid.cells();
    const std::size_t slot_count = cells * static_cast<std::size_t>(cap);
    if (slot_count > slots_.capacity()) {
      // The grid changed size: the one allocation outside upload, at a grid or capacity
      // change only.
      DeviceBuffer<std::uint32_t> fresh;
      if (Status s = fresh.reserve(slot_count); !s) return s;
      slots_.swap(fresh);
    }
    if (overflow_.capacity() < static_cast<std::size_t>(count)) {
      if (Status s = overflow_.reserve(std::max<std::size_t>(static_cast<std::size_t>(count), 16)); !s) return s;
    }
    SPATIA_CUDA_TRY(cudaMemsetAsync(overflow_.data(), 0, static_cast<std::size_t>(count) * sizeof(unsigned)));
    const int bs = def.gpu_block_size;
    const unsigned nb = grid_blocks(n_, bs);
    const double nd = static_cast<double>(n_);
    const double sd = static_cast<double>(slot_count) * 4.0;
    const double bytes[] = {nd * (32.0 + (forces_ ? 8.0 : 0.0)), sd + nd * 12.0,
                            def.iterations * (nd * 16.0 + sd + nd * 20.0), nd * 36.0};
    for (int s = 0; s < count; ++s) {
      prof_.begin(profile, 0, bytes[0]);
      k_integrate<<<nb, bs>>>(sp, n, state_.x.data(), state_.y.data(), state_.px.data(),
                              state_.py.data(), forces_ ? state_.ax.data() : nullptr,
                              forces_ ? state_.ay.data() : nullptr);
      SPATIA_CUDA_LAUNCHED("k_integrate");
      prof_.end(profile);
      prof_.begin(profile, 1, bytes[1]);
      SPATIA_CUDA_TRY(cudaMemsetAsync(slots_.data(), 0xff, slot_count * sizeof(std::uint32_t)));
      k_slots_insert<<<nb, bs>>>(g, n, cap, state_.x.data(), state_.y.data(), slots_.data(),
                                 overflow_.data() + s);
      SPATIA_CUDA_LAUNCHED("k_slots_insert");
      prof_.end(profile);
      prof_.begin(profile, 2, bytes[2]);
      float* in_x = state_.x.data();
      float* in_y = state_.y.data();
      float* out_x = jx_.data();
      float* out_y = jy_.data();
      for (int it = 0; it < def.iterations; ++it) {
        // Particles left out of the cells keep their position: copy all first.
        SPATIA_CUDA_TRY(cudaMemcpyAsync(out_x, in_x, n_ * sizeof(float), cudaMemcpyDeviceToDevice));
        SPATIA_CUDA_TRY(cudaMemcpyAsync(out_y, in_y, n_ * sizeof(float), cudaMemcpyDeviceToDevice));
        k_slots_pass<<<grid_blocks(cells, bs), bs>>>(sp, g, cap, slots_.data(), in_x, in_y,
                                                     state_.r.data(), out_x, out_y);
        SPATIA_CUDA_LAUNCHED("k_slots_pass");
        std::swap(in_x, out_x);
        std::swap(in_y, out_y);
      }
      if (in_x != state_.x.data()) {  // an odd number of passes: result is in jx/jy
        state_.x.swap(jx_);
        state_.y.swap(jy_);
      }
      prof_.end(profile);
      prof_.begin(profile, 3, bytes[3]);
      k_boundary<<<nb, bs>>>(sp, n, state_.x.data(), state_.y.data(), state_.px.data(),
                             state_.py.data(), state_.r.data());
      SPATIA_CUDA_LAUNCHED("k_boundary");
      prof_.end(profile);
    }
    std::vector<unsigned> over(static_cast<std::size_t>(count));
    SPATIA_CUDA_TRY(cudaMemcpy(over.data(), overflow_.data(), over.size() * sizeof(unsigned),
                               cudaMemcpyDeviceToHost));
    for (unsigned o : over) st.grid_overflow = std::max<std::size_t>(st.grid_overflow, o);
    st.resolve_s += sw.seconds();
    static const char* const names[] = {"integrate", "slots_insert", "slots_pass", "boundary"};
    return prof_.collect(st, names);
  }

 private:
  Status grow(std::size_t cap, std::size_t) override {
    if (Status s = jx_.reserve(cap); !s) return s;
    return jy_.reserve(cap);
  }
  std::size_t extra_bytes() const override {
    return jx_.bytes() + jy_.bytes() + slots_.bytes() + overflow_.bytes();
  }
  DeviceBuffer<float> jx_, jy_;
  DeviceBuffer<std::uint32_t> slots_;
  DeviceBuffer<unsigned> overflow_;
};

// ---- grid-gpu ----
class GridGpu final : public GpuSolverBase {
 public:
  GridGpu() : GpuSolverBase(true) {}
  Backend backend() const override { return Backend::grid_gpu; }

  ~GridGpu() override {
    drop_graph();
    if (stream_) cudaStreamDestroy(stream_);
  }

  Status run_substeps(const WorldDef& def, const GridSpec& grid, int count, bool profile,
                      StepStats& st, ThreadPool&, ParticleArrays&) override {
    if (n_ == 0) return {};
    Stopwatch sw;
    const SubstepParams sp = make_substep_params(def);
    const DevGrid g = dev_grid(grid);
    const std::size_t cells = grid.cells();
    if (cells + 1 > start_.capacity()) {  // at a grid change only
      DeviceBuffer<std::uint32_t> fresh_start, fresh_count;
      if (Status s = fresh_start.reserve(cells + 1); !s) return s;
      if (Status s = fresh_count.reserve(cells + 1); !s) return s;
      start_.swap(fresh_start);
      count_.swap(fresh_count);
    }
    int bits = 1;
    while (bits < 32 && (std::size_t{1} << bits) < cells) ++bits;
    const bool radix = def.reference_kernels;
    if (Status s = sort_storage(radix, bits, cells); !s) return s;
    if (!stream_) SPATIA_CUDA_TRY(cudaStreamCreate(&stream_));
    // A frame is some 60 launches; at a million particles and below their overhead is a
    // good part of it, so an even number of substeps (which leaves the buffers where they
    // started) is captured once into a CUDA graph and replayed while nothing changes.
    // Profiling needs events between the groups, so it launches them one by one.
    if (profile || count % 2 != 0) {
      if (Status s = enqueue(def, sp, g, cells, radix, bits, count, profile); !s) return s;
    } else {
      GraphKey key;
      std::memset(&key, 0, sizeof key);  // padding too: keys are compared bytewise
      key.sp = sp;
      key.g = g;
      key.n = n_;
      key.cells = cells;
      key.count = count;
      key.block = def.gpu_block_size;
      key.iterations = def.iterations;
      key.bits = bits;
      key.radix = radix;
      key.forces = forces_;
      // Every buffer the launches name: a graph replays raw pointers.
      key.state = state_.ptrs(forces_);
      key.alt = alt_.ptrs(forces_);
      const void* buffers[] = {pack_[0].data(), pack_[1].data(), key_.data(), idx_.data(),
                               key_sorted_.data(), idx_sorted_.data(), start_.data(),
                               count_.data(), temp_.data()};
      static_assert(sizeof buffers == sizeof key.buffers);
      std::memcpy(key.buffers, buffers, sizeof buffers);
      if (!graph_exec_ || std::memcmp(&key, &graph_key_, sizeof key) != 0) {
        drop_graph();
        SPATIA_CUDA_TRY(cudaStreamBeginCapture(stream_, cudaStreamCaptureModeThreadLocal));
        Status queued = enqueue(def, sp, g, cells, radix, bits, count, false);
        cudaGraph_t graph = nullptr;
        const cudaError_t ended = cudaStreamEndCapture(stream_, &graph);
        if (!queued) {
          if (graph) cudaGraphDestroy(graph);
          return queued;
        }
        SPATIA_CUDA_TRY(ended);
        const cudaError_t made = cudaGraphInstantiate(&graph_exec_, graph, 0);
        cudaGraphDestroy(graph);
        if (made != cudaSuccess) graph_exec_ = nullptr;
        SPATIA_CUDA_TRY(made);
        std::memcpy(&graph_key_, &key, sizeof key);
      }
      SPATIA_CUDA_TRY(cudaGraphLaunch(graph_exec_, stream_));
    }
    SPATIA_CUDA_TRY(cudaStreamSynchronize(stream_));
    st.resolve_s += sw.seconds();
    // With the integration fused into the last pass, integrate_key is a call's first
    // substep only, and grid_pass holds the others' integration.
    static const char* const names[] = {"integrate_key", "sort", "reorder", "grid_pass"};
    return prof_.collect(st, names);
  }

 private:
  // The launches of `count` substeps, on stream_. The host-side buffer swaps happen here as
  // the launches are queued, so a capture records the same sequence.
  Status enqueue(const WorldDef& def, const SubstepParams& sp, const DevGrid& g,
                 std::size_t cells, bool radix, int bits, int count, bool profile) {
    const auto n = static_cast<std::uint32_t>(n_);
    const auto nc = static_cast<std::uint32_t>(cells);
    const int bs = def.gpu_block_size;
    const unsigned nb = grid_blocks(n_, bs);
    const std::size_t count_bytes = (cells + 1) * sizeof(std::uint32_t);
    // The fewest bytes each must move: integrate_key reads 16 (+8), writes 16 + key + idx
    // (and counts into the cells); the sort reads and writes (key, idx) once (the counting
    // sort: the counts zeroed, read and the starts written, key, rank and the slot); reorder
    // reads keys, the order and the state (28 (+8)), writes px, py, r, id (+8), the packed
    // float4 and the key (the radix path: the cell starts); a pass reads key and a float4
    // and writes a float4, the last x, y, and px, py after reading them (fused with the next
    // integration: also ax, ay read and key, idx written, and the counts zeroed).
    const double nd = static_cast<double>(n_);
    const double cd = static_cast<double>(cells);
    const double f = forces_ ? 8.0 : 0.0;
    const double integrate_bytes = nd * (16.0 + f + 24.0);
    const double sort_bytes = radix ? nd * 16.0 : cd * 12.0 + nd * 12.0;
    const double reorder_bytes =
        nd * (8.0 + 28.0 + f + 16.0 + f + 16.0) + (radix ? cd * 4.0 : 0.0);
    const double pass_bytes = nd * (def.iterations * 36.0 + 16.0 - 8.0);
    const double fused_bytes = pass_bytes + nd * (f + 8.0) + cd * 4.0;
    for (int s = 0; s < count; ++s) {
      // The reference path (radix) keeps the kernels apart; the default integrates a
      // substep's particles in the last pass of the one before.
      const bool integrated = !radix && s > 0;
      const bool integrate_next = !radix && s + 1 < count;
      if (!integrated) {
        prof_.begin(profile, 0, integrate_bytes);
        if (!radix) SPATIA_CUDA_TRY(cudaMemsetAsync(count_.data(), 0, count_bytes, stream_));
        k_integrate_key<<<nb, bs, 0, stream_>>>(sp, g, n, state_.x.data(), state_.y.data(),
                                                state_.px.data(), state_.py.data(),
                                                forces_ ? state_.ax.data() : nullptr,
                                                forces_ ? state_.ay.data() : nullptr,
                                                key_.data(), idx_.data(),
                                                radix ? nullptr : count_.data());
        SPATIA_CUDA_LAUNCHED("k_integrate_key");
        prof_.end(profile);
      }
      prof_.begin(profile, 1, sort_bytes);
      std::size_t temp_bytes = temp_.capacity();
      if (radix) {
        SPATIA_CUDA_TRY(cub::DeviceRadixSort::SortPairs(temp_.data(), temp_bytes, key_.data(),
                                                        key_sorted_.data(), idx_.data(),
                                                        idx_sorted_.data(), n_, 0, bits, stream_));
      } else {
        // count_[cells] stays 0, so start_[cells] = n.
        SPATIA_CUDA_TRY(cub::DeviceScan::ExclusiveSum(temp_.data(), temp_bytes, count_.data(),
                                                      start_.data(), cells + 1, stream_));
        k_scatter<<<nb, bs, 0, stream_>>>(n, key_.data(), idx_.data(), start_.data(),
                                          idx_sorted_.data());
        SPATIA_CUDA_LAUNCHED("k_scatter");
      }
      prof_.end(profile);
      prof_.begin(profile, 2, reorder_bytes);
      if (radix) {
        k_reorder<<<nb, bs, 0, stream_>>>(n, nc, key_sorted_.data(), idx_sorted_.data(),
                                          state_.ptrs(forces_), alt_.ptrs(forces_),
                                          pack_[0].data(), start_.data());
        SPATIA_CUDA_LAUNCHED("k_reorder");
      } else {
        k_place<<<nb, bs, 0, stream_>>>(n, key_.data(), start_.data(), idx_sorted_.data(),
                                        state_.ptrs(forces_), alt_.ptrs(forces_),
                                        pack_[0].data(), key_sorted_.data());
        SPATIA_CUDA_LAUNCHED("k_place");
      }
      swap_states();
      prof_.end(profile);
      prof_.begin(profile, 3, integrate_next ? fused_bytes : pass_bytes);
      for (int it = 0; it < def.iterations; ++it) {
        const float4* in = pack_[it % 2].data();
        float4* out = pack_[(it + 1) % 2].data();
        const bool last = it + 1 == def.iterations;
        if (radix) {
          auto kernel = last ? k_grid_pass<true> : k_grid_pass<false>;
          kernel<<<nb, bs, 0, stream_>>>(sp, g, n, key_sorted_.data(), start_.data(), in, out,
                                         state_.x.data(), state_.y.data(), state_.px.data(),
                                         state_.py.data());
          SPATIA_CUDA_LAUNCHED("k_grid_pass");
          continue;
        }
        // The counts were read by this substep's scan; the fused pass counts the next's.
        if (last && integrate_next)
          SPATIA_CUDA_TRY(cudaMemsetAsync(count_.data(), 0, count_bytes, stream_));
        const PassState out_state{state_.x.data(), state_.y.data(), state_.px.data(),
                                  state_.py.data(), forces_ ? state_.ax.data() : nullptr,
                                  forces_ ? state_.ay.data() : nullptr, key_.data(),
                                  idx_.data(), count_.data()};
        auto kernel = !last            ? k_grid_pass_split<kToPack>
                      : integrate_next ? k_grid_pass_split<kToStateThenIntegrate>
                                       : k_grid_pass_split<kToState>;
        kernel<<<nb, bs, 0, stream_>>>(sp, g, n, key_sorted_.data(), start_.data(), in, out,
                                       out_state);
        SPATIA_CUDA_LAUNCHED("k_grid_pass_split");
      }
      prof_.end(profile);
    }
    return {};
  }

  struct GraphKey {
    SubstepParams sp;
    DevGrid g;
    std::size_t n, cells;
    int count, block, iterations, bits;
    bool radix, forces;
    StatePtrs state, alt;
    const void* buffers[9];
  };
  void drop_graph() {
    if (graph_exec_) cudaGraphExecDestroy(graph_exec_);
    graph_exec_ = nullptr;
  }

  Status grow(std::size_t cap, std::size_t) override {
    if (Status s = alt_.reserve(cap, 0, true, false); !s) return s;
    for (auto& b : pack_)
      if (Status s = b.reserve(cap); !s) return s;
    for (auto* b : {&key_, &idx_, &key_sorted_, &idx_sorted_})
      if (Status s = b->reserve(cap); !s) return s;
    sort_n_ = 0;  // the sort's scratch depends on n
    return {};
  }
  std::size_t extra_bytes() const override {
    return alt_.bytes() + pack_[0].bytes() + pack_[1].bytes() + key_.bytes() + idx_.bytes() +
           key_sorted_.bytes() + idx_sorted_.bytes() + start_.bytes() + count_.bytes() +
           temp_.bytes();
  }
  DevState* spare() override { return &alt_; }  // alt_ is free between steps

  // CUB's scratch: for sorting cap_ pairs on `bits` bits (the reference order), or for
  // scanning cells + 1 counts; sized on upload or a grid change.
  Status sort_storage(bool radix, int bits, std::size_t cells) {
    const std::size_t what = radix ? static_cast<std::size_t>(bits) : ~cells;
    if (what == sort_what_ && sort_n_ == cap_) return {};
    std::size_t need = 0;
    if (radix) {
      SPATIA_CUDA_TRY(cub::DeviceRadixSort::SortPairs(nullptr, need, key_.data(),
                                                      key_sorted_.data(), idx_.data(),
                                                      idx_sorted_.data(), cap_, 0, bits));
    } else {
      SPATIA_CUDA_TRY(cub::DeviceScan::ExclusiveSum(nullptr, need, count_.data(), start_.data(),
                                                    cells + 1));
    }
    if (need > temp_.capacity()) {
      DeviceBuffer<unsigned char> fresh;
      if (Status s = fresh.reserve(need); !s) return s;
      temp_.swap(fresh);
    }
    sort_what_ = what;
    sort_n_ = cap_;
    return {};
  }
  void swap_states() {
    state_.x.swap(alt_.x);
    state_.y.swap(alt_.y);
    state_.px.swap(alt_.px);
    state_.py.swap(alt_.py);
    state_.r.swap(alt_.r);
    state_.id.swap(alt_.id);
    if (forces_) {
      state_.ax.swap(alt_.ax);
      state_.ay.swap(alt_.ay);
    }
  }

  DevState alt_;
  DeviceBuffer<float4> pack_[2];  // (x, y, r, id) in cell order, the passes' input and output
  // key_: each particle's cell; idx_: its rank in the cell (counting sort) or its index
  // (radix sort); idx_sorted_: the scatter's slots (or the radix sort's order);
  // key_sorted_: the cells in the new order; start_[c]: where cell c begins, cells + 1 of
  // them; count_: the cells' counts.
  DeviceBuffer<std::uint32_t> key_, idx_, key_sorted_, idx_sorted_, start_, count_;
  DeviceBuffer<unsigned char> temp_;
  std::size_t sort_what_ = 0;
  std::size_t sort_n_ = 0;
  cudaStream_t stream_ = nullptr;
  cudaGraphExec_t graph_exec_ = nullptr;
  GraphKey graph_key_{};
};

}  // namespace
}  // namespace gpu

Result<double> measure_gpu_copy_bandwidth() {
  if (!gpu::device_info().present) {
    return Error{ErrorCode::unsupported, gpu::cat("no copy bandwidth: ", gpu::device_info().text)};
  }
  const std::size_t bytes = std::size_t{256} << 20;
  gpu::DeviceBuffer<unsigned char> a, b;
  if (Status s = a.reserve(bytes); !s) return s.error();
  if (Status s = b.reserve(bytes); !s) return s.error();
  SPATIA_CUDA_TRY(cudaMemset(a.data(), 1, bytes));  // not zeros
  cudaEvent_t e0, e1;
  SPATIA_CUDA_TRY(cudaEventCreate(&e0));
  SPATIA_CUDA_TRY(cudaEventCreate(&e1));
  std::vector<double> rates;
  bool failed = false;
  Error err;
  for (int k = 0; k < 22 && !failed; ++k) {
    cudaEventRecord(e0);
    const cudaError_t e = cudaMemcpyAsync(k % 2 ? a.data() : b.data(), k % 2 ? b.data() : a.data(),
                                          bytes, cudaMemcpyDeviceToDevice);
    cudaEventRecord(e1);
    float ms = 0.0f;
    if (e != cudaSuccess || cudaEventSynchronize(e1) != cudaSuccess ||
        cudaEventElapsedTime(&ms, e0, e1) != cudaSuccess) {
      failed = true;
      err = gpu::cuda_error(e != cudaSuccess ? e : cudaGetLastError(), "copy bandwidth");
    } else if (k >= 2) {  // the first two warm up
      rates.push_back(2.0 * static_cast<double>(bytes) / (ms * 1e-3));
    }
  }
  cudaEventDestroy(e0);
  cudaEventDestroy(e1);
  if (failed) return err;
  std::sort(rates.begin(), rates.end());
  return rates[rates.size() / 2];
}

Result<std::unique_ptr<Solver>> make_gpu_solver(Backend b) {
  const gpu::DeviceInfo& info = gpu::device_info();
  if (!info.present) {
    return Error{ErrorCode::unsupported,
                 gpu::cat("backend '", backend_name(b), "' is not available: ", info.text)};
  }
  switch (b) {
    case Backend::naive_gpu:
      return std::unique_ptr<Solver>(std::make_unique<gpu::NaiveGpu>());
    case Backend::grid_gpu_slots:
      return std::unique_ptr<Solver>(std::make_unique<gpu::SlotsGpu>());
    case Backend::grid_gpu:
      return std::unique_ptr<Solver>(std::make_unique<gpu::GridGpu>());
    default:
      return Error{ErrorCode::internal, "make_gpu_solver: not a GPU backend"};
  }
}

}  // namespace spatia::particles
