// spatia/iso/marching_cubes.hpp — isosurface extraction: an indexed, consistently wound,
// watertight (wherever the surface is closed) triangle mesh with shared vertices and normals
// from the volume gradient. A voxel is inside when its value is >= the level (NaN: outside).
#pragma once

#include <functional>

#include "spatia/core/error.hpp"
#include "spatia/core/mesh.hpp"
#include "spatia/core/thread_pool.hpp"
#include "spatia/iso/volume.hpp"

namespace spatia::iso {

struct ExtractOptions {
  /// Threshold in the volume's units (see level_from_normalized for the study's 0..255).
  float level = 0.0f;
  /// Vertices where the linear interpolation of the two voxel values crosses the level
  /// (true), or at edge midpoints (false, the study's other mode).
  bool interpolate = true;
  /// Vertex coordinates in voxel indices (true) or scanner millimetres through the
  /// volume's affine (false).
  bool voxel_coords = false;
  /// Close the surface where it meets the volume's border (as if one more voxel of the
  /// volume's minimum surrounded it): a cap less than a voxel outside, so that a region
  /// cut by the field of view still gives a closed, printable mesh. Costs a padded copy of
  /// the volume; the rest of the surface is unchanged.
  bool close_borders = false;
  /// Progress in [0, 1], called on the calling thread.
  std::function<void(double)> progress;
};

/// The study's normalised threshold: values scaled to 0..255 by the volume's maximum.
/// Fails when the maximum is not positive (nothing to scale by).
Result<float> level_from_normalized(const Volume& v, double level255);

/// Extracts the isosurface. Fails (invalid_input) when the level lies outside the volume's
/// value range, where the mesh would be empty. The result does not depend on pool's size.
Result<Mesh> extract_isosurface(const Volume& v, const ExtractOptions& opt, ThreadPool& pool);
/// The same into `out`, reusing its memory: repeated extractions (a threshold slider) then
/// allocate nothing once the mesh has been as large before. On failure `out` is emptied.
Status extract_isosurface(const Volume& v, const ExtractOptions& opt, ThreadPool& pool, Mesh& out);

namespace detail {
/// Loops of the case table that found no triangulation free of in-face diagonals (and
/// fell back to a fan): 0 is the claim the tests check.
int case_table_fallbacks();
/// Triangles of one of the 256 corner configurations (bit c set: corner c inside).
std::size_t case_triangle_count(int config);
/// The plain scalar extraction (every cube, every edge tested from the floats) that the
/// bit-plane fast path must reproduce exactly; for tests.
Result<Mesh> extract_isosurface_reference(const Volume& v, const ExtractOptions& opt, ThreadPool& pool);
}  // namespace detail

}  // namespace spatia::iso
