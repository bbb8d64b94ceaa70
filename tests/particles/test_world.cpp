// The particle world: validity first, then each backend against the simple one, then the
// invariants of long runs (no NaN, nobody leaves, speed limit held, piles settle).
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "spatia/particles/stats.hpp"
#include "spatia/particles/world.hpp"
#include "spatia_scenes/particles.hpp"

namespace spatia::particles {
namespace {

using scenes::Rng;

World make(WorldDef def = default_world_def()) {
  auto w = World::create(def);
  EXPECT_TRUE(w.ok()) << (w.ok() ? "" : w.error().message);
  return std::move(w).value();
}

bool contains(const Status& s, const std::string& part) {
  return !s.ok() && s.error().message.find(part) != std::string::npos;
}

// A def whose substeps only resolve collisions: no gravity, no damping, no speed limit.
WorldDef collide_only(Backend b, SolverMode mode = SolverMode::gauss_seidel) {
  WorldDef d = default_world_def();
  d.gravity = {0.0f, 0.0f};
  d.damping = 0.0f;
  d.max_speed = 1e6f;
  d.iterations = 1;
  d.backend = b;
  d.solver = mode;
  d.grid_cols = 0;
  d.grid_rows = 0;
  return d;
}

// Four float ulps at magnitude 1: positions here are within [-1, 1].
constexpr double kFewUlps = 4.0 * 1.1920929e-7;

double max_abs_diff(const World& a, const World& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    m = std::max(m, std::abs(static_cast<double>(a.particles().x[i]) - b.particles().x[i]));
    m = std::max(m, std::abs(static_cast<double>(a.particles().y[i]) - b.particles().y[i]));
  }
  return m;
}

// ---- validity ----
TEST(World, rejects_bad_defs) {
  auto bad = [](auto edit, const char* field) {
    WorldDef d = default_world_def();
    edit(d);
    Status s = validate(d);
    EXPECT_TRUE(contains(s, field)) << field << ": " << (s.ok() ? "accepted" : s.error().message);
    EXPECT_FALSE(World::create(d).ok());
  };
  bad([](WorldDef& d) { d.substeps = 0; }, "substeps");
  bad([](WorldDef& d) { d.response = 1.5f; }, "response");
  bad([](WorldDef& d) { d.response = 0.0f; }, "response");
  bad([](WorldDef& d) { d.dt = -1.0f; }, "dt");
  bad([](WorldDef& d) { d.gravity.y = NAN; }, "gravity");
  bad([](WorldDef& d) { d.bounds.hi.x = -2.0f; }, "bounds");
  bad([](WorldDef& d) { d.iterations = 0; }, "iterations");
  bad([](WorldDef& d) { d.damping = -1.0f; }, "damping");
  bad([](WorldDef& d) { d.max_speed = 0.0f; }, "max_speed");
  bad(
      [](WorldDef& d) {
        d.grid_cols = 5;
        d.grid_rows = 0;
      },
      "grid 5x0");
  bad(
      [](WorldDef& d) {
        d.grid_cols = 100000;
        d.grid_rows = 100000;
      },
      "cells");
}

TEST(World, add_rejects_bad_particles_and_adds_nothing) {
  World w = make();
  EXPECT_TRUE(contains(w.add({NAN, 0.0f}, 0.003f), "finite"));
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, 0.0f), "radius 0"));
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, -1.0f), "radius -1"));
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, 5.0f), "does not fit"));
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, 1e-30f), "below 1e-10"));
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, 9e-11f), "below 1e-10"));
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, 0.003f, {INFINITY, 0.0f}), "finite"));
  // 300x300 cells are 0.00667 wide: a particle of diameter 0.01 does not fit a cell.
  EXPECT_TRUE(contains(w.add({0.0f, 0.0f}, 0.005f), "smaller than the largest particle diameter"));
  EXPECT_EQ(w.size(), 0u);
  EXPECT_TRUE(w.add({0.0f, 0.0f}, 0.003f).ok());
  EXPECT_EQ(w.size(), 1u);
}

