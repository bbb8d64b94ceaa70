// spatia — the command line. One file per subcommand; this one only dispatches.
#include <functional>

#include "cli.hpp"

int main(int argc, char** argv) {
  CLI::App app{"spatia: real-time spatial algorithms (particles, iso, paint, walk)", "spatia"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "spatia 0.1.0");
  std::function<int()> run;
  spatia::cli::add_particles_commands(app, run);
#ifdef SPATIA_HAVE_ISO
  spatia::cli::add_iso_commands(app, run);
#endif
  spatia::cli::add_view_commands(app, run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints the message and usage hint
    return spatia::cli::kExitUsage;
  }
  if (!run) return spatia::cli::kExitUsage;
  try {
    return run();
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "spatia: out of memory\n");
    return spatia::cli::kExitFailure;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "spatia: internal error: %s\n", e.what());
    return spatia::cli::kExitFailure;
  }
}
