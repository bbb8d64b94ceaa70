// particles_scene.cpp — the study's interactive particle simulation in the viewer: emitters,
// substeps, backend / threads / grid switched while it runs, drawing on or off, plus pause,
// single step, reset, a push/pull mouse tool, colour by speed or cell, live counts and
// per-phase timings. Particles are drawn as instanced quads (one draw call), shaded round in
// the fragment shader. Physics runs at its own fixed step (dt of the world), decoupled from
// the frame rate.
#include <fmt/format.h>
#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "../gl_util.hpp"
#include "../particle_renderer.hpp"
#include "../viewer.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"
#include "spatia/particles/stats.hpp"
#include "spatia_scenes/particles.hpp"

namespace spatia::viewer {
namespace {

using particles::Backend;

struct Options {
  std::string scene = "seed";
  std::size_t n = 20000;
  float radius = 0.003f;
  std::string backend = "grid";
  int threads = 0;  // 0: all hardware threads
  int grid = 300;
  int substeps = 8;
  bool scale_world = false;
  // Scripted switch (tests, demos): at frame switch_at, change backend to switch_backend.
  std::string switch_backend;
  long long switch_at = -1;
};

class ParticlesScene final : public Scene {
 public:
  void add_options(CLI::App& cmd) override {
    cmd.add_option("--scene", o_.scene, "seed, lattice, uniform or clustered")->capture_default_str();
    cmd.add_option("--n", o_.n, "Particles in the scene")->capture_default_str();
    cmd.add_option("--radius", o_.radius, "Particle radius")->capture_default_str();
    cmd.add_option("--backend,-b", o_.backend, "naive, grid, naive-gpu, grid-gpu-slots or grid-gpu")
        ->capture_default_str();
    cmd.add_option("--threads,-t", o_.threads, "CPU threads (0 = all)")->capture_default_str();
    cmd.add_option("--grid", o_.grid, "Grid cells across and up (0 = automatic)")->capture_default_str();
    cmd.add_option("--substeps", o_.substeps, "Collision substeps per frame")->capture_default_str();
    cmd.add_flag("--scale-world", o_.scale_world, "Grow the world with N (study density)");
    cmd.add_option("--switch-backend", o_.switch_backend, "Switch to this backend at --switch-at");
    cmd.add_option("--switch-at", o_.switch_at, "Frame of the scripted backend switch");
  }

  Status init() override {
    auto scene = scenes::parse_particle_scene(o_.scene);
    if (!scene) return scene.error();
    auto backend = particles::parse_backend(o_.backend);
    if (!backend) return backend.error();
    if (!o_.switch_backend.empty()) {
      auto b = particles::parse_backend(o_.switch_backend);
      if (!b) return Error{ErrorCode::invalid_input, "--switch-backend: " + b.error().message};
      switch_to_ = *b;
    }
    if (o_.threads < 0) return invalid_input(fmt::format("--threads: {} must be >= 0", o_.threads));
    threads_ = o_.threads > 0 ? o_.threads : hardware_threads();
    pool_ = std::make_unique<ThreadPool>(threads_);
    scene_def_.scene = *scene;
    scene_def_.n = o_.n;
    scene_def_.radius = o_.radius;
    scene_def_.scale_world = o_.scale_world;
    world_def_ = particles::default_world_def();
    world_def_.backend = *backend;
    world_def_.grid_cols = world_def_.grid_rows = o_.grid;
    world_def_.substeps = o_.substeps;
    if (Status s = reset(); !s) return s;
    if (Status st = renderer_.init(); !st) return st;
    return {};
  }

