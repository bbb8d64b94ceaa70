// spatia/particles/world.hpp — the 2D particle world: circles under gravity, Verlet
// integration, several collision substeps a frame.
//
// One substep (h = dt / substeps) does, in this order:
//   1. integrate   v = (x - x_prev) * damping, |v| <= max_speed*h, x_prev = x,
//                  x += v + (gravity + a_i) h²
//   2. collide     every overlapping pair is pushed apart along the line of centres by
//                  response * overlap, shared in inverse proportion to mass (area);
//                  the grid backend's Gauss-Seidel passes also keep each particle inside
//                  the container as they go (the walls push back within the passes)
//   3. boundary    particles are clamped into the container (box or circle)
// The collision pass is done by a backend chosen at run time (see backend.hpp). All
// backends are deterministic: the same inputs give bitwise identical results for any
// ThreadPool size.
#pragma once

#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "spatia/core/error.hpp"
#include "spatia/core/math.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/particles/backend.hpp"

namespace spatia::particles {

enum class Container { box, circle };

/// The smallest particle radius a World accepts. With ra, rb >= 1e-10 every contact's push
/// is finite for any distance a float can hold (the mass split's (ra² + rb²) * distance stays
/// above 0); smaller radii are refused rather than allowed to turn into NaN.
inline constexpr float kMinRadius = 1e-10f;

/// World configuration. Defaults are the study's constants; see default_world_def().
struct WorldDef {
  /// Simulation box in world units; also the extent of the uniform grid. Default [-1,1]².
  Box2 bounds{};
  /// box: walls are the bounds. circle: centred in the bounds, radius = half the shorter side.
  Container container = Container::box;
  /// Gravity in world units / s². Default (0, -0.5).
  Vec2 gravity{0.0f, -0.5f};
  /// Frame time step in seconds. Default 1/60.
  float dt = 1.0f / 60.0f;
  /// Collision substeps per frame (each one integrates, collides, applies the boundary).
  /// Default 8.
  int substeps = 8;
  /// Fraction of each overlap removed when a pair is resolved, in (0, 1]. Default 1.
  float response = 1.0f;
  /// Speed limit in world units / s, applied before each substep's move. Default 2.
  float max_speed = 2.0f;
  /// Linear velocity damping per second (v *= 1/(1 + damping*h) each substep). Default 0.5,
  /// enough for a pile to come to rest; 0 keeps all the energy the solver leaves.
  float damping = 0.5f;
  /// Uniform grid cells across and up the bounds; 0 = automatic (cell = largest diameter).
  int grid_cols = 0;
  int grid_rows = 0;
  /// Collision passes per substep. Default 2: a single Gauss-Seidel pass at response 1
  /// lets tall piles (60+ rows) pump energy and burst; two keep them at rest.
  int iterations = 2;
  /// How the grid backend orders pair resolution (naive always uses Jacobi).
  SolverMode solver = SolverMode::gauss_seidel;
  /// Which backend resolves collisions.
  Backend backend = Backend::grid;
  /// Use the plain scalar loops instead of the vectorised ones (naive backend: a loop over
  /// every pair instead of the 16-wide block test; identical results; grid: the scalar
  /// Jacobi loop; grid-gpu: CUB's radix sort instead of the counting sort, same order). For
  /// tests and for checking a machine.
  bool reference_kernels = false;
  /// CUDA backends: threads per block of the per-particle kernels (1..1024). Default 256.
  int gpu_block_size = 256;
  /// grid-gpu-slots: particle slots per cell (the study's 25). A particle that finds its
  /// cell full skips collision for that substep and is counted (StepStats::grid_overflow).
  int slot_capacity = 25;
};

/// The study's world: [-1,1]², gravity (0,-0.5), dt 1/60, 8 substeps, grid 300×300.
WorldDef default_world_def();

/// Checks a WorldDef; the error names the first bad field.
Status validate(const WorldDef& def);

/// Bytes a particle takes, about, in a World with a CPU backend (the world's arrays and the
/// solver's; 51-65 measured).
inline constexpr std::size_t kBytesPerParticle = 64;

/// Whether n particles fit this machine's physical memory at kBytesPerParticle each: an
/// error naming both sizes when they do not (so that a mistyped count is refused at once
/// instead of filling the memory particle by particle).
Status check_particle_count(std::size_t n);

/// Whether a circle of radius r centred at c lies inside the def's container (box: the
/// bounds; circle: centred in them, radius half the shorter side), allowing `slack`.
bool inside_container(const WorldDef& def, Vec2 c, float r, float slack = 0.0f);

/// Particle state, structure of arrays. Index i is stable for the life of the world.
struct ParticleArrays {
  std::vector<float> x, y;    // position
  std::vector<float> px, py;  // position one substep ago (Verlet)
  std::vector<float> ax, ay;  // per-particle extra acceleration (user forces), added to gravity
  std::vector<float> r;       // radius
  std::size_t size() const { return x.size(); }
};

/// Counters of the last step, for the viewer and the benchmarks.
/// Time and device memory traffic of one GPU kernel group over the last step (only when
/// World::set_profiling(true); GPU backends only).
struct KernelStat {
  const char* name = "";
  double seconds = 0.0;
  double bytes = 0.0;  // the fewest bytes it must move: inputs read once, outputs written once
};

/// Counters of the last step, for the viewer and the benchmarks.
struct StepStats {
  double integrate_s = 0.0;
  double broad_phase_s = 0.0;
  double resolve_s = 0.0;
  double boundary_s = 0.0;
  /// grid-gpu-slots: the most particles that found their cell full in one substep of the
  /// step (they skipped that substep's collisions; none is ever removed). 0 elsewhere.
  std::size_t grid_overflow = 0;
  /// grid (CPU): particles that changed cell and were moved in the kept cell order, and
  /// full sorts of the cell order (the first step, a changed grid or particle set, more
  /// than one particle in 16 changing cell in a substep, reference kernels), over the step.
  std::size_t grid_moved = 0;
  std::size_t grid_sorts = 0;
  static constexpr int kMaxKernels = 8;
  KernelStat kernels[kMaxKernels]{};
  int kernel_count = 0;
};

class Solver;  // internal: one per backend

class World {
 public:
  /// Creates an empty world. Fails if `def` does not validate or its backend is not built.
  static Result<World> create(const WorldDef& def);

  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  ~World();

