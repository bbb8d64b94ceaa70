// The naive backend's block overlap test: its CPU-specific versions against the plain one
// on random blocks (the same blocks and masks), and the masks against the exact contact
// test (every contact flagged, nothing far flagged).
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "particles/naive_scan.hpp"

namespace spatia::particles::naive_scan {
namespace {

struct Blocks {
  std::vector<float> x, y, r;
  std::size_t count = 0;
};

// n random circles (clustered, with duplicates and coincident centres), padded to whole
// blocks with far-away sentinels as the backend pads them.
Blocks random_blocks(std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f), rad(0.001f, 0.05f);
  Blocks b;
  b.count = (n + kBlock - 1) / kBlock;
  const float far = std::numeric_limits<float>::max() / 4.0f;
  b.x.assign(b.count * kBlock, far);
  b.y.assign(b.count * kBlock, far);
  b.r.assign(b.count * kBlock, 0.0f);
  for (std::size_t i = 0; i < n; ++i) {
    if (i > 0 && i % 7 == 0) {  // a duplicate of an earlier one
      b.x[i] = b.x[i / 2];
      b.y[i] = b.y[i / 2];
    } else {
      b.x[i] = 0.1f * u(rng);
      b.y[i] = (i % 3 == 0 ? 0.05f : 0.5f) * u(rng);
    }
    b.r[i] = rad(rng);
  }
  return b;
}

// Every (block, mask) a one-particle scan reports, in order.
std::vector<std::pair<std::size_t, std::uint32_t>> hits(Fn fn, const Blocks& b, float ax,
                                                        float ay, float ar) {
  std::vector<std::pair<std::size_t, std::uint32_t>> out;
  std::uint32_t mask = 0;
  for (std::size_t blk = 0; (blk = fn(b.x.data(), b.y.data(), b.r.data(), b.count, blk, ax, ay,
                                      ar, mask)) < b.count;
       ++blk) {
    out.emplace_back(blk, mask);
  }
  return out;
}

TEST(NaiveScan, versions_give_the_plain_loops_blocks_and_masks) {
  std::vector<Fn> fast;
  if (avx2_available()) fast.push_back(avx2);
  if (avx512_available()) fast.push_back(avx512);
  if (fast.empty()) GTEST_SKIP() << "no vector version runs on this CPU";
  for (std::uint32_t seed = 1; seed <= 4; ++seed) {
    const Blocks b = random_blocks(203 + seed * 50, seed);
    for (std::size_t i = 0; i < b.count * kBlock; i += 3) {
      const auto want = hits(plain, b, b.x[i], b.y[i], b.r[i] > 0 ? b.r[i] : 0.01f);
      for (Fn f : fast) {
        EXPECT_EQ(hits(f, b, b.x[i], b.y[i], b.r[i] > 0 ? b.r[i] : 0.01f), want) << i;
      }
    }
  }
}

TEST(NaiveScan, masks_hold_every_contact_and_only_near_ones) {
  const Blocks b = random_blocks(500, 9);
  for (std::size_t i = 0; i < 500; ++i) {
    const auto found = hits(plain, b, b.x[i], b.y[i], b.r[i]);
    std::vector<bool> flagged(b.count * kBlock, false);
    for (const auto& [blk, mask] : found) {
      EXPECT_NE(mask, 0u);
      for (std::size_t l = 0; l < kBlock; ++l)
        if ((mask >> l) & 1) flagged[blk * kBlock + l] = true;
    }
    for (std::size_t j = 0; j < b.count * kBlock; ++j) {
      const double dx = static_cast<double>(b.x[i]) - b.x[j];
      const double dy = static_cast<double>(b.y[i]) - b.y[j];
      const double rr = static_cast<double>(b.r[i]) + b.r[j];
      const double d2 = dx * dx + dy * dy;
      if (d2 < rr * rr * (1.0 - 1e-6)) {
        EXPECT_TRUE(flagged[j]) << i << " " << j;
      }
      if (d2 > rr * rr * (1.0 + 1e-3)) {
        EXPECT_FALSE(flagged[j]) << i << " " << j;
      }
    }
  }
}

TEST(NaiveScan, four_at_once_reports_what_four_single_scans_report) {
  if (!avx512_available()) GTEST_SKIP() << "no AVX-512 on this CPU";
  using Seen = std::vector<std::pair<std::size_t, std::vector<std::uint32_t>>>;
  auto collect = [](void* ctx, std::size_t blk, const std::uint32_t* masks) {
    static_cast<Seen*>(ctx)->emplace_back(blk, std::vector<std::uint32_t>(masks, masks + 4));
  };
  for (std::uint32_t seed = 1; seed <= 3; ++seed) {
    const Blocks b = random_blocks(333, seed);
    for (std::size_t i = 0; i + 4 <= 333; i += 5) {
      Seen fast, ref;
      avx512_x4(b.x.data(), b.y.data(), b.r.data(), b.count, 0, &b.x[i], &b.y[i], &b.r[i],
                BlockFn{&fast, collect});
      plain_x4(b.x.data(), b.y.data(), b.r.data(), b.count, 0, &b.x[i], &b.y[i], &b.r[i],
               BlockFn{&ref, collect});
      Seen fast_late, ref_late;  // starting at the particles' own block
      avx512_x4(b.x.data(), b.y.data(), b.r.data(), b.count, i / kBlock, &b.x[i], &b.y[i],
                &b.r[i], BlockFn{&fast_late, collect});
      plain_x4(b.x.data(), b.y.data(), b.r.data(), b.count, i / kBlock, &b.x[i], &b.y[i],
               &b.r[i], BlockFn{&ref_late, collect});
      EXPECT_EQ(fast_late, ref_late) << i;
      ASSERT_FALSE(ref_late.empty());
      EXPECT_GE(ref_late.front().first, i / kBlock);
      EXPECT_EQ(fast, ref) << i;
      ASSERT_FALSE(ref.empty());  // each particle hits at least itself
      // plain_x4 against four single scans: each particle's blocks and masks, in order.
      for (int k = 0; k < 4; ++k) {
        std::vector<std::pair<std::size_t, std::uint32_t>> own;
        const auto kk = static_cast<std::size_t>(k);
        for (const auto& [blk, masks] : ref)
          if (masks[kk] != 0) own.emplace_back(blk, masks[kk]);
        EXPECT_EQ(own, hits(plain, b, b.x[i + k], b.y[i + k], b.r[i + k])) << i << " " << k;
      }
    }
  }
}

}  // namespace
}  // namespace spatia::particles::naive_scan
