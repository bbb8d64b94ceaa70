// pairs.cu — the pair query on the GPU, in double precision like the CPU's (pairs.cpp).
//
// Both backends count each circle's partners first, turn the counts into output offsets
// with a prefix sum, and then write the pairs, so the output is allocated once at its exact
// size. naive-gpu: thread i tests every j > i (tiles through shared memory) and writes its
// pairs in j order, so the output is sorted as written. grid-gpu: the CPU's size classes
// (pair_grid.hpp), each with its own PairGrid, their cells numbered one after the other, so
// one radix sort by cell puts every class's circles in cell order; a thread per circle scans
// the 3×3 cells of its class's grid for partners with a larger index, and the cells of each
// class of smaller circles that its reach covers for every partner there (each pair across
// classes is found once, from the larger circle's side); the pairs are then radix-sorted as
// 64-bit (i, j) keys.
#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>

#include <cstdint>
#include <vector>

#include "../gpu.hpp"
#include "../pair_grid.hpp"
#include "cuda_util.cuh"

namespace spatia::particles::gpu {
namespace {

using u64 = unsigned long long;
constexpr int kBlock = 256;

// ---- naive ----
// kWrite false: counts[i] = partners j > i. true: writes them at out[offset[i]...].
template <bool kWrite>
__global__ void k_naive_pairs(std::uint32_t n, const double* __restrict__ x,
                              const double* __restrict__ y, const double* __restrict__ r,
                              u64* __restrict__ counts, const u64* __restrict__ offset,
                              uint2* __restrict__ out) {
  __shared__ double tx[kBlock], ty[kBlock], tr[kBlock];
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  const bool active = i < n;
  const double xi = active ? x[i] : 0.0, yi = active ? y[i] : 0.0, ri = active ? r[i] : 0.0;
  u64 found = 0;
  u64 at = kWrite && active ? offset[i] : 0;
  // Tiles from this block's first particle on: earlier ones cannot be a j > i.
  for (std::uint32_t base = blockIdx.x * blockDim.x; base < n; base += blockDim.x) {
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
        if (jj > i && circles_overlap(xi, yi, ri, tx[t], ty[t], tr[t])) {
          if (kWrite) out[at++] = make_uint2(i, jj);
          ++found;
        }
      }
    }
    __syncthreads();
  }
  if (!kWrite && active) counts[i] = found;
}

// ---- grid ----
// The size classes present, in order (largest radii first), each a grid whose cells are
// numbered from `base`.
struct PairClass {
  PairGrid g;
  std::uint32_t base = 0;
  double rmax = 0.0;
};
struct PairClasses {
  PairClass c[kSizeClasses];
  int count = 0;
  std::uint32_t cells = 0;  // of all classes
};

__global__ void k_pair_keys(PairClasses cl, std::uint32_t n, const double* __restrict__ x,
                            const double* __restrict__ y, const std::uint8_t* __restrict__ cls,
                            std::uint32_t* __restrict__ key, std::uint32_t* __restrict__ idx) {
  const std::uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const PairClass& c = cl.c[cls[i]];
  key[i] = c.base + c.g.key(x[i], y[i]);
  idx[i] = i;
}

// sorted[k] = circle idx[k]; start[c] = the first k whose key is >= c (start[cells] = n).
__global__ void k_pair_gather(std::uint32_t n, std::uint32_t cells,
                              const std::uint32_t* __restrict__ key,
                              const std::uint32_t* __restrict__ idx, const double* __restrict__ x,
                              const double* __restrict__ y, const double* __restrict__ r,
                              double3* __restrict__ sorted, std::uint32_t* __restrict__ start) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  const std::uint32_t i = idx[k];
  sorted[k] = make_double3(x[i], y[i], r[i]);
  const std::uint32_t c = key[k];
  if (k == 0 || key[k - 1] != c) {  // k starts c and the empty cells before it
    for (std::uint32_t q = k == 0 ? 0u : key[k - 1] + 1u; q <= c; ++q) start[q] = k;
  }
  if (k + 1 == n)
    for (std::uint32_t q = c + 1; q <= cells; ++q) start[q] = n;
}

