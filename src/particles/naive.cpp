// naive.cpp — every pair, O(N²): the study's baseline and the reference for the grid.
//
// Jacobi updates: each particle sums its pushes from all others at the positions the pass
// started with, and writes only itself, so threads (which split the particles into
// contiguous ranges) never share a write and the result does not depend on their number.
//
// The inner loop first tests a block of kBlock candidates for overlap with no branches (one
// vector compare), and only the candidates that hit — a few per particle — go through the
// scalar contact_push, in index order. The snapshot arrays are padded to a whole block
// with far-away sentinels. Each pair is tested once (the half pass below: particle i scans
// only the candidates after it), and each particle still sums its pushes in index order,
// so the result is that of the plain loop over all pairs, bit for bit.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "contact.hpp"
#include "naive_scan.hpp"
#include "solver.hpp"
#include "spatia/core/timer.hpp"

namespace spatia::particles {

namespace naive_scan {
namespace {
constexpr float kWiden = 1.0001f;
}  // namespace

// Every version computes, lane by lane, d2 = dx*dx + dy*dy and rr = ar*w + r*w, and flags
// d2 < rr*rr: the same operations, so the same masks.

std::size_t plain(const float* x, const float* y, const float* r, std::size_t blocks,
                  std::size_t from, float ax, float ay, float ar, std::uint32_t& mask) {
  const float arw = ar * kWiden;
  for (std::size_t blk = from; blk < blocks; ++blk) {
    std::uint32_t m = 0;
    for (std::size_t l = 0; l < kBlock; ++l) {
      const std::size_t j = blk * kBlock + l;
      const float dx = ax - x[j];
      const float dy = ay - y[j];
      const float rr = arw + r[j] * kWiden;
      m |= static_cast<std::uint32_t>(dx * dx + dy * dy < rr * rr) << l;
    }
    if (m != 0) {
      mask = m;
      return blk;
    }
  }
  return blocks;
}

void plain_x4(const float* x, const float* y, const float* r, std::size_t blocks,
              std::size_t first, const float* ax, const float* ay, const float* ar,
              const BlockFn& fn) {
  std::size_t from[4] = {first, first, first, first};
  // Each particle on its own, but block by block across the four so that fn sees the
  // blocks in order.
  for (std::size_t blk = first; blk < blocks; ++blk) {
    std::uint32_t masks[4] = {0, 0, 0, 0};
    bool any = false;
    for (int k = 0; k < 4; ++k) {
      if (from[k] > blk) continue;
      std::uint32_t m = 0;
      from[k] = plain(x, y, r, blocks, blk, ax[k], ay[k], ar[k], m);
      if (from[k] == blk) {
        masks[k] = m;
        any = true;
      }
    }
    if (any) fn(blk, masks);
  }
}

#if defined(__x86_64__)
#define SPATIA_AVX512F __attribute__((target("avx512f")))
SPATIA_AVX512F inline __mmask16 hits16(__m512 bx, __m512 by, __m512 brw, __m512 ax, __m512 ay,
                                       __m512 arw) {
  const __m512 dx = _mm512_sub_ps(ax, bx);
  const __m512 dy = _mm512_sub_ps(ay, by);
  const __m512 rr = _mm512_add_ps(arw, brw);
  const __m512 d2 = _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy));
  return _mm512_cmp_ps_mask(d2, _mm512_mul_ps(rr, rr), _CMP_LT_OQ);
}

SPATIA_AVX512F std::size_t avx512(const float* x, const float* y, const float* r,
                                  std::size_t blocks, std::size_t from, float ax, float ay,
                                  float ar, std::uint32_t& mask) {
  const __m512 vx = _mm512_set1_ps(ax), vy = _mm512_set1_ps(ay);
  const __m512 varw = _mm512_set1_ps(ar * kWiden);
  const __m512 widen = _mm512_set1_ps(kWiden);
  for (std::size_t blk = from; blk < blocks; ++blk) {
    const std::size_t j = blk * kBlock;
    const __m512 brw = _mm512_mul_ps(_mm512_loadu_ps(r + j), widen);
    const __mmask16 m = hits16(_mm512_loadu_ps(x + j), _mm512_loadu_ps(y + j), brw, vx, vy, varw);
    if (m != 0) {
      mask = m;
      return blk;
    }
  }
  return blocks;
}

