// gl_util.hpp — small OpenGL helpers for the viewer's scenes (needs a current context).
#pragma once

#include <epoxy/gl.h>

#include <string>

#include "spatia/core/error.hpp"

namespace spatia::viewer {

/// Writes the w × h pixels of `read_buffer` of the bound framebuffer (GL_BACK for a window,
/// GL_COLOR_ATTACHMENT0 for a framebuffer object) as an opaque RGBA PNG, via a temporary file.
Status write_screenshot(const std::string& path, int w, int h, GLenum read_buffer);

/// Compiles and links a vertex + fragment shader pair; the error carries the GL log.
Result<GLuint> make_program(const char* name, const char* vertex_src, const char* fragment_src);

/// Owns a GL object name and deletes it with the given function.
template <void (*Delete)(GLuint)>
class GlName {
 public:
  GlName() = default;
  explicit GlName(GLuint id) : id_(id) {}
  GlName(const GlName&) = delete;
  GlName& operator=(const GlName&) = delete;
  GlName(GlName&& o) noexcept : id_(o.id_) { o.id_ = 0; }
  GlName& operator=(GlName&& o) noexcept {
    std::swap(id_, o.id_);
    return *this;
  }
  ~GlName() {
    if (id_) Delete(id_);
  }
  GLuint get() const { return id_; }

 private:
  GLuint id_ = 0;
};

inline void delete_program(GLuint id) { glDeleteProgram(id); }
inline void delete_buffer(GLuint id) { glDeleteBuffers(1, &id); }
inline void delete_vertex_array(GLuint id) { glDeleteVertexArrays(1, &id); }
using Program = GlName<delete_program>;
using Buffer = GlName<delete_buffer>;
using VertexArray = GlName<delete_vertex_array>;

inline Buffer make_buffer() {
  GLuint id = 0;
  glGenBuffers(1, &id);
  return Buffer(id);
}
inline VertexArray make_vertex_array() {
  GLuint id = 0;
  glGenVertexArrays(1, &id);
  return VertexArray(id);
}

}  // namespace spatia::viewer