// Circle k (sorted) against the circles of class `c` in cells [x0, x1] x [y0, y1] of its
// grid; `after` keeps only partners with a larger index (pairs within a class).
template <bool kWrite>
__device__ inline void scan_cells(const PairClass& c, int x0, int x1, int y0, int y1,
                                  std::uint32_t i, const double3& a, bool after,
                                  const std::uint32_t* __restrict__ idx,
                                  const double3* __restrict__ sorted,
                                  const std::uint32_t* __restrict__ start, u64& found,
                                  u64* __restrict__ out, u64& at) {
  for (int yy = y0; yy <= y1; ++yy) {
    const std::uint32_t row = c.base + static_cast<std::uint32_t>(yy) * static_cast<std::uint32_t>(c.g.cols);
    const std::uint32_t t1 = start[row + static_cast<std::uint32_t>(x1) + 1u];
    for (std::uint32_t t = start[row + static_cast<std::uint32_t>(x0)]; t < t1; ++t) {
      const std::uint32_t j = idx[t];
      if (after && j <= i) continue;
      const double3 b = sorted[t];
      if (circles_overlap(a.x, a.y, a.z, b.x, b.y, b.z)) {
        if (kWrite) out[at++] = i < j ? (static_cast<u64>(i) << 32) | j : (static_cast<u64>(j) << 32) | i;
        ++found;
      }
    }
  }
}

template <bool kWrite>
__global__ void k_grid_pairs(PairClasses cl, std::uint32_t n, const std::uint8_t* __restrict__ cls,
                             const std::uint32_t* __restrict__ key,
                             const std::uint32_t* __restrict__ idx,
                             const double3* __restrict__ sorted,
                             const std::uint32_t* __restrict__ start, u64* __restrict__ counts,
                             const u64* __restrict__ offset, u64* __restrict__ out) {
  const std::uint32_t k = blockIdx.x * blockDim.x + threadIdx.x;
  if (k >= n) return;
  const std::uint32_t i = idx[k];
  const double3 a = sorted[k];
  const int own = cls[i];
  const PairClass& c = cl.c[own];
  const std::uint32_t local = key[k] - c.base;
  const int cx = static_cast<int>(local % static_cast<std::uint32_t>(c.g.cols));
  const int cy = static_cast<int>(local / static_cast<std::uint32_t>(c.g.cols));
  u64 found = 0;
  u64 at = kWrite ? offset[k] : 0;
  scan_cells<kWrite>(c, max(cx - 1, 0), min(cx + 1, c.g.cols - 1), max(cy - 1, 0),
                     min(cy + 1, c.g.rows - 1), i, a, true, idx, sorted, start, found, out, at);
  for (int s = own + 1; s < cl.count; ++s) {  // the classes of smaller circles
    const PairClass& sc = cl.c[s];
    const PairGrid& g = sc.g;
    const double reach = a.z + sc.rmax;
    scan_cells<kWrite>(sc, g.coord(a.x - reach, g.lox, g.cols), g.coord(a.x + reach, g.lox, g.cols),
                       g.coord(a.y - reach, g.loy, g.rows), g.coord(a.y + reach, g.loy, g.rows), i,
                       a, false, idx, sorted, start, found, out, at);
  }
  if (!kWrite) counts[k] = found;
}

// The classes of the circles (the CPU grid's SizeClasses) and each circle's.
PairClasses make_classes(const Circles& c, std::vector<std::uint8_t>& of) {
  const std::size_t n = c.size();
  const SizeClasses class_of = SizeClasses::of(c);
  PairGrid::Extent ext[kSizeClasses];
  of.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const int s = class_of(c.r[i]);
    of[i] = static_cast<std::uint8_t>(s);
    ext[s].add(c.x[i], c.y[i], c.r[i]);
  }
  PairClasses cl;
  int dense[kSizeClasses] = {};
  for (int s = 0; s < kSizeClasses; ++s) {
    if (ext[s].n == 0) continue;
    PairClass& pc = cl.c[cl.count];
    pc.g = PairGrid::layout(ext[s]);
    pc.base = cl.cells;
    pc.rmax = ext[s].rmax;
    cl.cells += static_cast<std::uint32_t>(pc.g.cells());
    dense[s] = cl.count++;
  }
  for (auto& s : of) s = static_cast<std::uint8_t>(dense[s]);
  return cl;
}

