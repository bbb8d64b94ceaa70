// naive.cpp — every pair, O(N²): the study's baseline and the reference for the grid.
//
// Jacobi updates: each particle sums its pushes from all others at the positions the pass
// started with, and writes only itself, so threads (which split the particles into
// contiguous ranges) never share a write and the result does not depend on their number.
//
// The inner loop first tests a block of kBlock candidates for overlap with no branches
// (the compiler vectorises it), and only a block with a hit — a few per particle — goes
// through the scalar contact_push. The snapshot arrays are padded to a whole block with
// far-away sentinels.
#include <algorithm>
#include <limits>
#include <vector>

#include "contact.hpp"
#include "solver.hpp"
#include "spatia/core/timer.hpp"

namespace spatia::particles {
namespace {

constexpr std::size_t kBlock = 16;

// Index of the first block at or after `from` holding a candidate that overlaps
// (ax, ay, ar), or `blocks`. Written with GCC/Clang vector types so that it becomes 16-wide
// (or 2x8-wide) compares on every x86 level the clones target.
using v16f = float __attribute__((vector_size(64)));
using v16i = int __attribute__((vector_size(64)));

#if defined(__x86_64__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
std::size_t
first_hit_block(const float* __restrict x, const float* __restrict y, const float* __restrict r,
                std::size_t blocks, std::size_t from, float ax, float ay, float ar) {
  for (std::size_t blk = from; blk < blocks; ++blk) {
    v16f bx, by, br;
    __builtin_memcpy(&bx, x + blk * kBlock, sizeof bx);
    __builtin_memcpy(&by, y + blk * kBlock, sizeof by);
    __builtin_memcpy(&br, r + blk * kBlock, sizeof br);
    const v16f dx = ax - bx;
    const v16f dy = ay - by;
    // A hair wider than the exact test, so that a differently rounded d2 can never skip
    // a block; contact_push_a makes the exact decision.
    const v16f rr = (ar + br) * 1.0001f;
    const v16i hit = (dx * dx + dy * dy) < (rr * rr);
    unsigned long long lanes[8];
    __builtin_memcpy(lanes, &hit, sizeof lanes);
    if ((lanes[0] | lanes[1] | lanes[2] | lanes[3] | lanes[4] | lanes[5] | lanes[6] | lanes[7]) != 0) {
      return blk;
    }
  }
  return blocks;
}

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
      pool.parallel_for(n, 64, [&](std::size_t b, std::size_t e, std::size_t) {
        for (std::size_t i = b; i < e; ++i) {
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
          while ((blk = first_hit_block(sx_.data(), sy_.data(), sr_.data(), blocks, blk, ax, ay,
                                        ar)) < blocks) {
            const std::size_t j_end = std::min(n, (blk + 1) * kBlock);
            for (std::size_t j = blk * kBlock; j < j_end; ++j) {
              if (j == i) continue;
              float px, py;
              contact_push_a(ax, ay, ar, sx_[j], sy_[j], sr_[j], response, i < j, px, py);
              cx += px;
              cy += py;
            }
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
    return (sx_.capacity() + sy_.capacity() + sr_.capacity()) * sizeof(float);
  }

 private:
  bool reference_ = false;
  std::vector<float> sx_, sy_, sr_;
};

}  // namespace

std::unique_ptr<Solver> make_naive_solver(bool reference) {
  return std::make_unique<NaiveSolver>(reference);
}

}  // namespace spatia::particles