TEST(World, set_grid_checks_cell_size_and_memory) {
  World w = make();
  ASSERT_TRUE(w.add({0.0f, 0.0f}, 0.003f).ok());
  EXPECT_TRUE(contains(w.set_grid(400, 400), "smaller than the largest particle diameter"));
  EXPECT_TRUE(contains(w.set_grid(70000, 70000), "cells"));
  EXPECT_TRUE(contains(w.set_grid(-1, 3), "grid -1x3"));
  EXPECT_EQ(w.grid_cols(), 300);
  EXPECT_TRUE(w.set_grid(100, 50).ok());
  EXPECT_EQ(w.grid_cols(), 100);
  EXPECT_EQ(w.grid_rows(), 50);
  EXPECT_TRUE(w.set_grid(0, 0).ok());  // automatic: cell = one diameter
  EXPECT_EQ(w.grid_cols(), 333);
}

TEST(World, gpu_backend_unavailable_is_a_clear_error) {
  if (backend_available(Backend::grid_gpu)) GTEST_SKIP() << "CUDA build";
  World w = make();
  Status s = w.set_backend(Backend::grid_gpu);
  EXPECT_TRUE(contains(s, "not available"));
  EXPECT_EQ(w.def().backend, Backend::grid);  // unchanged
}

// ---- backends against the simple one ----
void fill_random(World& w, std::size_t n, float r, std::uint64_t seed) {
  Rng rng(seed);
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_TRUE(w.add({static_cast<float>(rng.uniform(-0.95, 0.95)),
                       static_cast<float>(rng.uniform(-0.95, 0.95))},
                      r)
                    .ok());
  }
}

TEST(World, grid_jacobi_matches_naive_on_random_inputs) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    World naive = make(collide_only(Backend::naive));
    World grid = make(collide_only(Backend::grid, SolverMode::jacobi));
    fill_random(naive, 3000, 0.01f, seed);
    fill_random(grid, 3000, 0.01f, seed);
    ThreadPool pool(2);
    for (int s = 0; s < 3; ++s) {
      ASSERT_TRUE(naive.substep(pool).ok());
      ASSERT_TRUE(grid.substep(pool).ok());
    }
    // Same pushes summed in a different order: rounding only (a few ulps of |x| <= 1).
    EXPECT_LT(max_abs_diff(naive, grid), kFewUlps) << "seed " << seed;
  }
}

TEST(World, grid_jacobi_matches_naive_with_variable_radii_and_duplicates) {
  World naive = make(collide_only(Backend::naive));
  World grid = make(collide_only(Backend::grid, SolverMode::jacobi));
  Rng rng(9);
  for (int i = 0; i < 1500; ++i) {
    const float x = static_cast<float>(rng.uniform(-0.9, 0.9));
    const float y = static_cast<float>(rng.uniform(-0.9, 0.9));
    const float r = static_cast<float>(rng.uniform(0.002, 0.02));
    ASSERT_TRUE(naive.add({x, y}, r).ok());
    ASSERT_TRUE(grid.add({x, y}, r).ok());
    if (i % 100 == 0) {  // an exact duplicate
      ASSERT_TRUE(naive.add({x, y}, r).ok());
      ASSERT_TRUE(grid.add({x, y}, r).ok());
    }
  }
  ThreadPool pool(1);
  ASSERT_TRUE(naive.substep(pool).ok());
  ASSERT_TRUE(grid.substep(pool).ok());
  EXPECT_LT(max_abs_diff(naive, grid), kFewUlps);
}

