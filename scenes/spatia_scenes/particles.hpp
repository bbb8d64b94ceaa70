// scenes/particles.hpp — particle scenes shared by the tests, the benchmarks and the viewer,
// so that what is measured is what is shown. Every scene is deterministic for its seed.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "spatia/core/error.hpp"
#include "spatia/particles/world.hpp"

namespace spatia::scenes {

/// seed:      particles poured in from the top by emitters, as the study's GUI adds them
/// lattice:   N touching particles on a square lattice from the floor up, left to settle
/// uniform:   N particles at uniformly random positions (overlaps allowed)
/// clustered: N particles in Gaussian clusters
enum class ParticleScene { seed, lattice, uniform, clustered };

Result<ParticleScene> parse_particle_scene(std::string_view name);
std::string_view particle_scene_name(ParticleScene s);

struct ParticleSceneDef {
  ParticleScene scene = ParticleScene::seed;
  std::size_t n = 20000;
  /// Particle radius; with radius_max > radius, radii are uniform in [radius, radius_max].
  float radius = 0.003f;
  float radius_max = 0.0f;
  std::uint64_t seed = 1;
  /// Grow the world (same radius, same grid cell size) so that n particles fill it about as
  /// densely as 100,000 fill the study's [-1,1]²: for runs beyond the study's size.
  bool scale_world = false;
};

/// Adds particles at a steady rate until a target count is reached.
/// Each frame it spawns `rows` rows across the top of the world, x jittered, moving down.
struct RainEmitter {
  std::size_t remaining = 0;
  int rows = 3;
  float radius = 0.003f;
  float radius_max = 0.0f;
  float speed = 1.0f;  // world units / s downward
  std::uint64_t state = 1;
  /// Adds one frame's row (as many as fit and remain). Returns the count added, or the
  /// world's error if a particle is refused (nothing is dropped silently).
  Result<std::size_t> emit(particles::World& world);
};

/// A world plus whatever keeps adding to it.
struct ParticleSceneState {
  particles::World world;
  std::vector<RainEmitter> emitters;
  /// Emits, then steps one frame. Fails only if an emitter's particle is refused.
  Status step(ThreadPool& pool);
  bool emitting() const;
};

/// Builds the scene into a world made from `world_def` (its bounds are replaced when
/// scale_world is set). Fails if n particles cannot fit (lattice) or the def is invalid.
Result<ParticleSceneState> make_particle_scene(const ParticleSceneDef& scene,
                                               const particles::WorldDef& world_def);

/// Deterministic random numbers (splitmix64), the same on every platform.
struct Rng {
  std::uint64_t s;
  explicit Rng(std::uint64_t seed) : s(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal (Box-Muller).
  double normal();
};

}  // namespace spatia::scenes
