#include "spatia/particles/stats.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "spatia/particles/pairs.hpp"

namespace spatia::particles {

OverlapStats overlap_stats(const World& world, ThreadPool& pool) {
  const ParticleArrays& p = world.particles();
  Circles c;
  c.x.assign(p.x.begin(), p.x.end());
  c.y.assign(p.y.begin(), p.y.end());
  c.r.assign(p.r.begin(), p.r.end());
  OverlapStats s;
  auto pairs = find_pairs(c, Backend::grid, pool);
  if (!pairs) return s;
  double sum = 0.0;
  for (const Pair& pr : *pairs) {
    const double dx = c.x[pr.i] - c.x[pr.j];
    const double dy = c.y[pr.i] - c.y[pr.j];
    const double rr = c.r[pr.i] + c.r[pr.j];
    const double pen = (rr - std::sqrt(dx * dx + dy * dy)) / rr;
    sum += pen;
    s.max_pen_over_d = std::max(s.max_pen_over_d, pen);
  }
  s.contacts = pairs->size();
  s.mean_pen_over_d = s.contacts ? sum / static_cast<double>(s.contacts) : 0.0;
  return s;
}

StateStats state_stats(const World& world) {
  const ParticleArrays& p = world.particles();
  const WorldDef& d = world.def();
  const double h = world.h();
  StateStats s;
  constexpr float kTol = 1e-5f;
  double sum_y = 0.0;
  s.max_height = -1e300;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.px[i]) ||
        !std::isfinite(p.py[i])) {
      ++s.non_finite;
      continue;
    }
    const double r = p.r[i];
    const bool inside = inside_container(d, {p.x[i], p.y[i]}, p.r[i], kTol);
    if (!inside) ++s.outside;
    const double vx = (static_cast<double>(p.x[i]) - p.px[i]) / h;
    const double vy = (static_cast<double>(p.y[i]) - p.py[i]) / h;
    const double v2 = vx * vx + vy * vy;
    s.max_speed = std::max(s.max_speed, std::sqrt(v2));
    s.kinetic_energy += 0.5 * r * r * v2;
    sum_y += p.y[i];
    s.max_height = std::max(s.max_height, static_cast<double>(p.y[i]) + r);
  }
  s.mean_height = p.size() ? sum_y / static_cast<double>(p.size()) : 0.0;
  if (p.size() == 0) s.max_height = 0.0;
  return s;
}

std::uint64_t state_hash(const World& world) {
  const ParticleArrays& p = world.particles();
  std::uint64_t h = 1469598103934665603ull;
  for (const auto* v : {&p.x, &p.y, &p.px, &p.py}) {
    for (float f : *v) {
      std::uint32_t bits;
      std::memcpy(&bits, &f, sizeof bits);
      for (int k = 0; k < 4; ++k) {
        h ^= (bits >> (8 * k)) & 0xffu;
        h *= 1099511628211ull;
      }
    }
  }
  return h;
}

}  // namespace spatia::particles
