// contact.hpp — the pair response shared by every backend (host and device).
//
// An overlapping pair is pushed apart along the line of centres by response * overlap,
// split in inverse proportion to mass (mass ∝ r², so equal radii share half each). Two
// particles at exactly the same point are separated along x: the one with the lower index
// moves to -x. Keeping this in one inline function is what makes the naive, grid and GPU
// backends agree.
#pragma once

#include "spatia/core/math.hpp"

namespace spatia::particles {

/// Push factor of a contact with centre offset (dx, dy) = a - b, d2 = dx² + dy² > 0,
/// rr = ra + rb and m = ra² + rb²: a moves by (dx, dy) * s * rb² and b by -(dx, dy) * s * ra²,
/// which removes response * overlap, split in inverse proportion to mass. s is 0 when they
/// do not overlap (d2 >= rr²). Written without a branch, so loops over candidates neither
/// mispredict nor serialise; one sqrt and one division.
SPATIA_HD inline float contact_scale(float d2, float rr, float m, float response) {
  const float dist = sqrtf(d2);
  const float s = response * (rr - dist) / (dist * m);
  return d2 < rr * rr ? s : 0.0f;
}

/// Push of a along x for centres at exactly the same point (d2 == 0), where the line of
/// centres is undefined: the particle with the lower index moves to -x, the other to +x.
/// Returns the factor f so that a moves by (f * rb², 0) and b by (-f * ra², 0).
SPATIA_HD inline float coincident_scale(float rr, float m, float response, bool a_lower) {
  return (a_lower ? -1.0f : 1.0f) * response * rr / m;
}

/// a's displacement from its contact with b (zero when apart), for the Jacobi backends.
SPATIA_HD inline void contact_push_a(float ax, float ay, float ar, float bx, float by, float br,
                                     float response, bool a_lower, float& out_x, float& out_y) {
  const float dx = ax - bx;
  const float dy = ay - by;
  const float rr = ar + br;
  const float d2 = dx * dx + dy * dy;
  const float br2 = br * br;
  const float m = ar * ar + br2;
  if (d2 > 0.0f) {
    const float s = contact_scale(d2, rr, m, response) * br2;
    out_x = dx * s;
    out_y = dy * s;
  } else {
    out_x = coincident_scale(rr, m, response, a_lower) * br2;
    out_y = 0.0f;
  }
}

}  // namespace spatia::particles
