// spatia particles bench — the study's figures: time per frame vs N for each backend and
// thread count, the largest N that holds 60 FPS, a grid-size sweep and a cell/particle
// size ratio sweep. Prints a table (or JSON lines), writes CSV and a PNG plot.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "cli.hpp"
#include "maxn_search.hpp"
#include "spatia/core/file_io.hpp"
#include "spatia/core/progress.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"
#include "spatia/particles/stats.hpp"
#include "spatia_scenes/particles.hpp"

#ifndef SPATIA_SOURCE_DIR
#define SPATIA_SOURCE_DIR "."
#endif

namespace spatia::cli {

namespace {

using particles::Backend;
using scenes::ParticleScene;

struct BenchArgs {
  std::string scene = "seed";
  std::vector<std::string> backends{"naive", "grid"};
  std::vector<int> threads;  // default: 1 and all hardware threads
  std::vector<std::size_t> n{1000, 4000, 10000, 30000, 100000};
  int substeps = 8;
  int warmup = 120;  // 2 s of simulated time: a poured pile has landed
  int frames = 30;
  double max_seconds = 2.0;  // per configuration, for the timed frames
  int iterations = 2;
  std::string solver = "gauss-seidel";
  std::string sweep = "n,maxn";
  int grid = 300;  // cells across and up (the study's 300x300); 0 = automatic
  float radius = 0.003f;
  float radius_max = 0.0f;
  std::size_t naive_max_n = 10000;
  std::size_t naive_gpu_max_n = 200000;
  bool scale_world = false;
  std::string csv = "bench/out/particles_bench.csv";
  std::string plot = "bench/out/particles_bench.png";
  bool json = false;
  bool quiet = false;
  bool reference_kernels = false;
  std::uint64_t seed = 1;
  int block = 256;       // GPU threads per block
  bool kernels = false;  // GPU: time each kernel group, report bytes against copy bandwidth
  bool fill_on_gpu = false;  // CPU backends: pour and warm up on grid-gpu where there is one
  std::string kernels_csv;  // default: the CSV's name with _kernels
};

struct RunSpec {
  std::string sweep;
  ParticleScene scene;
  Backend backend;
  int threads;
  std::size_t n;
  int grid;
  bool scale_world;
  int warmup;
  int frames;
  int block = 256;
  double ratio = 0.0;  // > 0: grid cells of this many particle diameters (overrides grid)
};

struct RunResult {
  RunSpec spec;
  Backend warmed_on = Backend::grid;
  int grid_cols = 0;
  int grid_rows = 0;
  double cell_over_d = 0;
  double ms_per_frame = 0;
  double fill_frames = 0;
  int frames_timed = 0;
  particles::OverlapStats overlap;
  particles::StepStats phases;  // median-frame phase split, seconds
  double bytes_per_particle = 0;
  double device_bytes_per_particle = 0;
  particles::StepStats kernels;  // one profiled frame (GPU, --kernels)
  std::size_t grid_overflow = 0;
  double particle_substeps_per_s(int substeps) const {
    return ms_per_frame > 0 ? static_cast<double>(spec.n) * substeps / (ms_per_frame * 1e-3) : 0;
  }
};

// The state a run's timed frames start from: poured and warmed up with the grid backend
// (on the GPU for a GPU backend). Runs that differ only in backend, thread count or grid
// start from the same state, so it is made once and kept for the runs after it: the CPU
// grid gives the same bits on any number of threads, so warming up on all of them gives
// every run exactly the state that warming up on its own thread count would.
struct WarmStart {
  std::string key;  // empty: nothing kept
  particles::WorldDef def;
  particles::ParticleArrays p;
  int fill_frames = 0;
};

// --fill-on-gpu: CPU backends too, where a device is present (at millions of particles the
// pour takes a thousand frames and more; only the timed frames run on the CPU).
Backend warm_backend(const BenchArgs& a, const RunSpec& spec) {
  const bool on_gpu = particles::is_gpu(spec.backend) ||
                      (a.fill_on_gpu && particles::backend_available(Backend::grid_gpu));
  return on_gpu ? Backend::grid_gpu : Backend::grid;
}

std::string warm_key(const RunSpec& spec, Backend warm) {
  return fmt::format("{}/{}/{}/{}/{}/{}", static_cast<int>(spec.scene), spec.n, spec.scale_world,
                     spec.warmup, particles::backend_name(warm),
                     particles::is_gpu(warm) ? spec.block : 0);
}

// A world holding the warm start's particles, bit for bit, in the warm-up's world (bounds,
// container) with the run's own block size; the caller sets the run's backend.
Result<particles::World> restore(const WarmStart& w, int block) {
  particles::WorldDef def = w.def;
  def.backend = Backend::grid;
  def.gpu_block_size = block;
  auto world = particles::World::create(def);
  if (!world) return world.error();
  world->reserve(w.p.size());
  for (std::size_t i = 0; i < w.p.size(); ++i) {
    if (Status s = world->add({w.p.x[i], w.p.y[i]}, w.p.r[i]); !s) return s.error();
  }
  particles::ParticleArrays& p = world->particles_mut();
  std::copy(w.p.px.begin(), w.p.px.end(), p.px.begin());
  std::copy(w.p.py.begin(), w.p.py.end(), p.py.begin());
  std::copy(w.p.ax.begin(), w.p.ax.end(), p.ax.begin());
  std::copy(w.p.ay.begin(), w.p.ay.end(), p.ay.begin());
  return world;
}

Result<particles::World> warm_world(const BenchArgs& a, const RunSpec& spec,
                                    particles::WorldDef def, ThreadPool& warm_pool,
                                    WarmStart& cache, RunResult& r) {
  const Backend warm = warm_backend(a, spec);
  const std::string key = warm_key(spec, warm);  // names warm: the cache's is warm too
  r.warmed_on = warm;
  if (cache.key != key) {
    scenes::ParticleSceneDef sd;
    sd.scene = spec.scene;
    sd.n = spec.n;
    sd.radius = a.radius;
    sd.radius_max = a.radius_max;
    sd.seed = a.seed;
    sd.scale_world = spec.scale_world;
    auto st = scenes::make_particle_scene(sd, def);
    if (!st) return st.error();
    // Pour until every particle is in (seed scene) and warm up, then hand the state to
    // the backend under test. (Warming up the O(N²) backends themselves would cost
    // minutes and measure nothing more.)
    if (Status s = st->world.set_backend(warm); !s) return s.error();
    int fill = 0;
    while (st->emitting()) {
      if (Status s = st->step(warm_pool); !s) return s.error();
      ++fill;
    }
    for (int f = 0; f < spec.warmup; ++f) {
      if (Status s = st->step(warm_pool); !s) return s.error();
    }
    cache.key.clear();
    cache.def = st->world.def();
    cache.p = st->world.particles();
    cache.fill_frames = fill;
    cache.key = key;
    r.fill_frames = fill;
    return std::move(st->world);  // the first run takes the warmed world itself
  }
  r.fill_frames = cache.fill_frames;
  return restore(cache, spec.block);
}

Result<RunResult> run_one(const BenchArgs& a, const RunSpec& spec, ThreadPool& warm_pool,
                          WarmStart& cache) {
  particles::WorldDef def = particles::default_world_def();
  def.substeps = a.substeps;
  def.iterations = a.iterations;
  def.reference_kernels = a.reference_kernels;
  def.backend = spec.backend;
  def.gpu_block_size = spec.block;
  // Pour and warm up on the study's grid; the grid under test is set before timing (a
  // 25x25 grid would make the warm-up alone take minutes at N = 100,000).
  def.grid_cols = a.grid;
  def.grid_rows = a.grid;
  auto mode = particles::parse_solver_mode(a.solver);
  if (!mode) return mode.error();
  def.solver = *mode;
  RunResult r;
  r.spec = spec;
  auto world = warm_world(a, spec, def, warm_pool, cache, r);
  if (!world) return world.error();
  ThreadPool pool(spec.threads);
  if (Status s = world->set_backend(spec.backend); !s) return s.error();
  if (spec.ratio > 0.0) {
    const Box2 b = world->def().bounds;
    const double cell = spec.ratio * 2.0 * world->max_radius();
    const int cols = std::max(1, static_cast<int>(std::floor(b.width() / cell)));
    const int rows = std::max(1, static_cast<int>(std::floor(b.height() / cell)));
    if (Status s = world->set_grid(cols, rows); !s) return s.error();
  } else if (spec.grid != a.grid && !spec.scale_world) {  // scaled worlds keep their own grid
    if (Status s = world->set_grid(spec.grid, spec.grid); !s) return s.error();
  }
  std::vector<double> ms;
  std::vector<particles::StepStats> phases;
  ms.reserve(static_cast<std::size_t>(spec.frames));
  // The overlap is taken after a fixed number of timed frames (3, or all if fewer), not
  // after however many fitted in --max-seconds: the same state on every machine.
  const int overlap_frame = std::min(spec.frames, 3) - 1;
  Stopwatch budget;
  for (int f = 0; f < spec.frames; ++f) {
    Stopwatch sw;
    if (Status s = world->step(pool); !s) return s.error();
    ms.push_back(sw.seconds() * 1e3);
    phases.push_back(world->last_step_stats());
    r.grid_overflow = std::max(r.grid_overflow, world->last_step_stats().grid_overflow);
    if (f == overlap_frame) r.overlap = particles::overlap_stats(*world, pool);
    if (f >= 2 && budget.seconds() > a.max_seconds) break;  // at least 3 frames
  }
  if (a.kernels && particles::is_gpu(spec.backend)) {
    world->set_profiling(true);
    if (Status s = world->step(pool); !s) return s.error();
    r.kernels = world->last_step_stats();
    world->set_profiling(false);
  }
  r.frames_timed = static_cast<int>(ms.size());
  r.ms_per_frame = median(ms);
  // Phase split of the frame closest to the median.
  std::size_t best = 0;
  for (std::size_t k = 0; k < ms.size(); ++k)
    if (std::abs(ms[k] - r.ms_per_frame) < std::abs(ms[best] - r.ms_per_frame)) best = k;
  if (!phases.empty()) r.phases = phases[best];
  r.bytes_per_particle = world->bytes_per_particle();
  r.device_bytes_per_particle =
      static_cast<double>(world->device_bytes()) / static_cast<double>(std::max<std::size_t>(world->size(), 1));
  r.grid_cols = world->grid_cols();
  r.grid_rows = world->grid_rows();
  const float cell = world->def().bounds.width() / static_cast<float>(r.grid_cols);
  r.cell_over_d = cell / (2.0 * world->max_radius());
  return r;
}

nlohmann::json to_json(const BenchArgs& a, const RunResult& r) {
  return {{"sweep", r.spec.sweep},
          {"scene", scenes::particle_scene_name(r.spec.scene)},
          {"backend", particles::backend_name(r.spec.backend)},
          {"threads", r.spec.threads},
          {"n", r.spec.n},
          {"substeps", a.substeps},
          {"iterations", a.iterations},
          {"grid_cols", r.grid_cols},
          {"grid_rows", r.grid_rows},
          {"cell_over_d", r.cell_over_d},
          {"ms_per_frame", r.ms_per_frame},
          {"fps", r.ms_per_frame > 0 ? 1000.0 / r.ms_per_frame : 0.0},
          {"particle_substeps_per_s", r.particle_substeps_per_s(a.substeps)},
          {"contacts", r.overlap.contacts},
          {"mean_pen_over_d", r.overlap.mean_pen_over_d},
          {"max_pen_over_d", r.overlap.max_pen_over_d},
          {"bytes_per_particle", r.bytes_per_particle},
          {"device_bytes_per_particle", r.device_bytes_per_particle},
          {"gpu_block", r.spec.block},
          {"grid_overflow", r.grid_overflow},
          {"integrate_ms", r.phases.integrate_s * 1e3},
          {"broad_phase_ms", r.phases.broad_phase_s * 1e3},
          {"resolve_ms", r.phases.resolve_s * 1e3},
          {"boundary_ms", r.phases.boundary_s * 1e3},
          {"grid_moved", r.phases.grid_moved},
          {"grid_sorts", r.phases.grid_sorts},
          {"scale_world", r.spec.scale_world},
          {"warmup", r.spec.warmup},
          {"warmed_on", particles::backend_name(r.warmed_on)},
          {"frames", r.frames_timed}};
}

const char* kCsvColumns[] = {"sweep",        "scene",        "backend",
                             "threads",      "n",            "substeps",
                             "iterations",   "grid_cols",    "grid_rows",
                             "cell_over_d",  "ms_per_frame", "fps",
                             "particle_substeps_per_s",      "contacts",
                             "mean_pen_over_d",              "max_pen_over_d",
                             "bytes_per_particle",           "device_bytes_per_particle",
                             "gpu_block",    "grid_overflow", "integrate_ms",
                             "broad_phase_ms",               "resolve_ms",
                             "boundary_ms",  "scale_world",  "warmup",
                             "frames",       "warmed_on",    "grid_moved",
                             "grid_sorts"};

std::string csv_cell(const nlohmann::json& v) {
  if (v.is_string()) return v.get<std::string>();
  if (v.is_boolean()) return v.get<bool>() ? "1" : "0";
  if (v.is_number_float()) return fmt::format("{:.6g}", v.get<double>());
  return v.dump();
}

void print_row(const BenchArgs& a, const RunResult& r) {
  std::printf("%-6s %-9s %-7s %3d %9zu %4dx%-4d %9.3f %8.1f %10.2f %9.4f %9.4f %6.1f\n",
              r.spec.sweep.c_str(), std::string(scenes::particle_scene_name(r.spec.scene)).c_str(),
              std::string(particles::backend_name(r.spec.backend)).c_str(), r.spec.threads,
              r.spec.n, r.grid_cols, r.grid_rows, r.ms_per_frame,
              r.ms_per_frame > 0 ? 1000.0 / r.ms_per_frame : 0.0,
              r.particle_substeps_per_s(a.substeps) / 1e6, r.overlap.mean_pen_over_d,
              r.overlap.max_pen_over_d, r.bytes_per_particle);
  std::fflush(stdout);
}

void print_header() {
  std::printf("%-6s %-9s %-7s %3s %9s %-9s %9s %8s %10s %9s %9s %6s\n", "sweep", "scene",
              "backend", "thr", "n", "grid", "ms/frame", "fps", "Mpsub/s", "mean_pen", "max_pen",
              "B/part");
}

// "a,b" "c" -> {"a", "b", "c"}: flags take comma-separated lists, repeated or not.
std::vector<std::string> split_commas(const std::vector<std::string>& in) {
  std::vector<std::string> out;
  for (const auto& item : in) {
    std::size_t start = 0;
    while (start <= item.size()) {
      const std::size_t comma = std::min(item.find(',', start), item.size());
      if (comma > start) out.push_back(item.substr(start, comma - start));
      start = comma + 1;
    }
  }
  return out;
}

template <class T>
Status parse_list(const std::vector<std::string>& in, std::vector<T>& out, const char* flag) {
  out.clear();
  for (const auto& tok : split_commas(in)) {
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(tok.c_str(), &end, 10);
    if (end == tok.c_str() || *end != '\0' || errno != 0 || v <= 0) {
      return invalid_input(fmt::format("{}: '{}' is not a positive integer", flag, tok));
    }
    out.push_back(static_cast<T>(v));
  }
  if (out.empty()) return invalid_input(fmt::format("{}: empty list", flag));
  return {};
}

// Per-kernel time and bytes of the profiled frame of each GPU run, against the device's
// measured copy bandwidth: a table on stdout and a CSV beside the main one.
Status report_kernels(const BenchArgs& a, const std::vector<RunResult>& results) {
  auto bw = particles::measure_gpu_copy_bandwidth();
  if (!bw) return bw.error();
  const double copy_bps = *bw;
  std::string csv_path = a.kernels_csv;
  if (csv_path.empty() && !a.csv.empty()) {
    const std::filesystem::path p(a.csv);
    csv_path = (p.parent_path() / (p.stem().string() + "_kernels" + p.extension().string())).string();
  }
  std::string csv = "sweep,backend,n,gpu_block,kernel,ms_per_frame,min_bytes_per_frame,gb_per_s,"
                    "fraction_of_copy_bw,copy_gb_per_s\n";
  std::printf("device: %s; device-to-device copy %.0f GB/s (read + write)\n",
              particles::gpu_device_text().c_str(), copy_bps / 1e9);
  std::printf("%-6s %-15s %10s %5s %-14s %9s %10s %8s %6s\n", "sweep", "backend", "n", "block",
              "kernel", "ms/frame", "MB/frame", "GB/s", "of_bw");
  for (const RunResult& r : results) {
    auto row = [&](const char* name, double sec, double bytes) {
      const double gbps = sec > 0 ? bytes / sec / 1e9 : 0.0;
      const double frac = sec > 0 ? bytes / sec / copy_bps : 0.0;
      std::printf("%-6s %-15s %10zu %5d %-14s %9.3f %10.1f %8.0f %6.2f\n", r.spec.sweep.c_str(),
                  std::string(particles::backend_name(r.spec.backend)).c_str(), r.spec.n,
                  r.spec.block, name, sec * 1e3, bytes / 1e6, gbps, frac);
      csv += fmt::format("{},{},{},{},{},{:.6g},{:.6g},{:.6g},{:.4f},{:.6g}\n", r.spec.sweep,
                         particles::backend_name(r.spec.backend), r.spec.n, r.spec.block, name,
                         sec * 1e3, bytes, gbps, frac, copy_bps / 1e9);
    };
    const particles::StepStats& k = r.kernels;
    if (k.kernel_count == 0) continue;
    double total_s = 0.0, total_b = 0.0;
    for (int i = 0; i < k.kernel_count; ++i) {
      row(k.kernels[i].name, k.kernels[i].seconds, k.kernels[i].bytes);
      total_s += k.kernels[i].seconds;
      total_b += k.kernels[i].bytes;
    }
    row("all", total_s, total_b);
  }
  if (!csv_path.empty()) {
    if (Status s = write_file_atomic(csv_path, csv); !s) return s;
    if (!a.quiet) std::fprintf(stderr, "wrote %s\n", csv_path.c_str());
  }
  return {};
}

int run_bench(BenchArgs a, const std::vector<std::string>& n_raw,
              const std::vector<std::string>& threads_raw,
              const std::vector<std::string>& backend_raw) {
  // ---- validate everything before any work ----
  auto scene = scenes::parse_particle_scene(a.scene);
  if (!scene) return report(scene.error());
  if (!n_raw.empty()) {
    if (Status s = parse_list(n_raw, a.n, "--n"); !s) return report(s.error());
  }
  if (!threads_raw.empty()) {
    if (Status s = parse_list(threads_raw, a.threads, "--threads"); !s) return report(s.error());
  } else {
    a.threads = {1};
    if (hardware_threads() > 1) a.threads.push_back(hardware_threads());
  }
  for (int t : a.threads)
    if (t > 1024) return report(invalid_input(fmt::format("--threads: {} is more than 1024", t)));
  for (std::size_t n : a.n)
    if (n > (std::size_t{1} << 31))
      return report(invalid_input(fmt::format("--n: {} is more than 2^31", n)));
  std::vector<Backend> backends;
  {
    for (const auto& name : split_commas(backend_raw.empty() ? a.backends : backend_raw)) {
      auto b = particles::parse_backend(name);
      if (!b) return report(b.error());
      if (!particles::backend_available(*b)) {
        return report(Error{ErrorCode::unsupported,
                            fmt::format("--backend {}: not available in this build", name)});
      }
      backends.push_back(*b);
    }
  }
  if (a.substeps < 1 || a.substeps > 1000)
    return report(invalid_input(fmt::format("--substeps: {} must be in 1..1000", a.substeps)));
  if (a.frames < 1) return report(invalid_input("--frames must be >= 1"));
  if (a.warmup < 0) return report(invalid_input("--warmup must be >= 0"));
  if (!(a.max_seconds > 0.0)) return report(invalid_input("--max-seconds must be > 0"));
  if (a.grid < 0) return report(invalid_input("--grid must be >= 0"));
  if (a.block < 1 || a.block > 1024)
    return report(invalid_input(fmt::format("--block: {} must be in 1..1024", a.block)));
  if (auto m = particles::parse_solver_mode(a.solver); !m) return report(m.error());
  std::vector<std::string> sweeps;
  for (const auto& w : split_commas({a.sweep})) {
    if (w == "all") {
      sweeps.insert(sweeps.end(), {"n", "maxn", "grid", "ratio", "block"});
    } else if (w == "n" || w == "maxn" || w == "grid" || w == "ratio" || w == "block") {
      sweeps.push_back(w);
    } else {
      return report(invalid_input(fmt::format(
          "--sweep: unknown '{}' (expected n, maxn, grid, ratio, block or all)", w)));
    }
  }

  // ---- plan ----
  std::vector<RunSpec> plan;
  const int tmax = *std::max_element(a.threads.begin(), a.threads.end());
  auto grid_like = [](Backend b) { return b != Backend::naive && b != Backend::naive_gpu; };
  for (const auto& sw : sweeps) {
    if (sw == "n") {
      for (Backend b : backends)
        for (int t : a.threads)
          for (std::size_t n : a.n) {
            if (b == Backend::naive && n > a.naive_max_n) continue;
            if (b == Backend::naive_gpu && n > a.naive_gpu_max_n) continue;
            RunSpec rs{"n", *scene, b, t, n, a.grid, a.scale_world, a.warmup, a.frames, a.block};
            plan.push_back(rs);
          }
    } else if (sw == "grid") {
      // The study's grid-size sweep: fixed N, grid from coarse to the finest legal one.
      const std::size_t n = std::min<std::size_t>(*std::max_element(a.n.begin(), a.n.end()), 100000);
      const int finest = static_cast<int>(2.0f / (2.0f * std::max(a.radius, a.radius_max)));
      for (Backend b : backends) {
        if (!grid_like(b)) continue;
        for (int g : {25, 50, 100, 150, 200, 250, 300, finest}) {
          if (g > finest) continue;
          plan.push_back({"grid", *scene, b, tmax, n, g, false, a.warmup, a.frames, a.block});
        }
      }
    } else if (sw == "ratio") {
      // Cell size / particle diameter from 1 to 4 at fixed N and radius (in the study's
      // world up to N = 100,000; at any N with --scale-world).
      std::size_t n = *std::max_element(a.n.begin(), a.n.end());
      if (!a.scale_world) n = std::min<std::size_t>(n, 100000);
      for (Backend b : backends) {
        if (!grid_like(b)) continue;
        for (double ratio : {1.0, 1.1, 1.25, 1.5, 2.0, 3.0, 4.0}) {
          RunSpec rs{"ratio", *scene, b, tmax, n, a.grid, a.scale_world, a.warmup, a.frames, a.block};
          rs.ratio = ratio;
          plan.push_back(rs);
        }
      }
    } else if (sw == "block") {
      // GPU threads per block, at the largest N.
      const std::size_t n = *std::max_element(a.n.begin(), a.n.end());
      for (Backend b : backends) {
        if (!particles::is_gpu(b)) continue;
        for (int block : {8, 16, 32, 64, 128, 256, 512, 1024})
          plan.push_back({"block", *scene, b, tmax, n, a.grid, a.scale_world, a.warmup, a.frames, block});
      }
    }
  }
  const bool want_maxn = std::find(sweeps.begin(), sweeps.end(), "maxn") != sweeps.end();

  std::vector<RunResult> results;
  constexpr int kMaxProbes = 14;
  const std::size_t maxn_probes = want_maxn ? backends.size() * kMaxProbes : 0;
  Progress progress("particles bench", plan.size() + maxn_probes, !a.quiet);
  if (!a.json) print_header();
  auto emit = [&](const RunResult& r) {
    results.push_back(r);
    if (a.json) {
      std::printf("%s\n", to_json(a, r).dump().c_str());
      std::fflush(stdout);
    } else {
      print_row(a, r);
    }
  };
  // Runs that start from the same warm state one after another (see WarmStart).
  std::stable_sort(plan.begin(), plan.end(), [&](const RunSpec& x, const RunSpec& y) {
    if (x.n != y.n) return x.n < y.n;
    return warm_key(x, warm_backend(a, x)) < warm_key(y, warm_backend(a, y));
  });
  ThreadPool warm_pool(tmax);
  WarmStart cache;
  std::size_t done = 0;
  for (const RunSpec& spec : plan) {
    progress.set_label(fmt::format("particles bench {} {} t={} n={}", spec.sweep,
                                   particles::backend_name(spec.backend), spec.threads, spec.n));
    auto r = run_one(a, spec, warm_pool, cache);
    if (!r) return report(r.error());
    emit(*r);
    progress.set(++done);
  }

  // ---- the headline: largest N at 60 FPS (doubling, then bisection) ----
  std::vector<std::string> headline;
  if (want_maxn) {
    const double budget_ms = 1000.0 / 60.0;
    for (Backend b : backends) {
      MaxnSearch search;
      std::optional<RunResult> best;
      auto probe = [&](std::size_t pn) -> Result<bool> {
        RunSpec spec{"maxn", *scene, b, tmax, pn, a.grid, true, std::min(a.warmup, 60),
                     std::min(a.frames, 10), a.block};
        progress.set_label(fmt::format("particles bench maxn {} t={} n={}",
                                       particles::backend_name(b), tmax, pn));
        auto r = run_one(a, spec, warm_pool, cache);
        progress.set(++done);
        if (!r) return r.error();
        const bool ok = r->ms_per_frame <= budget_ms;
        if (ok) best = *r;
        return ok;
      };
      if (auto ok = maxn_search(particles::is_gpu(b) ? 100000 : 1000, kMaxProbes, probe, search);
          !ok) {
        return report(ok.error());
      }
      const int probes = search.probes;
      done += static_cast<std::size_t>(kMaxProbes - probes);
      progress.set(done);
      if (best) {
        emit(*best);
        headline.push_back(fmt::format("{} on {} thread(s): {} particles at {:.1f} FPS with {} substeps",
                                       particles::backend_name(b), tmax, best->spec.n,
                                       1000.0 / best->ms_per_frame, a.substeps));
      } else {
        headline.push_back(fmt::format("{} on {} thread(s): not even {} particles at 60 FPS",
                                       particles::backend_name(b), tmax, search.bad));
      }
    }
  }
  progress.finish();
  if (!a.json) {
    for (const auto& h : headline) std::printf("largest N at 60 FPS: %s\n", h.c_str());
  }
  const bool any_gpu = std::any_of(results.begin(), results.end(),
                                   [](const RunResult& r) { return particles::is_gpu(r.spec.backend); });
  if (a.kernels && any_gpu) {
    if (Status s = report_kernels(a, results); !s) return report(s.error());
  } else if (a.kernels && !a.quiet) {
    std::fprintf(stderr, "spatia: --kernels: no GPU backend ran, nothing to report\n");
  }

  // ---- CSV and plot ----
  if (!a.csv.empty()) {
    const std::filesystem::path path(a.csv);
    std::error_code ec;
    if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
    {
    std::ofstream out(a.csv, std::ios::trunc);
    if (!out) return report(Error{ErrorCode::io, fmt::format("{}: cannot open for writing", a.csv)});
    for (std::size_t k = 0; k < std::size(kCsvColumns); ++k) out << (k ? "," : "") << kCsvColumns[k];
    out << "\n";
    for (const auto& r : results) {
      const auto j = to_json(a, r);
      for (std::size_t k = 0; k < std::size(kCsvColumns); ++k)
        out << (k ? "," : "") << csv_cell(j.at(kCsvColumns[k]));
      out << "\n";
    }
    out.close();
    if (!out) return report(Error{ErrorCode::io, fmt::format("{}: write failed", a.csv)});
    }
    if (!a.quiet) std::fprintf(stderr, "wrote %s\n", a.csv.c_str());
    if (!a.plot.empty()) {
      const std::string script = std::string(SPATIA_SOURCE_DIR) + "/tools/plot_particles_bench.py";
      const std::string cmd = fmt::format("/usr/bin/python3 '{}' '{}' '{}'", script, a.csv, a.plot);
      if (std::system(cmd.c_str()) != 0) {
        std::fprintf(stderr,
                     "spatia: warning: plotting failed (needs /usr/bin/python3 with "
                     "python3-matplotlib); the CSV is complete\n");
      } else if (!a.quiet) {
        std::fprintf(stderr, "wrote %s\n", a.plot.c_str());
      }
    }
  }
  return kExitOk;
}

}  // namespace

void add_particles_bench(CLI::App& group, std::function<int()>& run) {
  auto a = std::make_shared<BenchArgs>();
  auto n_raw = std::make_shared<std::vector<std::string>>();
  auto t_raw = std::make_shared<std::vector<std::string>>();
  auto b_raw = std::make_shared<std::vector<std::string>>();
  CLI::App* cmd = group.add_subcommand("bench", "Reproduce the study's particle benchmarks");
  cmd->add_option("--scene", a->scene, "seed, lattice, uniform or clustered")->capture_default_str();
  cmd->add_option("--backend", *b_raw, "Backends, comma-separated (default naive,grid)");
  cmd->add_option("--threads", *t_raw, "Thread counts, comma-separated (default 1 and all)");
  cmd->add_option("--n", *n_raw, "Particle counts, comma-separated (default 1000,...,100000)");
  cmd->add_option("--substeps", a->substeps, "Collision substeps per frame")->capture_default_str();
  cmd->add_option("--iterations", a->iterations, "Collision passes per substep")->capture_default_str();
  cmd->add_option("--solver", a->solver, "gauss-seidel or jacobi (grid backend)")->capture_default_str();
  cmd->add_option("--warmup", a->warmup, "Frames run before timing (after pouring)")->capture_default_str();
  cmd->add_option("--frames", a->frames, "Frames timed (median reported)")->capture_default_str();
  cmd->add_option("--max-seconds", a->max_seconds, "Stop timing a configuration after this long (>= 3 frames)")
      ->capture_default_str();
  cmd->add_option("--grid", a->grid, "Grid cells across and up (0 = automatic)")->capture_default_str();
  cmd->add_option("--radius", a->radius, "Particle radius")->capture_default_str();
  cmd->add_option("--radius-max", a->radius_max, "Largest radius (variable radii)");
  cmd->add_option("--sweep", a->sweep, "n, maxn, grid, ratio, block or all (comma-separated)")->capture_default_str();
  cmd->add_option("--naive-max-n", a->naive_max_n, "Skip naive above this N in the n sweep")->capture_default_str();
  cmd->add_option("--naive-gpu-max-n", a->naive_gpu_max_n, "Skip naive-gpu above this N in the n sweep")
      ->capture_default_str();
  cmd->add_option("--block", a->block, "GPU threads per block (1..1024)")->capture_default_str();
  cmd->add_flag("--kernels", a->kernels,
                "GPU: time each kernel group of one frame; bytes moved against the device's copy "
                "bandwidth (CSV next to --csv, _kernels)");
  cmd->add_flag("--scale-world", a->scale_world, "Grow the world with N (study density)");
  cmd->add_option("--csv", a->csv, "CSV output ('' for none)")->capture_default_str();
  cmd->add_option("--plot", a->plot, "PNG plot output ('' for none)")->capture_default_str();
  cmd->add_option("--seed", a->seed, "Random seed of the scene")->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one JSON object per run instead of the table");
  cmd->add_flag("--quiet", a->quiet, "No progress bar");
  cmd->add_flag("--fill-on-gpu", a->fill_on_gpu,
                "Pour and warm up CPU backends on grid-gpu when a CUDA device is present");
  cmd->add_flag("--reference-kernels", a->reference_kernels,
                "Use the reference loops instead of the fast ones (scalar instead of vector; "
                "grid-gpu: radix sort instead of the counting sort)");
  cmd->callback([=, &run] { run = [=] { return run_bench(*a, *n_raw, *t_raw, *b_raw); }; });
}

}  // namespace spatia::cli
