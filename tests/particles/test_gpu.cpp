// The CUDA backends against their CPU twins. Skipped (with the reason) where spatia is
// built without CUDA or no CUDA device is present; the GPU pair query is checked with the
// CPU ones in test_pairs.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "particles/gpu.hpp"
#include "spatia/particles/stats.hpp"
#include "spatia/particles/world.hpp"
#include "spatia_scenes/particles.hpp"

namespace spatia::particles {
namespace {

using scenes::Rng;

#define SKIP_WITHOUT_GPU()                                                 \
  do {                                                                     \
    const gpu::DeviceInfo& info = gpu::device_info();                      \
    if (!info.present) GTEST_SKIP() << "skipped: " << info.text;           \
  } while (0)

World make(const WorldDef& def) {
  auto w = World::create(def);
  EXPECT_TRUE(w.ok()) << (w.ok() ? "" : w.error().message);
  return std::move(w).value();
}

WorldDef def_for(Backend b) {
  WorldDef d = default_world_def();
  d.backend = b;
  return d;
}

void fill_random(World& w, std::size_t n, float r, std::uint64_t seed, float speed = 0.0f) {
  Rng rng(seed);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec2 p{static_cast<float>(rng.uniform(-0.95, 0.95)),
                 static_cast<float>(rng.uniform(-0.95, 0.95))};
    const Vec2 v{static_cast<float>(rng.uniform(-speed, speed)),
                 static_cast<float>(rng.uniform(-speed, speed))};
    ASSERT_TRUE(w.add(p, r, v).ok());
  }
}

// Radii drawn from [r_lo, r_hi]; every `dup`-th particle exactly on top of the one before
// (coincident centres: the pair that separates along x).
void fill_mixed(World& w, std::size_t n, float r_lo, float r_hi, std::uint64_t seed,
                std::size_t dup) {
  Rng rng(seed);
  Vec2 last{0.0f, 0.0f};
  for (std::size_t i = 0; i < n; ++i) {
    Vec2 p{static_cast<float>(rng.uniform(-0.95, 0.95)),
           static_cast<float>(rng.uniform(-0.95, 0.95))};
    if (i > 0 && i % dup == 0) p = last;
    const auto r = static_cast<float>(rng.uniform(r_lo, r_hi));
    const Vec2 v{static_cast<float>(rng.uniform(-0.3, 0.3)),
                 static_cast<float>(rng.uniform(-0.3, 0.3))};
    ASSERT_TRUE(w.add(p, r, v).ok());
    last = p;
  }
}

// Largest coordinate difference over x, y, px, py.
double max_state_diff(const World& a, const World& b) {
  const ParticleArrays& p = a.particles();
  const ParticleArrays& q = b.particles();
  EXPECT_EQ(p.size(), q.size());
  double m = 0.0;
  for (std::size_t i = 0; i < p.size() && i < q.size(); ++i) {
    for (auto [u, v] : {std::pair{p.x[i], q.x[i]}, std::pair{p.y[i], q.y[i]},
                        std::pair{p.px[i], q.px[i]}, std::pair{p.py[i], q.py[i]}}) {
      m = std::max(m, std::abs(static_cast<double>(u) - v));
    }
  }
  return m;
}

TEST(Gpu, device_is_reported) {
  const gpu::DeviceInfo& info = gpu::device_info();
  EXPECT_FALSE(info.text.empty());
  // Every GPU backend is available exactly when a device is.
  for (Backend b : {Backend::naive_gpu, Backend::grid_gpu_slots, Backend::grid_gpu})
    EXPECT_EQ(backend_available(b), info.present) << backend_name(b);
  std::cout << "[ info ] " << info.text << "\n";
}

// Same arithmetic in the same order (Jacobi, candidates by index): the same bits.
TEST(Gpu, naive_gpu_reproduces_cpu_naive_bit_for_bit) {
  SKIP_WITHOUT_GPU();
  for (std::uint64_t seed : {1u, 2u}) {
    WorldDef dc = def_for(Backend::naive);
    dc.grid_cols = dc.grid_rows = 0;  // r = 0.01 does not fit the study's 300x300 cells
    WorldDef dg = dc;
    dg.backend = Backend::naive_gpu;
    World cpu = make(dc);
    World gpu = make(dg);
    fill_random(cpu, 1500, 0.01f, seed, 0.5f);
    fill_random(gpu, 1500, 0.01f, seed, 0.5f);
    ThreadPool pool(2);
    for (int f = 0; f < 5; ++f) {
      ASSERT_TRUE(cpu.step(pool).ok());
      ASSERT_TRUE(gpu.step(pool).ok());
    }
    EXPECT_EQ(state_hash(cpu), state_hash(gpu)) << "seed " << seed
                                                << ", max diff " << max_state_diff(cpu, gpu);
  }
}

// The warp kernel (default; 1, 2 or 4 particles a warp as n grows) against the one-thread
// reference kernel and the CPU, with mixed radii and coincident pairs: the same bits.
TEST(Gpu, naive_gpu_warp_kernel_matches_reference_and_cpu_bit_for_bit) {
  SKIP_WITHOUT_GPU();
  ThreadPool pool(8);
  for (const std::size_t n : {1500u, 20000u, 70000u}) {
    auto run = [&](Backend b, bool reference) {
      WorldDef d = def_for(b);
      d.grid_cols = d.grid_rows = 0;
      d.reference_kernels = reference;
      World w = make(d);
      fill_mixed(w, n, 0.001f, 0.004f, 40 + n, 97);
      EXPECT_TRUE(w.step(pool).ok());
      return state_hash(w);
    };
    const auto fast = run(Backend::naive_gpu, false);
    EXPECT_EQ(fast, run(Backend::naive_gpu, true)) << "n " << n;
    if (n <= 20000) {
      EXPECT_EQ(fast, run(Backend::naive, false)) << "n " << n;
    }
  }
}

// One frame from the same state: grid-gpu against its CPU twin, the grid's Jacobi mode.
// (Within a cell the two visit particles in different orders, so sums round differently.)
TEST(Gpu, grid_gpu_frame_matches_cpu_grid_jacobi) {
  SKIP_WITHOUT_GPU();
  for (int grid : {0, 300}) {
    WorldDef dc = def_for(Backend::grid);
    dc.solver = SolverMode::jacobi;
    // The scalar Jacobi loop, which sums each particle's pushes in the kernel's order (the
    // vector one sums by lanes; from these dense, overlapping starts rounding differences
    // grow into different contacts within a frame).
    dc.reference_kernels = true;
    dc.grid_cols = dc.grid_rows = grid;
    WorldDef dg = dc;
    dg.backend = Backend::grid_gpu;
    World cpu = make(dc);
    World gpu = make(dg);
    const float r = 0.003f;
    fill_random(cpu, 20000, r, 7, 0.5f);
    fill_random(gpu, 20000, r, 7, 0.5f);
    ThreadPool pool(2);
    ASSERT_TRUE(cpu.step(pool).ok());
    ASSERT_TRUE(gpu.step(pool).ok());
    EXPECT_LT(max_state_diff(cpu, gpu), 1e-5 * r) << "grid " << grid;
  }
}

TEST(Gpu, grid_gpu_is_deterministic) {
  SKIP_WITHOUT_GPU();
  auto run = [] {
    World w = make(def_for(Backend::grid_gpu));
    fill_random(w, 30000, 0.003f, 11, 1.0f);
    ThreadPool pool(1);
    for (int f = 0; f < 20; ++f) EXPECT_TRUE(w.step(pool).ok());
    return state_hash(w);
  };
  EXPECT_EQ(run(), run());
}

// The counting sort and two-phase passes (default) against CUB's stable radix sort and the
// one-phase passes (reference_kernels): the same order in every cell and the same sums, so
// the same bits, with one particle a cell and with dozens.
TEST(Gpu, grid_gpu_counting_sort_matches_radix_sort_bit_for_bit) {
  SKIP_WITHOUT_GPU();
  struct Case {
    float r;
    int grid;
    std::size_t n;
  };
  for (const Case c : {Case{0.003f, 0, 30000}, Case{0.001f, 60, 20000}}) {
    auto run = [&](bool radix) {
      WorldDef d = def_for(Backend::grid_gpu);
      d.grid_cols = d.grid_rows = c.grid;
      d.reference_kernels = radix;
      World w = make(d);
      fill_random(w, c.n, c.r, 5, 1.0f);
      ThreadPool pool(1);
      for (int f = 0; f < 10; ++f) EXPECT_TRUE(w.step(pool).ok());
      // Particles added while running land in the middle of the sorted state.
      fill_random(w, 1000, c.r, 6, 0.5f);
      for (int f = 0; f < 5; ++f) EXPECT_TRUE(w.step(pool).ok());
      return w;
    };
    const World a = run(false);
    const World b = run(true);
    EXPECT_EQ(state_hash(a), state_hash(b)) << "r " << c.r << ", max diff " << max_state_diff(a, b);
  }
}

// The default path (counting sort, two-phase passes, integration fused into the last pass)
// against the references (radix sort, one-phase passes, kernels apart) with mixed radii,
// many particles a cell, coincident pairs and user forces; an even number of substeps (a
// replayed graph) and an odd one (launched one by one); blocks of 256, 32 and 1024.
TEST(Gpu, grid_gpu_matches_reference_kernels_with_mixed_radii) {
  SKIP_WITHOUT_GPU();
  for (const int substeps : {8, 3}) {
    auto run = [substeps](bool reference, int block) {
      WorldDef d = def_for(Backend::grid_gpu);
      d.grid_cols = d.grid_rows = 0;  // cells fit the largest radius: small ones crowd them
      d.reference_kernels = reference;
      d.substeps = substeps;
      d.gpu_block_size = block;
      World w = make(d);
      fill_mixed(w, 40000, 0.0005f, 0.004f, 9, 53);
      ParticleArrays& p = w.particles_mut();
      for (std::size_t i = 0; i < p.size(); i += 3) p.ax[i] = 0.3f;
      for (std::size_t i = 0; i < p.size(); i += 5) p.ay[i] = -0.2f;
      ThreadPool pool(1);
      for (int f = 0; f < 10; ++f) EXPECT_TRUE(w.step(pool).ok());
      return w;
    };
    const World b = run(true, 256);
    for (const int block : {256, 32, 1024}) {
      const World a = run(false, block);
      EXPECT_EQ(state_hash(a), state_hash(b)) << "substeps " << substeps << ", block " << block
                                              << ", max diff " << max_state_diff(a, b);
      EXPECT_EQ(state_stats(a).non_finite, 0u);
    }
  }
}

// A settled pile on the GPU and the CPU: height, overlap and kinetic energy agree.
TEST(Gpu, pile_statistics_match_cpu_after_1000_frames) {
  SKIP_WITHOUT_GPU();
  scenes::ParticleSceneDef sd;
  sd.scene = scenes::ParticleScene::lattice;
  sd.n = 8000;
  struct Pile {
    StateStats s;
    OverlapStats o;
  };
  auto run = [&](Backend b, SolverMode mode) {
    WorldDef d = default_world_def();
    d.backend = b;
    d.solver = mode;
    auto st = scenes::make_particle_scene(sd, d);
    EXPECT_TRUE(st.ok());
    ThreadPool pool(4);
    for (int f = 0; f < 1000; ++f) EXPECT_TRUE(st->step(pool).ok());
    EXPECT_EQ(st->world.size(), sd.n);
    return Pile{state_stats(st->world), overlap_stats(st->world, pool)};
  };
  const Pile cpu = run(Backend::grid, SolverMode::jacobi);
  const Pile gpu = run(Backend::grid_gpu, SolverMode::jacobi);
  EXPECT_EQ(gpu.s.non_finite, 0u);
  EXPECT_EQ(gpu.s.outside, 0u);
  EXPECT_NEAR(gpu.s.mean_height, cpu.s.mean_height, 0.03 * std::abs(cpu.s.mean_height) + 1e-3);
  EXPECT_NEAR(gpu.s.max_height, cpu.s.max_height, 0.03 * std::abs(cpu.s.max_height) + 1e-3);
  EXPECT_NEAR(gpu.o.mean_pen_over_d, cpu.o.mean_pen_over_d, 0.05 * cpu.o.mean_pen_over_d + 1e-4);
  // A pile at rest: energy is tiny on both, so compare on the scale of a falling particle.
  const double ke_scale = 0.5 * static_cast<double>(sd.n) * sd.radius * sd.radius * 0.01;
  EXPECT_NEAR(gpu.s.kinetic_energy, cpu.s.kinetic_energy, 0.05 * ke_scale);
  std::cout << "[ info ] mean height cpu " << cpu.s.mean_height << " gpu " << gpu.s.mean_height
            << ", mean pen/d cpu " << cpu.o.mean_pen_over_d << " gpu " << gpu.o.mean_pen_over_d
            << ", KE cpu " << cpu.s.kinetic_energy << " gpu " << gpu.s.kinetic_energy << "\n";
}

// The study's fixed slots: a full cell is counted, and no particle is lost.
TEST(Gpu, slots_report_particles_that_do_not_fit) {
  SKIP_WITHOUT_GPU();
  WorldDef d = def_for(Backend::grid_gpu_slots);
  d.slot_capacity = 2;
  d.grid_cols = d.grid_rows = 20;  // cells of 0.1: many particles of r 0.01 each
  World w = make(d);
  fill_random(w, 4000, 0.01f, 3);
  ThreadPool pool(1);
  ASSERT_TRUE(w.step(pool).ok());
  EXPECT_GT(w.last_step_stats().grid_overflow, 1000u);
  EXPECT_EQ(w.size(), 4000u);
  const StateStats s = state_stats(w);
  EXPECT_EQ(s.non_finite, 0u);
  EXPECT_EQ(s.outside, 0u);
  // With room for all, nothing overflows and it matches naive-gpu's collisions.
  WorldDef roomy = def_for(Backend::grid_gpu_slots);
  World w2 = make(roomy);
  fill_random(w2, 3000, 0.003f, 3);
  ASSERT_TRUE(w2.step(pool).ok());
  EXPECT_EQ(w2.last_step_stats().grid_overflow, 0u);
  World ref = make(def_for(Backend::naive_gpu));
  fill_random(ref, 3000, 0.003f, 3);
  ASSERT_TRUE(ref.step(pool).ok());
  EXPECT_LT(max_state_diff(w2, ref), 1e-5 * 0.003);
}

// Switching backends while running keeps every particle and its state; particles added
// while the state is on the device are simulated too.
TEST(Gpu, backend_switches_and_adds_keep_every_particle) {
  SKIP_WITHOUT_GPU();
  World a = make(def_for(Backend::grid));
  fill_random(a, 5000, 0.003f, 5, 0.3f);
  World b = make(def_for(Backend::grid));
  fill_random(b, 5000, 0.003f, 5, 0.3f);
  ThreadPool pool(2);
  ASSERT_TRUE(a.step(pool).ok());
  ASSERT_TRUE(b.step(pool).ok());
  ASSERT_TRUE(b.set_backend(Backend::grid_gpu).ok());
  ASSERT_TRUE(b.step(pool).ok());
  ASSERT_TRUE(b.add({0.0f, 0.9f}, 0.003f).ok());  // while the device holds a newer state
  ASSERT_TRUE(b.step(pool).ok());
  ASSERT_TRUE(b.set_backend(Backend::naive_gpu).ok());
  ASSERT_TRUE(b.step(pool).ok());
  ASSERT_TRUE(b.set_backend(Backend::grid).ok());
  ASSERT_EQ(b.size(), 5001u);
  const StateStats s = state_stats(b);
  EXPECT_EQ(s.non_finite, 0u);
  EXPECT_EQ(s.outside, 0u);
  // The added particle fell under gravity (it was simulated on the device).
  EXPECT_LT(b.particles().y[5000], 0.9f);
  // User forces reach the device: push everything right for a frame.
  for (auto& ax : b.particles_mut().ax) ax = 50.0f;
  ASSERT_TRUE(b.set_backend(Backend::grid_gpu).ok());
  const double before = state_stats(b).mean_height;
  double mean_x0 = 0.0, mean_x1 = 0.0;
  for (float x : b.particles().x) mean_x0 += x;
  ASSERT_TRUE(b.step(pool).ok());
  for (float x : b.particles().x) mean_x1 += x;
  EXPECT_GT(mean_x1, mean_x0);
  EXPECT_TRUE(std::isfinite(before));
}

TEST(Gpu, profiling_reports_kernels) {
  SKIP_WITHOUT_GPU();
  World w = make(def_for(Backend::grid_gpu));
  fill_random(w, 10000, 0.003f, 2);
  w.set_profiling(true);
  ThreadPool pool(1);
  ASSERT_TRUE(w.step(pool).ok());
  const StepStats& st = w.last_step_stats();
  ASSERT_EQ(st.kernel_count, 4);
  for (int k = 0; k < st.kernel_count; ++k) {
    EXPECT_GT(st.kernels[k].seconds, 0.0) << st.kernels[k].name;
    EXPECT_GT(st.kernels[k].bytes, 0.0) << st.kernels[k].name;
  }
}

}  // namespace
}  // namespace spatia::particles
