#!/usr/bin/env bash
# Error against run time of the moduli of a packing (issue 4; bench/RESULTS.md):
# the dynamic strain probes at several relaxation budgets, both schemes
# (components: 7 runs at fixed cell; paper: the Eqs. 4-5 stress-controlled
# pair, 4 runs), against the static linear response of the same frozen
# network, whose own wall time and solver are reported too.
#
# usage: bench/moduli_error_vs_time.sh EXE SNAPSHOT [BUDGET_TAU ...]
#   EXE       the polyelastic executable of a Release build (scripts/build.sh build Release)
#   SNAPSHOT  an isotropic project snapshot; friction mu = 0.3 is switched on
#             (every contact sticks with zero history, alpha_t from the snapshot)
#   BUDGET    relaxation budgets per probe run, in tau (default 3 10 30 100 300)
# One run at a time, one thread; prints markdown rows.
set -euo pipefail
exe=$1; snap=$2; shift 2
budgets=${*:-3 10 30 100 300}
summarise() {  # stdin: moduli --json; $1 scheme, $2 budget, $3 wall
  python3 -c '
import json, sys
j = json.load(sys.stdin)
scheme, budget, wall = sys.argv[1], sys.argv[2], float(sys.argv[3])
p, s = j["probe"], j["solver"]
same = p.get("max_rel_diff_same_scheme")
print("| %d | %s | %s | %d | %.2f | %.2f | %.2f %% | %s | %.1e |" % (
    j["n_particles"], scheme, budget, p["steps"], p["seconds"], wall,
    100 * p["max_rel_diff_ti"], "%.2f %%" % (100 * same) if same is not None else "-",
    p["max_ke_ratio"]))
' "$@"
}
echo "packing: $snap   date: $(date -u)   machine: $(lscpu | grep 'Model name' | sed 's/ \+/ /g')   load: $(cut -d' ' -f1-3 /proc/loadavg)"
# The linear response alone (time of assembly + solve, and the solver used).
t0=$(date +%s.%N)
"$exe" moduli --packing "$snap" --friction 0.3 --json > /tmp/moduli_lin_$$.json
t1=$(date +%s.%N)
python3 -c '
import json, sys
j = json.load(open(sys.argv[1]))
s = j["solver"]
print("linear response: N %d, solver %s, %d dof, %.2f s (assembly + solve, in-process), %.2f s wall of the command; C11 %.5f C44 %.5f K %.5f" % (
    j["n_particles"], s["name"], s["n_dof"], s["seconds"], float(sys.argv[2]), j["ti"]["C11"], j["ti"]["C44"], j["ti"]["K"]))
' /tmp/moduli_lin_$$.json "$(echo "$t1 - $t0" | bc)"
rm -f /tmp/moduli_lin_$$.json
echo
echo "| N | scheme | budget (tau per run) | steps (all runs) | probe s | command wall s | max rel. diff vs linear (TI entries) | vs linear, same scheme | E_kin/E_el left |"
echo "|---|---|---|---|---|---|---|---|---|"
for scheme in components paper; do
  for b in $budgets; do
    t0=$(date +%s.%N)
    out=$("$exe" moduli --packing "$snap" --friction 0.3 --method both --probe-scheme "$scheme" \
          --probe-relax-time "$b" --json)
    t1=$(date +%s.%N)
    echo "$out" | summarise "$scheme" "$b" "$(echo "$t1 - $t0" | bc)"
  done
done
