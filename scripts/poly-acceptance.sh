#!/usr/bin/env bash
# Acceptance runs of issue 5 (not in CI): frictionless isotropic compaction of
# polyhedra to p/E* = 1e-4 at two rounding radii, one run at a time.
#   scripts/poly-acceptance.sh [N] [OUTROOT] [SHAPES] [ROUNDINGS]
# defaults: N = 1000, OUTROOT = poly-acceptance, SHAPES = "dodecahedron icosahedron",
# ROUNDINGS = "0.02 0.05". Needs a Release build in build/ (scripts/build.sh build Release).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
n=${1:-1000}
out=${2:-poly-acceptance}
shapes=${3:-"dodecahedron icosahedron"}
roundings=${4:-"0.02 0.05"}
exe="$root/build/apps/polyelastic"
for shape in $shapes; do
  for rs in $roundings; do
    dir="$out/${shape}_N${n}_rs${rs}"
    echo "== $shape N=$n r_s=$rs -> $dir ($(date -u))"
    "$exe" simulate isotropic --shape "$shape" --rounding "$rs" --particles "$n" --seed 1 \
      --pressure 1e-4 --out "$dir" --json --quiet | tee "$dir.txt" || true
  done
done
