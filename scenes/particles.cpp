#include "spatia_scenes/particles.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace spatia::scenes {

using particles::World;
using particles::WorldDef;

double Rng::normal() {
  const double u1 = std::max(uniform(), 1e-300);
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

Result<ParticleScene> parse_particle_scene(std::string_view name) {
  if (name == "seed") return ParticleScene::seed;
  if (name == "lattice") return ParticleScene::lattice;
  if (name == "uniform") return ParticleScene::uniform;
  if (name == "clustered") return ParticleScene::clustered;
  return invalid_input(
      fmt::format("unknown scene '{}' (expected one of: seed, lattice, uniform, clustered)", name));
}

std::string_view particle_scene_name(ParticleScene s) {
  switch (s) {
    case ParticleScene::seed:
      return "seed";
    case ParticleScene::lattice:
      return "lattice";
    case ParticleScene::uniform:
      return "uniform";
    case ParticleScene::clustered:
      return "clustered";
  }
  return "?";
}

namespace {

float pick_radius(Rng& rng, float r, float rmax) {
  return rmax > r ? static_cast<float>(rng.uniform(r, rmax)) : r;
}

}  // namespace

Result<std::size_t> RainEmitter::emit(World& world) {
  const Box2 b = world.def().bounds;
  const float rm = std::max(radius, radius_max);
  const float pitch = 2.4f * rm;
  const std::size_t per_row =
      static_cast<std::size_t>(std::max(1.0f, std::floor((b.width() - 2.0f * rm) / pitch)));
  Rng rng(state);
  std::size_t added = 0;
  // The top rows of the container; spots outside it (a circle's corners) are skipped.
  const float top = world.def().container == particles::Container::circle
                        ? 0.5f * (b.lo.y + b.hi.y) + 0.45f * std::min(b.width(), b.height())
                        : b.hi.y - rm;
  for (int row = 0; row < rows && remaining > 0; ++row) {
    const float y = top - pitch * static_cast<float>(row);
    for (std::size_t k = 0; k < per_row && remaining > 0; ++k) {
      const float r = pick_radius(rng, radius, radius_max);
      const float jitter = static_cast<float>(rng.uniform(-0.15, 0.15)) * rm;
      const float x = b.lo.x + rm + pitch * (static_cast<float>(k) + 0.5f) + jitter;
      if (!particles::inside_container(world.def(), {x, y}, rm)) continue;
      if (Status s = world.add({x, y}, r, {0.0f, -speed}); !s) return s.error();
      ++added;
      --remaining;
    }
  }
  state = rng.next();
  return added;
}

Status ParticleSceneState::step(ThreadPool& pool) {
  for (auto& e : emitters) {
    if (e.remaining == 0) continue;
    if (auto added = e.emit(world); !added) return added.error();
  }
  return world.step(pool);
}

bool ParticleSceneState::emitting() const {
  for (const auto& e : emitters)
    if (e.remaining > 0) return true;
  return false;
}

Result<ParticleSceneState> make_particle_scene(const ParticleSceneDef& s, const WorldDef& def) {
  if (s.n == 0) return invalid_input("scene: n must be > 0");
  if (!(s.radius > 0.0f) || !std::isfinite(s.radius)) {
    return invalid_input(fmt::format("scene: radius {} must be > 0", s.radius));
  }
  WorldDef wd = def;
  const float rmax = std::max(s.radius, s.radius_max);
  if (s.scale_world) {
    // The study: 100,000 particles of radius 0.003 in [-1,1]² with 300x300 cells.
    const double area = 4.0 * static_cast<double>(s.n) / 100000.0 *
                        (static_cast<double>(rmax) / 0.003) * (static_cast<double>(rmax) / 0.003);
    const float half = static_cast<float>(0.5 * std::sqrt(std::max(area, 4.0)));
    wd.bounds = Box2{{-half, -1.0f}, {half, 2.0f * half - 1.0f}};
    if (wd.grid_cols > 0) {
      const float cell = 2.0f / 300.0f * (rmax / 0.003f);
      wd.grid_cols = std::max(1, static_cast<int>(2.0f * half / cell));
      wd.grid_rows = wd.grid_cols;
    }
  }
  auto world = World::create(wd);
  if (!world) return world.error();
  World& w = *world;
  if (Status ok = w.check_radius(rmax); !ok) {
    return invalid_input(
        fmt::format("scene {}: {}", particle_scene_name(s.scene), ok.error().message));
  }
  if (Status ok = particles::check_particle_count(s.n); !ok) {
    return invalid_input(
        fmt::format("scene {}: {}", particle_scene_name(s.scene), ok.error().message));
  }
  w.reserve(s.n);
  Rng rng(s.seed);
  const Box2 b = wd.bounds;
  ParticleSceneState st{std::move(w), {}};
  World& ww = st.world;
  auto add = [&](float x, float y, float r) -> Status { return ww.add({x, y}, r); };
  switch (s.scene) {
    case ParticleScene::seed: {
      RainEmitter e;
      e.remaining = s.n;
      e.radius = s.radius;
      e.radius_max = s.radius_max;
      e.state = s.seed;
      st.emitters.push_back(e);
      break;
    }
    case ParticleScene::lattice: {
      const float d = 2.0f * rmax;
      const auto cols = static_cast<std::size_t>(std::floor(b.width() / d));
      const auto rows = static_cast<std::size_t>(std::floor(b.height() / d));
      if (cols == 0 || cols * rows < s.n) {
        return invalid_input(fmt::format(
            "scene lattice: {} particles of diameter {} do not fit in the world ({}x{} = {} "
            "lattice sites); use fewer particles or --scale-world",
            s.n, d, cols, rows, cols * rows));
      }
      std::size_t placed = 0;
      for (std::size_t k = 0; k < cols * rows && placed < s.n; ++k) {
        const float x = b.lo.x + rmax + d * static_cast<float>(k % cols);
        const float y = b.lo.y + rmax + d * static_cast<float>(k / cols);
        if (!particles::inside_container(wd, {x, y}, rmax)) continue;
        if (Status e = add(x, y, pick_radius(rng, s.radius, s.radius_max)); !e) return e.error();
        ++placed;
      }
      if (placed < s.n) {
        return invalid_input(fmt::format(
            "scene lattice: {} particles of diameter {} do not fit in the container (room for "
            "{}); use fewer particles or --scale-world",
            s.n, d, placed));
      }
      break;
    }
    case ParticleScene::uniform: {
      for (std::size_t k = 0; k < s.n; ++k) {
        float x, y;
        int tries = 0;
        do {  // the box, or the circle inside it (78% accepted)
          x = static_cast<float>(rng.uniform(b.lo.x + rmax, b.hi.x - rmax));
          y = static_cast<float>(rng.uniform(b.lo.y + rmax, b.hi.y - rmax));
        } while (!particles::inside_container(wd, {x, y}, rmax) && ++tries < 1000);
        if (tries == 1000) {
          return invalid_input(
              fmt::format("scene uniform: no room for radius {} in the container", rmax));
        }
        if (Status e = add(x, y, pick_radius(rng, s.radius, s.radius_max)); !e) return e.error();
      }
      break;
    }
    case ParticleScene::clustered: {
      const std::size_t clusters = std::clamp<std::size_t>(s.n / 2000, 3, 64);
      std::vector<Vec2> centre(clusters);
      for (auto& c : centre) {
        do {
          c = {static_cast<float>(rng.uniform(b.lo.x + 0.2 * b.width(), b.hi.x - 0.2 * b.width())),
               static_cast<float>(
                   rng.uniform(b.lo.y + 0.2 * b.height(), b.hi.y - 0.2 * b.height()))};
        } while (!particles::inside_container(wd, c, 0.1f * std::min(b.width(), b.height())));
      }
      const double sigma = 0.05 * std::min(b.width(), b.height());
      for (std::size_t k = 0; k < s.n; ++k) {
        const Vec2 c = centre[k % clusters];
        float x, y;
        int tries = 0;
        do {  // a few sigma at most from a centre that is well inside
          x = static_cast<float>(c.x + sigma * rng.normal());
          y = static_cast<float>(c.y + sigma * rng.normal());
        } while (!particles::inside_container(wd, {x, y}, rmax) && ++tries < 100);
        if (tries == 100) {
          x = c.x;
          y = c.y;
        }
        if (Status e = add(x, y, pick_radius(rng, s.radius, s.radius_max)); !e) return e.error();
      }
      break;
    }
  }
  return st;
}

}  // namespace spatia::scenes
