#!/usr/bin/env bash
# Polyhedral engine throughput against spheres, narrow-phase share, and YADE (issue 5).
#   bench/bench_poly_engine.sh SPHERE_SNAPSHOT DODECA_SNAPSHOT ICOSA_SNAPSHOT [STEPS] [MU]
# Dense snapshots (scripts/poly-acceptance.sh, `simulate isotropic`, or replicated with
# bench/replicate_snapshot.py), Release build in build/. Runs each polyhedral scene STEPS
# steps (default 500; spheres 10 x STEPS) at fixed cell, one thread, friction MU (default
# 0.3), one after another in the same invocation; poly_engine_scene also times the narrow
# phase alone (detect() over the same pairs) and prints its share of the step time.
# Environment:
#   OLD_EXE=path   a second poly_engine_scene (e.g. a build of main): each polyhedral scene
#                  is run old, new, old, new and the CPU-time ratios new/old are printed
#                  (the machine is shared: compare binaries within one run).
#   YADE_STEPS=k   also run the dodecahedron scene in Debian's yade (Polyhedra module,
#                  bench/yade_polyhedra.py) for k steps (default 0: skipped) and print the
#                  ratio of our particle-steps/s to YADE's (CPU time and wall time).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
exe="$root/build/bench/poly_engine_scene"
steps=${4:-500}
mu=${5:-0.3}
date -u
lscpu | grep 'Model name' || true
uptime
# particle-steps/s (CPU) of one run: the "particle-steps/s X (CPU time)" line.
rate() { sed -n 's/^particle-steps\/s \([0-9.e+-]*\) (CPU time)$/\1/p' <<<"$1"; }
ratio() { python3 -c "import sys; print('%.3g' % (float(sys.argv[1]) / float(sys.argv[2])))" "$1" "$2"; }
echo "== spheres: $1 ($((10 * steps)) steps)"
out=$("$exe" run "$1" $((10 * steps)) "$mu"); echo "$out"
sphere_rate=$(rate "$out")
dodeca_rate=
for snap in "$2" "$3"; do
  echo "== $snap ($steps steps)"
  if [[ -n "${OLD_EXE:-}" ]]; then
    r_old=(); r_new=()
    for rep in 1 2; do
      o=$("$OLD_EXE" run "$snap" "$steps" "$mu"); echo "-- old: $o"; r_old+=("$(rate "$o")")
      out=$("$exe" run "$snap" "$steps" "$mu"); echo "-- new: $out"; r_new+=("$(rate "$out")")
    done
    echo "new/old particle-steps/s (CPU): $(ratio "${r_new[0]}" "${r_old[0]}"), $(ratio "${r_new[1]}" "${r_old[1]}")"
  else
    out=$("$exe" run "$snap" "$steps" "$mu"); echo "$out"
  fi
  r=$(rate "$out")
  [[ -z "$dodeca_rate" ]] && dodeca_rate=$r
  echo "sphere / polyhedron cost per particle-step: $(ratio "$sphere_rate" "$r")"
done
if [[ "${YADE_STEPS:-0}" -gt 0 ]]; then
  echo "== yade on $2 ($YADE_STEPS steps)"
  shape=$(sed -n 's/^# shape: //p' "$2" | head -1)
  y=$(yade -x -n -j1 "$root/bench/yade_polyhedra.py" "$2" "$root/data/shapes/$shape.txt" "$YADE_STEPS" 2>/dev/null |
      grep '^yade polyhedra')
  echo "$y"
  y_cpu=$(sed -n 's/.*particle-steps\/s (CPU) \([0-9.e+-]*\).*/\1/p' <<<"$y")
  echo "polyelastic / yade particle-steps/s (CPU time): $(ratio "$dodeca_rate" "$y_cpu")"
fi
