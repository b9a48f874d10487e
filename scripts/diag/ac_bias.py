#!/usr/bin/env python3
"""Which state variable of the trajectory rows carries the friction-dependent bias of the inverted
a_c (docs/calibrate.md, end of "Growth as K falls": z mean -0.76 at mu = 0.1, +0.65 at mu = 0.4 on
the shipped dodecahedra), and secondarily the friction trend of the Z_c error.

    scripts/diag/ac_bias.py [--polyelastic BIN] CAMPAIGN_DIR [CAMPAIGN_DIR...]

For every friction of each campaign (trajectory-mu<mu>-seed<k>.csv), runs
`polyelastic validate --calibration CAMPAIGN_DIR/calibration.json --trajectory ... --out CSV` (one
process at a time, like coverage_by_state.py), keeps the pre-peak converged rows (validate's
`pre_peak` = 1: at or before the first maximum of q/p of the file, with the calibration's peak
tolerance) and joins each to its trajectory row (file, 0-based `row`). Errors: da = a_c estimate -
true, dz = Z_c estimate - true, and z = error / sigma. It prints, per campaign:

1. per friction: rows, z mean / sd / 95 % coverage of a_c and Z_c, mean / sd of da and dz, and the
   means of a_c, q/p, the triple-contact and rattler fractions;
2. a screen of single state variables x for each of da, z(a_c), dz, z(Z_c) over all rows of all
   frictions: R^2 of y = c0 + c1 x; the slope pooled and within frictions (with friction dummies);
   the partial correlation of y with x given the friction (dummies) and of y with mu (numeric)
   given x; F of the friction dummies given x (F(3, ~700): 2.6 at 5 %, 5.5 at 0.1 %); and the
   per-friction mean of the residual (the bias left after x). R^2 of the dummies alone heads each
   block. Candidates: q/p, q/p/mu (mobilized friction; contains mu), eps_q, log10 eps_q, the
   fractions n_simple/n_double/n_triple over contacts, rattler fraction, ln xi, Phi, Z_c, Phi Z_c,
   Z_c/Z, a_c, Z, mu, and, in trajectories that have the column af (written since 2026-12-15),
   a_f (anisotropy of the normal-force-weighted fabric, ~ a_c + a_n) and a_n = a_f - a_c;
3. for da (and z(a_c)), the forms that Eq. 29 suggests if the moduli see an effective anisotropy
   a_c g(x) instead of a_c: da = c0 + c1 a_c + c2 a_c x (+ c3 x), the same statistics, and the best
   pairs of candidates (lowest F of friction given the pair);
4. the chosen correction da = c0 + c1 a_c + c2 q/p + c3 a_c q/p fitted on the calibration's fitted
   frictions only, applied to every friction (the held-out one out of sample): per friction the
   bias and z of a_c before and after, and the coverage of the corrected 95 % intervals;
5. the direction of the misfit: per friction, the mean relative residual (measured - model)/model
   at the true (Z_c, a_c) of each modulus; the contribution of each modulus to the linearized a_c
   error, g_j e_j with g the a_c row of (J^T W J)^-1 J^T W (J: d ln C / d(Z_c, a_c), W the inverse
   of the calibration's model-error covariance with its growth law at the row's state plus the
   propagated calibration covariance, as validate uses); the sum against the actual da (their
   correlation checks the linearization); and the plain projection of the centred misfit on the
   centred a_c-sensitivity direction s_ij/(r_ij + s_ij a_c);
6. per friction, the slope of C_ij/K (K of Eq. 23 of the measured moduli) against a_c (Eq. 28),
   and the pooled fit C_ij/K = r + s a_c + t q/p;
7. with two or more campaigns: the correction of part 4 fitted on the first campaign's fitted
   frictions, applied to every friction of the others (same shape only).

Python 3 standard library only.
"""
import csv
import itertools
import json
import math
import os
import statistics as st
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from coverage_by_state import MODULI, find_binary, trajectories_by_friction  # noqa: E402
from k_vs_ac import ols, solve  # noqa: E402

