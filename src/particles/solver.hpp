// solver.hpp — internal interface of the collision backends (one per backend).
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>

#include "spatia/core/thread_pool.hpp"
#include "spatia/particles/world.hpp"

namespace spatia::particles {

/// The uniform grid over the world bounds. Cells are numbered strip-major: the columns are
/// cut into `strips` vertical strips of as equal widths as whole columns allow (strip s
/// covers columns [s * cols / strips, (s + 1) * cols / strips), rounded down), and a strip's
/// cells are contiguous, row by row from the bottom. Strips two or more apart never touch
/// the same particles in the Gauss-Seidel pass, so they run in parallel.
struct GridSpec {
  Box2 bounds{};
  int cols = 1;
  int rows = 1;
  float inv_w = 1.0f;  // cells per world unit, across
  float inv_h = 1.0f;  // and up
  int strips = 1;

  /// strips <= 0: the default partition (GridSpec::make in grid.cpp says how it is chosen);
  /// otherwise that many strips, at most one a column.
  static GridSpec make(const Box2& bounds, int cols, int rows, int strips = 0);
  /// First column of strip s (s = strips gives cols).
  int strip_col0(int s) const {
    return static_cast<int>(static_cast<std::int64_t>(s) * cols / strips);
  }
  int strip_width(int s) const { return strip_col0(s + 1) - strip_col0(s); }
  /// The strip column cx lies in.
  int strip_of(int cx) const {
    return static_cast<int>(((static_cast<std::int64_t>(cx) + 1) * strips - 1) / cols);
  }
  std::uint32_t strip_base(int s) const {
    return static_cast<std::uint32_t>(strip_col0(s)) * static_cast<std::uint32_t>(rows);
  }
  std::uint32_t cell_id(int cx, int cy) const {
    const int s = strip_of(cx);
    return strip_base(s) +
           static_cast<std::uint32_t>(cy * strip_width(s) + (cx - strip_col0(s)));
  }
  std::uint32_t cells() const {
    return static_cast<std::uint32_t>(cols) * static_cast<std::uint32_t>(rows);
  }
  /// Cell column of x, clamped into the grid (clamping keeps neighbours neighbours, so
  /// particles outside the bounds are still paired correctly).
  int col_of(float x) const { return clamp_cell((x - bounds.lo.x) * inv_w, cols); }
  int row_of(float y) const { return clamp_cell((y - bounds.lo.y) * inv_h, rows); }

 private:
  static int clamp_cell(float f, int n) {
    if (!(f >= 0.0f)) return 0;  // also NaN
    if (f >= static_cast<float>(n)) return n - 1;
    const int c = static_cast<int>(f);
    return c < n ? c : n - 1;
  }
};

class Solver {
 public:
  virtual ~Solver() = default;
  virtual Backend backend() const = 0;
  /// CPU backends that do not keep the state (naive): resolves the collisions of one
  /// substep (def.iterations passes) on p.x / p.y. World does the integration and the
  /// boundary around it.
  virtual void collide(ParticleArrays& p, const WorldDef& def, const GridSpec& grid,
                       ThreadPool& pool, StepStats& stats) {
    (void)p, (void)def, (void)grid, (void)pool, (void)stats;
  }
  /// Heap bytes of the solver's own host buffers.
  virtual std::size_t heap_bytes() const = 0;

  // ---- backends that keep the particle state themselves (the GPU ones, and the CPU grid,
  // which keeps it in cell order) ---------------------------------------------------------
  // World hands them particles with upload(), runs whole substeps with run_substeps(), and
  // asks for the state back with download() only when someone reads it.
  virtual bool owns_state() const { return false; }
  /// Copies particles [first, p.size()) to the solver. first == 0 replaces its state;
  /// first == the number it holds appends.
  virtual Status upload(const ParticleArrays& p, std::size_t first) {
    (void)p, (void)first;
    return {};
  }
  /// Runs `count` substeps (integrate, collide, boundary) on the solver's state; with
  /// `profile`, times its kernel groups into stats.kernels. `pool` runs CPU work; `host`
  /// is the world's copy of the state (what upload() was given), which the solver may
  /// overwrite, as download() would, but not resize.
  virtual Status run_substeps(const WorldDef& def, const GridSpec& grid, int count,
                              bool profile, StepStats& stats, ThreadPool& pool,
                              ParticleArrays& host) {
    (void)def, (void)grid, (void)count, (void)profile, (void)stats, (void)pool, (void)host;
    return {};
  }
  /// Writes the solver's state into p.x/y/px/py (original indices < the number it holds).
  virtual Status download(ParticleArrays& p) {
    (void)p;
    return {};
  }
  /// Device memory held, in bytes.
  virtual std::size_t device_bytes() const { return 0; }
};

/// Whether any of particles [first, size) has a user force (ax, ay).
inline bool any_force(const ParticleArrays& p, std::size_t first) {
  for (std::size_t i = first; i < p.size(); ++i)
    if (p.ax[i] != 0.0f || p.ay[i] != 0.0f) return true;
  return false;
}

/// `reference`: the plain scalar loop instead of the vectorised block test (for tests).
std::unique_ptr<Solver> make_naive_solver(bool reference = false);
std::unique_ptr<Solver> make_grid_solver();
/// CUDA backends. Fails when spatia was built without CUDA or no CUDA device is present.
Result<std::unique_ptr<Solver>> make_gpu_solver(Backend backend);

}  // namespace spatia::particles
