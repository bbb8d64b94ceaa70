// ab_substep — times the grid backend's fast paths against their references on one state,
// substep by substep in alternation, for machines whose speed drifts from minute to minute
// (where timing one build and then the other measures the drift). Both worlds start from
// the same scene after its settling frames (emitters included) and stay bitwise equal
// (checked at the end), so every pair of substeps does the same work.
//   kernels  the default world against --reference-kernels (the scalar passes, and a full
//            sort of the cell order every substep)
//   order    the default world against one that is handed its particles again before every
//            substep (particles_mut), so that it sorts them afresh each time: the kept cell
//            order against a full sort, both with the vector passes
//   threads  the default world on one thread against the same world on `threads` threads
//            (the ratio the issue asks of two threads, on one state; the grid gives the
//            same bits on any thread count, so the worlds stay equal)
//
//   ab_substep [n=100000] [settle_frames=60] [pairs=200] [threads=1] [scene=lattice]
//              [kernels|order|threads]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "spatia/particles/world.hpp"
#include "spatia_scenes/particles.hpp"

namespace {

using namespace spatia;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  auto arg = [&](int i, long fallback) { return argc > i ? std::atol(argv[i]) : fallback; };
  const long n = arg(1, 100000), settle = arg(2, 60), pairs = arg(3, 200), threads = arg(4, 1);
  const std::string scene_name = argc > 5 ? argv[5] : "lattice";
  const std::string mode = argc > 6 ? argv[6] : "kernels";
  if (n <= 0 || settle < 0 || pairs <= 0 || threads <= 0 ||
      (mode != "kernels" && mode != "order" && mode != "threads")) {
    std::fprintf(stderr,
                 "usage: ab_substep [n>0] [settle_frames>=0] [pairs>0] [threads>0] [scene] "
                 "[kernels|order|threads]\n");
    return 2;
  }
  const bool order = mode == "order";
  const bool by_threads = mode == "threads";
  scenes::ParticleSceneDef sd;
  auto scene = scenes::parse_particle_scene(scene_name);
  if (!scene.ok()) {
    std::fprintf(stderr, "ab_substep: %s\n", scene.error().message.c_str());
    return 2;
  }
  sd.scene = scene.value();
  sd.n = static_cast<std::size_t>(n);
  ThreadPool pool(static_cast<int>(threads));
  ThreadPool one(1);  // threads mode: the first world's pool
  auto make = [&](bool reference) {
    particles::WorldDef d = particles::default_world_def();
    d.reference_kernels = reference;
    auto st = scenes::make_particle_scene(sd, d);
    if (!st.ok()) {
      std::fprintf(stderr, "ab_substep: %s\n", st.error().message.c_str());
      std::exit(2);
    }
    for (long f = 0; f < settle; ++f) (void)st->step(pool);  // emitters pour (seed)
    return std::move(st).value();
  };
  auto fast = make(false);
  auto ref = make(!order && !by_threads);
  std::vector<double> t_fast, t_ref;
  using clock = std::chrono::steady_clock;
  for (long k = 0; k < pairs; ++k) {
    for (int which = 0; which < 2; ++which) {
      const bool first_fast = (k % 2 == 0) == (which == 0);  // alternate who goes first
      auto& w = first_fast ? fast.world : ref.world;
      const auto t0 = clock::now();
      if (order && !first_fast) (void)w.particles_mut();  // timed: a full sort's share
      (void)w.substep(by_threads && first_fast ? one : pool);
      const double ms = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
      (first_fast ? t_fast : t_ref).push_back(ms);
    }
  }
  const auto& a = fast.world.particles();
  const auto& b = ref.world.particles();
  const bool same = std::memcmp(a.x.data(), b.x.data(), a.x.size() * sizeof(float)) == 0 &&
                    std::memcmp(a.y.data(), b.y.data(), a.y.size() * sizeof(float)) == 0;
  std::printf("scene %s, n %ld, %ld settling frames, %ld substep pairs, %ld threads, %s\n",
              scene_name.c_str(), n, settle, pairs, threads, mode.c_str());
  const char* first = order ? "kept order:" : by_threads ? "1 thread:  " : "vector:    ";
  const char* second = order ? "full sort: " : by_threads ? "threads:   " : "reference: ";
  const double min_a = *std::min_element(t_fast.begin(), t_fast.end());
  const double min_b = *std::min_element(t_ref.begin(), t_ref.end());
  std::printf("%s min %.3f  median %.3f ms a substep\n", first, min_a, median(t_fast));
  std::printf("%s min %.3f  median %.3f ms a substep\n", second, min_b, median(t_ref));
  std::printf("ratio first/second: min %.2f  median %.2f\n", min_a / min_b,
              median(t_fast) / median(t_ref));
  std::printf("states bitwise equal: %s\n", same ? "yes" : "NO");
  return same ? 0 : 1;
}
