// iso_load_cold — one load in a fresh process, ours or nifticlib's (argv[2] = spatia | nifti),
// for the cold-start comparison: bench_iso times repeated loads inside one process, where
// memory freed by one load is reused by the next.
#include <nifti2_io.h>
#include <chrono>
#include <cstdio>
#include <cstring>
#include "spatia/iso/volume.hpp"
int main(int argc, char** argv) {
  if (argc != 3 || (std::strcmp(argv[2], "nifti") != 0 && std::strcmp(argv[2], "spatia") != 0)) {
    std::fprintf(stderr, "usage: %s FILE nifti|spatia\n", argv[0]);
    return 2;
  }
  auto t0 = std::chrono::steady_clock::now();
  if (!std::strcmp(argv[2], "nifti")) { nifti_image* n = nifti_image_read(argv[1], 1); (void)n; }
  else { auto v = spatia::iso::load_nifti(argv[1]); (void)v; }
  std::printf("%s %.4f\n", argv[2], std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}
