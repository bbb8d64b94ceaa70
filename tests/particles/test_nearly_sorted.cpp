// sort_nearly_sorted (the grid's reorder sorts its listed particles with it) against
// std::sort: lists a few places out of order, with ties, already sorted, reversed (which
// runs out of insertion steps and hands over), empty and of one element.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <utility>
#include <vector>

#include "particles/nearly_sorted.hpp"

namespace spatia::particles {
namespace {

using Item = std::pair<std::uint32_t, std::uint32_t>;  // (key, unique tie-break)

TEST(NearlySorted, matches_std_sort) {
  std::mt19937 rng(3);
  for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{17},
                        std::size_t{1000}, std::size_t{5000}}) {
    for (int kind = 0; kind < 4; ++kind) {
      std::vector<Item> v(n);
      for (std::size_t i = 0; i < n; ++i) {
        auto key = static_cast<std::uint32_t>(i / 3);                 // ties
        if (kind == 1) key += static_cast<std::uint32_t>(rng() % 8);  // a few places off
        if (kind == 2 && rng() % 10 == 0) key += 200;                 // some far off
        if (kind == 3) key = static_cast<std::uint32_t>(n - i);       // reversed
        v[i] = {key, static_cast<std::uint32_t>(rng())};
      }
      std::vector<Item> want = v;
      std::sort(want.begin(), want.end());
      const bool handed_over = sort_nearly_sorted(v.data(), n, std::less<Item>());
      EXPECT_EQ(v, want) << n << " kind " << kind;
      if (kind == 3 && n >= 1000) {
        EXPECT_TRUE(handed_over) << n;  // n^2 / 2 steps are far past 16 n
      }
      if (kind <= 1) {
        EXPECT_FALSE(handed_over) << n << " kind " << kind;
      }
    }
  }
}

}  // namespace
}  // namespace spatia::particles
