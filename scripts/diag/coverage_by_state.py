#!/usr/bin/env python3
"""Where the inversion's 95 % intervals are too wide or too narrow, and which state variable the
misfit of Eq. 29 grows with (docs/calibrate.md, "Coverage by friction: the misfit grows as K falls").

    scripts/diag/coverage_by_state.py [--polyelastic BIN] CAMPAIGN_DIR

For every friction of the campaign (trajectory-mu<mu>-seed<k>.csv), runs
`polyelastic validate --calibration CAMPAIGN_DIR/calibration.json --trajectory ... --out CSV` and
reads the per-row table of the pre-peak rows. It prints:

1. per friction: the spread of the standardized inversion errors z = (estimate - true) / sigma of
   Z_c and a_c (sd 1 and mean 0 when the intervals are right) and the 95 % coverage;
2. the rms of the common mode of the six relative misfits (their mean, the part of the misfit that
   a change of Phi Z_c absorbs) by bins of K/E* = n + m Phi Z_c (Eq. 27) and friction;
3. the maximum likelihood of scalar growth laws of the model-error covariance over the rows of the
   fitted frictions (those of the calibration's provenance.campaign.frictions_held_out left out): a state's covariance
   w R0 with w = 1, 1 + beta a_c^2 (the fit's default), (k_ref/K)^(2 gamma), or both, where
   k_ref is the geometric mean of K over the rows; -2 ln L with R0 profiled out, and the
   likelihood-ratio statistics;
4. what the coverage would be, per friction, if only the common mode's variance grew as
   (k_ref/K)^(2 gamma_c) instead of (1 + beta a_c^2): each row's Z_c sigma rescaled by the square
   root of the ratio of the two laws, normalized so that the training rows' mean common-mode
   variance is unchanged. An approximation (the shape part of the misfit, which sets a_c, and the
   coupling of Z_c to a_c are left as they are), to judge whether such a law is worth building;
5. per friction, the z sd of the combination of the misfits that sets Phi Z_c at the true a_c, the
   generalized-least-squares mean 1^T R^-1 e / 1^T R^-1 1, against the sd the calibration's model
   error (its matrix R and its growth law, scalar or common-mode) gives it. 1 means the law is right
   for Phi Z_c; an interval of Z_c that is still too wide or narrow then comes through a_c.

The misfit here is validate's relative prediction error turned into (measured - model) / model.
Python 3 standard library only.
"""
import csv
import glob
import json
import math
import os
import re
import shutil
import statistics as st
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from k_vs_ac import solve  # noqa: E402

MODULI = ["C11", "C22", "C12", "C23", "C44", "C55"]


def find_binary(given):
    if given:
        return given
    here = os.path.dirname(os.path.abspath(__file__))
    for b in ("build", "build-tests"):
        p = os.path.join(here, "..", "..", b, "apps", "polyelastic")
        if os.path.exists(p):
            return os.path.abspath(p)
    p = shutil.which("polyelastic")
    if p:
        return p
    sys.exit("coverage_by_state.py: no polyelastic binary (build it, or pass --polyelastic BIN)")


def trajectories_by_friction(campaign, script):
    """{mu (text): [trajectory-mu<mu>-seed<k>.csv paths]} of a campaign folder, or exit naming it."""
    by_mu = {}
    for f in sorted(glob.glob(os.path.join(campaign, "trajectory-mu*-seed*.csv"))):
        mu = re.search(r"trajectory-mu([0-9.]+)-seed", os.path.basename(f)).group(1)
        by_mu.setdefault(mu, []).append(f)
    if not by_mu:
        sys.exit("%s: %s has no trajectory-mu*-seed*.csv" % (script, campaign))
    return by_mu