  void frame(const FrameInfo& f) override {
    if (switch_to_ && f.frame == o_.switch_at) set_backend(*switch_to_);
    view_transform(f);
    mouse_tool(f);
    // Physics at its own fixed step: as many world steps as real time asks for (at most 4 a
    // frame; beyond that the simulation runs slower than real time and says so).
    const double dt = world().def().dt;
    int steps = 0;
    if (f.fixed) {
      steps = paused_ && !step_once_ ? 0 : 1;
    } else if (!paused_) {
      behind_ = false;
      acc_ += f.dt;
      while (acc_ >= dt && steps < 4) {
        acc_ -= dt;
        ++steps;
      }
      if (acc_ >= dt) {
        behind_ = true;
        acc_ = 0.0;
      }
    } else if (step_once_) {
      steps = 1;
    }
    step_once_ = false;
    for (int k = 0; k < steps; ++k) {
      Stopwatch sw;
      if (Status s = state_->step(*pool_); !s) {
        message_ = s.error().message;
        paused_ = true;
        break;
      }
      phase_ = world().last_step_stats();
      physics_ms_ = sw.seconds() * 1e3;
      ++sim_frames_;
    }
    if (++stats_age_ >= 15 && live_counts_) refresh_counts();
    Stopwatch draw_sw;
    if (draw_) draw(f);
    draw_ms_ = draw_sw.seconds() * 1e3;
  }

  void panel() override {
    const particles::World& w = world();
    ImGui::Text("%zu particles   %d substeps   sim frame %lld", w.size(), w.def().substeps, sim_frames_);
    if (live_counts_) {
      ImGui::Text("contacts %zu   max overlap %.3f d   mean %.4f d", counts_.contacts,
                  counts_.max_pen_over_d, counts_.mean_pen_over_d);
    }
    if (behind_) ImGui::TextColored(ImVec4(1, 0.6f, 0.2f, 1), "physics slower than real time");
    if (!message_.empty()) ImGui::TextColored(ImVec4(1, 0.35f, 0.3f, 1), "%s", message_.c_str());
    ImGui::Separator();
    // Algorithm, threads, grid.
    const auto backends = particles::available_backends();
    const std::string current(particles::backend_name(w.def().backend));
    if (ImGui::BeginCombo("algorithm", current.c_str())) {
      for (Backend b : backends) {
        const std::string name(particles::backend_name(b));
        if (ImGui::Selectable(name.c_str(), b == w.def().backend)) set_backend(b);
      }
      ImGui::EndCombo();
    }
    int threads = threads_;
    if (ImGui::SliderInt("CPU threads", &threads, 1, std::max(2 * hardware_threads(), 2))) {
      threads_ = threads;
      pool_ = std::make_unique<ThreadPool>(threads_);
    }
    ImGui::InputInt("grid cells", &grid_edit_, 10, 50);
    ImGui::SameLine();
    if (ImGui::Button("apply")) {
      Status s = state_->world.set_grid(grid_edit_, grid_edit_);
      message_ = s ? "" : s.error().message;
    }
    ImGui::Text("grid in use: %d x %d", w.grid_cols(), w.grid_rows());
    int substeps = w.def().substeps;
    if (ImGui::SliderInt("substeps", &substeps, 1, 32)) {
      particles::WorldDef d = w.def();
      d.substeps = substeps;
      Status s = state_->world.set_params(d);
      message_ = s ? "" : s.error().message;
    }
    ImGui::Separator();
    // Emitter: add N particles of radius r.
    ImGui::InputInt("add N", &add_n_, 100, 1000);
    ImGui::InputFloat("radius", &add_r_, 0.0005f, 0.001f, "%.4f");
    if (ImGui::Button("add particles")) add_particles();
    ImGui::SameLine();
    ImGui::Text("(%zu still to come)", pending());
    ImGui::Separator();
    ImGui::Checkbox("pause", &paused_);
    ImGui::SameLine();
    if (ImGui::Button("step")) step_once_ = true;
    ImGui::SameLine();
    if (ImGui::Button("reset")) {
      Status s = reset();
      message_ = s ? "" : s.error().message;
    }
    ImGui::Checkbox("draw particles", &draw_);
    ImGui::SameLine();
    ImGui::Checkbox("live counts", &live_counts_);
    ImGui::RadioButton("colour by speed", &palette_, 0);
    ImGui::SameLine();
    ImGui::RadioButton("by cell", &palette_, 1);
    ImGui::SliderFloat("tool radius", &tool_r_, 0.01f, 0.5f);
    ImGui::SliderFloat("tool strength", &tool_strength_, 0.5f, 50.0f);
    ImGui::Separator();
    ImGui::Text("physics %.2f ms/step   draw %.2f ms", physics_ms_, draw_ms_);
    ImGui::Text("integrate %.2f  broad %.2f  resolve %.2f  boundary %.2f", phase_.integrate_s * 1e3,
                phase_.broad_phase_s * 1e3, phase_.resolve_s * 1e3, phase_.boundary_s * 1e3);
    if (phase_.grid_overflow > 0) {
      ImGui::TextColored(ImVec4(1, 0.6f, 0.2f, 1), "%zu particles found their cell full",
                         phase_.grid_overflow);
    }
  }

