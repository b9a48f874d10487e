#!/usr/bin/env python3
"""Replicates a project snapshot of spheres (rectangular cell) k x k x k times:
a static periodic packing of k^3 N spheres with the same stress and moduli
(a check of periodic assembly, and a cost benchmark at k^3 N: its response to
a homogeneous strain is the replica of the original's, so relaxation budgets
measured on it are those of the original size, not of a fresh large packing).
Contact records (tangential history) are dropped: use it for frictionless
snapshots, or with friction switched on from zero history.

usage: scripts/replicate-snapshot.py SNAPSHOT K OUT
"""
import os
import sys


def main():
    if len(sys.argv) != 4:
        print(__doc__)
        return 2
    src, k, dst = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    lines = open(src).read().splitlines()
    out, k_line = [], 0
    while k_line < len(lines):
        ln = lines[k_line]
        if ln.startswith("cell "):
            h = [float(x) for x in ln.split()[1:]]
            if any(abs(h[i]) > 0 for i in (1, 2, 3, 5, 6, 7)):
                sys.exit(f"{src}: the cell must be rectangular")
            L = (h[0], h[4], h[8])
            out.append("cell %.17g 0 0 0 %.17g 0 0 0 %.17g" % (k * L[0], k * L[1], k * L[2]))
        elif ln.startswith("particles "):
            n = int(ln.split()[1])
            body = [lines[k_line + 1 + j].split() for j in range(n)]
            out.append(f"particles {n * k ** 3}")
            idx = 0
            for a in range(k):
                for b in range(k):
                    for c in range(k):
                        for fs in body:
                            g = list(fs)
                            g[0] = str(idx)
                            for d, s in zip((2, 3, 4), (a, b, c)):
                                g[d] = "%.17g" % (float(fs[d]) + s * L[d - 2])
                            out.append(" ".join(g))
                            idx += 1
            k_line += n
        elif ln.startswith("contacts "):
            n = int(ln.split()[1])
            out.append("contacts 0")
            k_line += n
        else:
            out.append(ln)
        k_line += 1
    with open(dst + ".tmp", "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(dst + ".tmp", dst)
    print(f"{dst}: {k ** 3} copies of {src}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
