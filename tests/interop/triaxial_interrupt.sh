#!/usr/bin/env bash
# triaxial_interrupt.sh POLYELASTIC: `simulate triaxial` stopped by SIGINT
# while it loads (after its second instance), then the same command again: the
# interrupted run exits with 130 and says where it resumes; the resumed run's
# trajectory equals that of the run never stopped, byte for byte.
set -euo pipefail
exe=$1
base=$(mktemp -d "${TMPDIR:-/tmp}/triaxial_interrupt.XXXXXX")
trap 'rm -rf "$base"' EXIT
"$exe" simulate isotropic --particles 216 --seed 3 --quiet --out "$base/iso" > "$base/iso.log"
# ~4 s, most of it loading between instances 2 and 6.
args=(simulate triaxial --from "$base/iso/snapshot.txt" --friction 0.3 --instances 6 --max-strain 0.03
      --inertial-number 5e-4 --quiet)
"$exe" "${args[@]}" --out "$base/a" > "$base/a.log"

rows() { [ -e "$1" ] && grep -vc '^#' "$1" || echo 0; }  # header + data rows
"$exe" "${args[@]}" --out "$base/b" > "$base/b1.log" 2>&1 &
pid=$!
for _ in $(seq 1 3000); do [ "$(rows "$base/b/trajectory.csv")" -ge 3 ] && break; sleep 0.01; done
kill -INT "$pid"
rc=0
wait "$pid" || rc=$?
[ "$rc" -eq 130 ] || { echo "an interrupted run ended with status $rc, not 130:"; cat "$base/b1.log"; exit 1; }
grep -q "^status        not_converged (interrupted at eps_q" "$base/b1.log" ||
  { echo "the run was not interrupted (it ended before the signal?):"; cat "$base/b1.log"; exit 1; }
grep -q "the same command resumes from the last instance's checkpoint" "$base/b1.log"
grep -q "resumes from the checkpoint of instance 2 " "$base/b1.log"

"$exe" "${args[@]}" --out "$base/b" > "$base/b2.log"
grep -q "^instances     6 of 6 (2 present when started)" "$base/b2.log"
cmp "$base/a/trajectory.csv" "$base/b/trajectory.csv"
cmp "$base/a/snapshot.txt" "$base/b/snapshot.txt"
echo "$(grep -o "interrupted at eps_q [0-9.e-]* with [0-9]* of 6 instances measured" "$base/b1.log"), exit 130; resumed: trajectory identical to the run never stopped"