  std::vector<std::string> help() const override {
    return {"Left drag    push particles away from the cursor",
            "Right drag   pull particles towards it",
            "Wheel        zoom; middle of the view stays",
            "Space        pause / resume     S  single step",
            "R            reset the scene    C  colour by speed / cell",
            "D            drawing on / off (to time the physics alone)"};
  }

  void key(int k) override {
    switch (k) {
      case 32:  // space
        paused_ = !paused_;
        break;
      case 'S':
        step_once_ = true;
        break;
      case 'R':
        (void)reset();
        break;
      case 'C':
        palette_ = 1 - palette_;
        break;
      case 'D':
        draw_ = !draw_;
        break;
      default:
        break;
    }
  }

  void release() override { renderer_.release(); }

  nlohmann::json summary() const override {
    const particles::StateStats s = particles::state_stats(world());
    return {{"particles", world().size()},
            {"backend", particles::backend_name(world().def().backend)},
            {"sim_frames", sim_frames_},
            {"non_finite", s.non_finite},
            {"outside", s.outside},
            {"message", message_}};
  }

 private:
  const particles::World& world() const { return state_->world; }

  Status reset() {
    auto st = scenes::make_particle_scene(scene_def_, world_def_);
    if (!st) return st.error();
    state_ = std::make_unique<scenes::ParticleSceneState>(std::move(*st));
    sim_frames_ = 0;
    acc_ = 0.0;
    grid_edit_ = world_def_.grid_cols;
    zoom_ = 1.0f;
    return {};
  }

  void set_backend(Backend b) {
    Status s = state_->world.set_backend(b);
    message_ = s ? "" : s.error().message;
  }

  std::size_t pending() const {
    std::size_t n = 0;
    for (const auto& e : state_->emitters) n += e.remaining;
    return n;
  }

  void add_particles() {
    if (add_n_ <= 0) return;
    if (Status s = world().check_radius(add_r_); !s) {
      message_ = s.error().message;
      return;
    }
    scenes::RainEmitter e;
    e.remaining = static_cast<std::size_t>(add_n_);
    e.radius = add_r_;
    e.state = static_cast<std::uint64_t>(sim_frames_) * 7919u + 1u;
    state_->emitters.push_back(e);
    message_.clear();
  }

  void refresh_counts() {
    stats_age_ = 0;
    counts_ = particles::overlap_stats(world(), *pool_);
  }

  // World -> clip: the world's bounds fit the window, aspect kept, zoom about the centre.
  void view_transform(const FrameInfo& f) {
    if (f.scroll != 0.0f) zoom_ = std::clamp(zoom_ * std::pow(1.15f, f.scroll), 0.2f, 50.0f);
    view_ = View2::fit(world().def().bounds, f.width, f.height, zoom_);
  }

  Vec2 to_world(const FrameInfo& f, double mx, double my) const {
    const float cx = static_cast<float>(2.0 * mx / f.width - 1.0);
    const float cy = static_cast<float>(1.0 - 2.0 * my / f.height);
    return {(cx - view_.off_x) / view_.scale_x, (cy - view_.off_y) / view_.scale_y};
  }

