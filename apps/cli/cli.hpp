// cli.hpp — what the subcommands share: exit codes and error reporting.
#pragma once

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>

#include "spatia/core/error.hpp"

namespace spatia::cli {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;  // the job failed (I/O, resources)
constexpr int kExitUsage = 2;    // bad arguments or bad input

/// Prints "spatia: <message>" to stderr and returns the exit code for the error.
inline int report(const Error& e) {
  std::fprintf(stderr, "spatia: %s\n", e.message.c_str());
  return e.code == ErrorCode::invalid_input || e.code == ErrorCode::unsupported ? kExitUsage
                                                                                  : kExitFailure;
}

/// Registers the `particles` command group; each subcommand sets `run` when chosen.
void add_particles_commands(CLI::App& app, std::function<int()>& run);
void add_particles_pairs(CLI::App& group, std::function<int()>& run);
void add_particles_bench(CLI::App& group, std::function<int()>& run);
void add_particles_run(CLI::App& group, std::function<int()>& run);
/// Registers `iso` (extraction) and `iso info`.
void add_iso_commands(CLI::App& app, std::function<int()>& run);
/// Registers `view <scene>` (or a stub that explains the viewer is not built).
void add_view_commands(CLI::App& app, std::function<int()>& run);

}  // namespace spatia::cli
