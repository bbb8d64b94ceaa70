// bench_iso — the iso figures of issue 5 on one file: load time against nifticlib's own
// nifti_image_read, extraction time (fresh and into a reused mesh) for 1..T threads, and
// peak memory against volume + 2x mesh. Prints a table and one CSV line per measurement.
//   bench_iso FILE LEVEL255 [THREADS...]
//   bench_iso --memory FILE LEVEL255    (one load and one extraction: peak memory only)
#include <nifti2_io.h>
#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "spatia/core/timer.hpp"
#include "spatia/iso/marching_cubes.hpp"

using namespace spatia;

namespace {
double peak_rss_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s [--memory] FILE LEVEL255 [THREADS...]\n", argv[0]);
    return 2;
  }
  if (std::string(argv[1]) == "--memory" && argc >= 4) {
    const double base = peak_rss_mb();
    auto v = iso::load_nifti(argv[2]);
    if (!v) return 2;
    ThreadPool pool(hardware_threads());
    iso::ExtractOptions o;
    o.level = *iso::level_from_normalized(*v, std::atof(argv[3]));
    auto m = iso::extract_isosurface(*v, o, pool);
    if (!m) return 2;
    const double vol = static_cast<double>(v->data.capacity()) * 4.0 / 1048576.0;
    const double mesh = static_cast<double>(m->heap_bytes()) / 1048576.0;
    const double peak = peak_rss_mb() - base;
    std::printf("memory: peak RSS above the process baseline %.1f MB; volume %.1f MB + 2 x mesh %.1f MB = %.1f MB (%s)\n",
                peak, vol, mesh, vol + 2 * mesh, peak <= vol + 2 * mesh ? "within" : "OVER");
    std::printf("csv,peak_rss_mb,%d,%.1f\ncsv,volume_plus_2_mesh_mb,%d,%.1f\n", hardware_threads(), peak,
                hardware_threads(), vol + 2 * mesh);
    return 0;
  }
  const std::string file = argv[1];
  const double level255 = std::atof(argv[2]);
  std::vector<int> threads;
  for (int i = 3; i < argc; ++i) threads.push_back(std::atoi(argv[i]));
  if (threads.empty()) threads = {1, hardware_threads()};
  const double rss0 = peak_rss_mb();
  std::vector<double> ours, theirs;
  iso::Volume v;
  double rss_volume = 0.0;
  // Alternating, so that neither reader gets the warmer caches or the reused heap.
  for (int rep = 0; rep < 7; ++rep) {
    Stopwatch sw;
    auto r = iso::load_nifti(file);
    ours.push_back(sw.seconds());
    if (!r) {
      std::fprintf(stderr, "%s\n", r.error().message.c_str());
      return 2;
    }
    if (rep == 0) {
      v = std::move(*r);
      rss_volume = peak_rss_mb();
    }
    sw.reset();
    nifti_image* nim = nifti_image_read(file.c_str(), 1);
    theirs.push_back(sw.seconds());
    nifti_image_free(nim);
  }
  const float level = *iso::level_from_normalized(v, level255);
  std::printf("file %s, %dx%dx%d, level %.4g (%.1f/255)\n", file.c_str(), v.nx, v.ny, v.nz, level, level255);
  std::printf("csv,what,threads,seconds\n");
  std::printf("csv,load_spatia,1,%.4f\ncsv,load_nifti_image_read,1,%.4f\n", median(ours), median(theirs));
  std::size_t mesh_bytes = 0;
  for (int t : threads) {
    ThreadPool pool(t);
    iso::ExtractOptions o;
    o.level = level;
    std::vector<double> fresh, reused;
    Mesh m;
    for (int rep = 0; rep < 7; ++rep) {
      Stopwatch sw;
      auto r = iso::extract_isosurface(v, o, pool);
      fresh.push_back(sw.seconds());
      sw.reset();
      (void)iso::extract_isosurface(v, o, pool, m);
      reused.push_back(sw.seconds());
    }
    mesh_bytes = m.triangles.size() * 12 + m.positions.size() * 24;
    std::printf("csv,extract_fresh,%d,%.4f\ncsv,extract_reused,%d,%.4f\n", t, median(fresh), t, median(reused));
    std::printf("  %d thread(s): extract %.4f s fresh, %.4f s into a reused mesh; %zu triangles\n", t, median(fresh),
                median(reused), m.triangles.size());
  }
  std::printf("  load: spatia %.4f s, nifti_image_read %.4f s (ratio %.2f)\n", median(ours), median(theirs),
              median(ours) / median(theirs));
  const double vol_mb = static_cast<double>(v.voxels()) * 4.0 / 1048576.0;
  std::printf("  memory: peak RSS %.1f MB (process baseline %.1f MB, after loading %.1f MB); volume %.1f MB, "
              "mesh %.1f MB, volume + 2x mesh %.1f MB\n",
              peak_rss_mb(), rss0, rss_volume, vol_mb, static_cast<double>(mesh_bytes) / 1048576.0,
              vol_mb + 2.0 * static_cast<double>(mesh_bytes) / 1048576.0);
  return 0;
}
