// nearly_sorted.hpp — sorting a list that is almost in order already.
#pragma once

#include <algorithm>
#include <cstddef>

namespace spatia::particles {

/// Sorts a[0, n) by `less` (not stably): an insertion sort, which costs one step for each
/// place an element moves and so suits lists whose elements sit near their sorted places,
/// handing over to std::sort once it has taken more than steps_per_item * n steps (so a
/// list far from sorted costs O(n log n) more, never O(n^2)). Returns whether it handed
/// over.
template <class T, class Less>
bool sort_nearly_sorted(T* a, std::size_t n, Less less, std::size_t steps_per_item = 16) {
  std::size_t budget = steps_per_item * n;
  for (std::size_t i = 1; i < n; ++i) {
    const T v = a[i];
    std::size_t j = i;
    for (; j > 0 && budget > 0 && less(v, a[j - 1]); --j, --budget) a[j] = a[j - 1];
    a[j] = v;  // a[0, n) is still a permutation of the input
    if (budget == 0) {
      std::sort(a, a + n, less);
      return true;
    }
  }
  return false;
}

}  // namespace spatia::particles