SPATIA_AVX512F void avx512_x4(const float* x, const float* y, const float* r,
                              std::size_t blocks, std::size_t first, const float* ax,
                              const float* ay, const float* ar, const BlockFn& fn) {
  // Held in registers across fn, which the compiler cannot see into.
  const __m512 x0 = _mm512_set1_ps(ax[0]), y0 = _mm512_set1_ps(ay[0]);
  const __m512 x1 = _mm512_set1_ps(ax[1]), y1 = _mm512_set1_ps(ay[1]);
  const __m512 x2 = _mm512_set1_ps(ax[2]), y2 = _mm512_set1_ps(ay[2]);
  const __m512 x3 = _mm512_set1_ps(ax[3]), y3 = _mm512_set1_ps(ay[3]);
  const __m512 r0 = _mm512_set1_ps(ar[0] * kWiden), r1 = _mm512_set1_ps(ar[1] * kWiden);
  const __m512 r2 = _mm512_set1_ps(ar[2] * kWiden), r3 = _mm512_set1_ps(ar[3] * kWiden);
  const __m512 widen = _mm512_set1_ps(kWiden);
  for (std::size_t blk = first; blk < blocks; ++blk) {
    const std::size_t j = blk * kBlock;
    const __m512 bx = _mm512_loadu_ps(x + j);
    const __m512 by = _mm512_loadu_ps(y + j);
    const __m512 brw = _mm512_mul_ps(_mm512_loadu_ps(r + j), widen);
    const __mmask16 m0 = hits16(bx, by, brw, x0, y0, r0);
    const __mmask16 m1 = hits16(bx, by, brw, x1, y1, r1);
    const __mmask16 m2 = hits16(bx, by, brw, x2, y2, r2);
    const __mmask16 m3 = hits16(bx, by, brw, x3, y3, r3);
    if (((m0 | m1) | (m2 | m3)) != 0) [[unlikely]] {
      const std::uint32_t masks[4] = {m0, m1, m2, m3};
      fn(blk, masks);
    }
  }
}

__attribute__((target("avx2"))) inline std::uint32_t hits8(const float* x, const float* y,
                                                            const float* r, std::size_t j,
                                                            float ax, float ay, float arw) {
  const __m256 dx = _mm256_sub_ps(_mm256_set1_ps(ax), _mm256_loadu_ps(x + j));
  const __m256 dy = _mm256_sub_ps(_mm256_set1_ps(ay), _mm256_loadu_ps(y + j));
  const __m256 brw = _mm256_mul_ps(_mm256_loadu_ps(r + j), _mm256_set1_ps(kWiden));
  const __m256 rr = _mm256_add_ps(_mm256_set1_ps(arw), brw);
  const __m256 d2 = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
  return static_cast<std::uint32_t>(
      _mm256_movemask_ps(_mm256_cmp_ps(d2, _mm256_mul_ps(rr, rr), _CMP_LT_OQ)));
}

__attribute__((target("avx2"))) std::size_t avx2(const float* x, const float* y, const float* r,
                                                 std::size_t blocks, std::size_t from, float ax,
                                                 float ay, float ar, std::uint32_t& mask) {
  const float arw = ar * kWiden;
  for (std::size_t blk = from; blk < blocks; ++blk) {
    const std::size_t j = blk * kBlock;
    const std::uint32_t m =
        hits8(x, y, r, j, ax, ay, arw) | (hits8(x, y, r, j + 8, ax, ay, arw) << 8);
    if (m != 0) {
      mask = m;
      return blk;
    }
  }
  return blocks;
}

#else
std::size_t avx512(const float*, const float*, const float*, std::size_t, std::size_t, float,
                   float, float, std::uint32_t&) {
  __builtin_trap();  // never called: avx512_available() is false
}
void avx512_x4(const float*, const float*, const float*, std::size_t, std::size_t,
               const float*, const float*, const float*, const BlockFn&) {
  __builtin_trap();  // never called: avx512_available() is false
}
std::size_t avx2(const float*, const float*, const float*, std::size_t, std::size_t, float,
                 float, float, std::uint32_t&) {
  __builtin_trap();  // never called: avx2_available() is false
}
#endif

bool avx512_available() {
#if defined(__x86_64__)
  return __builtin_cpu_supports("avx512f");
#else
  return false;
#endif
}

