#!/usr/bin/env python3
"""Eq. 6 residual (C22 - C23 - 2 C44) / C44 of isotropic packings over seeds,
sizes and the three choices of symmetry axis (issue 4; bench/RESULTS.md).

usage: bench/eq6_statistics.py POLYELASTIC_EXE SNAPSHOT [SNAPSHOT ...]

For every snapshot (or LAMMPS dump, *.dump) it runs `polyelastic moduli --packing S --json` twice:
frictional (--friction 0.3: every contact sticks, k_t = alpha_t k_n,
rotations) and frictionless (k_t = 0, translations only), computes the
residual with the TI axis 1 along x, y and z from the printed 6x6 matrix, and
prints one row per packing and, per N, the mean, standard deviation, standard
error of the mean and rms of the 3 x (number of packings) values, with
rms x sqrt(N) (constant if the residual is finite-size noise ~ 1/sqrt(N)).
Only the Python standard library is used.
"""
import json
import math
import subprocess
import sys
import time


def residuals(v):
    # axis a -> transverse plane (b, c) and its shear Voigt index
    planes = [(1, 2, 3), (2, 0, 4), (0, 1, 5)]
    out = []
    for b, c, s in planes:
        c22 = 0.5 * (v[b][b] + v[c][c])
        c23 = 0.5 * (v[b][c] + v[c][b])
        c44 = v[s][s]
        out.append((c22 - c23 - 2.0 * c44) / c44)
    return out


def measure(exe, path, frictional):
    cmd = [exe, "moduli", "--packing", path, "--json"]
    if path.endswith(".dump"):  # LAMMPS dump: every contact sticks with --alpha-t > 0
        cmd += ["--alpha-t", "0.8" if frictional else "0"]
    elif frictional:
        cmd += ["--friction", "0.3"]
    t0 = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return None, r.stderr.strip().splitlines()[-1] if r.stderr else "failed"
    j = json.loads(r.stdout)
    j["_wall"] = time.time() - t0
    return j, None


def stats(xs):
    n = len(xs)
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else float("nan")
    rms = math.sqrt(sum(x * x for x in xs) / n)
    return m, sd, sd / math.sqrt(n) if n > 1 else float("nan"), rms


def main():
    if len(sys.argv) < 3:
        print(__doc__)
        return 2
    exe = sys.argv[1]
    rows = {True: {}, False: {}}
    print("| packing | N | phi | Z non-rattlers | friction | r_x | r_y | r_z | mean of 3 | C44-like mean |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for path in sys.argv[2:]:
        for fr in (True, False):
            j, err = measure(exe, path, fr)
            if j is None:
                print(f"| {path} | | | | {'sticking' if fr else 'frictionless'} | failed: {err} | | | | |")
                continue
            r = residuals(j["voigt"])
            n = j["n_particles"]
            rows[fr].setdefault(n, []).append(r)
            g = (j["voigt"][3][3] + j["voigt"][4][4] + j["voigt"][5][5]) / 3
            print(f"| {path} | {n} | {j['phi']:.4f} | {j['z_nonrattler']:.3f} | "
                  f"{'sticking' if fr else 'frictionless'} | {r[0]:+.4f} | {r[1]:+.4f} | {r[2]:+.4f} | "
                  f"{sum(r) / 3:+.4f} | {g:.4f} |", flush=True)
    print()
    print("| contacts | N | packings | values | mean | sd | s.e. of mean | rms | rms x sqrt(N) | "
          "sd of per-packing 3-axis mean |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for fr in (True, False):
        for n in sorted(rows[fr]):
            vals = [x for r in rows[fr][n] for x in r]
            m, sd, se, rms = stats(vals)
            pm = [sum(r) / 3 for r in rows[fr][n]]
            _, psd, _, _ = stats(pm) if len(pm) > 1 else (0, float("nan"), 0, 0)
            print(f"| {'sticking' if fr else 'frictionless'} | {n} | {len(rows[fr][n])} | {len(vals)} | "
                  f"{m:+.4f} | {sd:.4f} | {se:.4f} | {rms:.4f} | {rms * math.sqrt(n):.3f} | {psd:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
