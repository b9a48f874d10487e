#!/usr/bin/env python3
"""A direct test of Eq. 27: does K depend on a_c at fixed Phi Z_c? (docs/calibrate.md,
"s_K and the weighting of the joint fit").

    scripts/diag/k_vs_ac.py [--holdout MU[,MU...]] CAMPAIGN_DIR...

Eq. 27 says K = E*(n + m Phi Z_c), independent of the fabric; Eq. 29 with its K of Eq. 23 adds
s_K a_c, s_K = sum_w s. For the pre-peak rows of every trajectory-mu*.csv (frictions in --holdout
left out, as calibrate leaves them out of the fit), this fits K/E* = a + b Phi Z_c + c a_c by
ordinary least squares, Z_c over non-rattlers (the fit's default count), and prints c with its
standard error and as s_K = c / (a + b <Phi Z_c>), i.e. what K alone says s_K is, with no other
modulus involved. Python 3 standard library only.
"""
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from k_vs_phizc import load  # noqa: E402


def solve(A, b):
    n = len(b)
    M = [A[i][:] + [b[i]] for i in range(n)]
    for i in range(n):
        p = max(range(i, n), key=lambda r: abs(M[r][i]))
        M[i], M[p] = M[p], M[i]
        for r in range(n):
            if r != i:
                f = M[r][i] / M[i][i]
                M[r] = [u - f * v for u, v in zip(M[r], M[i])]
    return [M[i][n] / M[i][i] for i in range(n)]


def ols(X, y):
    """Coefficients, residuals and covariance s^2 (X^T X)^-1."""
    k = len(X[0])
    A = [[sum(x[i] * x[j] for x in X) for j in range(k)] for i in range(k)]
    b = solve(A, [sum(x[i] * v for x, v in zip(X, y)) for i in range(k)])
    e = [v - sum(bi * xi for bi, xi in zip(b, x)) for x, v in zip(X, y)]
    s2 = sum(t * t for t in e) / (len(y) - k)
    inv = [solve(A, [1.0 if r == c else 0.0 for r in range(k)]) for c in range(k)]  # columns
    return b, e, [[s2 * inv[c][r] for c in range(k)] for r in range(k)]


def main(argv):
    held = set()
    if argv[:1] == ["--holdout"]:
        held = {float(v) for v in argv[1].split(",")}
        argv = argv[2:]
    if not argv:
        sys.exit(__doc__)
    for d in argv:
        rows = [r for r in load(d)[0] if r["mu"] not in held]
        if len(rows) < 4:
            sys.exit(d + ": fewer than 4 pre-peak rows")
        X = [[1.0, r["phi"] * r["zc"], r["ac"]] for r in rows]
        y = [r["K"] for r in rows]
        b, e, cov = ols(X, y)
        b2, e2, _ = ols([x[:2] for x in X], y)
        kbar = sum(b[0] + b[1] * x[1] for x in X) / len(X)
        rms = lambda res: 100 * math.sqrt(sum((t / v) ** 2 for t, v in zip(res, y)) / len(y))
        se = math.sqrt(cov[2][2])
        print("%s: %d pre-peak rows%s" % (d, len(rows), " (mu %s left out)" % ",".join("%g" % m for m in sorted(held))
                                            if held else ""))
        print("  K = %+.4f + %.4f Phi Z_c %+.4f a_c (+- %.4f):  s_K = %+.3f +- %.3f;  RMS relative residual "
              "%.2f %% without the a_c term, %.2f %% with" % (b[0], b[1], b[2], se, b[2] / kbar, se / kbar, rms(e2),
                                                              rms(e)))


if __name__ == "__main__":
    main(sys.argv[1:])
