#!/usr/bin/env python3
"""Writes data/examples/lab-glass-beads.csv: SYNTHETIC laboratory data (wave
speeds, bulk density, void ratio, confining pressure) for two glass-bead
specimens in pressure series, made from the paper's Table 1 spheres parameters
(Eq. 29) with Hertz-Mindlin contacts, E* = Etilde (p/(Etilde Phi Z_c))^(1/3),
E = 70 GPa, nu = 0.22, grain density 2500 kg/m^3. Noise: 1 % on each speed,
0.5 % on rho, 0.01 on e, 1 % on p. Python's random, seed 8.
Usage: scripts/make_lab_example.py > data/examples/lab-glass-beads.csv"""
import math
import random

n, m = -0.265, 0.160
r = {"C11": 2.49, "C22": 2.49, "C12": 0.24, "C23": 0.25, "C44": 1.065, "C55": 1.087}
s = {"C11": 3.105, "C22": -2.812, "C12": 0.255, "C23": 0.08, "C44": -2.0, "C55": 0.12}
E, nu, rho_s = 70e9, 0.22, 2500.0
Et = E / (1 - nu * nu)
speeds = [("vp_z", "C11"), ("vp_x", "C22"), ("vs_zx", "C55"), ("vs_xy", "C44")]
rng = random.Random(8)
# (specimen, p kPa, Phi Z_c, a_c, Phi)
states = []
for k, p in enumerate([50, 100, 200, 400]):
    states.append(("GB-iso", p, 3.05 + 0.12 * k, 0.02, 0.615 + 0.003 * k))
for k, p in enumerate([50, 100, 200, 400]):
    states.append(("GB-tx", p, 2.95 + 0.10 * k, 0.25, 0.605 + 0.003 * k))
print("# SYNTHETIC laboratory example, not measured: glass-bead-like specimens, Table 1 spheres "
      "parameters, Hertz-Mindlin E* with E = 70 GPa, nu = 0.22; 1 % noise on speeds, 0.5 % on rho, "
      "0.01 on e, 1 % on p; made by scripts/make_lab_example.py (seed 8)")
print("# truth (id: Phi Z_c, a_c, Phi, Z_c): " + "; ".join(
    f"{sp}-{p}: {x:.2f}, {a:.2f}, {ph:.3f}, {x / ph:.3f}" for sp, p, x, a, ph in states))
print("# units: p in kPa (invert --unit kPa), speeds m/s, rho kg/m^3")
print("id,specimen,p,sigma_p," + ",".join(f"{v},sigma_{v}" for v, _ in speeds) +
      ",rho,sigma_rho,void_ratio,sigma_void_ratio")
for sp, p, x, a, ph in states:
    pa = p * 1e3
    estar = Et * (pa / (Et * x)) ** (1 / 3)
    B = n + m * x
    rho = rho_s * ph
    cells = [f"{sp}-{p}", sp, f"{p * (1 + 0.01 * rng.gauss(0, 1)):.4g}", f"{0.01 * p:.3g}"]
    for v, c in speeds:
        C = estar * B * (r[c] + s[c] * a)
        V = math.sqrt(C / rho)
        cells += [f"{V * (1 + 0.01 * rng.gauss(0, 1)):.5g}", f"{0.01 * V:.3g}"]
    e = 1 / ph - 1
    cells += [f"{rho * (1 + 0.005 * rng.gauss(0, 1)):.5g}", f"{0.005 * rho:.3g}",
              f"{e + 0.01 * rng.gauss(0, 1):.4f}", "0.01"]
    print(",".join(cells))
