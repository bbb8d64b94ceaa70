// gpu_stub.cpp — stands in for the CUDA backends when spatia is built without CUDA.
#include "solver.hpp"

namespace spatia::particles {

std::unique_ptr<Solver> make_gpu_solver(Backend) { return nullptr; }

}  // namespace spatia::particles
