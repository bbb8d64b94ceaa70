// maxn_search.hpp — the benchmark's headline search: the largest N for which a run still
// holds its frame budget.
#pragma once

#include <algorithm>
#include <cstddef>

namespace spatia::cli {

struct MaxnSearch {
  std::size_t good = 0;  // largest N seen within budget (0: none)
  std::size_t bad = 0;   // smallest N seen over budget (0: none)
  int probes = 0;
};

/// Doubles from `start` while runs hold the budget, halves while they do not (until one
/// does), then bisects between the two to within 5% (or 100 particles), at most
/// `max_probes` runs. `probe(n)` runs n particles and returns an optional-like value:
/// empty on error (returned at once, the search left as it stands), else whether n held.
template <class Probe>
auto maxn_search(std::size_t start, int max_probes, Probe&& probe, MaxnSearch& s)
    -> decltype(probe(start)) {
  std::size_t n = std::max<std::size_t>(start, 1);
  while (s.probes < max_probes) {
    auto ok = probe(n);
    ++s.probes;
    if (!ok) return ok;
    if (*ok) {
      s.good = n;
      if (s.bad == 0) {
        n *= 2;
        continue;
      }
    } else {
      s.bad = n;
    }
    if (s.good != 0 && s.bad - s.good <= std::max<std::size_t>(s.good / 20, 100)) break;
    n = s.good == 0 ? s.bad / 2 : (s.good + s.bad) / 2;
    if (n < 100) break;
  }
  return true;  // searched (s.good == 0: not even the smallest tried held)
}

}  // namespace spatia::cli
