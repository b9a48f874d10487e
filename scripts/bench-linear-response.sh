#!/usr/bin/env bash
# bench-linear-response.sh [OUTDIR]: makes jammed LAMMPS packings of N = 1000 and
# 8000 spheres (p = 1e-4, seed 1; kept in OUTDIR, default /tmp/polyelastic-bench)
# unless present, builds Release and times the static linear response
# (bench/bench_linear_response.cpp). Figures go to bench/RESULTS.md by hand.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-/tmp/polyelastic-bench}
mkdir -p "$out"
for n in 1000 8000; do
  [ -s "$out/N$n.dump" ] || "$root/scripts/make-lammps-packing.sh" "$n" 1 1e-4 "$out/N$n.dump"
done
"$root/scripts/build.sh" build Release -DPOLYELASTIC_BUILD_TESTS=OFF -DPOLYELASTIC_BUILD_BENCH=ON
POLYELASTIC_BENCH_PACKINGS="$out/N1000.dump,$out/N8000.dump" \
  "$root/build/bench/bench_linear_response" --benchmark_min_time=1
