#include "particle_renderer.hpp"

#include <algorithm>
#include <cmath>

namespace spatia::viewer {
namespace {

constexpr const char* kVertex = R"(#version 330 core
layout(location = 0) in vec2 corner;     // unit quad, [-1, 1]^2
layout(location = 1) in vec4 particle;   // x, y, r, colour value in [0, 1]
uniform vec2 scale;                      // world -> clip
uniform vec2 offset;
uniform float min_r;                     // world units of ~0.7 px, so tiny particles stay visible
out vec2 v_corner;
out float v_value;
void main() {
  float r = max(particle.z, min_r);
  v_corner = corner;
  v_value = particle.w;
  gl_Position = vec4((particle.xy + corner * r) * scale + offset, 0.0, 1.0);
}
)";

constexpr const char* kFragment = R"(#version 330 core
in vec2 v_corner;
in float v_value;
uniform int palette;                     // 0: speed (blue -> yellow -> red), 1: cell (hashed hues), 2: flat
out vec4 colour;
vec3 speed_colour(float t) {
  vec3 a = vec3(0.15, 0.35, 0.95), b = vec3(0.95, 0.85, 0.25), c = vec3(0.95, 0.25, 0.15);
  return t < 0.5 ? mix(a, b, t * 2.0) : mix(b, c, t * 2.0 - 1.0);
}
vec3 hue(float h) {
  vec3 k = clamp(abs(fract(h + vec3(0.0, 2.0 / 3.0, 1.0 / 3.0)) * 6.0 - 3.0) - 1.0, 0.0, 1.0);
  return mix(vec3(0.35), k, 0.75);
}
void main() {
  float d = length(v_corner);
  float edge = fwidth(d);
  float alpha = 1.0 - smoothstep(1.0 - edge, 1.0, d);
  if (alpha <= 0.0) discard;
  if (palette == 2) {
    colour = vec4(vec3(v_value), alpha);
    return;
  }
  vec3 base = palette == 0 ? speed_colour(clamp(v_value, 0.0, 1.0)) : hue(v_value);
  colour = vec4(base * (0.85 + 0.15 * (1.0 - d)), alpha);
}
)";

}  // namespace

View2 View2::fit(const Box2& b, int width, int height, float zoom) {
  View2 v;
  const float aspect = static_cast<float>(width) / static_cast<float>(height);
  const float half = 0.5f * std::max(b.width() / aspect, b.height()) * 1.04f / zoom;
  v.scale_x = 1.0f / (half * aspect);
  v.scale_y = 1.0f / half;
  v.off_x = -0.5f * (b.lo.x + b.hi.x) * v.scale_x;
  v.off_y = -0.5f * (b.lo.y + b.hi.y) * v.scale_y;
  v.px_per_unit = 0.5f * v.scale_y * static_cast<float>(height);
  return v;
}

Status ParticleRenderer::init() {
  auto program = make_program("particles", kVertex, kFragment);
  if (!program) return program.error();
  program_ = Program(*program);
  u_scale_ = glGetUniformLocation(program_.get(), "scale");
  u_offset_ = glGetUniformLocation(program_.get(), "offset");
  u_min_r_ = glGetUniformLocation(program_.get(), "min_r");
  u_palette_ = glGetUniformLocation(program_.get(), "palette");
  vao_ = make_vertex_array();
  quad_ = make_buffer();
  instances_ = make_buffer();
  glBindVertexArray(vao_.get());
  const float quad[] = {-1, -1, 1, -1, -1, 1, 1, 1};
  glBindBuffer(GL_ARRAY_BUFFER, quad_.get());
  glBufferData(GL_ARRAY_BUFFER, sizeof quad, quad, GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 0, nullptr);
  glBindBuffer(GL_ARRAY_BUFFER, instances_.get());
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, 0, nullptr);
  glVertexAttribDivisor(1, 1);
  glBindVertexArray(0);
  return {};
}

void ParticleRenderer::release() {
  program_ = Program();
  vao_ = VertexArray();
  quad_ = Buffer();
  instances_ = Buffer();
}

void ParticleRenderer::pack(const particles::World& w, Palette palette, ThreadPool& pool) {
  const particles::ParticleArrays& p = w.particles();  // copies back from a GPU backend
  const std::size_t n = p.size();
  data_.resize(n * 4);
  const float inv_vmax = 1.0f / (w.def().max_speed * w.h());
  const Box2 b = w.def().bounds;
  const float cw = static_cast<float>(w.grid_cols()) / b.width();
  const float ch = static_cast<float>(w.grid_rows()) / b.height();
  float* out = data_.data();
  pool.parallel_for(n, 16384, [&](std::size_t begin, std::size_t end, std::size_t) {
    for (std::size_t i = begin; i < end; ++i) {
      float v;
      if (palette == Palette::speed) {
        const float vx = p.x[i] - p.px[i], vy = p.y[i] - p.py[i];
        v = std::sqrt(vx * vx + vy * vy) * inv_vmax;
      } else {
        const auto cx = static_cast<unsigned>(std::clamp((p.x[i] - b.lo.x) * cw, 0.0f, 1e6f));
        const auto cy = static_cast<unsigned>(std::clamp((p.y[i] - b.lo.y) * ch, 0.0f, 1e6f));
        v = static_cast<float>(((cx * 73856093u) ^ (cy * 19349663u)) % 997u) / 997.0f;
      }
      float* q = out + i * 4;
      q[0] = p.x[i];
      q[1] = p.y[i];
      q[2] = p.r[i];
      q[3] = v;
    }
  });
}

void ParticleRenderer::draw_instances(const View2& v, int palette, const float* data,
                                      std::size_t n) {
  glBindBuffer(GL_ARRAY_BUFFER, instances_.get());
  // Orphan the old storage, then fill: the driver need not wait for last frame's draw.
  const auto bytes = static_cast<GLsizeiptr>(n * 4 * sizeof(float));
  glBufferData(GL_ARRAY_BUFFER, bytes, nullptr, GL_STREAM_DRAW);
  glBufferSubData(GL_ARRAY_BUFFER, 0, bytes, data);
  glUniform2f(u_scale_, v.scale_x, v.scale_y);
  glUniform2f(u_offset_, v.off_x, v.off_y);
  glUniform1f(u_min_r_, 0.7f / v.px_per_unit);
  glUniform1i(u_palette_, palette);
  glDrawArraysInstanced(GL_TRIANGLE_STRIP, 0, 4, static_cast<GLsizei>(n));
}

void ParticleRenderer::draw(const View2& v, Palette palette, const float* disc) {
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glUseProgram(program_.get());
  glBindVertexArray(vao_.get());
  if (disc) draw_instances(v, static_cast<int>(Palette::flat), disc, 1);
  draw_instances(v, static_cast<int>(palette), data_.data(), count());
  glBindVertexArray(0);
}

}  // namespace spatia::viewer
