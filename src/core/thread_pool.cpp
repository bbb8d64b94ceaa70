#include "spatia/core/thread_pool.hpp"

#include <algorithm>
#include <cassert>

namespace spatia {

ThreadPool::ThreadPool(int threads) {
  assert(threads >= 1);
  const int workers = std::max(threads, 1) - 1;
  workers_.reserve(static_cast<std::size_t>(workers));
  for (int i = 0; i < workers; ++i) workers_.emplace_back([this] { worker_loop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

// Takes the next chunk of the current job, if any, and runs it outside the lock.
bool ThreadPool::claim_and_run() {
  std::unique_lock<std::mutex> lock(mutex_);
  if (job_ == nullptr || next_chunk_ >= chunks_) return false;
  const std::size_t chunk = next_chunk_++;
  const auto* job = job_;
  lock.unlock();
  (*job)(chunk);
  lock.lock();
  if (++finished_ == chunks_) done_.notify_all();
  return true;
}

void ThreadPool::worker_loop() {
  std::size_t seen = 0;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
    }
    while (claim_and_run()) {
    }
  }
}

void ThreadPool::run_chunks(std::size_t chunks, const std::function<void(std::size_t)>& fn) {
  if (chunks == 0) return;
  if (workers_.empty() || chunks == 1) {
    for (std::size_t c = 0; c < chunks; ++c) fn(c);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = &fn;
    next_chunk_ = 0;
    chunks_ = chunks;
    finished_ = 0;
    ++generation_;
  }
  wake_.notify_all();
  while (claim_and_run()) {
  }
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return finished_ == chunks_; });
  job_ = nullptr;
}

int hardware_threads() {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1 : static_cast<int>(n);
}

}  // namespace spatia
