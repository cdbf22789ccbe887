#!/usr/bin/python3
"""The rough floor of the heap cases: one layer of fixed balls on the plane z = 0.

    /usr/bin/python3 cases/heap/make_floor.py

Random sequential addition (seed 27) of balls of radius R = 2.5 mm, centres at z = R, no two
closer than 2 R, in the square |x|, |y| <= 0.15 - R (inside the box walls), 400 000 tries:
2 372 balls, an area coverage of 0.535, near the jamming limit of RSA (0.547). The floor's
larger holes still take a ball: about 1 % of the poured balls end in one, on the plane z = 0
(seed 1 of the heap: 52 of 5 000 in granula, 50 in LIGGGHTS), a part of the floor's roughness. Writes cases/heap/floor.csv (granula's grain file,
columns x,y,z,radius) and bench/peers/liggghts_heap_floor.data (the same balls for LIGGGHTS'
read_data, atom_style granular: id type diameter density x y z; type 2, the floor's type, in a
box of 3 atom types).
"""
import math
import os

import numpy as np

R = 0.0025
HALF = 0.15
RHO = 2500.0
TRIES = 400_000
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def rsa(seed=27):
    rng = np.random.default_rng(seed)
    lo, hi = -HALF + R, HALF - R
    cell = 2 * R
    grid = {}
    pts = []
    cand = rng.uniform(lo, hi, size=(TRIES, 2))
    d2 = (2 * R) ** 2
    for x, y in cand:
        i, j = int((x - lo) / cell), int((y - lo) / cell)
        ok = True
        for a in (i - 1, i, i + 1):
            for b in (j - 1, j, j + 1):
                for k in grid.get((a, b), ()):
                    px, py = pts[k]
                    if (px - x) ** 2 + (py - y) ** 2 < d2:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            grid.setdefault((i, j), []).append(len(pts))
            pts.append((x, y))
    return np.array(pts)


def main():
    pts = rsa()
    cover = len(pts) * math.pi * R * R / (2 * (HALF - R)) ** 2
    with open(os.path.join(HERE, "floor.csv"), "w") as f:
        f.write("# cases/heap/make_floor.py: %d fixed balls, R = %g m, area coverage %.3f\n" % (len(pts), R, cover))
        f.write("x,y,z,radius\n")
        for x, y in pts:
            f.write("%.9f,%.9f,%.9f,%g\n" % (x, y, R, R))
    data = os.path.join(ROOT, "bench", "peers", "liggghts_heap_floor.data")
    with open(data, "w") as f:
        f.write("cases/heap/make_floor.py: the heap's rough floor, %d balls (type 2)\n\n" % len(pts))
        f.write("%d atoms\n3 atom types\n\n" % len(pts))
        f.write("-0.16 0.16 xlo xhi\n-0.16 0.16 ylo yhi\n-0.01 0.2 zlo zhi\n\nAtoms\n\n")
        for i, (x, y) in enumerate(pts):
            f.write("%d 2 %g %g %.9f %.9f %.9f\n" % (i + 1, 2 * R, RHO, x, y, R))
    print("%d balls, coverage %.3f" % (len(pts), cover))


if __name__ == "__main__":
    main()
