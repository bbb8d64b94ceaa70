#!/usr/bin/env bash
# The GPU particle results under bench/results/h100/: build, tests, compute-sanitizer and
# benchmarks on the device machine (one H100; CMake, ninja and nvcc but no Debian -dev
# packages, so the header-only libraries come from .device-deps/, made by
# ../shared/tools/device-deps and carried with the call).
#   bench/run_gpu.sh OUT [build] [test] [sanitize] [bench-quick] [ab] [pairs] [ncu] [maxn] [curve] [sweeps] [bench]
# (bench = maxn + curve + sweeps; each takes minutes: one phase a device call.)
# Each phase logs to OUT/<phase>.log; results (CSV, tables) go to OUT too.
set -uo pipefail
out=${1:?usage: bench/run_gpu.sh OUT [phases...]}
shift
phases=${*:-build test sanitize bench}
mkdir -p "$out"
deps=$PWD/.device-deps
b=${SPATIA_BUILD:-build-gpu}
spatia=$b/bin/spatia
has() { [[ " $phases " == *" $1 "* ]]; }
# x,y,r: n circles of r 0.001 in the unit square, one of r 0.3 and one of r 0.05.
mixed_radii_csv() {
  awk -v n="$1" 'BEGIN { srand(7); print "x,y,r"; for (i = 0; i < n; ++i) printf "%.9f,%.9f,0.001\n", rand(), rand();
                         print "0.5,0.5,0.3"; print "0.02,0.97,0.05" }'
}

if has build; then
  {
    date -u +%FT%TZ
    nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,clocks.max.mem,driver_version --format=csv
    nvcc --version | tail -1
    nproc
    grep PRETTY_NAME /etc/os-release; ldd --version | head -1
  } > "$out/machine.txt" 2>&1
  cmake -S . -B $b -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_CUDA_ARCHITECTURES=90 \
    -DSPATIA_CUDA=ON -DSPATIA_BUILD_BENCH=OFF -DSPATIA_BUILD_VIEWER=OFF -DSPATIA_BUILD_ISO=OFF -DSPATIA_GTEST_SOURCE_DIR="$deps/googletest" \
    -DCMAKE_INCLUDE_PATH="$deps/include" > "$out/build.log" 2>&1 &&
    cmake --build $b -j"$(nproc)" >> "$out/build.log" 2>&1 || { tail -40 "$out/build.log"; exit 1; }
  echo "build ok"
fi

if has test; then
  ctest --test-dir $b --output-on-failure -j8 > "$out/test.log" 2>&1
  echo "ctest rc=$?"; tail -4 "$out/test.log"
  $b/bin/test_particles_gpu > "$out/test_gpu.log" 2>&1
  echo "test_particles_gpu rc=$?"; grep -E "info|OK|FAILED|PASSED" "$out/test_gpu.log" | head -20
fi

if has sanitize; then
  # Small scenes through every GPU kernel: memcheck (bad accesses, leaks) and racecheck
  # (shared-memory races), plus initcheck (reads of memory nothing wrote).
  : > "$out/sanitize.log"
  for tool in memcheck racecheck initcheck; do
    for be in grid-gpu grid-gpu-slots naive-gpu; do
      timeout 120 compute-sanitizer --tool $tool --error-exitcode 99 \
        $spatia particles run --scene seed --n 3000 --frames 10 --backend $be --quiet >> "$out/sanitize.log" 2>&1
      echo "$tool $be rc=$?" | tee -a "$out/sanitize.log"
    done
    $spatia particles run --scene uniform --n 2000 --frames 0 --backend grid -o "$out/u.csv" --quiet
    mixed_radii_csv 2000 > "$out/m.csv"  # three size classes for the grid query
    for in in u m; do
      for be in grid-gpu naive-gpu; do
        timeout 120 compute-sanitizer --tool $tool --error-exitcode 99 $spatia particles pairs \
          --input "$out/$in.csv" --backend $be --output /dev/null >> "$out/sanitize.log" 2>&1
        echo "$tool pairs $in $be rc=$?" | tee -a "$out/sanitize.log"
      done
    done
  done
  rm -f "$out/u.csv" "$out/m.csv"
fi

bench() {  # name, then bench flags
  local name=$1
  shift
  $spatia particles bench --quiet --csv "$out/$name.csv" --plot '' "$@" > "$out/$name.txt" 2>&1
  echo "== $name rc=$?"; cat "$out/$name.txt"
}

