// spatia/iso/volume.hpp — a scalar volume as the isosurface code sees it, and the NIfTI
// loader (NIfTI-1 and -2; .nii, .nii.gz, .hdr/.img; any integer or float datatype, either
// byte order; scl_slope/scl_inter applied; one volume of a 4D/5D file).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "spatia/core/error.hpp"
#include "spatia/core/mesh.hpp"  // PodVector

namespace spatia::iso {

struct Volume {
  int nx = 0, ny = 0, nz = 0;  // voxels along i, j, k
  /// Values in the file's units (scl_slope/scl_inter applied), i fastest, then j, then k.
  /// NaN voxels are kept (the surface treats them as outside).
  PodVector<float> data;
  /// Voxel size in mm (pixdim 1..3).
  std::array<double, 3> spacing{1.0, 1.0, 1.0};
  /// Row-major 4x4 from voxel (i, j, k, 1) to scanner millimetres.
  std::array<double, 16> affine{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  /// Where the affine came from: "sform", "qform" or "pixdim" (neither code set).
  std::string affine_source = "pixdim";
  std::string datatype = "FLOAT32";
  int nifti_version = 1;
  int volumes = 1;        // volumes in the file (product of dims 4..7)
  int volume_index = 0;   // the one loaded
  float min_value = 0.0f; // over the finite voxels
  float max_value = 0.0f;
  std::size_t nan_count = 0;

  std::size_t voxels() const {
    return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) * static_cast<std::size_t>(nz);
  }
  float at(int i, int j, int k) const {
    return data[(static_cast<std::size_t>(k) * static_cast<std::size_t>(ny) + static_cast<std::size_t>(j)) *
                    static_cast<std::size_t>(nx) +
                static_cast<std::size_t>(i)];
  }
  /// Recomputes min/max/nan_count from data.
  void update_range();
};

struct LoadOptions {
  int volume = 0;  // which volume of a 4D/5D file
  /// Refuse volumes whose voxels (as float) would take more than this many bytes.
  std::size_t max_bytes = std::size_t{16} << 30;
  /// Progress in [0, 1] while reading (called from the loading thread).
  std::function<void(double)> progress;
};

/// Loads a NIfTI file. The header is checked before any allocation: dimensions, datatype,
/// the voxel count against max_bytes, and (uncompressed files) against the file's size.
/// Errors name the file and the problem (invalid_input for bad files).
Result<Volume> load_nifti(const std::string& path, const LoadOptions& options = {});

}  // namespace spatia::iso
