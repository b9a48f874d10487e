#!/usr/bin/env python3
"""Writes the spheres of a project snapshot (rectangular cell) as a LAMMPS text
dump (ITEM: BOX BOUNDS pp pp pp; ITEM: ATOMS id type x y z radius) that
`polyelastic moduli --packing` reads. Velocities, forces and contact history
are dropped: for an isotropic frictionless packing nothing is lost for the
static linear response (its contacts are the overlapping pairs; with
--alpha-t > 0 every contact sticks with zero history, as with --friction on
the snapshot). Positions are wrapped into the cell and written with 17
significant digits, i.e. exactly. 12 digits (the default before 2026-12-24,
with which data/packings/isotropic-N1000-K.dump were written) resolve 1e-10 d:
enough for the moduli, but not for the contact count: the static N = 27 000
packing of data/packings has 70 contacts below 1e-10 d (rattlers pushed out
of their cages exponentially), and 28 of them were lost (its moduli, without
rattlers, agreed to 1e-12).

usage: scripts/snapshot-to-lammps-dump.py SNAPSHOT OUT.dump
"""
import sys


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    src, dst = sys.argv[1], sys.argv[2]
    with open(src) as f:
        lines = f.read().splitlines()
    if not lines or not lines[0].startswith("polyelastic-snapshot"):
        sys.exit(f"{src}:1: not a polyelastic snapshot")
    meta, cell, steps, parts = {}, None, 0, []
    k = 1
    while k < len(lines):
        ln = lines[k]
        if ln.startswith("#"):
            key, _, val = ln[1:].partition(":")
            meta[key.strip()] = val.strip()
        elif ln.startswith("cell "):
            cell = [float(x) for x in ln.split()[1:]]
        elif ln.startswith("steps "):
            steps = int(ln.split()[1])
        elif ln.startswith("particles "):
            n = int(ln.split()[1])
            for j in range(n):
                fs = lines[k + 1 + j].split()
                parts.append((int(fs[0]), float(fs[1]), float(fs[2]), float(fs[3]), float(fs[4])))
            k += n
        k += 1
    if cell is None or any(abs(cell[i]) > 0 for i in (1, 2, 3, 5, 6, 7)):
        sys.exit(f"{src}: the cell must be rectangular (diagonal h)")
    L = (cell[0], cell[4], cell[8])
    with open(dst + ".tmp", "w") as out:
        out.write(f"ITEM: TIMESTEP\n{steps}\nITEM: NUMBER OF ATOMS\n{len(parts)}\n")
        out.write("ITEM: BOX BOUNDS pp pp pp\n")
        for a in L:
            out.write(f"0 {a:.17g}\n")
        out.write("ITEM: ATOMS id type x y z radius\n")
        for pid, r, x, y, z in parts:
            w = [c % a for c, a in zip((x, y, z), L)]
            out.write(f"{pid + 1} 1 {w[0]:.17g} {w[1]:.17g} {w[2]:.17g} {r:.17g}\n")
    import os
    os.replace(dst + ".tmp", dst)
    print(f"{dst}: {len(parts)} spheres, cell {L[0]:.6g} x {L[1]:.6g} x {L[2]:.6g}, "
          f"seed {meta.get('seed', '?')}, p/E* target {meta.get('p_over_estar_target', '?')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
