#!/usr/bin/env python3
"""K against Phi Z_c under both Z_c counts (docs/calibrate.md, "Which particles Z_c counts").

    scripts/diag/k_vs_phizc.py CAMPAIGN_DIR...

For the pre-peak rows of every trajectory-mu*.csv of each folder (rows up to and including the
largest q/p, the fit's default rule), fits one straight line K/E* = a + b Phi Z_c (Eq. 27) by least
squares with Z_c over non-rattlers (`zc`) and over all particles (`zc_all`), and prints the RMS
relative residual and its mean per friction. Files without `zc_all` use zc (N - N_r)/N, which leaves
out the rattlers' own contacts, and say so. Python 3 standard library only.
"""
import csv
import glob
import math
import sys


def load(d):
    rows, approx, fr_max = [], False, 0.0
    for f in sorted(glob.glob(d + "/trajectory-mu*.csv")):
        mu = float(f.split("mu")[-1].split("-")[0])
        with open(f) as fh:
            rs = list(csv.DictReader(l for l in fh if not l.startswith("#")))
        qp = [float(r["q_over_p"]) for r in rs]
        peak = qp.index(max(qp))
        for r in rs:
            fr_max = max(fr_max, int(r["n_rattlers"]) / int(r["n_particles"]))
        for r in rs[: peak + 1]:
            n, nr = int(r["n_particles"]), int(r["n_rattlers"])
            if r.get("zc_all") not in (None, ""):
                za = float(r["zc_all"])
            else:
                za, approx = float(r["zc"]) * (n - nr) / n, True
            rows.append(dict(mu=mu, phi=float(r["phi"]), zc=float(r["zc"]), za=za, ac=float(r["ac"]), K=float(r["K"]),
                             fr=nr / n))
    return rows, approx, fr_max


def line(x, y):
    mx, my = sum(x) / len(x), sum(y) / len(y)
    b = sum((u - mx) * (v - my) for u, v in zip(x, y)) / sum((u - mx) ** 2 for u in x)
    return my - b * mx, b


def main(dirs):
    for d in dirs:
        rows, approx, fr_max = load(d)
        if len(rows) < 3:
            sys.exit(d + ": fewer than 3 pre-peak rows")
        print("%s: %d pre-peak rows, rattler fraction pre-peak mean %.3f, any row max %.3f%s" % (
            d, len(rows), sum(r["fr"] for r in rows) / len(rows), fr_max,
            " (zc_all absent: zc (N - N_r)/N)" if approx else ""))
        for key, name in (("zc", "non-rattlers"), ("za", "all particles")):
            x = [r["phi"] * r[key] for r in rows]
            k = [r["K"] for r in rows]
            a, b = line(x, k)
            rel = [(kk - (a + b * xx)) / (a + b * xx) for kk, xx in zip(k, x)]
            per = []
            for mu in sorted(set(r["mu"] for r in rows)):
                e = [v for v, r in zip(rel, rows) if r["mu"] == mu]
                per.append("mu %g %+.2f %%" % (mu, 100 * sum(e) / len(e)))
            print("  %-13s K = %+.4f + %.4f Phi Z_c   RMS relative residual %.2f %%   mean by friction: %s" % (
                name, a, b, 100 * math.sqrt(sum(v * v for v in rel) / len(rel)), ", ".join(per)))


if __name__ == "__main__":
    main(sys.argv[1:])