def load_rows(binary, campaign, tmp):
    cal_path = os.path.join(campaign, "calibration.json")
    by_mu = trajectories_by_friction(campaign, "coverage_by_state.py")
    rows = {}
    for mu, files in sorted(by_mu.items(), key=lambda kv: float(kv[0])):
        out = os.path.join(tmp, "val-mu%s.csv" % mu)
        subprocess.run([binary, "validate", "--calibration", cal_path, "--trajectory", *files, "--out", out],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rows[mu] = [r for r in csv.DictReader(open(out)) if r["pre_peak"] == "1" and r["status"] == "converged"]
    return cal_path, rows


def logdet(S):
    k = len(S)
    L = [[0.0] * k for _ in range(k)]
    ld = 0.0
    for i in range(k):
        for j in range(i + 1):
            s = S[i][j] - sum(L[i][q] * L[j][q] for q in range(j))
            if i == j:
                if s <= 0:
                    return float("inf")
                L[i][i] = math.sqrt(s)
                ld += 2 * math.log(L[i][i])
            else:
                L[i][j] = s / L[j][j]
    return ld


def neg2l(E, w):
    """-2 ln L of rows e_i ~ N(0, w_i R0), R0 profiled out (its ML is mean e e^T / w)."""
    N, k = len(E), len(E[0])
    S = [[0.0] * k for _ in range(k)]
    for e, wi in zip(E, w):
        for i in range(k):
            for j in range(i + 1):
                S[i][j] += e[i] * e[j] / wi / N
    for i in range(k):
        for j in range(i):
            S[j][i] = S[i][j]
    return k * sum(math.log(x) for x in w) + N * logdet(S)


def coverage(z):
    return sum(abs(x) < 1.959964 for x in z) / len(z)


def main(argv):
    binary = None
    if len(argv) >= 2 and argv[0] == "--polyelastic":
        binary, argv = argv[1], argv[2:]
    if len(argv) != 1 or argv[0].startswith("-"):
        sys.exit(__doc__.split("\n\n")[1])
    campaign = argv[0]
    binary = find_binary(binary)
    with tempfile.TemporaryDirectory() as tmp:
        cal_path, rows = load_rows(binary, campaign, tmp)
    cal = json.load(open(cal_path))
    n, m = cal["n"], cal["m"]
    me = cal.get("model_error") or {}
    beta_cal = me.get("ac_beta", 0.0)
    camp = (cal.get("provenance") or {}).get("campaign") or {}
    holdout = {float(h) for h in camp.get("frictions_held_out") or []}

    data = {}
    for mu, rs in rows.items():
        d = []
        for r in rs:
            rel = [float(r["relerr_" + q]) for q in MODULI]
            e = [-x / (1 + x) for x in rel]  # (measured - model) / model
            K = n + m * float(r["phi"]) * float(r["zc"])
            zz = (float(r["zc_est"]) - float(r["zc"])) / float(r["zc_sigma"])
            za = (float(r["ac_est"]) - float(r["ac"])) / float(r["ac_sigma"])
            d.append({"a": float(r["ac"]), "K": K, "e": e, "c": st.mean(e), "zz": zz, "za": za})
        data[mu] = d

    print("campaign %s: n %.4f, m %.4f, model error %s, ac_beta %.3g; held out: %s"
          % (campaign, n, m, me.get("method", "none"), beta_cal, ", ".join("%g" % h for h in sorted(holdout)) or "none"))
    print("\n1. standardized inversion errors, pre-peak rows (sd 1, mean 0 and coverage 95 % when the intervals are right)")
    print("   mu     rows   Z_c: z mean   z sd  coverage    a_c: z mean   z sd  coverage   mean a_c  mean K/E*")
    for mu, d in data.items():
        zz = [r["zz"] for r in d]
        za = [r["za"] for r in d]
        print("   %-5s %5d  %+12.3f %6.2f %8.1f %%  %+12.3f %6.2f %8.1f %%   %8.3f %9.3f%s"
              % (mu, len(d), st.mean(zz), st.pstdev(zz), 100 * coverage(zz), st.mean(za), st.pstdev(za),
                 100 * coverage(za), st.mean(r["a"] for r in d), st.mean(r["K"] for r in d),
                 "  (held out)" if float(mu) in holdout else ""))

    allrows = [r for d in data.values() for r in d]
    Ks = sorted(r["K"] for r in allrows)
    q = [Ks[int(len(Ks) * f)] for f in (0.2, 0.4, 0.6, 0.8)]
    edges = [Ks[0]] + q + [Ks[-1] + 1e-12]
    print("\n2. rms of the common mode of the relative misfit [rows], by K/E* = n + m Phi Z_c (quintiles) and friction")
    print("   K/E* bin        " + "".join("mu %-10s" % mu for mu in data) + "all")
    for lo, hi in zip(edges[:-1], edges[1:]):
        line = "   [%.3f, %.3f) " % (lo, hi)
        for mu, d in data.items():
            s = [r["c"] for r in d if lo <= r["K"] < hi]
            line += ("%.4f[%3d]  " % (math.sqrt(st.mean(x * x for x in s)), len(s))) if s else "   -  [  0]  "
        s = [r["c"] for r in allrows if lo <= r["K"] < hi]
        line += "%.4f[%3d]" % (math.sqrt(st.mean(x * x for x in s)), len(s))
        print(line)

    train = [r for mu, d in data.items() if float(mu) not in holdout for r in d]
    E = [r["e"] for r in train]
    A = [r["a"] for r in train]
    K = [r["K"] for r in train]
    kref = math.exp(st.mean(math.log(x) for x in K))
    betas = [0.0] + [10 ** (-2 + 5 * i / 40) for i in range(41)]
    gammas = [2.5 * i / 50 for i in range(51)]
    law = lambda b, g: [(1 + b * a * a) * (kref / k) ** (2 * g) for a, k in zip(A, K)]
    f_none = neg2l(E, law(0, 0))
    f_b, b_b = min((neg2l(E, law(b, 0)), b) for b in betas)
    f_g, g_g = min((neg2l(E, law(0, g)), g) for g in gammas)
    f_bg, b_bg, g_bg = min((neg2l(E, law(b, g)), b, g) for b in betas for g in gammas)
    print("\n3. scalar growth laws of the model-error covariance, %d training rows, k_ref %.3f (grid maximum likelihood)"
          % (len(train), kref))
    print("   none                          -2 ln L %10.1f" % f_none)
    print("   1 + beta a_c^2, beta %-8.3g  -2 ln L %10.1f   LR against none %6.1f" % (b_b, f_b, f_none - f_b))
    print("   (k_ref/K)^2g, gamma %-8.3g   -2 ln L %10.1f   LR against none %6.1f" % (g_g, f_g, f_none - f_g))
    print("   both, beta %-6.3g gamma %-6.3g -2 ln L %10.1f   LR of gamma given beta %6.1f, of beta given gamma %6.1f"
          % (b_bg, g_bg, f_bg, f_b - f_bg, f_g - f_bg))

    # 4. The common mode alone: its variance law, by the same grid, and the what-if coverage.
    C = [[r["c"]] for r in train]
    f_cb, b_c = min((neg2l(C, law(b, 0)), b) for b in betas)
    f_cg, g_c = min((neg2l(C, law(0, g)), g) for g in gammas)
    print("\n4. the common mode alone: 1 + beta a_c^2 gives beta %.3g (-2 ln L %.1f); (k_ref/K)^2g gives gamma %.3g (-2 ln L %.1f)"
          % (b_c, f_cb, g_c, f_cg))
    old = lambda r: 1 + beta_cal * r["a"] ** 2
    new = lambda r: (kref / r["K"]) ** (2 * g_c)
    norm = st.mean(r["c"] ** 2 / new(r) for r in train) / st.mean(r["c"] ** 2 / old(r) for r in train)
    print("   Z_c coverage if the common mode's variance followed (k_ref/K)^2g, gamma %.3g (approximate, see the header):" % g_c)
    for mu, d in data.items():
        z = [r["zz"] / math.sqrt(new(r) / old(r) * norm) for r in d]
        print("   mu %-5s z sd %.2f -> %.2f, coverage %5.1f %% -> %5.1f %%%s"
              % (mu, st.pstdev([r["zz"] for r in d]), st.pstdev(z), 100 * coverage([r["zz"] for r in d]),
                 100 * coverage(z), "  (held out)" if float(mu) in holdout else ""))

    x_combination(cal, data, holdout)


def x_combination(cal, data, holdout):
    """Part 5: z sd per friction of the GLS combination that sets Phi Z_c."""
    me = cal.get("model_error")
    if not me:
        print("\n5. (the calibration has no model-error covariance)")
        return
    n, m = cal["n"], cal["m"]
    order, M = me["order"], me["matrix"]
    used = [q for q in MODULI if M[order.index(q)][order.index(q)] > 0]
    idx = [MODULI.index(q) for q in used]
    R = [[M[order.index(a)][order.index(b)] for b in used] for a in used]
    w = solve(R, [1.0] * len(used))
    den = sum(w)
    beta = me.get("ac_beta", 0.0)
    bc = me.get("ac_beta_common", beta)
    g, kref = me.get("k_gamma", 0.0), me.get("k_ref", 1.0)
    kmin, kmax = me.get("k_min", 0.0), me.get("k_max", float("inf"))
    print("\n5. the combination of the misfits that sets Phi Z_c (GLS mean with the calibration's R), z sd under its law")
    for mu, d in data.items():
        z = []
        for r in d:
            c = sum(wi * r["e"][j] for wi, j in zip(w, idx)) / den
            kc = max(min(max(r["K"], kmin), max(kmin, kmax)), 1e-12 * kref)
            sc2 = (1 + bc * r["a"] ** 2) * (kref / kc) ** (2 * g)  # S^-1 1 = 1/s_c: its variance is s_c^2 / den
            z.append(c / math.sqrt(sc2 / den))
        print("   mu %-5s z sd %.2f%s" % (mu, st.pstdev(z), "  (held out)" if float(mu) in holdout else ""))


if __name__ == "__main__":
    main(sys.argv[1:])
