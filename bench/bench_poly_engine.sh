#!/usr/bin/env bash
# Polyhedral engine throughput against spheres at the same N (issue 5).
#   bench/bench_poly_engine.sh SPHERE_SNAPSHOT DODECA_SNAPSHOT ICOSA_SNAPSHOT [STEPS] [MU]
# Dense snapshots (e.g. from scripts/poly-acceptance.sh and `simulate isotropic`),
# Release build in build/. Runs each scene STEPS steps (default 2000) at fixed
# cell, one thread, friction MU (default 0.3), one after another in the same
# invocation, then the narrow phase alone on the polyhedral scenes.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
exe="$root/build/bench/poly_engine_scene"
steps=${4:-2000}
mu=${5:-0.3}
date -u
lscpu | grep 'Model name' || true
uptime
for snap in "$1" "$2" "$3"; do
  echo "== $snap"
  "$exe" run "$snap" "$steps" "$mu"
done
