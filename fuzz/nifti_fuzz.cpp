// libFuzzer target for the NIfTI loader: any bytes (as a .nii, or gzipped as a .nii.gz when
// the first byte is odd) must give a consistent volume or an error naming the file, never a
// crash, a hang or an allocation beyond the limit.
#include <unistd.h>
#include <zlib.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "spatia/iso/volume.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const bool gz = data[0] & 1;
  const std::string path = "/tmp/spatia_fuzz_" + std::to_string(::getpid()) + (gz ? ".nii.gz" : ".nii");
  if (gz) {
    gzFile f = gzopen(path.c_str(), "wb1");
    if (!f) return 0;
    gzwrite(f, data + 1, static_cast<unsigned>(size - 1));
    gzclose(f);
  } else {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(data + 1, 1, size - 1, f);
    std::fclose(f);
  }
  spatia::iso::LoadOptions opt;
  opt.max_bytes = std::size_t{64} << 20;
  auto v = spatia::iso::load_nifti(path, opt);
  std::remove(path.c_str());
  if (v.ok()) {
    if (v->nx < 1 || v->ny < 1 || v->nz < 1 || v->data.size() != v->voxels()) std::abort();
    if (v->data.size() * sizeof(float) > opt.max_bytes) std::abort();
  } else if (v.error().message.find(path) == std::string::npos) {
    std::abort();  // every message names the file
  }
  return 0;
}
