#!/usr/bin/env bash
# Cost of merging near-coincident contact points (Scene::merge_length, the polyhedral
# default since 2026-12-24) against one spring per point, on the same dense state.
#   bench/bench_merge_cost.sh SNAPSHOT... [-- STEPS MU]
# For each polyhedral snapshot (written with `merge L`), runs poly_engine_scene on it and
# on a copy whose shape line has the merge removed, alternately twice (merged, plain,
# merged, plain: the machine is shared, so the ratios within one run are what counts),
# STEPS steps (default 500) at fixed cell, friction MU (default 0.3), one thread, and prints
# the CPU-time ratio of particle-steps/s plain/merged. Release build in build/.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
exe="$root/build/bench/poly_engine_scene"
snaps=(); steps=500; mu=0.3
while [[ $# -gt 0 && "$1" != "--" ]]; do snaps+=("$1"); shift; done
if [[ "${1:-}" == "--" ]]; then steps=${2:-500}; mu=${3:-0.3}; fi
date -u
lscpu | grep 'Model name' || true
uptime
rate() { sed -n 's/^particle-steps\/s \([0-9.e+-]*\) (CPU time)$/\1/p' <<<"$1"; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for snap in "${snaps[@]}"; do
  grep -q '^shape polyhedron .* merge ' "$snap" || { echo "$snap: no 'merge L' on its shape line" >&2; exit 2; }
  plain="$tmp/plain-$(basename "$(dirname "$snap")").txt"
  sed -E 's/^(shape polyhedron .*) merge [^ ]+$/\1/' "$snap" > "$plain"
  echo "== $snap ($steps steps, mu $mu): $(grep -m1 '^shape' "$snap")"
  ratios=()
  for rep in 1 2; do
    m=$("$exe" run "$snap" "$steps" "$mu"); echo "-- merged: $(rate "$m") particle-steps/s"
    p=$("$exe" run "$plain" "$steps" "$mu"); echo "-- plain:  $(rate "$p") particle-steps/s"
    ratios+=("$(python3 -c "import sys; print('%.3f' % (float(sys.argv[1]) / float(sys.argv[2])))" "$(rate "$p")" "$(rate "$m")")")
  done
  echo "plain/merged particle-steps/s (CPU): ${ratios[*]}"
done