  /// Adds a particle at `pos` with `radius` and initial velocity (world units / s).
  /// Fails (and adds nothing) on a non-finite value, radius <= 0, a centre outside the
  /// container, a particle that does not fit in it, or one too large for a user-set grid.
  /// (A centre inside but closer to a wall than its radius is moved in by the next substep.)
  Status add(Vec2 pos, float radius, Vec2 velocity = {});

  /// Whether a particle of this radius could be added: it fits the container and a
  /// user-set grid's cells. add() runs the same check.
  Status check_radius(float radius) const;

  /// Advances one frame (def().substeps substeps) using `pool` for the parallel passes.
  /// Fails only on a device error of a GPU backend (out of device memory, say).
  Status step(ThreadPool& pool);
  /// Advances one substep.
  Status substep(ThreadPool& pool);

  /// Switches the collision backend; the particles are kept. Fails if it is not built.
  Status set_backend(Backend backend);
  /// Sets the grid size (0,0 = automatic). Fails if a cell would be smaller than the largest
  /// diameter or the grid would need more memory than allowed (kMaxGridCells).
  Status set_grid(int cols, int rows);
  /// Sets substeps, dt, response, iterations, solver mode, damping, gravity, max speed and
  /// backend while running (bounds and container stay). Velocities are kept when the
  /// substep length changes.
  Status set_params(const WorldDef& def);

  const WorldDef& def() const { return def_; }
  /// The particle state. With a GPU backend or the CPU grid (which keep the state
  /// themselves, in their own order) this copies it back first when it has changed there
  /// (see sync()).
  const ParticleArrays& particles() const;
  /// Mutable access for user forces (ax/ay) and tools; sizes must not be changed. With a
  /// GPU backend or the CPU grid the whole state is handed to it again before the next
  /// step.
  ParticleArrays& particles_mut();
  /// Copies the state of a backend that keeps it (GPU, CPU grid) back to particles() now;
  /// a no-op for the naive CPU backend.
  Status sync() const;
  /// GPU backends: time each kernel group of a step (StepStats::kernels). Costs a
  /// synchronisation per kernel; off by default.
  void set_profiling(bool on) { profiling_ = on; }
  bool profiling() const { return profiling_; }
  std::size_t size() const { return p_.size(); }
  float max_radius() const { return max_radius_; }
  /// The grid actually used (resolving automatic sizes).
  int grid_cols() const;
  int grid_rows() const;
  /// Substep length in seconds.
  float h() const { return def_.dt / static_cast<float>(def_.substeps); }
  const StepStats& last_step_stats() const { return stats_; }
  /// Heap bytes held for particles by the world and its solver, divided by size().
  double bytes_per_particle() const;
  /// Device memory held by a GPU backend, in bytes (0 for CPU backends).
  std::size_t device_bytes() const;
  /// Removes every particle.
  void clear();
  /// Reserves room for n particles.
  void reserve(std::size_t n);

  /// The largest number of grid cells a world accepts (4 bytes of index each).
  static constexpr long long kMaxGridCells = 1LL << 28;

 private:
  World();
  void substep_impl(ThreadPool& pool);
  Status run_on_device(int substeps, ThreadPool& pool);

  WorldDef def_;
  // mutable: particles() const may refresh it from the solver's state.
  mutable ParticleArrays p_;
  float max_radius_ = 0.0f;
  std::unique_ptr<Solver> solver_;
  StepStats stats_;
  // Backends that keep the state (GPU, CPU grid): particles [0, on_device_) are on the
  // device (in the solver), and when host_stale_ it holds a newer state of them than p_
  // (later ones are only in p_, just added).
  std::size_t on_device_ = 0;
  mutable bool host_stale_ = false;
  bool profiling_ = false;
};

}  // namespace spatia::particles
