#include "spatia/core/thread_pool.hpp"

#include <algorithm>
#include <cassert>
#include <chrono>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define SPATIA_PAUSE() _mm_pause()
#else
#define SPATIA_PAUSE() std::this_thread::yield()
#endif

namespace spatia {

namespace {
// ticket = generation << 40 | chunks << 20 | next chunk
constexpr std::uint64_t kField = (std::uint64_t{1} << 20) - 1;
std::uint32_t gen_of(std::uint64_t t) { return static_cast<std::uint32_t>(t >> 40); }
std::size_t chunks_of(std::uint64_t t) { return static_cast<std::size_t>((t >> 20) & kField); }
std::size_t idx_of(std::uint64_t t) { return static_cast<std::size_t>(t & kField); }
// How long an idle worker spins before sleeping.
constexpr auto kSpin = std::chrono::microseconds(200);
}  // namespace

ThreadPool::ThreadPool(int threads) {
  assert(threads >= 1);
  const int workers = std::max(threads, 1) - 1;
  workers_.reserve(static_cast<std::size_t>(workers));
  for (int i = 0; i < workers; ++i) workers_.emplace_back([this] { worker_loop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true);
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPool::run_claimed(std::uint32_t gen) {
  std::uint64_t t = ticket_.load(std::memory_order_acquire);
  for (;;) {
    if (gen_of(t) != gen || idx_of(t) >= chunks_of(t)) return;
    if (!ticket_.compare_exchange_weak(t, t + 1, std::memory_order_acq_rel,
                                       std::memory_order_acquire)) {
      continue;  // t was reloaded
    }
    (*job_[gen & 1])(idx_of(t));
    finished_.fetch_add(1, std::memory_order_acq_rel);
    t = ticket_.load(std::memory_order_acquire);
  }
}

void ThreadPool::worker_loop() {
  std::uint32_t seen = 0;
  for (;;) {
    // Spin for a new generation, then sleep.
    const auto spin_until = std::chrono::steady_clock::now() + kSpin;
    std::uint32_t gen = gen_of(ticket_.load(std::memory_order_acquire));
    while (gen == seen && !stop_.load(std::memory_order_relaxed) &&
           std::chrono::steady_clock::now() < spin_until) {
      for (int k = 0; k < 64; ++k) SPATIA_PAUSE();
      gen = gen_of(ticket_.load(std::memory_order_acquire));
    }
    if (gen == seen) {
      std::unique_lock<std::mutex> lock(mutex_);
      sleepers_.fetch_add(1);
      wake_.wait(lock, [&] {
        return stop_.load() || gen_of(ticket_.load(std::memory_order_acquire)) != seen;
      });
      sleepers_.fetch_sub(1);
      gen = gen_of(ticket_.load(std::memory_order_acquire));
    }
    if (stop_.load()) return;
    seen = gen;
    run_claimed(gen);
  }
}

void ThreadPool::run_chunks(std::size_t chunks, const std::function<void(std::size_t)>& fn) {
  if (chunks == 0) return;
  if (workers_.empty() || chunks == 1) {
    for (std::size_t c = 0; c < chunks; ++c) fn(c);
    return;
  }
  if (chunks > kField) {  // more chunks than a ticket holds: run them in rounds
    for (std::size_t b = 0; b < chunks; b += kField)
      run_chunks(std::min(kField, chunks - b), [&](std::size_t c) { fn(b + c); });
    return;
  }
  // Every chunk of the previous job is finished (we waited), so no worker reads this slot
  // until it claims a chunk of the new ticket, whose release store publishes the write.
  const std::uint32_t gen = (gen_of(ticket_.load(std::memory_order_relaxed)) + 1) & 0xFFFFFFu;
  job_[gen & 1] = &fn;
  finished_.store(0, std::memory_order_relaxed);
  {
    // Under the mutex, so that a worker about to sleep sees either the new ticket or the
    // notification.
    std::lock_guard<std::mutex> lock(mutex_);
    ticket_.store(static_cast<std::uint64_t>(gen) << 40 | static_cast<std::uint64_t>(chunks) << 20,
                  std::memory_order_release);
  }
  if (sleepers_.load() > 0) wake_.notify_all();
  run_claimed(gen);
  while (finished_.load(std::memory_order_acquire) < chunks) SPATIA_PAUSE();
}

int hardware_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

}  // namespace spatia
