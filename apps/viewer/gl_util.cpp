#include "gl_util.hpp"

#include <fmt/format.h>
#include <stb_image_write.h>

#include <algorithm>
#include <vector>

#include "spatia/core/file_io.hpp"

namespace spatia::viewer {

Status write_screenshot(const std::string& path, int w, int h, GLenum read_buffer) {
  std::vector<unsigned char> rgba(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(read_buffer);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
  if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
    return Error{ErrorCode::internal, fmt::format("screenshot: glReadPixels failed (0x{:x})", e)};
  }
  // GL rows run bottom-up; PNG rows top-down.
  const std::size_t row = static_cast<std::size_t>(w) * 4;
  std::vector<unsigned char> flipped(rgba.size());
  for (int y = 0; y < h; ++y) {
    std::copy_n(rgba.data() + static_cast<std::size_t>(h - 1 - y) * row, row,
                flipped.data() + static_cast<std::size_t>(y) * row);
  }
  for (std::size_t i = 3; i < flipped.size(); i += 4) flipped[i] = 255;  // opaque
  std::string png;
  auto sink = [](void* ctx, void* data, int size) {
    static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), static_cast<std::size_t>(size));
  };
  if (!stbi_write_png_to_func(sink, &png, w, h, 4, flipped.data(), static_cast<int>(row))) {
    return Error{ErrorCode::internal, "screenshot: PNG encoding failed"};
  }
  return write_file_atomic(path, png);
}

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
