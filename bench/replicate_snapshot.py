#!/usr/bin/env python3
"""Replicate a polyelastic snapshot (version 1 or 2) 2x2x2: the same packing in a
cell twice as wide on each axis, 8N particles (a periodic packing stays a
static periodic packing). Contact records are dropped (histories restart).
   bench/replicate_snapshot.py IN OUT"""
import sys

lines = open(sys.argv[1]).read().split('\n')
out = []
k = 0
h = None
while not lines[k].startswith('particles'):
    l = lines[k]
    if l.startswith('cell'):
        h = [float(t) for t in l.split()[1:]]
        l = 'cell ' + ' '.join('%.17g' % (2 * x) for x in h)
    out.append(l)
    k += 1
n = int(lines[k].split()[1])
rows = [lines[k + 1 + i].split() for i in range(n)]
out.append('particles %d' % (8 * n))
idx = 0
for a in (0, 1):
    for b in (0, 1):
        for c in (0, 1):
            # columns of h (row-major) are the cell vectors: shift = h (a, b, c)
            s = [h[3 * r] * a + h[3 * r + 1] * b + h[3 * r + 2] * c for r in range(3)]
            for r in rows:
                f = list(r)
                f[0] = str(idx)
                for q in range(3):
                    f[2 + q] = '%.17g' % (float(r[2 + q]) + s[q])
                out.append(' '.join(f))
                idx += 1
out.append('contacts 0')
out.append('end')
open(sys.argv[2], 'w').write('\n'.join(out) + '\n')
