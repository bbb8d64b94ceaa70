// spatia/core/math.hpp — the small vector math shared by every system. Host and device
// (CUDA) code both include it, so everything here is constexpr/inline and header-only.
#pragma once

#include <cmath>

#if defined(__CUDACC__)
#define SPATIA_HD __host__ __device__
#else
#define SPATIA_HD
#endif

namespace spatia {

struct Vec2 {
  float x = 0.0f;
  float y = 0.0f;
};

SPATIA_HD constexpr Vec2 operator+(Vec2 a, Vec2 b) { return {a.x + b.x, a.y + b.y}; }
SPATIA_HD constexpr Vec2 operator-(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }
SPATIA_HD constexpr Vec2 operator*(Vec2 a, float s) { return {a.x * s, a.y * s}; }
SPATIA_HD constexpr float dot(Vec2 a, Vec2 b) { return a.x * b.x + a.y * b.y; }

/// Axis-aligned box [lo, hi].
struct Box2 {
  Vec2 lo{-1.0f, -1.0f};
  Vec2 hi{1.0f, 1.0f};
  SPATIA_HD constexpr float width() const { return hi.x - lo.x; }
  SPATIA_HD constexpr float height() const { return hi.y - lo.y; }
};

}  // namespace spatia