// The vector Jacobi kernel (packed windows, and straight from the spans when a block has
// more than 128 candidates) against the scalar reference: dense cells of small particles
// under a few large ones (so the cells are large), exact duplicates, variable radii.
TEST(World, grid_jacobi_vector_kernel_matches_the_scalar_reference) {
  WorldDef ref_def = collide_only(Backend::grid, SolverMode::jacobi);
  ref_def.reference_kernels = true;
  World ref = make(ref_def);
  World fast = make(collide_only(Backend::grid, SolverMode::jacobi));
  Rng rng(21);
  auto add_both = [&](float x, float y, float r) {
    ASSERT_TRUE(ref.add({x, y}, r).ok());
    ASSERT_TRUE(fast.add({x, y}, r).ok());
  };
  for (int i = 0; i < 4; ++i) add_both(-0.8f + 0.5f * static_cast<float>(i), 0.8f, 0.04f);
  for (int i = 0; i < 3000; ++i) {
    const bool dense = i % 3 == 0;  // a third packed into a small square: hundreds a cell
    const double span = dense ? 0.05 : 0.9;
    const float x = static_cast<float>(rng.uniform(-span, span));
    const float y = static_cast<float>(rng.uniform(-span, span));
    add_both(x, y, static_cast<float>(rng.uniform(0.001, 0.006)));
    if (i % 250 == 0) add_both(x, y, 0.004f);  // an exact duplicate
  }
  const ParticleArrays before = ref.particles();
  ThreadPool pool(2);
  // One substep: deep overlaps in the dense square turn rounding differences into larger
  // ones within a few substeps (chaos, not error), so compare where it is rounding alone.
  ASSERT_TRUE(ref.substep(pool).ok());
  ASSERT_TRUE(fast.substep(pool).ok());
  EXPECT_LT(max_abs_diff(ref, fast), kFewUlps);
  double moved = 0.0;  // the pushes are real: the dense square spreads out
  for (std::size_t i = 0; i < before.size(); ++i)
    moved = std::max(moved, std::abs(static_cast<double>(ref.particles().x[i]) - before.x[i]));
  EXPECT_GT(moved, 1e-3);
}

// Pairs far apart from each other: each pair is independent, so Gauss-Seidel (one visit
// per pair) and Jacobi must agree, and each pair must end exactly touching (response 1).
TEST(World, gauss_seidel_resolves_every_isolated_pair_once) {
  World gs = make(collide_only(Backend::grid));
  World jac = make(collide_only(Backend::naive));
  Rng rng(4);
  const float r = 0.004f;
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (int gy = 0; gy < 40; ++gy) {
    for (int gx = 0; gx < 40; ++gx) {
      // One pair per 0.05 x 0.05 box (several cells apart), random orientation and depth,
      // placed anywhere in its box, so cell and strip borders are crossed often.
      const float cx =
          -0.975f + 0.05f * static_cast<float>(gx) + static_cast<float>(rng.uniform(-0.01, 0.01));
      const float cy =
          -0.975f + 0.05f * static_cast<float>(gy) + static_cast<float>(rng.uniform(-0.01, 0.01));
      const float ang = static_cast<float>(rng.uniform(0, 6.283185));
      const float half = r * static_cast<float>(rng.uniform(0.2, 0.99));
      const Vec2 a{cx + half * std::cos(ang), cy + half * std::sin(ang)};
      const Vec2 b{cx - half * std::cos(ang), cy - half * std::sin(ang)};
      pairs.emplace_back(gs.size(), gs.size() + 1);
      for (World* w : {&gs, &jac}) {
        ASSERT_TRUE(w->add(a, r).ok());
        ASSERT_TRUE(w->add(b, r).ok());
      }
    }
  }
  ThreadPool pool(2);
  ASSERT_TRUE(gs.substep(pool).ok());
  ASSERT_TRUE(jac.substep(pool).ok());
  EXPECT_LT(max_abs_diff(gs, jac), 1e-7);
  for (auto [i, j] : pairs) {
    const auto& p = gs.particles();
    const double d = std::hypot(p.x[i] - p.x[j], p.y[i] - p.y[j]);
    EXPECT_NEAR(d, 2.0 * r, 1e-6) << i;
  }
}

TEST(World, coincident_particles_separate_without_nan) {
  for (Backend b : {Backend::naive, Backend::grid}) {
    World w = make(collide_only(b));
    for (int i = 0; i < 4; ++i) ASSERT_TRUE(w.add({0.1f, 0.2f}, 0.01f).ok());
    ThreadPool pool(1);
    for (int s = 0; s < 50; ++s) ASSERT_TRUE(w.substep(pool).ok());
    const StateStats st = state_stats(w);
    EXPECT_EQ(st.non_finite, 0u);
    const OverlapStats ov = overlap_stats(w, pool);
    EXPECT_LT(ov.max_pen_over_d, 0.05) << backend_name(b);
  }
}