bool avx2_available() {
#if defined(__x86_64__)
  return __builtin_cpu_supports("avx2");
#else
  return false;
#endif
}

Fn best() {
  if (avx512_available()) return avx512;
  if (avx2_available()) return avx2;
  return plain;
}

}  // namespace naive_scan

namespace {

constexpr std::size_t kBlock = naive_scan::kBlock;

class NaiveSolver final : public Solver {
 public:
  explicit NaiveSolver(bool reference) : reference_(reference) {}
  Backend backend() const override { return Backend::naive; }

  void collide(ParticleArrays& p, const WorldDef& def, const GridSpec&, ThreadPool& pool,
               StepStats& stats) override {
    const std::size_t n = p.size();
    if (n == 0) return;
    Stopwatch sw;
    const std::size_t blocks = (n + kBlock - 1) / kBlock;
    const std::size_t padded = blocks * kBlock;
    // Sentinels: far away, tiny radius, so they never overlap anything.
    const float far = std::numeric_limits<float>::max() / 4.0f;
    sx_.assign(padded, far);
    sy_.assign(padded, far);
    sr_.assign(padded, 0.0f);
    std::copy(p.r.begin(), p.r.end(), sr_.begin());
    stats.broad_phase_s += sw.seconds();
    sw.reset();
    const float response = def.response;
    for (int it = 0; it < def.iterations; ++it) {
      std::copy(p.x.begin(), p.x.end(), sx_.begin());
      std::copy(p.y.begin(), p.y.end(), sy_.begin());
      if (!reference_ && half_pass(p, blocks, response, pool)) continue;
      pool.parallel_for(n, 64, [&](std::size_t b, std::size_t e, std::size_t) {
        std::size_t i = b;
        if (!reference_ && naive_scan::avx512_available()) {
          for (; i + 4 <= e; i += 4) resolve_four(p, i, blocks, response);
        }
        for (; i < e; ++i) {
          const float ax = sx_[i];
          const float ay = sy_[i];
          const float ar = sr_[i];
          float cx = 0.0f;
          float cy = 0.0f;
          if (reference_) {  // the plain loop the block test must agree with
            for (std::size_t j = 0; j < n; ++j) {
              if (j == i) continue;
              float px, py;
              contact_push_a(ax, ay, ar, sx_[j], sy_[j], sr_[j], response, i < j, px, py);
              cx += px;
              cy += py;
            }
            p.x[i] = ax + cx;
            p.y[i] = ay + cy;
            continue;
          }
          std::size_t blk = 0;
          std::uint32_t mask = 0;
          while ((blk = scan_(sx_.data(), sy_.data(), sr_.data(), blocks, blk, ax, ay, ar,
                              mask)) < blocks) {
            add_hits(i, ax, ay, ar, blk, mask, response, cx, cy);
            ++blk;
          }
          p.x[i] = ax + cx;
          p.y[i] = ay + cy;
        }
      });
    }
    stats.resolve_s += sw.seconds();
  }

  std::size_t heap_bytes() const override {
    std::size_t b = (sx_.capacity() + sy_.capacity() + sr_.capacity()) * sizeof(float) +
                    upper_count_.capacity() * sizeof(std::uint32_t);
    for (const auto& u : upper_) b += u.capacity() * sizeof(std::uint32_t);
    return b;
  }

 private:
  // fn(j) for the candidates j of block blk flagged in `mask`, in index order.
  template <class F>
  static void each_flagged(std::size_t blk, std::uint32_t mask, F&& fn) {
    for (; mask != 0; mask &= mask - 1)
      fn(blk * kBlock + static_cast<std::size_t>(__builtin_ctz(mask)));
  }

  // a's pushes from the candidates of block blk in `mask`, in index order (a is skipped).
  void add_hits(std::size_t a, float ax, float ay, float ar, std::size_t blk, std::uint32_t mask,
                float response, float& cx, float& cy) const {
    each_flagged(blk, mask, [&](std::size_t j) {
      if (j == a) return;
      float px, py;
      contact_push_a(ax, ay, ar, sx_[j], sy_[j], sr_[j], response, a < j, px, py);
      cx += px;
      cy += py;
    });
  }

