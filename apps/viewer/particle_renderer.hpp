// particle_renderer.hpp — particles drawn as instanced quads shaded round in the fragment
// shader: one buffer upload and one draw call a frame. Used by the viewer's particle scene
// and by bench_draw, which times it without a window (EGL), so it needs only a current
// OpenGL 3.3 core context: no GLFW, no ImGui.
#pragma once

#include <cstddef>
#include <vector>

#include "gl_util.hpp"
#include "spatia/core/error.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/particles/world.hpp"

namespace spatia::viewer {

enum class Palette : int { speed = 0, cell = 1, flat = 2 };

/// World -> clip transform: clip = world * scale + offset; px_per_unit for the smallest
/// radius drawn (~0.7 px, so that tiny particles stay visible).
struct View2 {
  float scale_x = 1.0f, scale_y = 1.0f, off_x = 0.0f, off_y = 0.0f, px_per_unit = 1.0f;
  /// The bounds fit a width x height viewport, aspect kept, zoomed about the centre.
  static View2 fit(const Box2& b, int width, int height, float zoom = 1.0f);
};

class ParticleRenderer {
 public:
  /// Compiles the program and makes the buffers (needs the context current).
  Status init();

  /// Each particle's (x, y, r, colour value) into the instance data, in parallel on the
  /// pool: speed as a fraction of the world's top speed, or a hashed cell hue.
  void pack(const particles::World& w, Palette palette, ThreadPool& pool);
  /// Uploads the packed data and draws every particle (blending on), over one flat disc
  /// (x, y, r, shade) if `disc` is given: the circle container behind them.
  void draw(const View2& v, Palette palette, const float* disc = nullptr);
  std::size_t count() const { return data_.size() / 4; }
  /// Deletes the GL objects (while the context is still current).
  void release();

 private:
  void draw_instances(const View2& v, int palette, const float* data, std::size_t n);

  std::vector<float> data_;
  Program program_;
  VertexArray vao_;
  Buffer quad_, instances_;
  GLint u_scale_ = -1, u_offset_ = -1, u_min_r_ = -1, u_palette_ = -1;
};

}  // namespace spatia::viewer