CANDIDATES = ["q_over_p", "mob", "eps_q", "leps", "f_s", "f_d", "f_t", "f_r", "lxi", "phi", "zc", "phizc", "zc_z",
              "ac", "z", "mu"]
LABEL = {"q_over_p": "q/p", "mob": "q/p/mu", "eps_q": "eps_q", "leps": "log10 eps_q", "f_s": "N_s/N_c",
         "f_d": "N_d/N_c", "f_t": "N_t/N_c", "f_r": "N_r/N_p", "lxi": "ln xi", "phi": "Phi", "zc": "Z_c",
         "phizc": "Phi Z_c", "zc_z": "Z_c/Z", "ac": "a_c", "z": "Z", "mu": "mu",
         "af": "a_f", "an": "a_f - a_c"}
# Only in trajectories written since 2026-12-15 (column af): the anisotropy of the normal-force-
# weighted fabric a_f ~ a_c + a_n, and a_n = a_f - a_c, the normal-force anisotropy.
FORCE_CANDIDATES = ["af", "an"]


def candidates(rows):
    """CANDIDATES, and the force-fabric ones when every row has them."""
    have = rows and all(math.isfinite(r["af"]) for r in rows)
    return CANDIDATES + (FORCE_CANDIDATES if have else [])
Z95 = 1.959964