// The smallest radius a world accepts, coincident and almost coincident (offsets of a few
// float steps, whose squares underflow or nearly do), beside and inside a large circle:
// every push stays finite. (Radius 1e-30 was accepted and gave NaN in the first substep.)
TEST(World, smallest_radius_stays_finite_when_coincident) {
  for (Backend b : {Backend::naive, Backend::grid}) {
    World w = make(collide_only(b));
    const float r = kMinRadius;
    const float offsets[] = {0.0f, 0.0f, 1e-22f, 3e-23f, 1e-19f, 1e-12f};
    for (float o : offsets) ASSERT_TRUE(w.add({0.1f + o, 0.2f}, r).ok());
    ASSERT_TRUE(w.add({-0.5f, -0.5f}, 0.003f).ok());
    ASSERT_TRUE(w.add({-0.5f, -0.5f}, r).ok());  // inside the larger one
    ASSERT_TRUE(w.add({-0.5f + 1e-21f, -0.5f}, r).ok());
    ThreadPool pool(1);
    for (int s = 0; s < 20; ++s) ASSERT_TRUE(w.substep(pool).ok());
    const StateStats st = state_stats(w);
    EXPECT_EQ(st.non_finite, 0u) << backend_name(b);
    EXPECT_EQ(st.outside, 0u) << backend_name(b);
  }
}

// ---- determinism ----
// Builds scene `sd` in a world made from `d`, runs `frames` frames on `threads` threads and
// hashes the final positions.
std::uint64_t scene_hash(const WorldDef& d, const scenes::ParticleSceneDef& sd, int threads,
                         int frames) {
  auto st = scenes::make_particle_scene(sd, d);
  EXPECT_TRUE(st.ok());
  if (!st.ok()) return 0;
  ThreadPool pool(threads);
  for (int f = 0; f < frames; ++f) EXPECT_TRUE(st->step(pool).ok());
  EXPECT_EQ(st->world.size(), sd.n);
  return state_hash(st->world);
}

std::uint64_t run_hash(Backend b, SolverMode mode, int threads, std::size_t n, int frames,
                       scenes::ParticleScene scene = scenes::ParticleScene::seed) {
  WorldDef d = default_world_def();
  d.backend = b;
  d.solver = mode;
  scenes::ParticleSceneDef sd;
  sd.scene = scene;
  sd.n = n;
  return scene_hash(d, sd, threads, frames);
}

TEST(World, threads_grid_gauss_seidel_is_bitwise_identical_for_any_thread_count) {
  const std::uint64_t one = run_hash(Backend::grid, SolverMode::gauss_seidel, 1, 3000, 40);
  for (int t : {2, 3, 4})
    EXPECT_EQ(run_hash(Backend::grid, SolverMode::gauss_seidel, t, 3000, 40), one) << t;
  const std::uint64_t u1 = run_hash(Backend::grid, SolverMode::gauss_seidel, 1, 4000, 10,
                                    scenes::ParticleScene::uniform);
  EXPECT_EQ(run_hash(Backend::grid, SolverMode::gauss_seidel, 2, 4000, 10,
                     scenes::ParticleScene::uniform),
            u1);
}

TEST(World, threads_grid_jacobi_is_bitwise_identical_for_any_thread_count) {
  const std::uint64_t one = run_hash(Backend::grid, SolverMode::jacobi, 1, 2000, 30);
  for (int t : {2, 3})
    EXPECT_EQ(run_hash(Backend::grid, SolverMode::jacobi, t, 2000, 30), one) << t;
}

TEST(World, threads_naive_is_bitwise_identical_for_any_thread_count) {
  const std::uint64_t one = run_hash(Backend::naive, SolverMode::jacobi, 1, 600, 20);
  for (int t : {2, 3})
    EXPECT_EQ(run_hash(Backend::naive, SolverMode::jacobi, t, 600, 20), one) << t;
}

