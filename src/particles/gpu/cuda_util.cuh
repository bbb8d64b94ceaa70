// cuda_util.cuh — error checking and an owning device buffer for the CUDA backends.
#pragma once

#include <cuda_runtime.h>

#include <cstddef>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

#include "spatia/core/error.hpp"

namespace spatia::particles::gpu {

/// Concatenates strings and numbers into a message. (fmt's compile-time format strings do
/// not get through nvcc's front end, so the .cu files build messages with this.)
template <class... T>
std::string cat(const T&... parts) {
  std::string s;
  auto add = [&s](const auto& v) {
    using V = std::decay_t<decltype(v)>;
    if constexpr (std::is_arithmetic_v<V>) {
      s += std::to_string(v);
    } else {
      s += std::string_view(v);
    }
  };
  (add(parts), ...);
  return s;
}

/// An Error from a failed CUDA call: allocation failures are resource errors.
inline Error cuda_error(cudaError_t e, const char* what) {
  const ErrorCode code = e == cudaErrorMemoryAllocation ? ErrorCode::resource : ErrorCode::internal;
  return Error{code, cat("CUDA: ", what, ": ", cudaGetErrorString(e), " (", cudaGetErrorName(e), ")")};
}

// Returns the Error from the enclosing function (which returns Status or Result<T>) when
// a CUDA call fails.
#define SPATIA_CUDA_TRY(call)                                            \
  do {                                                                   \
    const cudaError_t spatia_cuda_e_ = (call);                           \
    if (spatia_cuda_e_ != cudaSuccess) {                                 \
      (void)cudaGetLastError(); /* clear a sticky launch error */        \
      return ::spatia::particles::gpu::cuda_error(spatia_cuda_e_, #call); \
    }                                                                    \
  } while (0)

// After a kernel launch: the launch's own error (bad configuration).
#define SPATIA_CUDA_LAUNCHED(name) SPATIA_CUDA_TRY(cudaPeekAtLastError())

/// Device memory of `n` elements of T; never copied, moved by swap. Grows only on request.
template <class T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
  DeviceBuffer(DeviceBuffer&& o) noexcept { swap(o); }
  DeviceBuffer& operator=(DeviceBuffer&& o) noexcept {
    swap(o);
    return *this;
  }
  ~DeviceBuffer() {
    if (p_) cudaFree(p_);
  }

  /// Makes room for n elements, keeping the first `keep` (<= size()) elements.
  Status reserve(std::size_t n, std::size_t keep = 0) {
    if (n <= cap_) return {};
    T* q = nullptr;
    SPATIA_CUDA_TRY(cudaMalloc(reinterpret_cast<void**>(&q), n * sizeof(T)));
    if (keep > 0 && p_) {
      const cudaError_t e = cudaMemcpy(q, p_, keep * sizeof(T), cudaMemcpyDeviceToDevice);
      if (e != cudaSuccess) {
        cudaFree(q);
        return cuda_error(e, "cudaMemcpy (grow buffer)");
      }
    }
    if (p_) cudaFree(p_);
    p_ = q;
    cap_ = n;
    return {};
  }
  T* data() { return p_; }
  const T* data() const { return p_; }
  std::size_t capacity() const { return cap_; }
  std::size_t bytes() const { return cap_ * sizeof(T); }
  void swap(DeviceBuffer& o) noexcept {
    std::swap(p_, o.p_);
    std::swap(cap_, o.cap_);
  }

 private:
  T* p_ = nullptr;
  std::size_t cap_ = 0;
};

/// Blocks of `block` threads covering n items.
inline unsigned blocks_for(std::size_t n, int block) {
  return static_cast<unsigned>((n + static_cast<std::size_t>(block) - 1) / static_cast<std::size_t>(block));
}

}  // namespace spatia::particles::gpu
