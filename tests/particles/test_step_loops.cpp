// The per-particle loops of a substep (cpu_steps.hpp): the AVX-512 versions, taken where
// this CPU has them, against the references, bit for bit, on random particles: at rest,
// slow, past the speed limit, outside the box and the circle on every side, exactly on the
// walls, with user forces and without, NaN and infinite coordinates, and index ranges
// that leave partial vectors at both ends.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "particles/cpu_steps.hpp"

namespace spatia::particles {
namespace {

// Equal bits, or both NaN (which NaN a vector unit returns for two NaN operands may
// depend on the operand order, which the references do not fix).
bool same(float a, float b) {
  if (std::isnan(a) && std::isnan(b)) return true;
  std::uint32_t ua, ub;
  std::memcpy(&ua, &a, 4);
  std::memcpy(&ub, &b, 4);
  return ua == ub;
}

struct State {
  std::vector<float> x, y, px, py, r, ax, ay;
};

State random_state(std::mt19937& rng, std::size_t n) {
  std::uniform_real_distribution<float> pos(-1.3f, 1.3f), step(-0.004f, 0.004f), rad(0.001f, 0.05f),
      pick(0.0f, 1.0f), force(-3.0f, 3.0f);
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  State s;
  for (std::size_t i = 0; i < n; ++i) {
    float x = pos(rng), y = pos(rng), r = rad(rng);
    float vx = step(rng), vy = step(rng);
    const float p = pick(rng);
    if (p < 0.1f)
      vx = vy = 0.0f;  // at rest
    else if (p < 0.25f)
      vx *= 40.0f, vy *= 40.0f;  // past the speed limit
    else if (p < 0.3f)
      x = -1.0f + r;  // on the box's left wall
    else if (p < 0.35f)
      y = 1.0f - r;  // on its ceiling
    else if (p < 0.37f)
      x = nan;
    else if (p < 0.39f)
      y = inf;
    else if (p < 0.41f)
      vx = -inf;
    s.x.push_back(x);
    s.y.push_back(y);
    s.px.push_back(x - vx);
    s.py.push_back(y - vy);
    s.r.push_back(r);
    s.ax.push_back(force(rng));
    s.ay.push_back(force(rng));
  }
  return s;
}

void expect_same(const State& a, const State& b, const std::string& what) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < a.x.size(); ++i) {
    const bool ok = same(a.x[i], b.x[i]) && same(a.y[i], b.y[i]) && same(a.px[i], b.px[i]) &&
                    same(a.py[i], b.py[i]);
    if (!ok && bad++ < 5) {
      ADD_FAILURE() << what << ": particle " << i << " x " << a.x[i] << " / " << b.x[i] << " y "
                    << a.y[i] << " / " << b.y[i] << " px " << a.px[i] << " / " << b.px[i];
    }
  }
  EXPECT_EQ(bad, 0u) << what;
}

TEST(StepLoops, vector_versions_match_the_references_bitwise) {
  if (!step_loops_simd_available()) {
    GTEST_SKIP() << "this CPU has no AVX-512 (F, VL): both paths are the references";
  }
  std::mt19937 rng(11);
  for (bool circle : {false, true}) {
    WorldDef d = default_world_def();
    if (circle) d.container = Container::circle;
    d.max_speed = 2.0f;
    const SubstepParams sp = make_substep_params(d);
    for (std::size_t n : {std::size_t{1}, std::size_t{16}, std::size_t{37}, std::size_t{5000}}) {
      const std::size_t b = n > 20 ? 3 : 0;  // a range that starts and ends mid-vector
      const std::size_t e = n > 20 ? n - 2 : n;
      const State start = random_state(rng, n);
      const std::string what = std::string(circle ? "circle" : "box") + " n " + std::to_string(n);
      for (int forces = 0; forces < 2; ++forces) {
        State ref = start, fast = start;
        const float* ax = forces ? start.ax.data() : nullptr;
        const float* ay = forces ? start.ay.data() : nullptr;
        integrate_range_ref(sp, b, e, ref.x.data(), ref.y.data(), ref.px.data(), ref.py.data(), ax,
                            ay);
        integrate_range(sp, b, e, fast.x.data(), fast.y.data(), fast.px.data(), fast.py.data(), ax,
                        ay);
        expect_same(ref, fast, what + " integrate, forces " + std::to_string(forces));
      }
      State ref = start, fast = start;
      boundary_range_ref(sp, b, e, ref.x.data(), ref.y.data(), ref.px.data(), ref.py.data(),
                         ref.r.data());
      boundary_range(sp, b, e, fast.x.data(), fast.y.data(), fast.px.data(), fast.py.data(),
                     fast.r.data());
      expect_same(ref, fast, what + " boundary");
      ref = start;
      fast = start;
      contain_range_ref(sp, b, e, ref.x.data(), ref.y.data(), ref.r.data());
      contain_range(sp, b, e, fast.x.data(), fast.y.data(), fast.r.data());
      expect_same(ref, fast, what + " contain");
      // The loops did something, and left the particles outside [b, e) alone.
      std::size_t changed = 0;
      for (std::size_t i = 0; i < n; ++i) changed += !same(ref.x[i], start.x[i]);
      if (n >= 5000) {
        EXPECT_GT(changed, n / 20) << what;
      }
      for (std::size_t i = 0; i < n; ++i) {
        if (i >= b && i < e) continue;
        EXPECT_TRUE(same(fast.x[i], start.x[i]) && same(fast.px[i], start.px[i]))
            << what << " " << i;
      }
    }
  }
}

}  // namespace
}  // namespace spatia::particles
