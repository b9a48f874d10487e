#!/usr/bin/env bash
# Acceptance runs of issue 5 (not in CI): frictionless isotropic compaction of
# polyhedra to p/E* = 1e-4 at two rounding radii, one run at a time.
#   scripts/poly-acceptance.sh [N] [OUTROOT] [SHAPES] [ROUNDINGS] [MAXSTEPS]
# defaults: N = 1000, OUTROOT = poly-acceptance, SHAPES = "dodecahedron icosahedron",
# ROUNDINGS = "0.02 0.05", MAXSTEPS = 400000. Needs a Release build in build/
# (scripts/build.sh build Release). Protocol: the sphere protocol of
# `simulate isotropic` with a gas at Phi = 0.2 (bounding spheres at most 0.35),
# slow rate 1e-4 per tau (also the servo's bound) and drag 0.05 per tau
# (polyhedra cost ~50x a sphere step: the sphere defaults 3e-5 and 0.01 would
# need ~4e5 steps).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
n=${1:-1000}
out=${2:-poly-acceptance}
shapes=${3:-"dodecahedron icosahedron"}
roundings=${4:-"0.02 0.05"}
maxsteps=${5:-400000}
exe="$root/build/apps/polyelastic"
mkdir -p "$out"
for shape in $shapes; do
  for rs in $roundings; do
    dir="$out/${shape}_N${n}_rs${rs}"
    echo "== $shape N=$n r_s=$rs -> $dir ($(date -u))"
    "$exe" simulate isotropic --shape "$shape" --rounding "$rs" --particles "$n" --seed 1 \
      --pressure 1e-4 --slow-rate 1e-4 --drag 0.05 --max-steps "$maxsteps" \
      --out "$dir" --json > "$dir.txt" 2>&1 || true
    cat "$dir.txt"
  done
done
