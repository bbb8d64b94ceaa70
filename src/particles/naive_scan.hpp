// naive_scan.hpp — the naive backend's block overlap test, in its CPU-specific versions.
#pragma once

#include <cstddef>
#include <cstdint>

namespace spatia::particles::naive_scan {

/// Candidates tested at once; the arrays hold whole blocks (padded with far-away sentinels).
inline constexpr std::size_t kBlock = 16;

/// Returns the first block at or after `from` (of `blocks`) holding a candidate that may
/// overlap particle (ax, ay, ar), and sets bit l of `mask` for each such candidate l of it;
/// returns `blocks` when there is none (mask untouched). The test is a hair wider than the
/// exact one (each radius x 1.0001), so that no contact is missed whatever the rounding; the
/// caller makes the exact decision. Every version does the same float operations, so it
/// gives the same blocks and masks.
using Fn = std::size_t (*)(const float* x, const float* y, const float* r, std::size_t blocks,
                           std::size_t from, float ax, float ay, float ar, std::uint32_t& mask);

std::size_t plain(const float* x, const float* y, const float* r, std::size_t blocks,
                  std::size_t from, float ax, float ay, float ar, std::uint32_t& mask);
/// One 16-lane compare into a mask register (call only where avx512_available()).
std::size_t avx512(const float* x, const float* y, const float* r, std::size_t blocks,
                   std::size_t from, float ax, float ay, float ar, std::uint32_t& mask);
/// Two 8-lane compares and movemask (call only where avx2_available()).
std::size_t avx2(const float* x, const float* y, const float* r, std::size_t blocks,
                 std::size_t from, float ax, float ay, float ar, std::uint32_t& mask);
/// Called for every block in which any of a group's particles may hit, in block order, with
/// each particle's mask (zero for those without a hit in it).
struct BlockFn {
  void* ctx = nullptr;
  void (*call)(void* ctx, std::size_t blk, const std::uint32_t* masks) = nullptr;
  void operator()(std::size_t blk, const std::uint32_t* masks) const { call(ctx, blk, masks); }
};

/// The test for four particles at once over blocks [first, blocks) (each block loaded once
/// for the four), with the same masks as four calls of plain(); AVX-512 only.
void avx512_x4(const float* x, const float* y, const float* r, std::size_t blocks,
               std::size_t first, const float* ax, const float* ay, const float* ar,
               const BlockFn& fn);
/// The same from plain() (any CPU).
void plain_x4(const float* x, const float* y, const float* r, std::size_t blocks,
              std::size_t first, const float* ax, const float* ay, const float* ar,
              const BlockFn& fn);

bool avx512_available();
bool avx2_available();
/// The fastest version this CPU runs.
Fn best();

}  // namespace spatia::particles::naive_scan
