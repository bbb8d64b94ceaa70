// libFuzzer target for the circles CSV reader: any bytes must give circles or an error,
// never a crash, a hang or a non-finite value.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "spatia/particles/csv.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto r = spatia::particles::parse_circles_csv(text, "fuzz.csv");
  if (r.ok()) {
    const auto& c = *r;
    if (c.y.size() != c.x.size() || c.r.size() != c.x.size()) std::abort();
    for (std::size_t i = 0; i < c.size(); ++i) {
      if (!std::isfinite(c.x[i]) || !std::isfinite(c.y[i]) || !(c.r[i] > 0.0)) std::abort();
    }
  } else if (r.error().message.empty()) {
    std::abort();
  }
  return 0;
}
