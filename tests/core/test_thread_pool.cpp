#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>
#include <numeric>
#include <vector>

#include "spatia/core/file_io.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"

namespace spatia {
namespace {

TEST(ThreadPool, threads_run_every_chunk_exactly_once) {
  for (int threads : {1, 2, 3, 8}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (std::size_t chunks : {0u, 1u, 2u, 7u, 100u}) {
      std::vector<std::atomic<int>> hits(chunks);
      pool.run_chunks(chunks, [&](std::size_t c) { hits[c].fetch_add(1); });
      for (std::size_t c = 0; c < chunks; ++c) EXPECT_EQ(hits[c].load(), 1) << c;
    }
  }
}

TEST(ThreadPool, threads_parallel_for_partitions_the_range) {
  for (int threads : {1, 2, 4}) {
    ThreadPool pool(threads);
    for (std::size_t n : {0u, 1u, 5u, 1000u, 12345u}) {
      std::vector<int> seen(n, 0);
      pool.parallel_for(n, 16, [&](std::size_t b, std::size_t e, std::size_t) {
        ASSERT_LE(b, e);
        ASSERT_LE(e, n);
        for (std::size_t i = b; i < e; ++i) seen[i] += 1;
      });
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(seen[i], 1) << "n=" << n << " i=" << i;
    }
  }
}

TEST(ThreadPool, threads_pool_is_reusable_many_times) {
  ThreadPool pool(3);
  std::atomic<long> sum{0};
  for (int rep = 0; rep < 2000; ++rep) {
    pool.run_chunks(5, [&](std::size_t c) { sum += static_cast<long>(c); });
  }
  EXPECT_EQ(sum.load(), 2000L * 10);
}

TEST(ThreadPool, threads_more_chunks_than_one_ticket_holds) {
  ThreadPool pool(2);
  const std::size_t chunks = (std::size_t{1} << 20) + 37;  // the ticket's chunk field is 20 bits
  std::vector<unsigned char> hits(chunks, 0);
  pool.run_chunks(chunks, [&](std::size_t c) { hits[c] += 1; });
  for (std::size_t c = 0; c < chunks; ++c) ASSERT_EQ(hits[c], 1) << c;
}

TEST(FileIo, atomic_write_replaces_the_file_and_leaves_nothing_on_failure) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("spatia_io_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string path = (dir / "out.txt").string();
  ASSERT_TRUE(write_file_atomic(path, "first").ok());
  ASSERT_TRUE(write_file_atomic(path, "second").ok());
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "second");
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  // A directory where the file should go: the rename fails, the directory stays.
  fs::create_directories(dir / "taken");
  Status s = write_file_atomic((dir / "taken").string(), "x");
  EXPECT_FALSE(s.ok());
  EXPECT_TRUE(fs::is_directory(dir / "taken"));
  EXPECT_FALSE(fs::exists((dir / "taken").string() + ".tmp"));
  // A missing folder: cannot open.
  EXPECT_FALSE(write_file_atomic((dir / "no" / "such" / "f").string(), "x").ok());
  fs::remove_all(dir);
}

TEST(Timer, median_of_odd_and_even_samples) {
  EXPECT_EQ(median({}), 0.0);
  EXPECT_EQ(median({3.0, 1.0, 2.0}), 2.0);
  EXPECT_EQ(median({4.0, 1.0, 3.0, 2.0}), 2.5);
}

}  // namespace
}  // namespace spatia