def load(binary, campaign, tmp):
    cal = json.load(open(os.path.join(campaign, "calibration.json")))
    by_mu = trajectories_by_friction(campaign, "ac_bias.py")
    zall = cal.get("zc_count") == "all"
    rows = []
    for mu, files in sorted(by_mu.items(), key=lambda kv: float(kv[0])):
        out = os.path.join(tmp, "val-%d-mu%s.csv" % (abs(hash(campaign)), mu))
        subprocess.run([binary, "validate", "--calibration", os.path.join(campaign, "calibration.json"),
                        "--trajectory", *files, "--out", out], check=True, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        traj = {}
        for f in files:
            with open(f) as fh:
                traj[os.path.basename(f)] = list(csv.DictReader(l for l in fh if not l.startswith("#")))
        for v in csv.DictReader(open(out)):
            if v["pre_peak"] != "1" or v["status"] != "converged":
                continue
            t = traj[os.path.basename(v["file"])][int(v["row"])]
            if abs(float(t["ac"]) - float(v["ac"])) > 1e-8:
                sys.exit("ac_bias.py: %s row %s does not match its validate row" % (v["file"], v["row"]))
            num = lambda k: float(t[k]) if t.get(k) not in (None, "") else float("nan")
            r = {"mu": float(mu)}
            for k in ("eps_q", "q_over_p", "phi", "z", "ac", "xi"):
                r[k] = num(k)
            r["zc"] = num("zc_all") if zall else num("zc")
            r["af"] = num("af")
            r["an"] = r["af"] - r["ac"]
            ns, nd, nt = (int(t[k]) for k in ("n_simple", "n_double", "n_triple"))
            nc = max(ns + nd + nt, 1)
            r["f_s"], r["f_d"], r["f_t"] = ns / nc, nd / nc, nt / nc
            r["f_r"] = int(t["n_rattlers"]) / int(t["n_particles"])
            r["mob"] = r["q_over_p"] / r["mu"]
            r["leps"] = math.log10(max(r["eps_q"], 0.0) + 1e-6)
            r["lxi"] = math.log(r["xi"]) if r["xi"] > 0 else float("nan")
            r["phizc"] = r["phi"] * r["zc"]
            r["zc_z"] = r["zc"] / r["z"] if r["z"] > 0 else float("nan")
            r["meas"] = [float(t[q]) for q in MODULI]
            r["e"] = [-x / (1 + x) for x in (float(v["relerr_" + q]) for q in MODULI)]  # (measured - model)/model
            r["da"] = float(v["ac_est"]) - r["ac"]
            r["dz"] = float(v["zc_est"]) - r["zc"]
            r["sa"], r["sz"] = float(v["ac_sigma"]), float(v["zc_sigma"])
            r["za"], r["zz"] = r["da"] / r["sa"], r["dz"] / r["sz"]
            rows.append(r)
    return cal, rows


def design(rows, xs):
    return [[1.0] + [float(r["mu"] == float(x[3:])) if x.startswith("mu=") else
                     (r[x[3:]] * r["ac"] if x.startswith("ac*") else r[x]) for x in xs] for r in rows]


def fit(rows, y, xs):
    """OLS of y on 1 + xs; None when singular or a column is missing. (coef, resid, cov, R^2, SSE)."""
    X = design(rows, xs)
    if any(math.isnan(v) for x in X for v in x):
        return None
    Y = [r[y] for r in rows]
    try:
        b, e, cov = ols(X, Y)
    except ZeroDivisionError:
        return None
    if any(cov[i][i] <= 0 or math.isnan(cov[i][i]) for i in range(len(b))):
        return None
    my = st.mean(Y)
    sse = sum(t * t for t in e)
    return b, e, cov, 1 - sse / sum((v - my) ** 2 for v in Y), sse


def pcorr(rows, y, x, given):
    """Partial correlation of y and x given the columns `given` (residuals of both on 1 + given)."""
    a, b = fit(rows, y, given), None
    tmp = [dict(r, _x=(r[x[3:]] * r["ac"] if x.startswith("ac*") else r[x])) for r in rows]
    b = fit(tmp, "_x", given)
    if a is None or b is None:
        return float("nan")
    try:
        return st.correlation(a[1], b[1])
    except st.StatisticsError:
        return float("nan")


def stats_line(rows, y, xs, mus, dummies):
    f = fit(rows, y, xs)
    if f is None:
        return None
    b, e, cov, r2, sse = f
    g = fit(rows, y, xs + dummies) if "mu" not in xs else None
    if g is not None:
        F = ((sse - g[4]) / len(dummies)) / (g[4] / (len(rows) - len(dummies) - 1 - len(xs)))
        within = g[0][1]
    else:
        F, within = float("nan"), float("nan")
    means = [st.mean(t for t, r in zip(e, rows) if r["mu"] == u) for u in mus]
    return dict(b=b, cov=cov, r2=r2, F=F, within=within, means=means, e=e)


def fmt_means(v, f="%+.3f"):
    return " ".join(f % x for x in v)


def gain(cal, r):
    """The a_c and Z_c rows of (J^T W J)^-1 J^T W at the row's true state (the linearized inversion)."""
    n, m = cal["n"], cal["m"]
    rr = [cal["r"][q] for q in MODULI]
    ss = [cal["s"][q] for q in MODULI]
    K = n + m * r["phizc"]
    a = r["ac"]
    den = [q + s * a for q, s in zip(rr, ss)]
    J = [[m * r["phi"] / K, s / d] for s, d in zip(ss, den)]
    me = cal.get("model_error") or {}
    if me:
        order = me["order"]
        R = [[me["matrix"][order.index(p)][order.index(q)] for q in MODULI] for p in MODULI]
        beta = me.get("ac_beta", 0.0)
        bc = me.get("ac_beta_common", beta)
        g, kref = me.get("k_gamma", 0.0), me.get("k_ref", 1.0)
        kc = min(max(K, me.get("k_min", 0.0)), me.get("k_max", float("inf")))
        sd = math.sqrt(1 + beta * a * a)
        sc = math.sqrt((1 + bc * a * a) * (kref / max(kc, 1e-12)) ** (2 * g))
        S = [[(sc - sd) / 6 + (sd if i == j else 0.0) for j in range(6)] for i in range(6)]
        SRS = [[sum(S[i][k] * R[k][l] * S[l][j] for k in range(6) for l in range(6)) for j in range(6)]
               for i in range(6)]
    else:
        SRS = [[(0.05 ** 2 if i == j else 0.0) for j in range(6)] for i in range(6)]
    cv = cal.get("covariance")
    if cv:
        order = cv["order"]
        Jp = []
        for j, q in enumerate(MODULI):
            d = {"n": 1 / K, "m": r["phizc"] / K, "r_" + q: 1 / den[j], "s_" + q: a / den[j]}
            Jp.append([d.get(p, 0.0) for p in order])
        P = cv["matrix"]
        for i in range(6):
            for j in range(6):
                SRS[i][j] += sum(Jp[i][k] * P[k][l] * Jp[j][l] for k in range(len(order)) for l in range(len(order))
                                 if Jp[i][k] and Jp[j][l])
    used = [i for i in range(6) if SRS[i][i] > 0]
    Ru = [[SRS[i][j] for j in used] for i in used]
    WJ = [solve(Ru, [J[i][c] for i in used]) for c in range(2)]
    A = [[sum(J[i][c] * WJ[d][k] for k, i in enumerate(used)) for d in range(2)] for c in range(2)]
    det = A[0][0] * A[1][1] - A[0][1] * A[1][0]
    Ai = [[A[1][1] / det, -A[0][1] / det], [-A[1][0] / det, A[0][0] / det]]
    G = [[0.0] * 6 for _ in range(2)]
    for k, i in enumerate(used):
        for c in range(2):
            G[c][i] = Ai[c][0] * WJ[0][k] + Ai[c][1] * WJ[1][k]
    u = [s / d for s, d in zip(ss, den)]
    return G[1], G[0], u


CORR = ["ac", "q_over_p", "ac*q_over_p"]


def correction(rows):
    f = fit(rows, "da", CORR)
    return f[0] if f else None


def apply_corr(b, rows, mus, title):
    print("   %s" % title)
    print("   mu     rows   da mean before -> after   z(a_c) mean before -> after   z sd before -> after   coverage before -> after")
    for u in mus:
        d = [r for r in rows if r["mu"] == u]
        pred = [sum(c * x for c, x in zip(b, row)) for row in design(d, CORR)]
        da2 = [r["da"] - p for r, p in zip(d, pred)]
        z1 = [r["za"] for r in d]
        z2 = [x / r["sa"] for x, r in zip(da2, d)]
        cov = lambda z: 100 * sum(abs(x) < Z95 for x in z) / len(z)
        print("   %-5g %5d   %+.4f -> %+.4f          %+.3f -> %+.3f               %.2f -> %.2f            %5.1f -> %5.1f %%"
              % (u, len(d), st.mean(r["da"] for r in d), st.mean(da2), st.mean(z1), st.mean(z2), st.pstdev(z1),
                 st.pstdev(z2), cov(z1), cov(z2)))


def analyse(campaign, cal, rows):
    mus = sorted({r["mu"] for r in rows})
    dummies = ["mu=%g" % u for u in mus[1:]]
    camp = (cal.get("provenance") or {}).get("campaign") or {}
    held = {float(h) for h in camp.get("frictions_held_out") or []}
    me = cal.get("model_error") or {}
    print("=" * 100)
    print("campaign %s: shape %s, %d pre-peak converged rows, model error %s (beta %.3g, gamma %.3g), held out: %s"
          % (campaign, cal.get("shape"), len(rows), me.get("method", "none"), me.get("ac_beta", 0),
             me.get("k_gamma", 0), ", ".join("%g" % h for h in sorted(held)) or "none"))

    print("\n1. inversion errors per friction (z = error/sigma; sd 1, mean 0, coverage 95 % when right)")
    print("   mu     rows  a_c: z mean  z sd  cover   da mean   da sd | Z_c: z mean  z sd  cover   dz mean   dz sd |"
          "  a_c   q/p  N_t/N_c N_r/N_p")
    for u in mus:
        d = [r for r in rows if r["mu"] == u]
        cv = lambda k: 100 * sum(abs(r[k]) < Z95 for r in d) / len(d)
        m_ = lambda k: st.mean(r[k] for r in d)
        s_ = lambda k: st.pstdev(r[k] for r in d)
        print("   %-5g %5d   %+7.3f %6.2f %5.1f  %+8.4f %7.4f |   %+7.3f %6.2f %5.1f  %+8.4f %7.4f | %5.3f %5.3f %6.3f %6.3f%s"
              % (u, len(d), m_("za"), s_("za"), cv("za"), m_("da"), s_("da"), m_("zz"), s_("zz"), cv("zz"), m_("dz"),
                 s_("dz"), m_("ac"), m_("q_over_p"), m_("f_t"), m_("f_r"), "  (held out)" if u in held else ""))

    print("\n2. single state variables: y = c0 + c1 x over all rows; residual mean by friction (%s)"
          % " ".join("%g" % u for u in mus))
    for y in ("da", "za", "dz", "zz"):
        base = fit(rows, y, dummies)
        print("   y = %s: R^2 of the friction dummies alone %.3f" % (y, base[3] if base else float("nan")))
        print("   %-12s %6s %11s %11s %8s %8s %8s   %s" % ("x", "R^2", "slope", "within-mu", "r(y,x|mu)", "r(y,mu|x)",
                                                             "F(mu|x)", "residual mean by friction"))
        for x in candidates(rows):
            s = stats_line(rows, y, [x], mus, dummies)
            if s is None:
                continue
            print("   %-12s %6.3f %+11.4g %+11.4g %8.3f %8.3f %8.1f   %s"
                  % (LABEL[x], s["r2"], s["b"][1], s["within"], pcorr(rows, y, x, dummies) if x != "mu" else float("nan"),
                     pcorr(rows, y, "mu", [x]) if x != "mu" else float("nan"), s["F"], fmt_means(s["means"])))

    print("\n3. effective anisotropy forms, y = c0 + c1 a_c + c2 a_c x [+ c3 x], and the best pairs of candidates")
    for y in ("da", "za"):
        print("   y = %s" % y)
        out = []
        for x in candidates(rows):
            if x == "ac":
                continue
            for xs in (["ac", "ac*" + x], ["ac", x, "ac*" + x]):
                if x == "mu" and len(xs) == 3:
                    continue
                s = stats_line(rows, y, xs, mus, dummies)
                if s is not None:
                    out.append((s, xs))
        for s, xs in sorted(out, key=lambda t: -t[0]["r2"])[:10]:
            print("   %-34s R^2 %.3f  F(mu|x) %6.1f  coef %s  residual mean %s"
                  % (" + ".join(LABEL.get(v, "a_c " + LABEL.get(v[3:], v)) for v in xs), s["r2"], s["F"],
                     fmt_means(s["b"][1:], "%+.3g"), fmt_means(s["means"])))
        pairs = []
        for xs in itertools.combinations([c for c in candidates(rows) if c not in ("mu", "mob")], 2):
            s = stats_line(rows, y, list(xs), mus, dummies)
            if s is not None and not math.isnan(s["F"]):
                pairs.append((s, xs))
        print("   best pairs (no mu inside):")
        for s, xs in sorted(pairs, key=lambda t: t[0]["F"])[:5]:
            print("   %-34s R^2 %.3f  F(mu|x) %6.1f  coef %s  residual mean %s"
                  % (" + ".join(LABEL[v] for v in xs), s["r2"], s["F"], fmt_means(s["b"][1:], "%+.3g"),
                     fmt_means(s["means"])))

    train = [r for r in rows if r["mu"] not in held]
    b = correction(train)
    print("\n4. correction da = c0 + c1 a_c + c2 q/p + c3 a_c q/p, fitted on the %d rows of the fitted frictions:" % len(train))
    if b is None:
        print("   (singular)")
    else:
        print("   c = %s" % fmt_means(b, "%+.4f"))
        apply_corr(b, rows, mus, "applied to every friction (held out: %s)" % (", ".join("%g" % h for h in sorted(held)) or "none"))

    print("\n5. direction of the misfit (measured - model)/model at the true state")
    for r in rows:
        ga, gz, u = gain(cal, r)
        r["ca"] = [g_ * e for g_, e in zip(ga, r["e"])]
        r["cz"] = [g_ * e for g_, e in zip(gz, r["e"])]
        r["ga"] = ga
        uc = [x - st.mean(u) for x in u]
        ec = [x - st.mean(r["e"]) for x in r["e"]]
        r["proj"] = sum(x * y for x, y in zip(ec, uc)) / sum(x * x for x in uc)
    lin = [sum(r["ca"]) for r in rows]
    linz = [sum(r["cz"]) for r in rows]
    slope = ols([[1.0, x] for x in lin], [r["da"] for r in rows])[0][1]
    print("   linearized da against validate's: corr %.3f, slope %.3f; Z_c: corr %.3f"
          % (st.correlation(lin, [r["da"] for r in rows]), slope, st.correlation(linz, [r["dz"] for r in rows])))
    print("   mu    quantity                 " + "".join("%9s" % q for q in MODULI) + "      sum   da(validate)  projection")
    for u in mus:
        d = [r for r in rows if r["mu"] == u]
        me_ = [st.mean(r["e"][i] for r in d) for i in range(6)]
        ca = [st.mean(r["ca"][i] for r in d) for i in range(6)]
        ga = [st.mean(r["ga"][i] for r in d) for i in range(6)]
        cz = [st.mean(r["cz"][i] for r in d) for i in range(6)]
        print("   %-5g mean misfit e_j         %s" % (u, "".join("%+9.4f" % x for x in me_)))
        print("         a_c gain g_j             %s" % "".join("%+9.3f" % x for x in ga))
        print("         contribution to da       %s %+8.4f %+10.4f %+10.4f"
              % ("".join("%+9.4f" % x for x in ca), sum(ca), st.mean(r["da"] for r in d),
                 st.mean(r["proj"] for r in d)))
        print("         contribution to dz       %s %+8.4f %+10.4f" % ("".join("%+9.4f" % x for x in cz), sum(cz),
                                                                      st.mean(r["dz"] for r in d)))

    print("\n6. Eq. 28 per friction: C_ij/K = r + s a_c (K of Eq. 23 of the measured moduli), s (se)")
    print("   mu   " + "".join("%16s" % q for q in MODULI))
    ratio = lambda r, i: r["meas"][i] / ((r["meas"][0] + 2 * r["meas"][1] + 4 * r["meas"][2] + 2 * r["meas"][3]) / 9)
    for u in mus:
        d = [r for r in rows if r["mu"] == u]
        line = "   %-5g" % u
        for i in range(6):
            bb, _, cv = ols([[1.0, r["ac"]] for r in d], [ratio(r, i) for r in d])
            line += "  %+7.3f (%.3f)" % (bb[1], math.sqrt(cv[1][1]))
        print(line)
    line = "   pooled C_ij/K = r + s a_c + t q/p, s / t (t-values):"
    for i, q in enumerate(MODULI):
        bb, _, cv = ols([[1.0, r["ac"], r["q_over_p"]] for r in rows], [ratio(r, i) for r in rows])
        line += "\n     %s  s %+.3f (%.1f)  t %+.3f (%.1f)" % (q, bb[1], bb[1] / math.sqrt(cv[1][1]), bb[2],
                                                             bb[2] / math.sqrt(cv[2][2]))
    print(line)
    return b


def main(argv):
    binary = None
    if len(argv) >= 2 and argv[0] == "--polyelastic":
        binary, argv = argv[1], argv[2:]
    if not argv or any(a.startswith("-") for a in argv):
        sys.exit(__doc__.split("\n\n")[1])
    binary = find_binary(binary)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for c in argv:
            results.append((c,) + load(binary, c, tmp))
    first = None
    for c, cal, rows in results:
        b = analyse(c, cal, rows)
        if first is None:
            first = (c, cal.get("shape"), b)
    if len(results) > 1 and first[2] is not None:
        print("\n7. the correction of the first campaign (%s, c = %s) applied to the others" % (first[0], fmt_means(first[2], "%+.4f")))
        for c, cal, rows in results[1:]:
            if cal.get("shape") != first[1]:
                print("   %s: shape %s, not %s: skipped" % (c, cal.get("shape"), first[1]))
                continue
            apply_corr(first[2], rows, sorted({r["mu"] for r in rows}), c)


if __name__ == "__main__":
    main(sys.argv[1:])
