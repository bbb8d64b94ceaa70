// viewer.hpp — the interactive viewer shell shared by every system's scene: a GLFW window
// with an OpenGL 3.3 core context, Dear ImGui panels, a scene menu, an F1 help overlay, a
// frame-time graph and screenshots. Scenes register themselves (SPATIA_REGISTER_SCENE) and
// become both a menu entry and a `spatia view <name>` subcommand with their own options.
// The libraries never include this: only apps/ does.
#pragma once

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "spatia/core/error.hpp"

namespace spatia::viewer {

/// What a scene gets each frame.
struct FrameInfo {
  double dt = 0.0;       // real seconds since the last frame
  long long frame = 0;   // frames rendered so far
  bool fixed = false;    // --frames mode: advance exactly one fixed step per frame
  int width = 1;         // framebuffer size in pixels
  int height = 1;
  // Mouse, in framebuffer pixels from the top left, and buttons (not over an ImGui window).
  double mouse_x = 0.0, mouse_y = 0.0;
  bool left = false, right = false;
  float scroll = 0.0f;
};

class Scene {
 public:
  virtual ~Scene() = default;
  /// Registers the scene's command-line options on its `spatia view <name>` subcommand.
  virtual void add_options(CLI::App& cmd) { (void)cmd; }
  /// Called once the GL context exists; an error ends the viewer with its message.
  virtual Status init() = 0;
  /// Advances the scene and draws it into the current framebuffer.
  virtual void frame(const FrameInfo& f) = 0;
  /// The scene's ImGui controls (drawn inside the shell's scene panel).
  virtual void panel() = 0;
  /// The scene's own menus in the main menu bar (ImGui::BeginMenu ... EndMenu), if any.
  virtual void menu() {}
  /// Lines for the F1 help overlay: the scene's keys and mouse actions.
  virtual std::vector<std::string> help() const { return {}; }
  /// Key press (GLFW key code), when ImGui does not want the keyboard.
  virtual void key(int glfw_key) { (void)glfw_key; }
  /// Frees the scene's GL objects; called while the context is still current, before the
  /// viewer closes (the scene object itself may outlive the context).
  virtual void release() {}
  /// State printed as JSON when the viewer exits after --frames (for tests and scripts).
  virtual nlohmann::json summary() const { return nlohmann::json::object(); }
};

struct SceneEntry {
  std::string name;
  std::string description;
  std::function<std::unique_ptr<Scene>()> make;
};

/// The registered scenes, in registration order.
std::vector<SceneEntry>& scene_registry();

struct RegisterScene {
  RegisterScene(std::string name, std::string description,
                std::function<std::unique_ptr<Scene>()> make) {
    scene_registry().push_back({std::move(name), std::move(description), std::move(make)});
  }
};

#define SPATIA_REGISTER_SCENE(type, name, description) \
  static ::spatia::viewer::RegisterScene spatia_register_##type(name, description, [] { \
    return std::unique_ptr<::spatia::viewer::Scene>(std::make_unique<type>());        \
  })

struct ViewerOptions {
  int width = 1280;
  int height = 720;
  long long frames = 0;        // > 0: render this many frames, then exit
  std::string screenshot;      // with frames: write the last frame here (PNG)
  bool vsync = true;
};

/// Opens the window and runs `scene` (already given its options) until closed, or for
/// opts.frames frames. Returns the process exit code: 2 when there is no display or no
/// OpenGL 3.3, 1 on other failures.
int run(std::shared_ptr<Scene> scene, const std::string& scene_name, const ViewerOptions& opts);

}  // namespace spatia::viewer