// The naive backend's vectorised block test against its plain loop: the same pushes in the
// same order, so bitwise the same state.
TEST(World, naive_block_test_matches_the_plain_loop_bitwise) {
  for (auto scene : {scenes::ParticleScene::uniform, scenes::ParticleScene::clustered}) {
    std::uint64_t hashes[2];
    for (int ref = 0; ref < 2; ++ref) {
      WorldDef d = default_world_def();
      d.backend = Backend::naive;
      d.reference_kernels = ref == 1;
      d.grid_cols = 0;
      d.grid_rows = 0;
      scenes::ParticleSceneDef sd;
      sd.scene = scene;
      sd.n = 1000;
      sd.radius_max = 0.006f;
      hashes[ref] = scene_hash(d, sd, 2, 5);
    }
    EXPECT_EQ(hashes[0], hashes[1]) << scenes::particle_scene_name(scene);
  }
}

// A clump far denser than the naive backend's pair budget (four flagged partners a particle):
// its half pass gives up and the full scan runs, with the same bits as the plain loop, on
// any number of threads; and a sparse scene next to it takes the half pass.
TEST(World, naive_dense_clump_takes_the_full_scan_with_the_same_bits) {
  auto run = [](bool reference, int threads, bool clump) {
    WorldDef d = collide_only(Backend::naive, SolverMode::jacobi);
    d.reference_kernels = reference;
    World w = make(d);
    Rng rng(5);
    const std::size_t n = clump ? 600 : 900;
    for (std::size_t i = 0; i < n; ++i) {
      const float s = clump ? 0.02f : 1.8f;
      const Vec2 c{static_cast<float>(s * rng.uniform(-0.5, 0.5)),
                   static_cast<float>(s * rng.uniform(-0.5, 0.5))};
      EXPECT_TRUE(w.add(i % 5 == 0 ? Vec2{0.0f, 0.0f} : c, 0.01f).ok());
    }
    ThreadPool pool(threads);
    for (int s = 0; s < 6; ++s) EXPECT_TRUE(w.substep(pool).ok());
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_TRUE(std::isfinite(w.particles().x[i]) && std::isfinite(w.particles().y[i]));
    }
    return state_hash(w);
  };
  for (bool clump : {true, false}) {
    const std::uint64_t ref = run(true, 1, clump);
    for (int t : {1, 2, 3}) EXPECT_EQ(run(false, t, clump), ref) << clump << " " << t;
  }
}

TEST(World, same_run_twice_gives_the_same_state) {
  EXPECT_EQ(run_hash(Backend::grid, SolverMode::gauss_seidel, 1, 1500, 20),
            run_hash(Backend::grid, SolverMode::gauss_seidel, 1, 1500, 20));
}

// ---- invariants of long runs ----
void expect_sane(const World& w, std::size_t n, const char* what) {
  const StateStats st = state_stats(w);
  EXPECT_EQ(w.size(), n) << what;
  EXPECT_EQ(st.non_finite, 0u) << what;
  EXPECT_EQ(st.outside, 0u) << what;
  EXPECT_LE(st.max_speed, w.def().max_speed * (1.0 + 1e-3)) << what;
}

