#!/usr/bin/env bash
# make-lammps-packing.sh N SEED P OUT [FTOL]: a frictionless jammed packing of N
# monodisperse unit spheres (linear springs k_n = 1) at pressure P (units
# k_n/d), made with LAMMPS (/usr/bin/lmp) and data/examples/jammed-spheres.in,
# written as a LAMMPS text dump (id type x y z radius) to OUT.
# Prints the final pressure and solid fraction. Example:
#   scripts/make-lammps-packing.sh 250 1 1e-4 data/examples/jammed-spheres-N250.dump
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
if [ $# -lt 4 ] || [ $# -gt 5 ]; then
  echo "usage: $0 N SEED P OUT [FTOL (default 1e-14)]" >&2
  exit 2
fi
n=$1; seed=$2; p=$3; out=$4; ftol=${5:-1e-14}
command -v lmp >/dev/null || { echo "$0: lmp (Debian package lammps) not found" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Force table of the linear spring f = max(0, 1 - r) (d = 1, k_n = 1): nodes
# uniform in r^2 from r = 0.5, with node 16000 at r = 1 exactly.
tablen=20001
tablecut=1.089724735885168   # sqrt(0.25 + 20000 * 4.6875e-5)
awk -v n=$tablen -v cut=$tablecut 'BEGIN {
  printf "# linear spring k_n = 1, contact at r = 1\nSPRING\nN %d RSQ 0.5 %s\n\n", n, cut;
  for (k = 0; k < n; ++k) { r = sqrt(0.25 + k * 4.6875e-5); if (k == 16000) r = 1.0;
    f = r < 1 ? 1 - r : 0;
    printf "%d %.17g %.17g %.17g\n", k + 1, r, 0.5 * f * f, f } }' > "$work/spring.table"
mkdir -p "$(dirname "$out")"
(cd "$work" && lmp -in "$root/data/examples/jammed-spheres.in" -var N "$n" -var seed "$seed" \
   -var P "$p" -var out "$work/packing.dump" -var table "$work/spring.table" \
   -var tablen $tablen -var tablecut $tablecut -var ftol "$ftol" -log "$work/log" \
   > "$work/screen" 2>&1) || { tail -20 "$work/screen" >&2; exit 1; }
# The release loop stops when |p/P - 1| < 1e-3; refuse a run that ran out of iterations.
awk '/^RELEASE/ {e = $NF} END {exit !(e + 0 < 1e-3)}' "$work/screen" ||
  { echo "$0: pressure did not converge to $p" >&2; grep '^RELEASE' "$work/screen" | tail -3 >&2; exit 1; }
grep '^FINAL' "$work/screen" | tail -1
mv "$work/packing.dump" "$out"
