#include "spatia/particles/backend.hpp"

#include <fmt/format.h>

#include <array>
#include <vector>

#include "gpu.hpp"
#include "solver.hpp"

namespace spatia::particles {

namespace {
struct Named {
  Backend b;
  std::string_view name;
};
constexpr std::array<Named, 5> kBackends{{{Backend::naive, "naive"},
                                          {Backend::grid, "grid"},
                                          {Backend::naive_gpu, "naive-gpu"},
                                          {Backend::grid_gpu_slots, "grid-gpu-slots"},
                                          {Backend::grid_gpu, "grid-gpu"}}};
}  // namespace

Result<Backend> parse_backend(std::string_view name) {
  for (const auto& n : kBackends)
    if (n.name == name) return n.b;
  std::string list;
  for (const auto& n : kBackends) list += fmt::format("{}{}", list.empty() ? "" : ", ", n.name);
  return invalid_input(fmt::format("unknown backend '{}' (expected one of: {})", name, list));
}

std::string_view backend_name(Backend b) {
  for (const auto& n : kBackends)
    if (n.b == b) return n.name;
  return "?";
}

bool is_gpu(Backend b) { return b != Backend::naive && b != Backend::grid; }

std::string gpu_device_text() { return gpu::device_info().text; }

bool backend_available(Backend b) {
  if (!is_gpu(b)) return true;
  return make_gpu_solver(b).ok();
}

std::span<const Backend> available_backends() {
  static const std::vector<Backend> list = [] {
    std::vector<Backend> v;
    for (const auto& n : kBackends)
      if (backend_available(n.b)) v.push_back(n.b);
    return v;
  }();
  return list;
}

Result<SolverMode> parse_solver_mode(std::string_view name) {
  if (name == "gauss-seidel") return SolverMode::gauss_seidel;
  if (name == "jacobi") return SolverMode::jacobi;
  return invalid_input(
      fmt::format("unknown solver '{}' (expected gauss-seidel or jacobi)", name));
}

std::string_view solver_mode_name(SolverMode m) {
  return m == SolverMode::jacobi ? "jacobi" : "gauss-seidel";
}

}  // namespace spatia::particles
