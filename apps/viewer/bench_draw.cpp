// bench_draw.cpp — times the particle scene's drawing without a window or display, so that
// it runs on a GPU machine that has neither: an OpenGL 3.3 core context from EGL (the first
// EGL device that gives one, else the surfaceless platform), a framebuffer object of the
// window's size, and the viewer's own ParticleRenderer. Each frame, timed apart:
//   step   one world step (physics; on a GPU backend the state stays on the device)
//   pack   the particles read back (a GPU backend downloads) and packed into instance data
//   draw   upload, one instanced draw call, and glFinish, so the GPU's work is in the time
// FPS of drawing = 1000 / (pack + draw) ms: what the viewer's frame rate is with the physics
// on its own step. Prints one row per N (and --csv); --png writes the last frame.
//
//   bench_draw [--n 100000,1000000] [--frames 120] [--size 1920x1080] [--scene uniform]
//              [--backend grid]
//              [--threads T] [--step] [--csv F] [--png F]
#include <CLI/CLI.hpp>
#include <epoxy/egl.h>
#include <epoxy/gl.h>
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "particle_renderer.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"
#include "spatia_scenes/particles.hpp"

namespace {

using namespace spatia;

struct Egl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  EGLSurface surface = EGL_NO_SURFACE;
  std::string platform;
  ~Egl() {
    if (display == EGL_NO_DISPLAY) return;
    eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (surface != EGL_NO_SURFACE) eglDestroySurface(display, surface);
    if (context != EGL_NO_CONTEXT) eglDestroyContext(display, context);
    eglTerminate(display);
  }
};

// An OpenGL 3.3 core context on `d`, current (surfaceless, or on a 16x16 pbuffer).
bool make_context(EGLDisplay d, Egl& egl) {
  EGLint major = 0, minor = 0;
  if (!eglInitialize(d, &major, &minor)) return false;
  if (!eglBindAPI(EGL_OPENGL_API)) {
    eglTerminate(d);
    return false;
  }
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                                   EGL_OPENGL_BIT, EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8,
                                   EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint count = 0;
  if (!eglChooseConfig(d, config_attribs, &config, 1, &count) || count < 1) {
    eglTerminate(d);
    return false;
  }
  const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                                    EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                    EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext c = eglCreateContext(d, config, EGL_NO_CONTEXT, context_attribs);
  if (c == EGL_NO_CONTEXT) {
    eglTerminate(d);
    return false;
  }
  EGLSurface s = EGL_NO_SURFACE;
  if (!eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, c)) {
    const EGLint pbuffer_attribs[] = {EGL_WIDTH, 16, EGL_HEIGHT, 16, EGL_NONE};
    s = eglCreatePbufferSurface(d, config, pbuffer_attribs);
    if (s == EGL_NO_SURFACE || !eglMakeCurrent(d, s, s, c)) {
      if (s != EGL_NO_SURFACE) eglDestroySurface(d, s);
      eglDestroyContext(d, c);
      eglTerminate(d);
      return false;
    }
  }
  egl.display = d;
  egl.context = c;
  egl.surface = s;
  return true;
}

Status open_egl(Egl& egl) {
  // NVIDIA's EGL names EGL_EXT_device_base (enumeration + query in one), Mesa the parts.
  const bool enumerate = epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_device_enumeration") ||
                         epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_device_base");
  if (enumerate && epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_platform_device")) {
    EGLDeviceEXT devices[16];
    EGLint n = 0;
    if (eglQueryDevicesEXT(16, devices, &n)) {
      for (EGLint i = 0; i < n; ++i) {
        EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        if (d != EGL_NO_DISPLAY && make_context(d, egl)) {
          egl.platform = fmt::format("EGL device {} of {}", i, n);
          return {};
        }
      }
    }
  }
  if (epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_MESA_platform_surfaceless")) {
    EGLDisplay d = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY,
                                            nullptr);
    if (d != EGL_NO_DISPLAY && make_context(d, egl)) {
      egl.platform = "EGL surfaceless platform (EGL_MESA_platform_surfaceless)";
      return {};
    }
  }
  return Error{ErrorCode::unsupported,
               "no OpenGL 3.3 core context from EGL (no EGL device or surfaceless platform "
               "gave one; is libEGL with a vendor library installed?)"};
}

