// spatia particles run — simulate a scene or a CSV of circles for N frames and write the
// final state as CSV (x,y,r,vx,vy), with a summary on stderr (or JSON on stdout).
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli.hpp"
#include "spatia/core/file_io.hpp"
#include "spatia/core/progress.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"
#include "spatia/particles/csv.hpp"
#include "spatia/particles/stats.hpp"
#include "spatia_scenes/particles.hpp"

namespace spatia::cli {

namespace {

struct RunArgs {
  std::string input;
  std::string scene = "seed";
  std::size_t n = 20000;
  int frames = 600;
  std::string backend = "grid";
  std::string solver = "gauss-seidel";
  int threads = 1;
  int substeps = 8;
  int iterations = 2;
  int grid = 300;
  std::string container = "box";
  std::string output;
  bool json = false;
  bool quiet = false;
  bool scale_world = false;
  bool reference_kernels = false;
  std::vector<double> bounds;  // x0, y0, x1, y1; empty: the study's [-1,1]²
  bool grid_set = false;       // --grid given (else automatic cells with --bounds)
};

// --bounds x0,y0,x1,y1 (CLI11 has split it into four numbers): finite, x0 < x1, y0 < y1.
Result<Box2> box_of(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return invalid_input(fmt::format("--bounds: {} is not a finite number", x));
  if (!(v[0] < v[2]) || !(v[1] < v[3])) {
    return invalid_input(
        fmt::format("--bounds: {},{},{},{} needs x0 < x1 and y0 < y1", v[0], v[1], v[2], v[3]));
  }
  return Box2{{static_cast<float>(v[0]), static_cast<float>(v[1])},
              {static_cast<float>(v[2]), static_cast<float>(v[3])}};
}

int run_sim(const RunArgs& a) {
  using namespace particles;
  auto backend = parse_backend(a.backend);
  if (!backend) return report(backend.error());
  auto mode = parse_solver_mode(a.solver);
  if (!mode) return report(mode.error());
  if (a.threads < 1 || a.threads > 1024)
    return report(invalid_input(fmt::format("--threads: {} must be in 1..1024", a.threads)));
  if (a.frames < 0) return report(invalid_input("--frames must be >= 0"));
  if (a.grid < 0) return report(invalid_input("--grid must be >= 0"));
  if (a.container != "box" && a.container != "circle")
    return report(invalid_input(fmt::format("--container: '{}' (expected box or circle)", a.container)));
  WorldDef def = default_world_def();
  if (!a.bounds.empty()) {
    if (a.scale_world) return report(invalid_input("--bounds and --scale-world: give one of them"));
    auto b = box_of(a.bounds);
    if (!b) return report(b.error());
    def.bounds = *b;
  }
  def.backend = *backend;
  def.solver = *mode;
  def.reference_kernels = a.reference_kernels;
  def.substeps = a.substeps;
  def.iterations = a.iterations;
  // The study's 300x300 fits its world; another world gets cells from the largest
  // particle unless --grid says otherwise.
  const int grid = !a.bounds.empty() && !a.grid_set ? 0 : a.grid;
  def.grid_cols = grid;
  def.grid_rows = grid;
  def.container = a.container == "circle" ? Container::circle : Container::box;

  std::optional<scenes::ParticleSceneState> st;
  if (!a.input.empty()) {
    auto rows = read_particles_csv(a.input);
    if (!rows) return report(rows.error());
    const Circles& circles = rows->circles;
    const bool moving = !rows->vx.empty();  // a state written by -o: it runs on as it was
    auto world = World::create(def);
    if (!world) return report(world.error());
    world->reserve(circles.size());
    for (std::size_t i = 0; i < circles.size(); ++i) {
      const Vec2 v = moving ? Vec2{static_cast<float>(rows->vx[i]), static_cast<float>(rows->vy[i])}
                            : Vec2{};
      const Vec2 pos{static_cast<float>(circles.x[i]), static_cast<float>(circles.y[i])};
      const Status s = world->add(pos, static_cast<float>(circles.r[i]), v);
      // Data line i+2 assumes no blank lines before it; the row number is exact.
      if (!s) {
        const bool outside = !inside_container(def, pos, 0.0f);  // add()'s own test
        return report(invalid_input(fmt::format("{}: row {}: {}{}", a.input, i + 1, s.error().message,
                                                outside ? " (--bounds x0,y0,x1,y1 sets the world)" : "")));
      }
    }
    st.emplace(scenes::ParticleSceneState{std::move(world).value(), {}});
  } else {
    auto scene = scenes::parse_particle_scene(a.scene);
    if (!scene) return report(scene.error());
    scenes::ParticleSceneDef sd;
    sd.scene = *scene;
    sd.n = a.n;
    sd.scale_world = a.scale_world;
    auto made = scenes::make_particle_scene(sd, def);
    if (!made) return report(made.error());
    st.emplace(std::move(made).value());
  }
  ThreadPool pool(a.threads);
  Progress progress("particles run", static_cast<std::size_t>(a.frames), !a.quiet);
  Stopwatch sw;
  for (int f = 0; f < a.frames; ++f) {
    if (Status s = st->step(pool); !s) return report(s.error());
    progress.set(static_cast<std::size_t>(f + 1));
  }
  const double seconds = sw.seconds();
  progress.finish();
  const World& w = st->world;
  const OverlapStats ov = overlap_stats(w, pool);
  const StateStats ss = state_stats(w);
  if (!a.output.empty()) {
    std::string text = "x,y,r,vx,vy\n";
    const auto& p = w.particles();
    const double h = w.h();
    for (std::size_t i = 0; i < p.size(); ++i) {
      fmt::format_to(std::back_inserter(text), "{},{},{},{},{}\n", p.x[i], p.y[i], p.r[i],
                     (p.x[i] - p.px[i]) / h, (p.y[i] - p.py[i]) / h);
    }
    if (Status s = write_file_atomic(a.output, text); !s) return report(s.error());
  }
  const nlohmann::json j = {{"particles", w.size()},
                            {"frames", a.frames},
                            {"backend", backend_name(w.def().backend)},
                            {"threads", a.threads},
                            {"ms_per_frame", a.frames ? seconds * 1e3 / a.frames : 0.0},
                            {"contacts", ov.contacts},
                            {"mean_pen_over_d", ov.mean_pen_over_d},
                            {"max_pen_over_d", ov.max_pen_over_d},
                            {"kinetic_energy", ss.kinetic_energy},
                            {"max_speed", ss.max_speed},
                            {"max_height", ss.max_height},
                            {"non_finite", ss.non_finite},
                            {"outside", ss.outside}};
  if (a.json) {
    std::printf("%s\n", j.dump().c_str());
  } else if (!a.quiet) {
    std::fprintf(stderr, "%s\n", j.dump(1).c_str());
  }
  return kExitOk;
}

}  // namespace

void add_particles_run(CLI::App& group, std::function<int()>& run) {
  auto a = std::make_shared<RunArgs>();
  CLI::App* cmd = group.add_subcommand("run", "Simulate a scene or a CSV of circles; write the final state");
  cmd->add_option("--input,-i", a->input,
                  "Start from this CSV (header naming x, y, r; vx, vy too: velocities, as -o writes) "
                  "instead of a scene");
  cmd->add_option("--scene", a->scene, "seed, lattice, uniform or clustered")->capture_default_str();
  cmd->add_option("--n", a->n, "Particles in the scene")->capture_default_str();
  cmd->add_option("--frames", a->frames, "Frames to simulate")->capture_default_str();
  cmd->add_option("--backend,-b", a->backend, "naive, grid, naive-gpu, grid-gpu-slots or grid-gpu")->capture_default_str();
  cmd->add_option("--solver", a->solver, "gauss-seidel or jacobi (grid)")->capture_default_str();
  cmd->add_option("--threads,-t", a->threads, "Worker threads")->capture_default_str();
  cmd->add_option("--substeps", a->substeps, "Substeps per frame")->capture_default_str();
  cmd->add_option("--iterations", a->iterations, "Collision passes per substep")->capture_default_str();
  cmd->add_option("--grid", a->grid, "Grid cells across and up (0 = automatic; with --bounds the default)")
      ->capture_default_str();
  cmd->add_option("--bounds", a->bounds, "World box x0,y0,x1,y1 (default -1,-1,1,1, the study's)")
      ->delimiter(',')
      ->expected(4);
  cmd->add_option("--container", a->container, "box or circle")->capture_default_str();
  cmd->add_option("--output,-o", a->output, "Final state as CSV x,y,r,vx,vy");
  cmd->add_flag("--scale-world", a->scale_world, "Grow the world with N (study density)");
  cmd->add_flag("--json", a->json, "Print the summary as one JSON object on stdout");
  cmd->add_flag("--reference-kernels", a->reference_kernels,
                "Use the scalar reference loops instead of the vector ones (same result)");
  cmd->add_flag("--quiet", a->quiet, "No progress bar or summary");
  cmd->callback([a, cmd, &run] {
    a->grid_set = cmd->get_option("--grid")->count() > 0;
    run = [a] { return run_sim(*a); };
  });
}

}  // namespace spatia::cli