// The grid keeps its particles in cell order from one substep to the next and moves only
// those that changed cell; the reference sorts the world's arrays afresh every substep.
// Both orders are (cell, index), so the states must be the same bits, through a pour
// (particles appended every frame), variable radii, reads between steps, user forces, a
// grid change, and a drop fast enough that most particles change cell every substep (the
// fallback to a full sort).
// The kept order against the reference on `threads` threads (two tests, one a thread
// count, so that ctest runs them side by side: the longest test under TSan).
void kept_cell_order_matches_a_full_sort(int threads) {
  {
    SCOPED_TRACE(threads);
    ThreadPool pool(threads);
    scenes::ParticleSceneDef sd;
    sd.scene = scenes::ParticleScene::lattice;  // 12 rows of touching particles, settling
    sd.n = 4000;
    WorldDef ref_def = default_world_def();
    ref_def.reference_kernels = true;
    auto ref_scene = scenes::make_particle_scene(sd, ref_def);
    auto fast_scene = scenes::make_particle_scene(sd, default_world_def());
    ASSERT_TRUE(ref_scene.ok() && fast_scene.ok());
    World& ref = ref_scene->world;
    World& fast = fast_scene->world;
    struct Counts {
      std::size_t moved = 0, sorts = 0;
    };
    auto run = [&](int frames, ThreadPool* with = nullptr) {
      Counts c;
      for (int f = 0; f < frames; ++f) {
        EXPECT_TRUE(fast.step(with ? *with : pool).ok());
        EXPECT_TRUE(ref.step(pool).ok());
        c.moved += fast.last_step_stats().grid_moved;
        c.sorts += fast.last_step_stats().grid_sorts;
      }
      return c;
    };
    auto same_state = [&](const char* what) {
      const ParticleArrays& a = fast.particles();
      const ParticleArrays& b = ref.particles();
      ASSERT_EQ(a.size(), b.size()) << what;
      for (std::size_t i = 0; i < a.size(); ++i) {
        if (a.x[i] != b.x[i] || a.y[i] != b.y[i] || a.px[i] != b.px[i] || a.py[i] != b.py[i]) {
          ADD_FAILURE() << what << ": particle " << i << " differs";
          return;
        }
      }
    };
    const Counts settle = run(40);
    same_state("settling");
    ThreadPool other(threads == 1 ? 2 : 1);  // the thread count changed while running
    run(5, &other);
    same_state("other pool");
    EXPECT_GT(settle.moved, 100u);  // the kept order is used, and particles do change cell
    EXPECT_LT(settle.sorts, 40u * 8u / 4u);

    // A pour on top: particles of other radii appended every frame, reads between steps.
    Rng rng(7 + static_cast<std::uint64_t>(threads));
    Counts pour;
    for (int f = 0; f < 60; ++f) {
      for (int k = 0; k < 6; ++k) {
        const float x = static_cast<float>(rng.uniform(-0.9, 0.9));
        const float y = static_cast<float>(rng.uniform(-0.8, -0.7));
        const float r = static_cast<float>(rng.uniform(0.0015, 0.003));
        const Vec2 v{static_cast<float>(rng.uniform(-0.2, 0.2)), -0.3f};
        ASSERT_TRUE(fast.add({x, y}, r, v).ok());
        ASSERT_TRUE(ref.add({x, y}, r, v).ok());
      }
      const Counts c = run(1);
      pour.moved += c.moved;
      pour.sorts += c.sorts;
      if (f % 20 == 10) same_state("pouring");
    }
    same_state("poured");
    EXPECT_GT(pour.moved, 360u);  // at least the added ones went in through the reorder
    EXPECT_LT(pour.sorts, 10u);

    for (World* w : {&fast, &ref}) {
      ParticleArrays& p = w->particles_mut();
      for (std::size_t i = 0; i < p.size(); i += 7) p.ax[i] = i % 2 ? 0.8f : -0.8f;
    }
    const Counts forces = run(30);
    same_state("user forces");
    EXPECT_GE(forces.sorts, 1u);  // the world handed over its arrays again
    EXPECT_GT(forces.moved, 0u);

    // Coarse cells, dozens of particles each: several particles enter one cell in the same
    // substep, and their order there is by world index.
    ASSERT_TRUE(fast.set_grid(40, 30).ok());
    ASSERT_TRUE(ref.set_grid(40, 30).ok());
    const Counts regrid = run(15);
    same_state("new grid");
    EXPECT_GE(regrid.sorts, 1u);
    EXPECT_GT(regrid.moved, 0u);
    for (int k = 0; k < 40; ++k) {  // a clump added at once, into one or two cells
      const float x = 0.31f + 0.003f * static_cast<float>(k % 8);  // overlapping
      const float y = 0.5f + 0.003f * static_cast<float>(k / 8);
      ASSERT_TRUE(fast.add({x, y}, 0.0019f).ok());
      ASSERT_TRUE(ref.add({x, y}, 0.0019f).ok());
    }
    const Counts clump = run(10);
    same_state("clump");
    EXPECT_GT(clump.moved, 40u);
    EXPECT_EQ(clump.sorts, 0u);

    for (World* w : {&fast, &ref}) {  // everything thrown up at 1.5 cells a substep
      ParticleArrays& p = w->particles_mut();
      for (std::size_t i = 0; i < p.size(); ++i) p.py[i] = p.y[i] - 0.03f;
    }
    const Counts throw_up = run(2);
    same_state("thrown");
    EXPECT_GT(throw_up.sorts, 8u);  // more than one in 16 changed cell: full sorts
    expect_sane(fast, 4400, "kept order");
  }
}

