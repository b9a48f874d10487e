#!/usr/bin/env python3
"""Writes data/examples/measured-dodecahedra.csv: SYNTHETIC measured moduli made
from the paper's Table 1 dodecahedra parameters (Eq. 29) along a plausible
triaxial path (Phi Z_c falling, a_c growing), with 1 % Gaussian noise on every
modulus and 0.003 on Phi. Python's random (Mersenne Twister), seed 2026.
Usage: scripts/make_example_measurements.py > data/examples/measured-dodecahedra.csv"""
import random

n, m = -0.378, 0.145
r = {"C11": 2.617, "C22": 2.542, "C12": 0.225, "C23": 0.213, "C44": 1.132, "C55": 1.234}
s = {"C11": 4.151, "C22": -3.258, "C12": 0.387, "C23": 0.100, "C44": -1.694, "C55": 0.500}
names = ["C11", "C22", "C12", "C23", "C44", "C55"]
rel, sphi = 0.01, 0.003
rng = random.Random(2026)
# (id, Phi Z_c, a_c, Phi, moduli given)
states = [
    ("D01", 7.60, 0.00, 0.632, names),
    ("D02", 7.10, 0.06, 0.628, names),
    ("D03", 6.60, 0.12, 0.623, names),
    ("D04", 6.10, 0.18, 0.618, names),
    ("D05", 5.60, 0.24, 0.613, names),
    ("D06", 5.10, 0.30, 0.608, names),
    ("D07", 4.80, 0.34, 0.604, ["C11", "C22", "C55"]),
    ("D08", 4.60, 0.36, 0.601, ["K"]),
]
print("# SYNTHETIC example, not measured: moduli over E* from paper Table 1 dodecahedra "
      "(n=-0.378, m=0.145, r, s) by Eq. 29 with 1 % Gaussian noise; sigma = 1 %; "
      "made by scripts/make_example_measurements.py (seed 2026)")
print("# truth (id: Phi Z_c, a_c, Phi): " + "; ".join(
    f"{i}: {x:.2f}, {a:.2f}, {p:.3f}" for i, x, a, p, _ in states))
cols = names + ["K"]
print(",".join(["id"] + cols + ["sigma_" + c for c in cols] + ["phi", "sigma_phi"]))
for sid, x, a, phi, given in states:
    B = n + m * x
    true = {c: B * (r[c] + s[c] * a) for c in names}
    true["K"] = B  # Eq. 27
    vals, sigs = [], []
    for c in cols:
        if c in given:
            vals.append(f"{true[c] * (1 + rel * rng.gauss(0, 1)):.6g}")
            sigs.append(f"{rel * true[c]:.3g}")
        else:
            vals.append("")
            sigs.append("")
    phim = phi + sphi * rng.gauss(0, 1)
    print(",".join([sid] + vals + sigs + [f"{phim:.4f}", f"{sphi}"]))
