// libFuzzer target for the circles CSV reader, with and without velocities: any bytes must
// give rows or an error, never a crash, a hang or a non-finite value; and both readings of
// one input agree on the circles wherever both succeed.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "spatia/particles/csv.hpp"

namespace {
void check_circles(const spatia::particles::Circles& c) {
  if (c.y.size() != c.x.size() || c.r.size() != c.x.size()) std::abort();
  for (std::size_t i = 0; i < c.size(); ++i) {
    if (!std::isfinite(c.x[i]) || !std::isfinite(c.y[i]) || !(c.r[i] > 0.0)) std::abort();
  }
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  auto r = spatia::particles::parse_circles_csv(text, "fuzz.csv");
  if (r.ok()) {
    check_circles(*r);
  } else if (r.error().message.empty()) {
    std::abort();
  }
  auto p = spatia::particles::parse_particles_csv(text, "fuzz.csv");
  if (p.ok()) {
    check_circles(p->circles);
    if (!p->vx.empty() && (p->vx.size() != p->circles.size() || p->vy.size() != p->vx.size())) {
      std::abort();
    }
    for (std::size_t i = 0; i < p->vx.size(); ++i)
      if (!std::isfinite(p->vx[i]) || !std::isfinite(p->vy[i])) std::abort();
    // Velocities only add checks: what they accept, the circle reader accepts the same.
    if (!r.ok() || r->x != p->circles.x || r->y != p->circles.y || r->r != p->circles.r) std::abort();
  } else if (p.error().message.empty()) {
    std::abort();
  }
  return 0;
}