TEST(World, threads_grid_kept_cell_order_matches_a_full_sort_every_substep_1) {
  kept_cell_order_matches_a_full_sort(1);
}

TEST(World, threads_grid_kept_cell_order_matches_a_full_sort_every_substep_3) {
  kept_cell_order_matches_a_full_sort(3);
}

TEST(World, poured_pile_settles_with_small_overlap) {
  scenes::ParticleSceneDef sd;
  sd.n = 5000;
  auto st = scenes::make_particle_scene(sd, default_world_def());
  ASSERT_TRUE(st.ok());
  ThreadPool pool(2);
  for (int f = 0; f < 500; ++f) {
    ASSERT_TRUE(st->step(pool).ok());
    if (f % 100 == 99)
      expect_sane(st->world, std::min<std::size_t>(5000, st->world.size()), "pouring");
  }
  expect_sane(st->world, 5000, "settled");
  const OverlapStats ov = overlap_stats(st->world, pool);
  EXPECT_GT(ov.contacts, 5000u);  // a pile, not a gas
  EXPECT_LT(ov.mean_pen_over_d, 0.01);
  EXPECT_LT(ov.max_pen_over_d, 0.2);
  const StateStats s = state_stats(st->world);
  EXPECT_LT(s.max_speed, 0.2);    // at rest
  EXPECT_LT(s.max_height, -0.6);  // 5000 particles of 0.006 fill ~15 rows above y = -1
}

TEST(World, random_scenes_stay_finite_inside_and_under_the_speed_limit) {
  for (auto scene : {scenes::ParticleScene::uniform, scenes::ParticleScene::clustered}) {
    for (Backend b : {Backend::grid, Backend::naive}) {
      scenes::ParticleSceneDef sd;
      sd.scene = scene;
      sd.n = b == Backend::naive ? 800 : 6000;
      WorldDef d = default_world_def();
      d.backend = b;
      auto st = scenes::make_particle_scene(sd, d);
      ASSERT_TRUE(st.ok());
      ThreadPool pool(2);
      for (int f = 0; f < 60; ++f) ASSERT_TRUE(st->step(pool).ok());
      expect_sane(st->world, sd.n, scenes::particle_scene_name(scene).data());
    }
  }
}

TEST(World, circle_container_and_variable_radii) {
  WorldDef d = default_world_def();
  d.container = Container::circle;
  d.grid_cols = 0;
  d.grid_rows = 0;
  scenes::ParticleSceneDef sd;
  sd.scene = scenes::ParticleScene::uniform;
  sd.n = 3000;
  sd.radius = 0.002f;
  sd.radius_max = 0.008f;
  auto st = scenes::make_particle_scene(sd, d);
  ASSERT_TRUE(st.ok());
  ThreadPool pool(2);
  for (int f = 0; f < 300; ++f) ASSERT_TRUE(st->step(pool).ok());
  expect_sane(st->world, 3000, "circle");
  const OverlapStats ov = overlap_stats(st->world, pool);
  EXPECT_LT(ov.mean_pen_over_d, 0.02);
  EXPECT_LT(ov.max_pen_over_d, 0.3);
}

TEST(World, speed_limit_holds_for_a_fast_particle) {
  World w = make();
  ASSERT_TRUE(w.add({0.0f, 0.0f}, 0.003f, {100.0f, 50.0f}).ok());
  ThreadPool pool(1);
  ASSERT_TRUE(w.substep(pool).ok());
  EXPECT_LE(state_stats(w).max_speed, w.def().max_speed * (1.0 + 1e-4));
}

TEST(World, particles_outside_the_world_are_refused_and_wall_overlaps_fixed) {
  World w = make();
  EXPECT_TRUE(contains(w.add({5.0f, -7.0f}, 0.003f), "outside the world"));
  EXPECT_TRUE(contains(w.add({-1.5f, 0.5f}, 0.003f), "outside the world"));
  ASSERT_TRUE(w.add({-1.0f, 1.0f}, 0.003f).ok());  // on the corner: inside, overlapping walls
  ThreadPool pool(1);
  ASSERT_TRUE(w.step(pool).ok());
  expect_sane(w, 1, "corner");
  WorldDef c = default_world_def();
  c.container = Container::circle;
  World wc = make(c);
  EXPECT_TRUE(contains(wc.add({0.9f, 0.9f}, 0.003f), "circle container"));
}

