#!/usr/bin/env bash
# calibrate_mpi.sh POLYELASTIC MPIEXEC: a tiny calibration campaign farmed over
# 2 MPI ranks must give the single-process campaign's trajectories (line for
# line) and calibration (parameters, covariance, diagnostics: the whole file
# but its date), and must resume: (1) serial run a; (2) the same campaign on 2
# ranks, b; (3) b again on 2 ranks: every run reused, same calibration; (4) a
# campaign of two of the three frictions on one process, completed on 2 ranks
# with the third: the same as a; (5) --from-packings with a's packings
# (project snapshots) on 2 ranks: the same trajectories as a, no compaction.
# Exits 77 (ctest: skipped) without mpirun.
set -euo pipefail
exe=$1
mpiexec=${2:-mpirun}
if ! command -v "$mpiexec" > /dev/null 2>&1; then
  echo "SKIPPED: $mpiexec not found (install openmpi-bin and libopenmpi-dev for the MPI campaign test)"
  exit 77
fi
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
mpi=("$mpiexec" --oversubscribe --allow-run-as-root -np 2)
base=$(mktemp -d "${TMPDIR:-/tmp}/calibrate_mpi.XXXXXX")
trap 'rm -rf "$base"' EXIT
scene=(--shape sphere --seeds 2 --particles 100 --instances 5 --max-strain 0.02 --inertial-number 1e-2 --quiet)
args=(calibrate "${scene[@]}" --frictions 0.2,0.3,0.4 --holdout 0.3)

status=0
same_as_a() {  # same_as_a DIR WHAT: trajectories and calibration of DIR equal a's
  local d=$1 what=$2 n=0
  for f in "$base"/a/trajectory-*.csv; do
    name=$(basename "$f")
    if ! diff <(sed "s#$base/a#DIR#g" "$f") <(sed "s#$d#DIR#g" "$d/$name") > /dev/null; then
      echo "$what: $name differs from the single-process run"; status=1
    fi
    n=$((n + 1))
  done
  [ "$n" -eq 6 ] || { echo "$what: $n trajectories in a, expected 6"; status=1; }
  strip() { grep -v '"date"' "$1" | sed "s#$2#DIR#g"; }
  if ! diff <(strip "$base/a/calibration.json" "$base/a") <(strip "$d/calibration.json" "$d") > /dev/null; then
    echo "$what: calibration.json differs from the single-process run"; status=1
  fi
}

"$exe" "${args[@]}" --jobs 2 --out "$base/a" > "$base/a.log"

"${mpi[@]}" "$exe" "${args[@]}" --out "$base/b" > "$base/b.log" 2>&1 || { cat "$base/b.log"; exit 1; }
same_as_a "$base/b" "2 ranks"
grep -q "farmed over 2 MPI ranks" "$base/b.log" || { echo "rank 0 did not report 2 ranks:"; cat "$base/b.log"; status=1; }
grep -q "\[rank 1/2\]: 3 of my 3 runs complete" "$base/b.log" || { echo "rank 1 did not report its 3 runs:"; cat "$base/b.log"; status=1; }
# Rank 1's record names its runs (odd positions of the friction-major list) as done here.
python3 - "$base/b" <<'PY' || status=1
import json, sys
d = sys.argv[1]
main = json.load(open(d + "/campaign.json"))
r1 = json.load(open(d + "/work/campaign-rank1.json"))
labels = [r["label"] for r in main["runs"]]
assert all(r["status"] == "done" for r in main["runs"]), main["runs"]
mine = [r["label"] for r in r1["runs"] if r["status"] == "done"]
assert mine == labels[1::2], (mine, labels)
assert main["ranks"] == 2
print("rank 1 ran", mine)
PY

"${mpi[@]}" "$exe" "${args[@]}" --out "$base/b" > "$base/b2.log" 2>&1 || { cat "$base/b2.log"; exit 1; }
reused=$(grep -c " reused " "$base/b2.log" || true)
[ "$reused" -eq 6 ] || { echo "rerun on 2 ranks: $reused of 6 runs reused"; cat "$base/b2.log"; status=1; }
same_as_a "$base/b" "2 ranks, rerun"

"$exe" calibrate "${scene[@]}" --frictions 0.2,0.4 --jobs 2 --out "$base/c" > "$base/c.log"
"${mpi[@]}" "$exe" "${args[@]}" --out "$base/c" > "$base/c2.log" 2>&1 || { cat "$base/c2.log"; exit 1; }
reused=$(grep -c " reused " "$base/c2.log" || true)
[ "$reused" -eq 4 ] || { echo "one process then 2 ranks: $reused of 4 runs reused"; cat "$base/c2.log"; status=1; }
same_as_a "$base/c" "one process, then 2 ranks"

"${mpi[@]}" "$exe" calibrate --shape sphere --instances 5 --max-strain 0.02 --inertial-number 1e-2 --quiet \
  --frictions 0.2,0.3,0.4 --holdout 0.3 \
  --from-packings "$base/a/work/packing-seed1/snapshot.txt" "$base/a/work/packing-seed2/snapshot.txt" \
  --out "$base/d" > "$base/d.log" 2>&1 || { cat "$base/d.log"; exit 1; }
for f in "$base"/a/trajectory-*.csv; do
  name=$(basename "$f")
  # Rows only: the metadata name the packing's folder and its source.
  if ! diff <(sed -n '/^eps_q,/,$p' "$f") <(sed -n '/^eps_q,/,$p' "$base/d/$name") > /dev/null; then
    echo "--from-packings: $name rows differ from the campaign that made the packings"; status=1
  fi
done
[ ! -e "$base/d/work/packing-seed1/state.csv" ] || { echo "--from-packings compacted a packing"; status=1; }

[ "$status" -eq 0 ] && echo "2 ranks: same trajectories and calibration as one process (fresh, rerun, resumed, from packings)"
exit $status
