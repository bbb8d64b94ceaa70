// spatia/core/thread_pool.hpp — a small fork-join pool that the caller owns and injects.
//
// Libraries never create threads of their own: every parallel entry point takes a
// ThreadPool& (a pool of 1 runs everything on the calling thread). Work is split into
// contiguous chunks; algorithms built on it are written so that their results do not
// depend on how many chunks there are.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace spatia {

class ThreadPool {
 public:
  /// Starts `threads - 1` workers; the calling thread is the last one. threads >= 1.
  explicit ThreadPool(int threads = 1);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  /// Number of threads that run a parallel_for, the caller included.
  int size() const { return static_cast<int>(workers_.size()) + 1; }

  /// Calls fn(chunk) for chunk in [0, chunks) across the threads and returns when all are
  /// done. Chunks are handed out in order; each runs on exactly one thread.
  void run_chunks(std::size_t chunks, const std::function<void(std::size_t chunk)>& fn);

  /// Splits [0, n) into size() contiguous ranges (or fewer, at least `grain` items each) and
  /// calls fn(begin, end, range_index) for each.
  template <class F>
  void parallel_for(std::size_t n, std::size_t grain, F&& fn) {
    if (n == 0) return;
    std::size_t parts = static_cast<std::size_t>(size());
    if (grain > 0 && n / grain < parts) parts = n / grain > 0 ? n / grain : 1;
    if (parts <= 1) {
      fn(std::size_t{0}, n, std::size_t{0});
      return;
    }
    run_chunks(parts, [&](std::size_t c) { fn(n * c / parts, n * (c + 1) / parts, c); });
  }

 private:
  void worker_loop();
  // Claims and runs chunks of generation `gen` until none are left.
  void run_claimed(std::uint32_t gen);

  std::vector<std::thread> workers_;
  // Fork-join state. A job is published by storing `ticket_`: generation (24 bits), chunk
  // count (20 bits) and next chunk (20 bits) in one word, so a claim (a CAS on it) can
  // never cross into a later job. The job itself sits in a two-slot ring: a worker reads
  // it only after claiming a chunk, and the caller cannot publish two jobs further on
  // before that chunk is finished.
  std::atomic<std::uint64_t> ticket_{0};
  std::atomic<std::size_t> finished_{0};
  const std::function<void(std::size_t)>* job_[2] = {nullptr, nullptr};
  // Workers spin briefly for the next job (fork-joins come in quick bursts within a
  // substep), then sleep on the condition variable.
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<int> sleepers_{0};
  std::atomic<bool> stop_{false};
};

/// Number of hardware threads, at least 1.
int hardware_threads();

}  // namespace spatia
