#!/usr/bin/env bash
# kill_resume.sh POLYELASTIC: a tiny calibration campaign is killed for real at
# several moments (SIGINT: graceful stop at the checkpoints; SIGTERM twice
# 0.05 s apart: one request, as when a wrapper such as `timeout` forwards the
# terminal's signal, so still graceful; SIGTERM twice 2.2 s apart: the second
# kills at once; SIGKILL) and resumed with the same command each time.
# Its trajectories and calibration must equal those of an uninterrupted run.
set -euo pipefail
exe=$1
base=$(mktemp -d "${TMPDIR:-/tmp}/kill_resume.XXXXXX")
trap 'rm -rf "$base"' EXIT
args=(calibrate --shape sphere --frictions 0.2,0.3 --holdout 0.3 --seeds 2 --particles 100
      --instances 5 --max-strain 0.02 --inertial-number 1e-2 --jobs 2 --quiet)

"$exe" "${args[@]}" --out "$base/a" > "$base/a.log"

# Interrupt at growing delays until the campaign completes on its own.
b="$base/b"
kills=0
for delay in 0.3 0.6 0.9 1.2 1.5 1.8 2.1 2.4 2.7 3.0; do
  "$exe" "${args[@]}" --out "$b" > "$base/b.log" 2>&1 &
  pid=$!
  sleep "$delay"
  how=$((kills % 4))
  case $how in
    0) kill -INT "$pid" 2>/dev/null || true ;;
    1) kill -TERM "$pid" 2>/dev/null || true; sleep 0.05; kill -TERM "$pid" 2>/dev/null || true ;;
    2) kill -TERM "$pid" 2>/dev/null || true; sleep 2.2; kill -TERM "$pid" 2>/dev/null || true ;;
    3) kill -KILL "$pid" 2>/dev/null || true ;;
  esac
  rc=0
  wait "$pid" || rc=$?
  kills=$((kills + 1))
  if [ "$how" -eq 1 ] && [ "$rc" -ne 130 ] && [ "$rc" -ne 0 ]; then
    echo "two SIGTERMs 0.05 s apart ended the campaign with status $rc, not its graceful stop (130):"
    cat "$base/b.log"; exit 1
  fi
  if [ "$rc" -eq 0 ] && [ -f "$b/calibration.json" ]; then break; fi
  if [ "$rc" -ne 130 ] && [ "$rc" -ne 143 ] && [ "$rc" -ne 137 ] && [ "$rc" -ne 0 ]; then
    echo "unexpected exit status $rc after a kill:"; cat "$base/b.log"; exit 1
  fi
done
# Resume to the end.
"$exe" "${args[@]}" --out "$b" > "$base/b.log"
echo "campaign killed $kills times"

status=0
for f in "$base"/a/trajectory-*.csv; do
  name=$(basename "$f")
  # Rows and metadata; the metadata name the packing's folder (a vs b).
  if ! diff <(sed "s#$base/a#DIR#g" "$f") <(sed "s#$base/b#DIR#g" "$b/$name") > /dev/null; then
    echo "$name differs after the kills"; status=1
  fi
done
strip() { grep -v '"date"' "$1" | sed "s#$2#DIR#g"; }
if ! diff <(strip "$base/a/calibration.json" "$base/a") <(strip "$b/calibration.json" "$b"); then
  echo "calibration differs after the kills"; status=1
fi
[ "$status" -eq 0 ] && echo "same trajectories and calibration as the uninterrupted campaign"
exit $status
