#!/usr/bin/env bash
# isotropic_resume.sh POLYELASTIC: `simulate isotropic` stopped by SIGINT once
# it has written a checkpoint, then the same command with --resume: the
# snapshot and the state CSV must equal those of the run never stopped. Also:
# the same command without --resume refuses to overwrite the checkpoint, and
# --resume without one is an error.
set -euo pipefail
exe=$1
base=$(mktemp -d "${TMPDIR:-/tmp}/isotropic_resume.XXXXXX")
trap 'rm -rf "$base"' EXIT
# 400 spheres with a preload: ~60 000 steps, the first checkpoint at 5000.
args=(simulate isotropic --particles 400 --preload 1e-3 --seed 3 --quiet)

"$exe" "${args[@]}" --out "$base/a" > "$base/a.log"
[ ! -e "$base/a/checkpoint.txt" ] || { echo "a run that ended left its checkpoint"; exit 1; }

# stop_after_checkpoint DIR LOG ARGS...: runs `polyelastic ARGS --out DIR`,
# sends SIGINT once DIR/checkpoint.txt exists, and requires the graceful stop
# (status 130, "interrupted" in LOG).
stop_after_checkpoint() {
  local dir=$1 log=$2
  shift 2
  "$exe" "$@" --out "$dir" > "$log" 2>&1 &
  local pid=$! rc=0
  for _ in $(seq 1 3000); do [ -e "$dir/checkpoint.txt" ] && break; sleep 0.01; done
  kill -INT "$pid"
  wait "$pid" || rc=$?
  [ "$rc" -eq 130 ] || { echo "an interrupted run ended with status $rc, not 130:"; cat "$log"; exit 1; }
  if ! grep -q "interrupted" "$log"; then
    echo "the run was not interrupted (it ended before the signal?):"; cat "$log"; exit 1
  fi
}

stop_after_checkpoint "$base/b" "$base/b1.log" "${args[@]}"
grep -q "the same command with --resume goes on from it" "$base/b1.log"

rc=0
"$exe" "${args[@]}" --out "$base/b" > "$base/b2.log" 2>&1 || rc=$?
[ "$rc" -ne 0 ] || { echo "rerun without --resume overwrote the checkpoint"; exit 1; }
grep -q "is the checkpoint of an interrupted run" "$base/b2.log"

"$exe" "${args[@]}" --out "$base/b" --resume > "$base/b3.log"
grep -q "^resumed       from" "$base/b3.log"
cmp "$base/a/snapshot.txt" "$base/b/snapshot.txt"
cmp "$base/a/state.csv" "$base/b/state.csv"
[ ! -e "$base/b/checkpoint.txt" ] || { echo "the resumed run left its checkpoint"; exit 1; }

rc=0
"$exe" "${args[@]}" --out "$base/b" --resume > "$base/b4.log" 2>&1 || rc=$?
[ "$rc" -ne 0 ] && grep -q "no checkpoint to resume from" "$base/b4.log"
first=$(grep -o "interrupted at step [0-9]*" "$base/b1.log")

# A run started --from a snapshot resumes the same way (--from gives the options).
from=(simulate isotropic --from "$base/a/snapshot.txt" --pressure 1e-5 --quiet)
"$exe" "${from[@]}" --out "$base/c" > "$base/c.log"
stop_after_checkpoint "$base/d" "$base/d1.log" "${from[@]}"
"$exe" "${from[@]}" --out "$base/d" --resume > "$base/d2.log"
cmp "$base/c/snapshot.txt" "$base/d/snapshot.txt"
cmp "$base/c/state.csv" "$base/d/state.csv"

# Polyhedra: a run begun with one spring per point (the default before 2026-12-24, so its
# checkpoint holds no merge length) resumes by a command without --merge-length, with the
# checkpoint's merge length, and ends as the run never stopped.
poly=(simulate isotropic --shape dodecahedron --particles 30 --pressure 1e-3 --max-steps 30000
      --checkpoint-every 20 --quiet)
"$exe" "${poly[@]}" --merge-length 0 --out "$base/e" > "$base/e.log"
stop_after_checkpoint "$base/f" "$base/f1.log" "${poly[@]}" --merge-length 0
if grep -q "merge" <(grep '^shape' "$base/f/checkpoint.txt"); then echo "the checkpoint holds a merge length"; exit 1; fi
"$exe" "${poly[@]}" --out "$base/f" --resume > "$base/f2.log"
grep -q "one spring per point" "$base/f2.log" || { echo "the resumed polyhedral run merged:"; cat "$base/f2.log"; exit 1; }
cmp "$base/e/snapshot.txt" "$base/f/snapshot.txt"
cmp "$base/e/state.csv" "$base/f/state.csv"
echo "$first, resumed with --resume: identical to the run never stopped; a --from run: $(grep -o "interrupted at step [0-9]*" "$base/d1.log"), identical too; dodecahedra without merging: $(grep -o "interrupted at step [0-9]*" "$base/f1.log"), resumed without --merge-length, identical too"
