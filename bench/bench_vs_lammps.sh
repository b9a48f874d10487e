#!/usr/bin/env bash
# Peer benchmark: our DEM engine against LAMMPS (pair_style gran/hooke/history)
# on the same dense frictional sphere scene, one core each.
#
#   bench/bench_vs_lammps.sh [BUILD_DIR]      (BUILD_DIR: a Release build with
#                                               POLYELASTIC_BUILD_BENCH=ON; default build/)
#
# Scene: N = 1000 and 8000 monodisperse spheres (d = 1, rho = 1) prepared by
# bench/dem_scene (gas -> frictionless compression to Phi = 0.63), then, in
# both engines from the same positions: mu = 0.3, k_n = 1, k_t = 0.8 k_n,
# restitution 0.5 (LAMMPS gamma_n = 2 beta sqrt(k_n / m_eff), m_eff = m/2),
# gamma_t = gamma_n / 2, dt = 0.1 tau (tau = sqrt(m / k_n)), skin 0.1 d,
# neighbour check every step, slow isotropic compression at 1e-6 per tau.
# Prints particle-steps per second of each and, as the LAST line, `ratio X`:
# ours over LAMMPS's, the smaller of the two system sizes' ratios. Each engine
# runs 3 times, interleaved, and its best rate counts (the machine is shared).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
scene="$build/bench/dem_scene"
lmp=${LMP:-/usr/bin/lmp}
[ -x "$scene" ] || { echo "missing $scene (build with: scripts/build.sh build Release)" >&2; exit 2; }
[ -x "$lmp" ] || { echo "missing LAMMPS at $lmp" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1

tau=$(python3 -c "import math; print(math.sqrt(math.pi/6))")
dt=$(python3 -c "print(0.1*$tau)")
rate=1e-6
er=$(python3 -c "print(-$rate/$tau)")
gn=$(python3 -c "
import math
e=0.5; l=math.log(e); b=-l/math.sqrt(math.pi**2+l*l); meff=math.pi/12
print(2*b*math.sqrt(1.0/meff))")
gt=$(python3 -c "print($gn/2)")

echo "date: $(date -u)"
echo "machine: $(lscpu | grep 'Model name' | sed 's/  */ /g'), $(nproc --all) cores"
echo "lammps: $("$lmp" -h | grep -m1 'Large-scale' | sed 's/.*- \(.*\)/\1/')"
echo "parameters: k_n 1, k_t 0.8, mu 0.3, dt $dt, gamma_n $gn, gamma_t $gt (per m_eff), erate $er"
best() { sort -g | tail -1; }          # largest rate of the repetitions
reps=3
ratios=()
for n in 1000 8000; do
  if [ "$n" = 1000 ]; then steps=20000; else steps=4000; fi
  "$scene" prepare "$n" 7 "$work/s$n.txt" "$work/s$n.data" | sed 's/^/  /'
  ours_all=(); theirs_all=()
  for rep in $(seq $reps); do             # interleaved, so that load from others hits both
    out=$("$scene" run "$work/s$n.txt" "$steps" "$rate" 1 0.3)
    [ "$rep" = 1 ] && echo "  $out" | head -1
    ours_all+=("$(echo "$out" | awk '/^particle-steps/ {print $2}')")
    (cd "$work" && "$lmp" -in "$root/bench/in.granular" -log "l$n.log" -screen none \
        -var data "s$n.data" -var kt 0.8 -var gn "$gn" -var gt "$gt" -var mu 0.3 \
        -var dt "$dt" -var er "$er" -var steps "$steps")
    loop=$(awk '/^Loop time of/ {print $4}' "$work/l$n.log")
    theirs_all+=("$(python3 -c "print('%.4g' % ($n*$steps/$loop))")")
    if [ "$rep" = 1 ]; then
      lastthermo=$(awk '/^Loop time/ {print prev} {prev=$0}' "$work/l$n.log" | sed 's/  */ /g')
      echo "  lammps N=$n steps=$steps: loop $loop s; last thermo (step temp epair emol etotal press vol):$lastthermo"
    fi
  done
  ours=$(printf '%s\n' "${ours_all[@]}" | best)
  theirs=$(printf '%s\n' "${theirs_all[@]}" | best)
  echo "  repetitions: ours ${ours_all[*]}; lammps ${theirs_all[*]}"
  # Our second core (OpenMP) and our frictionless kernel on the same scene.
  omp=$(OMP_NUM_THREADS=2 OMP_WAIT_POLICY=passive "$scene" run "$work/s$n.txt" "$steps" "$rate" 2 0.3 | awk '/^particle-steps/ {print $2}')
  fl=$("$scene" run "$work/s$n.txt" "$steps" "$rate" 1 0.0)
  echo "  ours 2 threads: $omp particle-steps/s (speed-up $(python3 -c "print('%.2f' % ($omp/$ours))"))"
  echo "  ours frictionless kernel, same scene: $(echo "$fl" | awk '/^particle-steps/ {print $2}') particle-steps/s ($(echo "$fl" | head -1 | sed 's/.*\(Z [0-9.]*\).*/\1/'))"
  r=$(python3 -c "print('%.3f' % ($ours/$theirs))")
  echo "N=$n ours $ours particle-steps/s, lammps $theirs particle-steps/s, ratio $r"
  ratios+=("$r")
done
echo "ratio $(python3 -c "print(min(${ratios[0]}, ${ratios[1]}))")"