TEST(World, switching_backend_and_grid_while_running_keeps_every_particle) {
  scenes::ParticleSceneDef sd;
  sd.n = 2000;
  auto st = scenes::make_particle_scene(sd, default_world_def());
  ASSERT_TRUE(st.ok());
  ThreadPool pool(2);
  for (int f = 0; f < 30; ++f) ASSERT_TRUE(st->step(pool).ok());
  ASSERT_TRUE(st->world.set_backend(Backend::naive).ok());
  for (int f = 0; f < 10; ++f) ASSERT_TRUE(st->step(pool).ok());
  ASSERT_TRUE(st->world.set_grid(150, 150).ok());
  ASSERT_TRUE(st->world.set_backend(Backend::grid).ok());
  WorldDef p = st->world.def();
  p.solver = SolverMode::jacobi;
  p.substeps = 4;
  ASSERT_TRUE(st->world.set_params(p).ok());
  for (int f = 0; f < 10; ++f) ASSERT_TRUE(st->step(pool).ok());
  expect_sane(st->world, st->world.size(), "switched");
  EXPECT_GT(st->world.size(), 1000u);
}

TEST(World, changing_substeps_keeps_velocities) {
  World w = make();
  ASSERT_TRUE(w.add({0.0f, 0.0f}, 0.003f, {0.3f, -0.2f}).ok());
  const double h8 = w.h();
  WorldDef d = w.def();
  d.substeps = 4;
  ASSERT_TRUE(w.set_params(d).ok());
  const auto& p = w.particles();
  EXPECT_NEAR((p.x[0] - p.px[0]) / w.h(), 0.3, 1e-4);
  EXPECT_NEAR((p.y[0] - p.py[0]) / w.h(), -0.2, 1e-4);
  EXPECT_NEAR(w.h(), 2.0 * h8, 1e-9);
}

// The grid with either solver (Jacobi's output went into 8 bytes a particle of its own,
// 64.8-67.8 in all on the settled lattice).
TEST(World, memory_stays_under_64_bytes_a_particle) {
  scenes::ParticleSceneDef sd;
  sd.scene = scenes::ParticleScene::lattice;
  sd.n = 100000;
  WorldDef jacobi = default_world_def();
  jacobi.solver = SolverMode::jacobi;
  jacobi.iterations = 3;
  for (const WorldDef& d : {default_world_def(), jacobi}) {
    auto st = scenes::make_particle_scene(sd, d);
    ASSERT_TRUE(st.ok());
    ThreadPool pool(2);
    for (int f = 0; f < 3; ++f) ASSERT_TRUE(st->world.step(pool).ok());
    EXPECT_LE(st->world.bytes_per_particle(), 64.0) << solver_mode_name(d.solver);
  }
}

TEST(World, lattice_that_does_not_fit_is_an_error) {
  scenes::ParticleSceneDef sd;
  sd.scene = scenes::ParticleScene::lattice;
  sd.n = 200000;
  auto st = scenes::make_particle_scene(sd, default_world_def());
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("do not fit"), std::string::npos);
}

// A count no machine's memory holds is refused before anything is allocated (a mistyped
// --n 4000000000 used to grow the uniform scene by 0.5 GB every few seconds until the
// machine ran out); one that fits is not.
TEST(World, particle_count_beyond_the_memory_is_an_error) {
  EXPECT_TRUE(check_particle_count(1000000).ok());
  const Status huge = check_particle_count(std::size_t{1} << 40);
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.error().message.find("GiB of memory"), std::string::npos) << huge.error().message;
  for (auto scene : {scenes::ParticleScene::seed, scenes::ParticleScene::uniform}) {
    scenes::ParticleSceneDef sd;
    sd.scene = scene;
    sd.n = std::size_t{1} << 40;
    auto st = scenes::make_particle_scene(sd, default_world_def());
    ASSERT_FALSE(st.ok());
    EXPECT_NE(st.error().message.find("GiB of memory"), std::string::npos);
  }
}

}  // namespace
}  // namespace spatia::particles