// offsets = exclusive prefix sum of counts; returns the total.
Result<u64> scan_counts(DeviceBuffer<u64>& counts, DeviceBuffer<u64>& offsets, std::size_t n) {
  std::size_t temp_bytes = 0;
  SPATIA_CUDA_TRY(cub::DeviceScan::ExclusiveSum(nullptr, temp_bytes, counts.data(), offsets.data(), n));
  DeviceBuffer<unsigned char> temp;
  if (Status s = temp.reserve(std::max<std::size_t>(temp_bytes, 1)); !s) return s.error();
  SPATIA_CUDA_TRY(cub::DeviceScan::ExclusiveSum(temp.data(), temp_bytes, counts.data(), offsets.data(), n));
  u64 last_offset = 0, last_count = 0;
  SPATIA_CUDA_TRY(cudaMemcpy(&last_offset, offsets.data() + n - 1, sizeof(u64), cudaMemcpyDeviceToHost));
  SPATIA_CUDA_TRY(cudaMemcpy(&last_count, counts.data() + n - 1, sizeof(u64), cudaMemcpyDeviceToHost));
  return last_offset + last_count;
}

Status check_output_fits(u64 total, std::size_t bytes_each) {
  std::size_t free_b = 0, total_b = 0;
  SPATIA_CUDA_TRY(cudaMemGetInfo(&free_b, &total_b));
  if (static_cast<double>(total) * static_cast<double>(bytes_each) > 0.9 * static_cast<double>(free_b)) {
    return resource_error(cat("pair query: ", total, " pairs need ",
                              (static_cast<double>(total) * static_cast<double>(bytes_each)) / (1 << 20),
                              " MiB of device memory, ", free_b >> 20, " MiB are free"));
  }
  return {};
}

struct Uploaded {
  DeviceBuffer<double> x, y, r;
};

Status upload(const Circles& c, Uploaded& u) {
  const std::size_t n = c.size();
  for (auto [buf, src] : {std::pair{&u.x, &c.x}, std::pair{&u.y, &c.y}, std::pair{&u.r, &c.r}}) {
    if (Status s = buf->reserve(n); !s) return s;
    SPATIA_CUDA_TRY(cudaMemcpy(buf->data(), src->data(), n * sizeof(double), cudaMemcpyHostToDevice));
  }
  return {};
}

Result<std::vector<Pair>> pairs_naive(const Circles& c) {
  const std::size_t n = c.size();
  const auto n32 = static_cast<std::uint32_t>(n);
  Uploaded u;
  if (Status s = upload(c, u); !s) return s.error();
  DeviceBuffer<u64> counts, offsets;
  if (Status s = counts.reserve(n); !s) return s.error();
  if (Status s = offsets.reserve(n); !s) return s.error();
  const unsigned nb = blocks_for(n, kBlock);
  k_naive_pairs<false><<<nb, kBlock>>>(n32, u.x.data(), u.y.data(), u.r.data(), counts.data(), nullptr, nullptr);
  SPATIA_CUDA_LAUNCHED("k_naive_pairs");
  auto total = scan_counts(counts, offsets, n);
  if (!total) return total.error();
  std::vector<Pair> result;
  if (*total == 0) return Result<std::vector<Pair>>(std::move(result));
  if (Status s = check_output_fits(*total, sizeof(uint2)); !s) return s.error();
  DeviceBuffer<uint2> out;
  if (Status s = out.reserve(*total); !s) return s.error();
  k_naive_pairs<true><<<nb, kBlock>>>(n32, u.x.data(), u.y.data(), u.r.data(), nullptr, offsets.data(), out.data());
  SPATIA_CUDA_LAUNCHED("k_naive_pairs");
  result.resize(*total);
  static_assert(sizeof(Pair) == sizeof(uint2));
  SPATIA_CUDA_TRY(cudaMemcpy(result.data(), out.data(), *total * sizeof(uint2), cudaMemcpyDeviceToHost));
  return Result<std::vector<Pair>>(std::move(result));
}

