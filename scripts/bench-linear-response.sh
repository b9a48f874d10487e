#!/usr/bin/env bash
# bench-linear-response.sh [OUTDIR]: makes a jammed LAMMPS packing of N = 1000
# spheres (p = 1e-4, seed 1) and its 2x2x2 replica (N = 8000, a static periodic
# packing too; a fresh LAMMPS N = 8000 run takes far longer on a loaded 2-core
# VM), kept in OUTDIR (default /tmp/polyelastic-bench) unless present, builds
# Release and times the static linear response (bench/bench_linear_response.cpp).
# Figures go to bench/RESULTS.md by hand.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-/tmp/polyelastic-bench}
mkdir -p "$out"
[ -s "$out/N1000.dump" ] || "$root/scripts/make-lammps-packing.sh" 1000 1 1e-4 "$out/N1000.dump"
if [ ! -s "$out/N8000.dump" ]; then
  # Replicate the (orthogonal) dump 2x2x2: ids renumbered, positions shifted by the box lengths.
  awk 'NR == 4 { n = $1; print 8 * n; next }
       NR >= 6 && NR <= 8 { lo[NR] = $1; len[NR] = $2 - $1; printf "%.15g %.15g\n", $1, $1 + 2 * len[NR]; next }
       NR <= 9 { print; next }
       NR <= 9 + n { line[NR - 9] = $0 }
       END { id = 0
         for (a = 0; a < 2; ++a) for (b = 0; b < 2; ++b) for (c = 0; c < 2; ++c)
           for (k = 1; k <= n; ++k) { split(line[k], f, " ")
             printf "%d %s %.15g %.15g %.15g %s\n", ++id, f[2], f[3] + a * len[6], f[4] + b * len[7], f[5] + c * len[8], f[6] } }' \
    "$out/N1000.dump" > "$out/N8000.dump"
fi
"$root/scripts/build.sh" build Release -DPOLYELASTIC_BUILD_TESTS=OFF -DPOLYELASTIC_BUILD_BENCH=ON
POLYELASTIC_BENCH_PACKINGS="$out/N1000.dump,$out/N8000.dump" \
  "$root/build/bench/bench_linear_response" --benchmark_min_time=0.1
