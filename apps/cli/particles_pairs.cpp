// spatia particles pairs — the overlap pair query on a CSV of circles.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "cli.hpp"
#include "spatia/core/file_io.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/particles/csv.hpp"
#include "spatia/particles/pairs.hpp"

namespace spatia::cli {

namespace {

struct PairsArgs {
  std::string input;
  std::string output;
  std::string backend = "grid";
  int threads = 1;
};

int run_pairs(const PairsArgs& a) {
  using namespace particles;
  auto backend = parse_backend(a.backend);
  if (!backend) return report(backend.error());
  if (a.threads < 1) return report(invalid_input(fmt::format("--threads: {} must be >= 1", a.threads)));
  if (!a.output.empty()) {
    std::error_code ec;
    if (std::filesystem::equivalent(a.input, a.output, ec)) {
      return report(invalid_input(fmt::format("--output {} is the input file", a.output)));
    }
  }
  auto circles = read_circles_csv(a.input);
  if (!circles) return report(circles.error());
  ThreadPool pool(a.threads);
  auto pairs = find_pairs(*circles, *backend, pool);
  if (!pairs) return report(pairs.error());

  // At most digits(largest index) twice, a comma and a newline a line: one allocation.
  std::size_t digits = 1;
  for (std::size_t v = circles->size(); v >= 10; v /= 10) ++digits;
  std::string text = "i,j\n";
  text.reserve(text.size() + pairs->size() * (2 * digits + 2));
  for (const Pair& p : *pairs) {
    const fmt::format_int i(p.i), j(p.j);
    text.append(i.data(), i.size());
    text.push_back(',');
    text.append(j.data(), j.size());
    text.push_back('\n');
  }
  if (a.output.empty()) {
    if (std::fwrite(text.data(), 1, text.size(), stdout) != text.size() || std::fflush(stdout) != 0) {
      return report(Error{ErrorCode::io, "cannot write to standard output"});
    }
    return kExitOk;
  }
  if (Status s = write_file_atomic(a.output, text); !s) return report(s.error());
  return kExitOk;
}

}  // namespace

void add_particles_pairs(CLI::App& group, std::function<int()>& run) {
  auto args = std::make_shared<PairsArgs>();
  CLI::App* cmd = group.add_subcommand(
      "pairs",
      "Every pair i<j of circles closer than r_i + r_j, as CSV 'i,j' sorted by i then j");
  cmd->add_option("--input,-i", args->input, "CSV with a header naming x, y and r")->required();
  cmd->add_option("--output,-o", args->output, "Output CSV (default: standard output)");
  cmd->add_option("--backend,-b", args->backend, "naive or grid (GPU backends where built)")
      ->capture_default_str();
  cmd->add_option("--threads,-t", args->threads, "Worker threads (>= 1)")->capture_default_str();
  cmd->callback([args, &run] { run = [args] { return run_pairs(*args); }; });
}

}  // namespace spatia::cli