Result<std::vector<Pair>> pairs_grid(const Circles& c) {
  const std::size_t n = c.size();
  const auto n32 = static_cast<std::uint32_t>(n);
  std::vector<std::uint8_t> of;
  const PairClasses cl = make_classes(c, of);
  const std::size_t cells = cl.cells;
  Uploaded u;
  if (Status s = upload(c, u); !s) return s.error();
  DeviceBuffer<std::uint8_t> cls;
  DeviceBuffer<std::uint32_t> key, idx, key_s, idx_s, start;
  DeviceBuffer<double3> sorted;
  DeviceBuffer<u64> counts, offsets;
  for (auto* b : {&key, &idx, &key_s, &idx_s})
    if (Status s = b->reserve(n); !s) return s.error();
  if (Status s = cls.reserve(n); !s) return s.error();
  if (Status s = sorted.reserve(n); !s) return s.error();
  if (Status s = start.reserve(cells + 1); !s) return s.error();
  if (Status s = counts.reserve(n); !s) return s.error();
  if (Status s = offsets.reserve(n); !s) return s.error();
  SPATIA_CUDA_TRY(cudaMemcpy(cls.data(), of.data(), n, cudaMemcpyHostToDevice));
  const unsigned nb = blocks_for(n, kBlock);
  k_pair_keys<<<nb, kBlock>>>(cl, n32, u.x.data(), u.y.data(), cls.data(), key.data(), idx.data());
  SPATIA_CUDA_LAUNCHED("k_pair_keys");
  int bits = 1;
  while (bits < 32 && (std::size_t{1} << bits) < cells) ++bits;
  {
    std::size_t temp_bytes = 0;
    SPATIA_CUDA_TRY(cub::DeviceRadixSort::SortPairs(nullptr, temp_bytes, key.data(), key_s.data(),
                                                    idx.data(), idx_s.data(), n, 0, bits));
    DeviceBuffer<unsigned char> temp;
    if (Status s = temp.reserve(std::max<std::size_t>(temp_bytes, 1)); !s) return s.error();
    SPATIA_CUDA_TRY(cub::DeviceRadixSort::SortPairs(temp.data(), temp_bytes, key.data(), key_s.data(),
                                                    idx.data(), idx_s.data(), n, 0, bits));
  }
  k_pair_gather<<<nb, kBlock>>>(n32, cl.cells, key_s.data(), idx_s.data(), u.x.data(), u.y.data(),
                                u.r.data(), sorted.data(), start.data());
  SPATIA_CUDA_LAUNCHED("k_pair_gather");
  k_grid_pairs<false><<<nb, kBlock>>>(cl, n32, cls.data(), key_s.data(), idx_s.data(), sorted.data(),
                                      start.data(), counts.data(), nullptr, nullptr);
  SPATIA_CUDA_LAUNCHED("k_grid_pairs");
  auto total = scan_counts(counts, offsets, n);
  if (!total) return total.error();
  std::vector<Pair> result;
  if (*total == 0) return Result<std::vector<Pair>>(std::move(result));
  if (Status s = check_output_fits(*total, 2 * sizeof(u64)); !s) return s.error();
  DeviceBuffer<u64> out, out_sorted;
  if (Status s = out.reserve(*total); !s) return s.error();
  if (Status s = out_sorted.reserve(*total); !s) return s.error();
  k_grid_pairs<true><<<nb, kBlock>>>(cl, n32, cls.data(), key_s.data(), idx_s.data(), sorted.data(),
                                     start.data(), nullptr, offsets.data(), out.data());
  SPATIA_CUDA_LAUNCHED("k_grid_pairs");
  {
    int ibits = 1;
    while (ibits < 32 && (std::size_t{1} << ibits) < n) ++ibits;
    std::size_t temp_bytes = 0;
    SPATIA_CUDA_TRY(cub::DeviceRadixSort::SortKeys(nullptr, temp_bytes, out.data(), out_sorted.data(),
                                                   *total, 0, 32 + ibits));
    DeviceBuffer<unsigned char> temp;
    if (Status s = temp.reserve(std::max<std::size_t>(temp_bytes, 1)); !s) return s.error();
    SPATIA_CUDA_TRY(cub::DeviceRadixSort::SortKeys(temp.data(), temp_bytes, out.data(), out_sorted.data(),
                                                   *total, 0, 32 + ibits));
  }
  std::vector<u64> keys(*total);
  SPATIA_CUDA_TRY(cudaMemcpy(keys.data(), out_sorted.data(), *total * sizeof(u64), cudaMemcpyDeviceToHost));
  result.resize(*total);
  for (std::size_t k = 0; k < keys.size(); ++k) {
    result[k] = Pair{static_cast<std::uint32_t>(keys[k] >> 32), static_cast<std::uint32_t>(keys[k])};
  }
  return Result<std::vector<Pair>>(std::move(result));
}

}  // namespace

Result<std::vector<Pair>> find_pairs(const Circles& c, Backend backend) {
  const DeviceInfo& info = device_info();
  if (!info.present) {
    return Error{ErrorCode::unsupported,
                 cat("backend '", backend_name(backend), "' is not available: ", info.text)};
  }
  if (c.size() == 0) return Result<std::vector<Pair>>(std::vector<Pair>());
  if (backend == Backend::naive_gpu) return pairs_naive(c);
  if (backend == Backend::grid_gpu) return pairs_grid(c);
  return Error{ErrorCode::unsupported, cat("backend '", backend_name(backend), "' has no pair query")};
}

}  // namespace spatia::particles::gpu