  // Push (left) or pull (right) the particles within tool_r_ of the cursor through their
  // per-particle acceleration; cleared when the buttons are released.
  void mouse_tool(const FrameInfo& f) {
    const bool active = f.left || f.right;
    if (!active && !tool_was_active_) return;
    particles::ParticleArrays& p = state_->world.particles_mut();
    std::fill(p.ax.begin(), p.ax.end(), 0.0f);
    std::fill(p.ay.begin(), p.ay.end(), 0.0f);
    tool_was_active_ = active;
    if (!active) return;
    const Vec2 c = to_world(f, f.mouse_x, f.mouse_y);
    const float sign = f.left ? 1.0f : -1.0f;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const float dx = p.x[i] - c.x, dy = p.y[i] - c.y;
      const float d = std::sqrt(dx * dx + dy * dy);
      if (d >= tool_r_ || d == 0.0f) continue;
      const float k = sign * tool_strength_ * (1.0f - d / tool_r_) / d;
      p.ax[i] = dx * k;
      p.ay[i] = dy * k;
    }
  }

  void draw(const FrameInfo& f) {
    const particles::World& w = world();
    renderer_.pack(w, static_cast<Palette>(palette_), *pool_);
    // The container, a shade lighter than the background: a clear inside the box's pixels,
    // or one flat disc for a circle.
    const float shade = 0.16f;
    const Box2 b = w.def().bounds;
    if (w.def().container == particles::Container::box) {
      const auto px = [&](float wx, float wy, int& ox, int& oy) {
        ox = static_cast<int>(std::lround((wx * view_.scale_x + view_.off_x + 1.0f) * 0.5f * static_cast<float>(f.width)));
        oy = static_cast<int>(std::lround((wy * view_.scale_y + view_.off_y + 1.0f) * 0.5f * static_cast<float>(f.height)));
      };
      int x0, y0, x1, y1;
      px(b.lo.x, b.lo.y, x0, y0);
      px(b.hi.x, b.hi.y, x1, y1);
      glEnable(GL_SCISSOR_TEST);
      glScissor(x0, y0, std::max(x1 - x0, 0), std::max(y1 - y0, 0));
      glClearColor(shade, shade, shade * 1.1f, 1.0f);
      glClear(GL_COLOR_BUFFER_BIT);
      glDisable(GL_SCISSOR_TEST);
      renderer_.draw(view_, static_cast<Palette>(palette_));
    } else {
      const float disc[4] = {0.5f * (b.lo.x + b.hi.x), 0.5f * (b.lo.y + b.hi.y),
                             0.5f * std::min(b.width(), b.height()), shade};
      renderer_.draw(view_, static_cast<Palette>(palette_), disc);
    }
  }

  Options o_;
  scenes::ParticleSceneDef scene_def_;
  particles::WorldDef world_def_;
  std::unique_ptr<scenes::ParticleSceneState> state_;
  std::unique_ptr<ThreadPool> pool_;
  std::optional<Backend> switch_to_;
  int threads_ = 1;
  int grid_edit_ = 300;
  int add_n_ = 5000;
  float add_r_ = 0.003f;
  bool paused_ = false;
  bool step_once_ = false;
  bool draw_ = true;
  bool live_counts_ = true;
  bool behind_ = false;
  bool tool_was_active_ = false;
  int palette_ = 0;
  float tool_r_ = 0.1f;
  float tool_strength_ = 10.0f;
  double acc_ = 0.0;
  long long sim_frames_ = 0;
  int stats_age_ = 1000;
  particles::OverlapStats counts_;
  particles::StepStats phase_;
  double physics_ms_ = 0.0;
  double draw_ms_ = 0.0;
  std::string message_;
  float zoom_ = 1.0f;
  View2 view_;
  ParticleRenderer renderer_;
};

}  // namespace

SPATIA_REGISTER_SCENE(ParticlesScene, "particles", "2D circles under gravity: the study's simulation");

}  // namespace spatia::viewer
