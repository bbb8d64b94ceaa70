// spatia view <scene> — the interactive viewer. Every scene the viewer registers becomes a
// subcommand with its own options, plus the shell's (--frames, --screenshot, window size).
#include "cli.hpp"

#ifdef SPATIA_HAVE_VIEWER
#include <map>
#include <memory>

#include "viewer.hpp"
#endif

namespace spatia::cli {

void add_view_commands(CLI::App& app, std::function<int()>& run) {
  CLI::App* view = app.add_subcommand("view", "Open the interactive viewer on a scene");
#ifdef SPATIA_HAVE_VIEWER
  view->require_subcommand(1);
  auto opts = std::make_shared<viewer::ViewerOptions>();
  for (const viewer::SceneEntry& e : viewer::scene_registry()) {
    CLI::App* cmd = view->add_subcommand(e.name, e.description);
    auto scene = std::shared_ptr<viewer::Scene>(e.make());
    scene->add_options(*cmd);
    cmd->add_option("--frames", opts->frames, "Render this many frames, then exit (0 = until closed)");
    cmd->add_option("--screenshot", opts->screenshot, "With --frames: write the last frame to this PNG");
    cmd->add_option("--width", opts->width, "Window width")->capture_default_str();
    cmd->add_option("--height", opts->height, "Window height")->capture_default_str();
    cmd->add_flag("--no-vsync", [opts](std::int64_t) { opts->vsync = false; }, "Do not wait for vsync");
    const std::string name = e.name;
    cmd->callback([opts, scene, name, &run] {
      run = [opts, scene, name] {
        if (opts->frames < 0) return report(invalid_input("--frames must be >= 0"));
        if (!opts->screenshot.empty() && opts->frames == 0) {
          return report(invalid_input("--screenshot needs --frames N"));
        }
        if (opts->width < 64 || opts->height < 64 || opts->width > 16384 || opts->height > 16384) {
          return report(invalid_input("--width/--height must be in 64..16384"));
        }
        return viewer::run(scene, name, *opts);
      };
    });
  }
#else
  view->allow_extras();
  view->callback([&run] {
    run = [] {
      return report(Error{ErrorCode::unsupported,
                          "view: spatia was built without the viewer (configure with "
                          "-DSPATIA_BUILD_VIEWER=ON after tools/install-deps)"});
    };
  });
#endif
}

}  // namespace spatia::cli
