// spatia/particles/backend.hpp — names of the collision backends, chosen at run time.
#pragma once

#include <span>
#include <string>
#include <string_view>

#include "spatia/core/error.hpp"

namespace spatia::particles {

/// naive: every pair, O(N²), Jacobi updates, parallel over particles.
/// grid:  uniform grid (cell >= largest diameter), own + 8 neighbouring cells, parallel
///        insertion (counting sort) and parallel resolution.
/// naive-gpu, grid-gpu-slots, grid-gpu: CUDA versions (only where built with CUDA).
enum class Backend { naive, grid, naive_gpu, grid_gpu_slots, grid_gpu };

/// Gauss-Seidel resolves pairs one after another in a fixed order (converges about twice as
/// fast per pass); Jacobi computes every particle's correction from the same positions.
enum class SolverMode { gauss_seidel, jacobi };

/// Parses "naive", "grid", "naive-gpu", "grid-gpu-slots", "grid-gpu".
Result<Backend> parse_backend(std::string_view name);
std::string_view backend_name(Backend b);
/// Backends compiled into this build (GPU ones only with CUDA).
std::span<const Backend> available_backends();
bool backend_available(Backend b);
/// True for the CUDA backends.
bool is_gpu(Backend b);
/// The CUDA device the GPU backends use (name, memory), or why there is none.
std::string gpu_device_text();
/// Device-to-device copy bandwidth of that device, bytes read + written per second
/// (a 256 MiB buffer copied 20 times, timed with events, median).
Result<double> measure_gpu_copy_bandwidth();

Result<SolverMode> parse_solver_mode(std::string_view name);
std::string_view solver_mode_name(SolverMode m);

}  // namespace spatia::particles
