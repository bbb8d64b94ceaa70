// step_math.hpp — the per-particle parts of a substep (integrate, boundary), shared by the
// CPU loops in world.cpp and the CUDA kernels, so that every backend moves particles with
// the same arithmetic. The collision response is in contact.hpp.
#pragma once

#include "spatia/core/math.hpp"
#include "spatia/particles/world.hpp"

namespace spatia::particles {

/// Constants of one substep, worked out once on the host from a WorldDef.
struct SubstepParams {
  float keep = 1.0f;   // velocity kept per substep, 1 / (1 + damping h)
  float vmax = 0.0f;   // per-substep displacement limit, max_speed h
  float vmax2 = 0.0f;
  float gx = 0.0f;     // gravity
  float gy = 0.0f;
  float h2 = 0.0f;     // h²
  float response = 1.0f;
  Box2 bounds{};
  bool circle = false;
  float cx = 0.0f;     // circle container: centre and radius
  float cy = 0.0f;
  float big_r = 0.0f;
  bool reference_loops = false;  // CPU: the per-particle loops' references (cpu_steps.hpp)
};

inline SubstepParams make_substep_params(const WorldDef& d) {
  SubstepParams p;
  const float h = d.dt / static_cast<float>(d.substeps);
  p.keep = 1.0f / (1.0f + d.damping * h);
  p.vmax = d.max_speed * h;
  p.vmax2 = p.vmax * p.vmax;
  p.gx = d.gravity.x;
  p.gy = d.gravity.y;
  p.h2 = h * h;
  p.response = d.response;
  p.bounds = d.bounds;
  p.circle = d.container == Container::circle;
  p.cx = 0.5f * (d.bounds.lo.x + d.bounds.hi.x);
  p.cy = 0.5f * (d.bounds.lo.y + d.bounds.hi.y);
  const float w = d.bounds.width();
  const float hh = d.bounds.height();
  p.big_r = 0.5f * (w < hh ? w : hh);
  p.reference_loops = d.reference_kernels;
  return p;
}

/// The factor that brings a displacement of squared length v2 down to vmax: vmax/|v| above
/// it, else 1. The quotient is worked out either way and then selected (for v2 = 0 it is
/// inf, never selected), so that a CPU loop over particles vectorises; a branch around a
/// division or square root is not if-converted by compilers that keep FP exceptions.
SPATIA_HD inline float speed_clamp(const SubstepParams& s, float v2) {
  const float q = s.vmax / sqrtf(v2);
  return v2 > s.vmax2 ? q : 1.0f;
}

/// Verlet step of one particle: damped velocity, clamped to vmax, plus gravity and its own
/// acceleration (ax, ay). Branch-free so that the CPU loop vectorises.
SPATIA_HD inline void integrate_one(const SubstepParams& s, float& x, float& y, float& px,
                                    float& py, float ax, float ay) {
  float vx = (x - px) * s.keep;
  float vy = (y - py) * s.keep;
  const float v2 = vx * vx + vy * vy;
  const float k = speed_clamp(s, v2);
  vx *= k;
  vy *= k;
  px = x;
  py = y;
  x += vx + (s.gx + ax) * s.h2;
  y += vy + (s.gy + ay) * s.h2;
}

/// Moves (x, y) into the container, so that a circle of radius r lies inside it (position
/// only).
SPATIA_HD inline void contain_one(const SubstepParams& s, float& x, float& y, float r) {
  float nx = x;
  float ny = y;
  if (s.circle) {
    const float dx = nx - s.cx;
    const float dy = ny - s.cy;
    const float lim = s.big_r - r;
    const float d2 = dx * dx + dy * dy;
    if (d2 > lim * lim) {
      const float k = lim / sqrtf(d2);
      nx = s.cx + dx * k;
      ny = s.cy + dy * k;
    }
  } else {
    // fmin/fmax order as std::clamp: lo first, then hi.
    const float lx = s.bounds.lo.x + r, hx = s.bounds.hi.x - r;
    const float ly = s.bounds.lo.y + r, hy = s.bounds.hi.y - r;
    nx = nx < lx ? lx : (hx < nx ? hx : nx);
    ny = ny < ly ? ly : (hy < ny ? hy : ny);
  }
  x = nx;
  y = ny;
}

/// Clamps a particle of radius r into the container, then holds the speed limit on its
/// displacement over the substep (collision pushes included): a deep overlap is still
/// removed, but cannot turn into a velocity above max_speed.
SPATIA_HD inline void boundary_one(const SubstepParams& s, float& x, float& y, float& px,
                                   float& py, float r) {
  contain_one(s, x, y, r);
  const float nx = x;
  const float ny = y;
  const float vx = nx - px;
  const float vy = ny - py;
  const float v2 = vx * vx + vy * vy;
  const float k = speed_clamp(s, v2);
  px = nx - vx * k;
  py = ny - vy * k;
}

}  // namespace spatia::particles
