// spatia iso — NIfTI volumes to isosurface meshes.
//   spatia iso info FILE
//   spatia iso FILE --level L [--normalized] [--no-interp] [--volume K] [--voxel-coords] [--close]
//              -o OUT.stl [--format stl|stl-ascii|ply|obj] [--threads T] [--json]
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli.hpp"
#include "spatia/core/progress.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/core/timer.hpp"
#include "spatia/iso/marching_cubes.hpp"
#include "spatia/iso/mesh_io.hpp"
#include "spatia/iso/volume.hpp"

namespace spatia::cli {

namespace {

struct IsoArgs {
  std::string file;
  std::optional<double> level;
  bool normalized = false;
  bool no_interp = false;
  int volume = 0;
  bool voxel_coords = false;
  bool close_borders = false;
  std::string output;
  std::string format;
  int threads = 0;
  bool json = false;
  bool quiet = false;
};

Result<iso::Volume> load(const std::string& file, int volume, bool quiet) {
  Progress progress("load " + std::filesystem::path(file).filename().string(), 1000, !quiet);
  iso::LoadOptions lo;
  lo.volume = volume;
  lo.progress = [&](double f) { progress.set(static_cast<std::size_t>(f * 1000)); };
  auto v = iso::load_nifti(file, lo);
  progress.finish();
  return v;
}

int run_info(const IsoArgs& a) {
  auto v = load(a.file, a.volume, true);
  if (!v) return report(v.error());
  // Histogram of the finite voxels in 16 bins over [min, max].
  constexpr int kBins = 16;
  std::vector<std::size_t> hist(kBins, 0);
  const double lo = v->min_value, hi = v->max_value;
  for (float x : v->data) {
    if (!std::isfinite(x)) continue;
    const int b = hi > lo ? std::min(kBins - 1, static_cast<int>((x - lo) / (hi - lo) * kBins)) : 0;
    ++hist[static_cast<std::size_t>(b)];
  }
  if (a.json) {
    nlohmann::json j{{"file", a.file},
                     {"nifti_version", v->nifti_version},
                     {"dims", {v->nx, v->ny, v->nz}},
                     {"volumes", v->volumes},
                     {"datatype", v->datatype},
                     {"voxel_size_mm", v->spacing},
                     {"affine", v->affine},
                     {"affine_source", v->affine_source},
                     {"min", v->min_value},
                     {"max", v->max_value},
                     {"nan_voxels", v->nan_count},
                     {"histogram", hist}};
    std::printf("%s\n", j.dump().c_str());
    return kExitOk;
  }
  std::printf("file        %s (NIfTI-%d)\n", a.file.c_str(), v->nifti_version);
  std::printf("dimensions  %d x %d x %d voxels, %d volume(s)\n", v->nx, v->ny, v->nz, v->volumes);
  std::printf("datatype    %s\n", v->datatype.c_str());
  std::printf("voxel size  %g x %g x %g mm\n", v->spacing[0], v->spacing[1], v->spacing[2]);
  std::printf("affine      (%s, voxel -> mm)\n", v->affine_source.c_str());
  for (int r = 0; r < 4; ++r) {
    std::printf("  %10.4f %10.4f %10.4f %10.4f\n", v->affine[static_cast<std::size_t>(r * 4)],
                v->affine[static_cast<std::size_t>(r * 4 + 1)], v->affine[static_cast<std::size_t>(r * 4 + 2)],
                v->affine[static_cast<std::size_t>(r * 4 + 3)]);
  }
  std::printf("values      %g .. %g%s\n", v->min_value, v->max_value,
              v->nan_count ? fmt::format(" ({} NaN voxels)", v->nan_count).c_str() : "");
  std::size_t peak = 1;
  for (auto h : hist) peak = std::max(peak, h);
  std::printf("histogram\n");
  for (int b = 0; b < kBins; ++b) {
    const double b0 = lo + (hi - lo) * b / kBins;
    const int bar = static_cast<int>(40.0 * static_cast<double>(hist[static_cast<std::size_t>(b)]) / static_cast<double>(peak));
    std::printf("  %12.4g %10zu %s\n", b0, hist[static_cast<std::size_t>(b)], std::string(static_cast<std::size_t>(bar), '#').c_str());
  }
  return kExitOk;
}

int run_extract(const IsoArgs& a) {
  if (!a.level) return report(invalid_input("--level is required"));
  if (a.output.empty()) return report(invalid_input("-o/--output is required"));
  if (a.threads < 0) return report(invalid_input(fmt::format("--threads: {} must be >= 0", a.threads)));
  iso::MeshFormat format = iso::format_for_path(a.output);
  if (!a.format.empty()) {
    auto f = iso::parse_mesh_format(a.format);
    if (!f) return report(f.error());
    format = *f;
  }
  std::error_code ec;
  if (std::filesystem::exists(a.output, ec) && std::filesystem::equivalent(a.output, a.file, ec)) {
    return report(invalid_input(fmt::format("{}: the output would overwrite the input volume", a.output)));
  }
  Stopwatch sw;
  auto v = load(a.file, a.volume, a.quiet || a.json);
  if (!v) return report(v.error());
  const double load_s = sw.seconds();
  float level = static_cast<float>(*a.level);
  if (a.normalized) {
    auto l = iso::level_from_normalized(*v, *a.level);
    if (!l) return report(Error{l.error().code, a.file + ": " + l.error().message});
    level = *l;
  }
  ThreadPool pool(a.threads > 0 ? a.threads : hardware_threads());
  iso::ExtractOptions eo;
  eo.level = level;
  eo.interpolate = !a.no_interp;
  eo.voxel_coords = a.voxel_coords;
  eo.close_borders = a.close_borders;
  Progress progress("marching cubes", 1000, !(a.quiet || a.json));
  eo.progress = [&](double f) { progress.set(static_cast<std::size_t>(f * 1000)); };
  sw.reset();
  auto mesh = iso::extract_isosurface(*v, eo, pool);
  progress.finish();
  if (!mesh) return report(Error{mesh.error().code, a.file + ": " + mesh.error().message});
  const double extract_s = sw.seconds();
  sw.reset();
  if (Status s = iso::write_mesh(*mesh, a.output, format); !s) return report(s.error());
  const double write_s = sw.seconds();
  const MeshStats st = mesh_stats(*mesh);
  if (a.json) {
    nlohmann::json j{{"file", a.file},
                     {"output", a.output},
                     {"format", iso::mesh_format_name(format)},
                     {"level", level},
                     {"interpolate", !a.no_interp},
                     {"coordinates", a.voxel_coords ? "voxel" : "mm"},
                     {"close_borders", a.close_borders},
                     {"triangles", st.triangles},
                     {"vertices", st.vertices},
                     {"area", st.area},
                     {"volume", st.volume},
                     {"boundary_edges", st.boundary_edges},
                     {"non_manifold_edges", st.non_manifold_edges},
                     {"degenerate_triangles", st.degenerate_triangles},
                     {"euler", st.euler()},
                     {"load_s", load_s},
                     {"extract_s", extract_s},
                     {"write_s", write_s},
                     {"threads", pool.size()}};
    std::printf("%s\n", j.dump().c_str());
  } else if (!a.quiet) {
    std::printf("%s: level %g, %zu triangles, %zu vertices, area %.6g %s², volume %.6g %s³, %zu boundary "
                "and %zu non-manifold edges; load %.3f s, extract %.3f s, write %.3f s\n",
                a.output.c_str(), level, st.triangles, st.vertices, st.area, a.voxel_coords ? "voxel" : "mm",
                st.volume, a.voxel_coords ? "voxel" : "mm", st.boundary_edges, st.non_manifold_edges, load_s,
                extract_s, write_s);
  }
  return kExitOk;
}

}  // namespace

void add_iso_commands(CLI::App& app, std::function<int()>& run) {
  auto a = std::make_shared<IsoArgs>();
  CLI::App* iso = app.add_subcommand("iso", "NIfTI volumes to isosurface meshes (STL, PLY, OBJ)");
  iso->add_option("file", a->file, "NIfTI volume (.nii, .nii.gz, .hdr/.img)");
  iso->add_option("--level,-l", a->level, "Threshold (file units; with --normalized on 0..255)");
  iso->add_flag("--normalized", a->normalized, "The level is on the study's 0..255 scale (by the maximum)");
  iso->add_flag("--no-interp", a->no_interp, "Vertices at edge midpoints instead of interpolated");
  iso->add_option("--volume", a->volume, "Volume of a 4D/5D file (from 0)")->capture_default_str();
  iso->add_flag("--voxel-coords", a->voxel_coords, "Vertices in voxel indices instead of scanner mm");
  iso->add_flag("--close", a->close_borders,
                "Cap the surface where it meets the volume's border (a closed, printable mesh)");
  iso->add_option("--output,-o", a->output, "Mesh file to write");
  iso->add_option("--format", a->format, "stl (binary, default), stl-ascii, ply or obj (default: from -o)");
  iso->add_option("--threads,-t", a->threads, "Threads (0 = all)")->capture_default_str();
  iso->add_flag("--json", a->json, "Print the result as one JSON object");
  iso->add_flag("--quiet", a->quiet, "No progress bar or summary");
  CLI::App* info = iso->add_subcommand("info", "Dimensions, datatype, voxel size, affine, value range, histogram");
  info->add_option("file", a->file, "NIfTI volume")->required();
  info->add_option("--volume", a->volume, "Volume of a 4D/5D file (from 0)");
  info->add_flag("--json", a->json, "Print as one JSON object");
  info->callback([a, &run] { run = [a] { return run_info(*a); }; });
  iso->callback([a, iso, &run] {
    if (iso->got_subcommand("info")) return;
    run = [a] {
      if (a->file.empty()) return report(invalid_input("iso: a NIfTI file is required (or: iso info FILE)"));
      return run_extract(*a);
    };
  });
}

}  // namespace spatia::cli