  // Particles i..i+3 with one scan of the blocks: each gets the pushes it would get on its
  // own, in the same order.
  void resolve_four(ParticleArrays& p, std::size_t i, std::size_t blocks, float response) {
    struct Group {
      const NaiveSolver* self;
      std::size_t i;
      float response;
      float ax[4], ay[4], ar[4];
      float cx[4] = {0.0f, 0.0f, 0.0f, 0.0f};
      float cy[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    } g{this, i, response, {}, {}, {}};
    for (int k = 0; k < 4; ++k) {
      g.ax[k] = sx_[i + k];
      g.ay[k] = sy_[i + k];
      g.ar[k] = sr_[i + k];
    }
    naive_scan::BlockFn fn;
    fn.ctx = &g;
    fn.call = [](void* ctx, std::size_t blk, const std::uint32_t* masks) {
      auto& gg = *static_cast<Group*>(ctx);
      for (int k = 0; k < 4; ++k) {
        if (masks[k] != 0) {
          gg.self->add_hits(gg.i + k, gg.ax[k], gg.ay[k], gg.ar[k], blk, masks[k], gg.response,
                            gg.cx[k], gg.cy[k]);
        }
      }
    };
    naive_scan::avx512_x4(sx_.data(), sy_.data(), sr_.data(), blocks, 0, g.ax, g.ay, g.ar, fn);
    for (int k = 0; k < 4; ++k) {
      p.x[i + k] = g.ax[k] + g.cx[k];
      p.y[i + k] = g.ay[k] + g.cy[k];
    }
  }

  // ---- the half pass ---------------------------------------------------------------
  // The overlap test is symmetric (the same float operations from either side), so each
  // pair needs testing once: particle i scans only the candidates after it, and the pass
  // keeps, per particle, the later candidates that it flagged (its "upper" partners). Each
  // particle's sum must still run over all its partners in index order, as the full scan
  // adds them: first its lower partners (i < p), then its upper ones. The lower sums are
  // built in one serial sweep over i in ascending order, adding p's push from i into p's
  // sum, so each arrives in index order; then each particle goes on with its upper
  // partners. The same pushes, in the same order, as the full scan: the same bits.
  // Returns false, having changed nothing, when the flagged pairs would need more than
  // kMaxUpperPerParticle a particle on average (dense clumps): the full scan then runs.
  static constexpr std::size_t kMaxUpperPerParticle = 4;

  // The candidates after particle a in block blk's mask, in index order, onto `to`.
  static void take_upper(std::size_t a, std::size_t blk, std::uint32_t mask,
                         std::vector<std::uint32_t>& to) {
    each_flagged(blk, mask, [&](std::size_t j) {
      if (j > a) to.push_back(static_cast<std::uint32_t>(j));
    });
  }

  // Draws `count` pairs from the pass's shared budget; false when it has run out.
  static bool draw(std::atomic<std::size_t>& budget, std::size_t count) {
    std::size_t left = budget.load(std::memory_order_relaxed);
    do {
      if (left < count) return false;
    } while (!budget.compare_exchange_weak(left, left - count, std::memory_order_relaxed));
    return true;
  }

  // Particles [b, e) of one chunk: their upper partners, i-major, into out, and their
  // counts into upper_count_. False when the budget ran out.
  bool find_upper(std::size_t b, std::size_t e, std::size_t blocks, std::vector<std::uint32_t>& out,
                  std::atomic<std::size_t>& budget) {
    out.clear();
    std::size_t i = b;
    if (naive_scan::avx512_available()) {
      struct Group {
        std::size_t i;
        std::vector<std::uint32_t> own[4];
      } g;
      naive_scan::BlockFn fn;
      fn.ctx = &g;
      fn.call = [](void* ctx, std::size_t blk, const std::uint32_t* masks) {
        auto& gg = *static_cast<Group*>(ctx);
        for (std::size_t k = 0; k < 4; ++k) take_upper(gg.i + k, blk, masks[k], gg.own[k]);
      };
      for (; i + 4 <= e; i += 4) {
        g.i = i;
        for (auto& o : g.own) o.clear();
        naive_scan::avx512_x4(sx_.data(), sy_.data(), sr_.data(), blocks, i / kBlock, &sx_[i],
                              &sy_[i], &sr_[i], fn);
        std::size_t found = 0;
        for (std::size_t k = 0; k < 4; ++k) {
          upper_count_[i + k] = static_cast<std::uint32_t>(g.own[k].size());
          found += g.own[k].size();
        }
        if (!draw(budget, found)) return false;
        for (const auto& o : g.own) out.insert(out.end(), o.begin(), o.end());
      }
    }
    for (; i < e; ++i) {
      const std::size_t before = out.size();
      std::uint32_t mask = 0;
      for (std::size_t blk = i / kBlock; (blk = scan_(sx_.data(), sy_.data(), sr_.data(), blocks,
                                                      blk, sx_[i], sy_[i], sr_[i], mask)) < blocks;
           ++blk) {
        take_upper(i, blk, mask, out);
      }
      upper_count_[i] = static_cast<std::uint32_t>(out.size() - before);
      if (!draw(budget, out.size() - before)) return false;
    }
    return true;
  }

  bool half_pass(ParticleArrays& p, std::size_t blocks, float response, ThreadPool& pool) {
    const std::size_t n = p.size();
    if (n >= (std::size_t{1} << 32)) return false;
    // Chunks of equal work (particle i tests the n - i candidates after it), several a
    // thread; their upper lists are kept apart and read back in chunk order.
    const std::size_t chunks = std::max<std::size_t>(
        1, std::min<std::size_t>(n / 256, 4 * static_cast<std::size_t>(pool.size())));
    bounds_.assign(chunks + 1, n);
    for (std::size_t c = 0; c < chunks; ++c) {
      const double f = static_cast<double>(c) / static_cast<double>(chunks);
      const auto at = static_cast<std::size_t>(static_cast<double>(n) * (1.0 - std::sqrt(1.0 - f)));
      bounds_[c] = std::min(n, at & ~std::size_t{3});
    }
    if (upper_.size() < chunks) upper_.resize(chunks);
    upper_count_.resize(n);
    std::atomic<std::size_t> budget{kMaxUpperPerParticle * n + 4096};
    std::atomic<bool> ok{true};
    pool.run_chunks(chunks, [&](std::size_t c) {
      if (ok.load(std::memory_order_relaxed) &&
          !find_upper(bounds_[c], bounds_[c + 1], blocks, upper_[c], budget)) {
        ok.store(false, std::memory_order_relaxed);
      }
    });
    if (!ok.load()) return false;
    // Lower partners first, in index order: p.x / p.y hold the running sums.
    std::fill(p.x.begin(), p.x.end(), 0.0f);
    std::fill(p.y.begin(), p.y.end(), 0.0f);
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::uint32_t* u = upper_[c].data();
      for (std::size_t i = bounds_[c]; i < bounds_[c + 1]; ++i) {
        for (std::uint32_t k = 0; k < upper_count_[i]; ++k) {
          const std::uint32_t j = *u++;
          float px, py;
          contact_push_a(sx_[j], sy_[j], sr_[j], sx_[i], sy_[i], sr_[i], response, false, px, py);
          p.x[j] += px;
          p.y[j] += py;
        }
      }
    }
    // Then the upper ones, and the new positions.
    pool.run_chunks(chunks, [&](std::size_t c) {
      const std::uint32_t* u = upper_[c].data();
      for (std::size_t i = bounds_[c]; i < bounds_[c + 1]; ++i) {
        const float ax = sx_[i], ay = sy_[i], ar = sr_[i];
        float cx = p.x[i];
        float cy = p.y[i];
        for (std::uint32_t k = 0; k < upper_count_[i]; ++k) {
          const std::uint32_t j = *u++;
          float px, py;
          contact_push_a(ax, ay, ar, sx_[j], sy_[j], sr_[j], response, true, px, py);
          cx += px;
          cy += py;
        }
        p.x[i] = ax + cx;
        p.y[i] = ay + cy;
      }
    });
    return true;
  }

  bool reference_ = false;
  naive_scan::Fn scan_ = naive_scan::best();
  std::vector<float> sx_, sy_, sr_;
  std::vector<std::size_t> bounds_;
  std::vector<std::vector<std::uint32_t>> upper_;  // per chunk, i-major
  std::vector<std::uint32_t> upper_count_;         // per particle
};

}  // namespace

std::unique_ptr<Solver> make_naive_solver(bool reference) {
  return std::make_unique<NaiveSolver>(reference);
}

}  // namespace spatia::particles