struct Args {
  std::vector<std::size_t> n{100000, 1000000};
  int frames = 120;
  std::string size = "1920x1080";
  std::string backend = "grid";
  std::string scene = "uniform";
  int threads = 0;
  bool step = false;
  std::string csv, png;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

int run(const Args& a) {
  int width = 0, height = 0;
  if (std::sscanf(a.size.c_str(), "%dx%d", &width, &height) != 2 || width < 16 || height < 16 ||
      width > 16384 || height > 16384) {
    fmt::print(stderr, "bench_draw: --size: '{}' is not WxH with 16..16384 each\n", a.size);
    return 2;
  }
  if (a.frames < 1) {
    fmt::print(stderr, "bench_draw: --frames: {} must be >= 1\n", a.frames);
    return 2;
  }
  auto scene_kind = scenes::parse_particle_scene(a.scene);
  if (!scene_kind) {
    fmt::print(stderr, "bench_draw: --scene: {}\n", scene_kind.error().message);
    return 2;
  }
  auto backend = particles::parse_backend(a.backend);
  if (!backend) {
    fmt::print(stderr, "bench_draw: --backend: {}\n", backend.error().message);
    return 2;
  }
  if (!particles::backend_available(*backend)) {
    fmt::print(stderr, "bench_draw: --backend: '{}' is not available here{}\n", a.backend,
               particles::is_gpu(*backend) ? " (" + particles::gpu_device_text() + ")" : "");
    return 2;
  }
  if (a.threads < 0) {
    fmt::print(stderr, "bench_draw: --threads: {} must be >= 0\n", a.threads);
    return 2;
  }
  Egl egl;
  if (Status s = open_egl(egl); !s) {
    fmt::print(stderr, "bench_draw: {}\n", s.error().message);
    return 2;
  }
  const auto* renderer_name = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  fmt::print("# {}; GL_RENDERER {}; GL_VERSION {}; {}x{} framebuffer object\n", egl.platform,
             renderer_name ? renderer_name : "?", version ? version : "?", width, height);
  GLuint fbo = 0, rbo = 0;
  glGenFramebuffers(1, &fbo);
  glGenRenderbuffers(1, &rbo);
  glBindRenderbuffer(GL_RENDERBUFFER, rbo);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, rbo);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
    fmt::print(stderr, "bench_draw: the {}x{} framebuffer object is incomplete\n", width, height);
    return 2;
  }
  glViewport(0, 0, width, height);
  viewer::ParticleRenderer renderer;
  if (Status s = renderer.init(); !s) {
    fmt::print(stderr, "bench_draw: {}\n", s.error().message);
    return 2;
  }
  ThreadPool pool(a.threads > 0 ? a.threads : hardware_threads());
  std::string csv = "n,backend,threads,width,height,frames,step_ms,pack_ms,draw_ms,draw_fps\n";
  fmt::print("{:>10} {:>10} {:>4} {:>9} {:>9} {:>9} {:>10}\n", "n", "backend", "thr", "step_ms",
             "pack_ms", "draw_ms", "draw_fps");
  for (std::size_t n : a.n) {
    scenes::ParticleSceneDef sd;
    sd.scene = *scene_kind;
    sd.n = n;
    sd.scale_world = true;
    particles::WorldDef wd = particles::default_world_def();
    wd.backend = *backend;
    wd.grid_cols = wd.grid_rows = 0;
    auto scene = scenes::make_particle_scene(sd, wd);
    if (!scene) {
      fmt::print(stderr, "bench_draw: n {}: {}\n", n, scene.error().message);
      return 2;
    }
    particles::World& w = scene->world;
    const viewer::View2 view = viewer::View2::fit(w.def().bounds, width, height);
    std::vector<double> step_ms, pack_ms, draw_ms;
    for (int f = 0; f < a.frames + 5; ++f) {  // five to warm up
      Stopwatch sw;
      if (a.step) {
        if (Status s = w.step(pool); !s) {
          fmt::print(stderr, "bench_draw: step: {}\n", s.error().message);
          return 1;
        }
      }
      const double t_step = sw.seconds();
      sw.reset();
      renderer.pack(w, viewer::Palette::speed, pool);
      const double t_pack = sw.seconds();
      sw.reset();
      glClearColor(0.1f, 0.1f, 0.12f, 1.0f);
      glClear(GL_COLOR_BUFFER_BIT);
      renderer.draw(view, viewer::Palette::speed);
      glFinish();
      const double t_draw = sw.seconds();
      if (f >= 5) {
        step_ms.push_back(t_step * 1e3);
        pack_ms.push_back(t_pack * 1e3);
        draw_ms.push_back(t_draw * 1e3);
      }
    }
    if (const GLenum e = glGetError(); e != GL_NO_ERROR) {
      fmt::print(stderr, "bench_draw: GL error 0x{:x}\n", e);
      return 1;
    }
    const double s = median(step_ms), p = median(pack_ms), d = median(draw_ms);
    const double fps = 1000.0 / (p + d);
    fmt::print("{:>10} {:>10} {:>4} {:>9.3f} {:>9.3f} {:>9.3f} {:>10.1f}\n", n, a.backend,
               pool.size(), s, p, d, fps);
    csv += fmt::format("{},{},{},{},{},{},{:.4f},{:.4f},{:.4f},{:.2f}\n", n, a.backend,
                       pool.size(), width, height, a.frames, s, p, d, fps);
  }
  if (!a.png.empty()) {
    if (Status s = viewer::write_screenshot(a.png, width, height, GL_COLOR_ATTACHMENT0); !s) {
      fmt::print(stderr, "bench_draw: {}\n", s.error().message);
      return 1;
    }
  }
  renderer.release();
  glDeleteRenderbuffers(1, &rbo);
  glDeleteFramebuffers(1, &fbo);
  if (!a.csv.empty()) {
    std::ofstream out(a.csv);
    out << csv;
    if (!out) {
      fmt::print(stderr, "bench_draw: {}: cannot write\n", a.csv);
      return 1;
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Times the viewer's particle drawing headless (EGL), one row per N"};
  Args a;
  app.add_option("--n", a.n, "Particle counts (world scaled with N at the study's density)")
      ->delimiter(',')
      ->check(CLI::Range(std::size_t{1}, std::size_t{100000000}));
  app.add_option("--frames", a.frames, "Timed frames per N")->capture_default_str();
  app.add_option("--size", a.size, "Framebuffer size, WxH")->capture_default_str();
  app.add_option("--scene", a.scene, "seed, lattice, uniform or clustered")->capture_default_str();
  app.add_option("--backend", a.backend, "Physics backend (only with --step)")->capture_default_str();
  app.add_option("--threads", a.threads, "CPU threads for packing and physics (0 = all)");
  app.add_flag("--step", a.step, "Step the physics every frame too (timed apart)");
  app.add_option("--csv", a.csv, "CSV output");
  app.add_option("--png", a.png, "Write the last frame as PNG");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  return run(a);
}
