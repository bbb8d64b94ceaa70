#include "gl_util.hpp"

#include <fmt/format.h>

#include <vector>

namespace spatia::viewer {

namespace {
Result<GLuint> compile(const char* name, GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    glGetShaderiv(s, GL_INFO_LOG_LENGTH, &len);
    std::vector<char> log(static_cast<std::size_t>(std::max(len, 1)));
    glGetShaderInfoLog(s, len, nullptr, log.data());
    glDeleteShader(s);
    return Error{ErrorCode::internal,
                 fmt::format("{} {} shader: {}", name, type == GL_VERTEX_SHADER ? "vertex" : "fragment",
                             log.data())};
  }
  return s;
}
}  // namespace

Result<GLuint> make_program(const char* name, const char* vertex_src, const char* fragment_src) {
  auto vs = compile(name, GL_VERTEX_SHADER, vertex_src);
  if (!vs) return vs.error();
  auto fs = compile(name, GL_FRAGMENT_SHADER, fragment_src);
  if (!fs) {
    glDeleteShader(*vs);
    return fs.error();
  }
  const GLuint p = glCreateProgram();
  glAttachShader(p, *vs);
  glAttachShader(p, *fs);
  glLinkProgram(p);
  glDeleteShader(*vs);
  glDeleteShader(*fs);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    GLint len = 0;
    glGetProgramiv(p, GL_INFO_LOG_LENGTH, &len);
    std::vector<char> log(static_cast<std::size_t>(std::max(len, 1)));
    glGetProgramInfoLog(p, len, nullptr, log.data());
    glDeleteProgram(p);
    return Error{ErrorCode::internal, fmt::format("{} program: {}", name, log.data())};
  }
  return p;
}

}  // namespace spatia::viewer
