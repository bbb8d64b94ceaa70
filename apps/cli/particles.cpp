#include "cli.hpp"

namespace spatia::cli {

void add_particles_commands(CLI::App& app, std::function<int()>& run) {
  CLI::App* group = app.add_subcommand("particles", "2D particle collision engine");
  group->require_subcommand(1);
  add_particles_pairs(*group, run);
  add_particles_bench(*group, run);
  add_particles_run(*group, run);
}

}  // namespace spatia::cli
