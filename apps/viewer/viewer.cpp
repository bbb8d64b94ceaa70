// viewer.cpp — the shell: window, context, ImGui, menus, help, frame graph, screenshots.
#include "viewer.hpp"

#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <string>

#include "gl_util.hpp"
#include "spatia/core/timer.hpp"

namespace spatia::viewer {

std::vector<SceneEntry>& scene_registry() {
  static std::vector<SceneEntry> entries;
  return entries;
}

namespace {

struct Shell {
  GLFWwindow* window = nullptr;
  std::shared_ptr<Scene> scene;
  std::string scene_name;
  std::string pending_scene;  // switch at the start of the next frame
  bool show_help = false;
  bool show_graph = true;
  bool screenshot_key = false;
  int screenshot_count = 0;
  std::array<float, 240> frame_ms{};
  int frame_pos = 0;
  float scroll = 0.0f;
  std::string status_line;
};

void on_key(GLFWwindow* w, int key, int, int action, int) {
  if (action != GLFW_PRESS) return;
  auto* shell = static_cast<Shell*>(glfwGetWindowUserPointer(w));
  if (key == GLFW_KEY_F1) {
    shell->show_help = !shell->show_help;
  } else if (key == GLFW_KEY_F12) {
    shell->screenshot_key = true;
  } else if (key == GLFW_KEY_ESCAPE) {
    glfwSetWindowShouldClose(w, GLFW_TRUE);
  } else if (!ImGui::GetIO().WantCaptureKeyboard && shell->scene) {
    shell->scene->key(key);
  }
}

void on_scroll(GLFWwindow* w, double, double dy) {
  auto* shell = static_cast<Shell*>(glfwGetWindowUserPointer(w));
  if (!ImGui::GetIO().WantCaptureMouse) shell->scroll += static_cast<float>(dy);
}

void draw_shell_ui(Shell& s, double fps) {
  if (ImGui::BeginMainMenuBar()) {
    s.scene->menu();  // the scene's own (File, ...) first, as desktop programs have them
    if (ImGui::BeginMenu("Scene")) {
      for (const SceneEntry& e : scene_registry()) {
        if (ImGui::MenuItem(e.name.c_str(), nullptr, e.name == s.scene_name)) s.pending_scene = e.name;
        if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", e.description.c_str());
      }
      ImGui::EndMenu();
    }
    if (ImGui::BeginMenu("View")) {
      ImGui::MenuItem("Help (F1)", nullptr, &s.show_help);
      ImGui::MenuItem("Frame time graph", nullptr, &s.show_graph);
      if (ImGui::MenuItem("Screenshot (F12)")) s.screenshot_key = true;
      ImGui::EndMenu();
    }
    ImGui::Text("  %s   %.0f FPS", s.scene_name.c_str(), fps);
    if (!s.status_line.empty()) ImGui::TextDisabled("  %s", s.status_line.c_str());
    ImGui::EndMainMenuBar();
  }
  ImGui::SetNextWindowPos(ImVec2(10, 30), ImGuiCond_FirstUseEver);
  ImGui::SetNextWindowSize(ImVec2(380, 0), ImGuiCond_FirstUseEver);
  if (ImGui::Begin(s.scene_name.c_str())) s.scene->panel();
  ImGui::End();
  if (s.show_graph) {
    const ImVec2 size = ImGui::GetIO().DisplaySize;
    ImGui::SetNextWindowPos(ImVec2(size.x - 330, size.y - 110), ImGuiCond_Always);
    ImGui::SetNextWindowSize(ImVec2(320, 100), ImGuiCond_Always);
    ImGui::Begin("Frame time", &s.show_graph,
                 ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoSavedSettings);
    float worst = 0.0f;
    for (float v : s.frame_ms) worst = std::max(worst, v);
    const std::string overlay = fmt::format("{:.2f} ms (worst {:.1f})",
                                            s.frame_ms[static_cast<std::size_t>((s.frame_pos + 239) % 240)], worst);
    ImGui::PlotLines("##ft", s.frame_ms.data(), static_cast<int>(s.frame_ms.size()), s.frame_pos,
                     overlay.c_str(), 0.0f, std::max(33.4f, worst),
                     ImVec2(ImGui::GetContentRegionAvail().x, 60));
    ImGui::End();
  }
  if (s.show_help) {
    const ImVec2 size = ImGui::GetIO().DisplaySize;
    ImGui::SetNextWindowPos(ImVec2(size.x * 0.5f, size.y * 0.5f), ImGuiCond_Always, ImVec2(0.5f, 0.5f));
    ImGui::SetNextWindowBgAlpha(0.85f);
    ImGui::Begin("Help", &s.show_help, ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoSavedSettings);
    ImGui::TextUnformatted("F1      this help");
    ImGui::TextUnformatted("F12     screenshot (spatia_screenshot_N.png)");
    ImGui::TextUnformatted("Esc     quit");
    ImGui::TextUnformatted("Scene menu: switch scene");
    ImGui::Separator();
    for (const std::string& line : s.scene->help()) ImGui::TextUnformatted(line.c_str());
    ImGui::End();
  }
}

}  // namespace

int run(std::shared_ptr<Scene> scene, const std::string& scene_name, const ViewerOptions& opts) {
  glfwSetErrorCallback([](int code, const char* msg) {
    std::fprintf(stderr, "spatia view: GLFW error %d: %s\n", code, msg);
  });
  if (!glfwInit()) {
    std::fprintf(stderr,
                 "spatia view: cannot open a window: no display (set DISPLAY, or run under "
                 "xvfb-run for headless use)\n");
    return 2;
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  Shell shell;
  shell.window = glfwCreateWindow(opts.width, opts.height, "spatia", nullptr, nullptr);
  if (!shell.window) {
    std::fprintf(stderr, "spatia view: cannot create an OpenGL 3.3 core window (no GL driver?)\n");
    glfwTerminate();
    return 2;
  }
  glfwMakeContextCurrent(shell.window);
  glfwSwapInterval(opts.vsync && opts.frames == 0 ? 1 : 0);
  glfwSetWindowUserPointer(shell.window, &shell);
  // Ours first: ImGui's backend chains to callbacks installed before it.
  glfwSetKeyCallback(shell.window, on_key);
  glfwSetScrollCallback(shell.window, on_scroll);

  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;  // the same layout every run
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(shell.window, true);
  ImGui_ImplOpenGL3_Init("#version 330 core");

  int rc = 0;
  auto fail = [&](const Error& e) {
    std::fprintf(stderr, "spatia view: %s\n", e.message.c_str());
    rc = e.code == ErrorCode::invalid_input || e.code == ErrorCode::unsupported ? 2 : 1;
  };
  shell.scene = std::move(scene);
  shell.scene_name = scene_name;
  if (Status s = shell.scene->init(); !s) fail(s.error());

  Stopwatch clock;
  double last = clock.seconds();
  double fps = 0.0;
  double avg_dt = 0.0;  // smoothed frame interval
  long long frame = 0;
  while (rc == 0 && !glfwWindowShouldClose(shell.window)) {
    glfwPollEvents();
    if (!shell.pending_scene.empty()) {
      for (const SceneEntry& e : scene_registry()) {
        if (e.name != shell.pending_scene) continue;
        auto next = e.make();
        if (Status s = next->init(); !s) {
          shell.status_line = fmt::format("{}: {}", e.name, s.error().message);
        } else {
          shell.scene->release();
          shell.scene = std::shared_ptr<Scene>(std::move(next));
          shell.scene_name = e.name;
          shell.status_line.clear();
        }
      }
      shell.pending_scene.clear();
    }
    const double now = clock.seconds();
    FrameInfo fi;
    fi.dt = now - last;
    last = now;
    fi.frame = frame;
    fi.fixed = opts.frames > 0;
    glfwGetFramebufferSize(shell.window, &fi.width, &fi.height);
    fi.width = std::max(fi.width, 1);
    fi.height = std::max(fi.height, 1);
    ImGui_ImplOpenGL3_NewFrame();
    ImGui_ImplGlfw_NewFrame();
    ImGui::NewFrame();
    const ImGuiIO& io = ImGui::GetIO();
    if (!io.WantCaptureMouse) {
      double mx, my;
      glfwGetCursorPos(shell.window, &mx, &my);
      int ww, wh;
      glfwGetWindowSize(shell.window, &ww, &wh);
      fi.mouse_x = mx * fi.width / std::max(ww, 1);
      fi.mouse_y = my * fi.height / std::max(wh, 1);
      fi.left = glfwGetMouseButton(shell.window, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS;
      fi.right = glfwGetMouseButton(shell.window, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS;
    }
    fi.scroll = shell.scroll;
    shell.scroll = 0.0f;

    glViewport(0, 0, fi.width, fi.height);
    glClearColor(0.08f, 0.08f, 0.09f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    shell.scene->frame(fi);
    draw_shell_ui(shell, fps);
    ImGui::Render();
    ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    ++frame;
    const bool last_frame = opts.frames > 0 && frame >= opts.frames;
    if (shell.screenshot_key || (last_frame && !opts.screenshot.empty())) {
      const std::string path = last_frame && !opts.screenshot.empty()
                                   ? opts.screenshot
                                   : fmt::format("spatia_screenshot_{}.png", shell.screenshot_count++);
      if (Status s = write_screenshot(path, fi.width, fi.height, GL_BACK); !s) {
        if (last_frame) fail(s.error());
        shell.status_line = s.error().message;
      } else {
        shell.status_line = "wrote " + path;
      }
      shell.screenshot_key = false;
    }
    glfwSwapBuffers(shell.window);
    const double frame_s = clock.seconds() - now;
    shell.frame_ms[static_cast<std::size_t>(shell.frame_pos)] = static_cast<float>(frame_s * 1e3);
    shell.frame_pos = (shell.frame_pos + 1) % static_cast<int>(shell.frame_ms.size());
    avg_dt = avg_dt == 0.0 ? fi.dt : 0.9 * avg_dt + 0.1 * fi.dt;
    fps = 1.0 / std::max(avg_dt, 1e-6);
    if (last_frame) break;
  }
  if (rc == 0 && opts.frames > 0) {
    nlohmann::json j = shell.scene->summary();
    j["scene"] = shell.scene_name;
    j["frames"] = frame;
    std::printf("%s\n", j.dump().c_str());
  }
  shell.scene->release();  // while the context is current
  shell.scene.reset();
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(shell.window);
  glfwTerminate();
  return rc;
}

}  // namespace spatia::viewer
