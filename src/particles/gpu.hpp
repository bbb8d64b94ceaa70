// gpu.hpp — what the CUDA part of the particle library offers the rest of it (internal).
// Implemented in gpu/*.cu when spatia is built with CUDA, in gpu_stub.cpp otherwise.
#pragma once

#include <string>
#include <vector>

#include "spatia/core/error.hpp"
#include "spatia/particles/backend.hpp"
#include "spatia/particles/pairs.hpp"

namespace spatia::particles::gpu {

struct DeviceInfo {
  bool built = false;    // spatia was compiled with CUDA
  bool present = false;  // and a usable device was found
  std::string text;      // device name and memory, or why there is none
};

/// The CUDA device that the GPU backends use (device 0), looked up once.
DeviceInfo device_info();

/// The pair query on the GPU (naive-gpu or grid-gpu); the same set as the CPU's.
Result<std::vector<Pair>> find_pairs(const Circles& c, Backend backend);

}  // namespace spatia::particles::gpu
