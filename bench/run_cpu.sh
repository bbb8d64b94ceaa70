#!/usr/bin/env bash
# Reproduces every CPU particle result under bench/results/<machine>/ (default: this host's
# name). Run from the repository root after building Release (README command 1).
# Takes about 10 minutes on a 2-core machine. Timings are medians of the timed frames.
set -euo pipefail
machine=${1:-$(hostname)}
out=bench/results/$machine
mkdir -p "$out"
spatia=build/bin/spatia
{ echo "# $(date -u +%FT%TZ) $(git rev-parse --short HEAD)"; lscpu | grep -E 'Model name|^CPU\(s\)'; } > "$out/machine.txt"

# 1. The default job: time per frame vs N for naive and grid on 1 and all threads, and the
#    largest N that holds 60 FPS (world scaled with N at the study's density).
$spatia particles bench --quiet --csv "$out/default.csv" --plot "$out/default.png" | tee "$out/default.txt"

# 2. The lattice target: N = 100,000 after 300 settling frames, grid, 1 and 2 threads,
#    with the default 2 passes per substep and with 1 (the study's single pass).
for it in 2 1; do
  $spatia particles bench --quiet --scene lattice --backend grid --threads 1,2 --n 100000 \
    --warmup 300 --frames 30 --max-seconds 10 --sweep n --iterations $it \
    --csv "$out/lattice_100k_it$it.csv" --plot '' | tee "$out/lattice_100k_it$it.txt"
done

# 3. naive at N = 10,000 on 1 thread, 1 and 2 passes.
for it in 2 1; do
  $spatia particles bench --quiet --scene seed --backend naive --threads 1 --n 10000 \
    --frames 10 --max-seconds 10 --sweep n --iterations $it \
    --csv "$out/naive_10k_it$it.csv" --plot '' | tee "$out/naive_10k_it$it.txt"
done

# 4. The study's grid-size and cell/particle size ratio sweeps (seed scene, N = 100,000).
$spatia particles bench --quiet --scene seed --threads 2 --n 100000 --sweep grid,ratio \
  --csv "$out/sweeps.csv" --plot "$out/sweeps.png" | tee "$out/sweeps.txt"
