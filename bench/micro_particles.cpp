// Micro benchmarks (Google Benchmark) of the pieces of one substep. The study's figures
// come from `spatia particles bench`; these are for looking at one piece at a time.
#include <benchmark/benchmark.h>

#include "spatia/particles/pairs.hpp"
#include "spatia/particles/world.hpp"
#include "spatia_scenes/particles.hpp"

namespace {

using namespace spatia;

void BM_GridSubstepLattice(benchmark::State& state) {
  scenes::ParticleSceneDef sd;
  sd.scene = scenes::ParticleScene::lattice;
  sd.n = static_cast<std::size_t>(state.range(0));
  particles::WorldDef d = particles::default_world_def();
  d.solver = state.range(2) ? particles::SolverMode::jacobi : particles::SolverMode::gauss_seidel;
  d.reference_kernels = state.range(3) != 0;  // the scalar passes instead of the vector ones
  auto st = scenes::make_particle_scene(sd, d);
  ThreadPool pool(static_cast<int>(state.range(1)));
  for (int f = 0; f < 60; ++f) (void)st->world.step(pool);
  for (auto _ : state) (void)st->world.substep(pool);
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
// Args: particles, threads, Jacobi, reference kernels. For A/B runs on a noisy machine:
// --benchmark_repetitions=10 --benchmark_enable_random_interleaving=true.
BENCHMARK(BM_GridSubstepLattice)
    ->ArgNames({"n", "threads", "jacobi", "reference"})
    ->Args({100000, 1, 0, 0})
    ->Args({100000, 1, 0, 1})
    ->Args({100000, 2, 0, 0})
    ->Args({100000, 2, 0, 1})
    ->Args({100000, 1, 1, 0})
    ->Unit(benchmark::kMillisecond);

void BM_PairsGrid(benchmark::State& state) {
  scenes::Rng rng(1);
  particles::Circles c;
  for (int i = 0; i < state.range(0); ++i) {
    c.x.push_back(rng.uniform(-1, 1));
    c.y.push_back(rng.uniform(-1, 1));
    c.r.push_back(0.003);
  }
  ThreadPool pool(1);
  for (auto _ : state) benchmark::DoNotOptimize(particles::find_pairs(c, particles::Backend::grid, pool));
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_PairsGrid)->Arg(100000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
