// gpu_stub.cpp — stands in for the CUDA backends when spatia is built without CUDA.
#include <fmt/format.h>

#include "gpu.hpp"
#include "solver.hpp"

namespace spatia::particles {

namespace {
Error not_built(Backend b) {
  return Error{ErrorCode::unsupported,
               fmt::format("backend '{}' is not available: spatia was built without CUDA",
                           backend_name(b))};
}
}  // namespace

Result<std::unique_ptr<Solver>> make_gpu_solver(Backend b) { return not_built(b); }

Result<double> measure_gpu_copy_bandwidth() {
  return Error{ErrorCode::unsupported, "no GPU copy bandwidth: spatia was built without CUDA"};
}

namespace gpu {
DeviceInfo device_info() { return DeviceInfo{false, false, "built without CUDA"}; }
Result<std::vector<Pair>> find_pairs(const Circles&, Backend b) { return not_built(b); }
}  // namespace gpu

}  // namespace spatia::particles