if has bench-quick; then
  bench quick --scene seed --backend grid-gpu,grid-gpu-slots --n 100000,1000000,10000000 \
    --scale-world --sweep n --warmup 60 --frames 20 --kernels
  # grid-gpu's reference order (CUB radix sort) for comparison with the counting sort.
  bench quick_radix --scene seed --backend grid-gpu --n 100000,1000000,10000000 \
    --scale-world --sweep n --warmup 60 --frames 20 --kernels --reference-kernels
fi

if has ab; then
  # The default kernels against their simple references, same machine, same run: naive-gpu's
  # warp kernel against one thread a particle; grid-gpu's counting sort and two-phase
  # passes against CUB's radix sort and one-phase passes.
  for ref in "" --reference-kernels; do
    bench ab_naive${ref:+_ref} --scene seed --backend naive-gpu \
      --n 2000,4000,8000,16000,32000,64000 --sweep n --warmup 10 --frames 10 $ref
    bench ab_grid${ref:+_ref} --scene seed --backend grid-gpu --n 1000000,10000000 \
      --scale-world --sweep n --warmup 60 --frames 20 --kernels $ref
  done
fi

if has pairs; then
  # The grid pair query where radii differ widely (size classes): one circle of r 0.3 and
  # one of r 0.05 among 200,000 of r 0.001; every backend must give the same pairs.
  mixed_radii_csv 200000 > "$out/big.csv"
  for be in grid grid-gpu naive-gpu; do
    { TIMEFORMAT="$be: %R s"; time $spatia particles pairs --input "$out/big.csv" --backend $be \
      --threads "$(nproc)" --output "$out/pairs_$be.csv"; } 2>&1 | tee -a "$out/pairs_mixed.txt"
  done
  wc -l "$out"/pairs_*.csv | tee -a "$out/pairs_mixed.txt"
  for be in grid-gpu naive-gpu; do
    cmp "$out/pairs_grid.csv" "$out/pairs_$be.csv" && echo "$be = grid" | tee -a "$out/pairs_mixed.txt"
  done
  rm -f "$out/big.csv" "$out"/pairs_*.csv
fi

if has ncu; then
  # Nsight Compute counters of grid-gpu's kernels, a 10M lattice (a dense pile without a
  # pour, so that --launch-skip lands ~25 frames in): instructions issued against the
  # issue rate, DRAM and L2 bytes, occupancy; what bounds the passes.
  m=gpu__time_duration.sum,smsp__inst_executed.sum,smsp__thread_inst_executed.sum
  m=$m,smsp__issue_active.avg.pct_of_peak_sustained_active,sm__warps_active.avg.pct_of_peak_sustained_active
  m=$m,dram__bytes_read.sum,dram__bytes_write.sum,lts__t_bytes.sum,sm__cycles_elapsed.avg
  ncu --metrics "$m" --launch-skip 1500 --launch-count 14 $spatia particles bench --quiet --plot '' \
    --csv '' --scene lattice --backend grid-gpu --n 10000000 --scale-world --sweep n --warmup 40 \
    --frames 3 > "$out/ncu.txt" 2>&1
  echo "ncu rc=$?"; grep -E "k_|duration|inst_executed|issue_active|warps_active|bytes" "$out/ncu.txt" | head -80
fi

if has maxn || has bench; then
  # The headline: the largest N at 60 FPS with 8 substeps.
  bench maxn_gpu --scene seed --backend grid-gpu,grid-gpu-slots,naive-gpu --sweep maxn
  bench maxn_cpu --scene seed --backend grid,naive --threads "$(nproc)" --sweep maxn
fi

if has curve || has bench; then
  t=$(nproc)
  # CPU vs GPU time per frame vs N (world scaled with N at the study's density). The CPU's
  # largest worlds are poured on the GPU (--fill-on-gpu): the pour alone is over a thousand
  # frames there; the timed frames run on the CPU.
  bench n_gpu --scene seed --backend grid-gpu,grid-gpu-slots,naive-gpu --threads "$t" \
    --n 10000,100000,1000000,4000000,10000000,16000000 --scale-world --sweep n --kernels
  bench n_cpu --scene seed --backend grid,naive --threads 1,"$t" --n 10000,100000,1000000 \
    --scale-world --sweep n --naive-max-n 30000
  bench n_cpu_big --scene seed --backend grid --threads "$t" --n 4000000,16000000 \
    --scale-world --sweep n --warmup 10 --frames 3 --fill-on-gpu
fi

if has sweeps || has bench; then
  # Block size and cell/particle size ratio at 1M particles.
  bench block --scene seed --backend grid-gpu,grid-gpu-slots --n 1000000 --scale-world --sweep block
  bench ratio --scene seed --backend grid-gpu,grid-gpu-slots --n 1000000 --scale-world --sweep ratio
fi
