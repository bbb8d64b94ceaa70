#!/usr/bin/env bash
# The viewer's drawing figure on the device machine (a GPU with no display): bench_draw,
# built here (Debian 12) and carried in .drawbench/ with the libraries it links that the
# device lacks (fmt, epoxy, stb) and glvnd's EGL/GL loaders as Debian packages.
#   bench/run_draw.sh OUT
set -uo pipefail
out=${1:?usage: bench/run_draw.sh OUT}
d=.drawbench
for f in $d/deb/*.deb; do dpkg -x "$f" /; done
ldconfig
export LD_LIBRARY_PATH=$PWD/$d/lib
if ! $d/bench_draw --n 1000 --frames 2 > /dev/null 2>&1; then
  export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
fi
{
  $d/bench_draw --n 100000,1000000,4000000 --frames 120 --csv "$out/draw.csv" --png "$out/draw.png"
  echo "rc=$?"
  # The viewer's whole frame at 1M: the physics on the GPU, read back, packed, drawn.
  $d/bench_draw --n 1000000 --frames 60 --step --backend grid-gpu --csv "$out/draw_step.csv"
  echo "rc=$?"
} 2>&1 | tee "$out/draw.txt"
