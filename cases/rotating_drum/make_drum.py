#!/usr/bin/python3
"""Writes drum.stl: the mantle of a cylinder about the z axis (radius R, length L, centred on
the origin, open ends: the case closes them with two planes), N facets around, each a
rectangle of two triangles, as a binary STL. Standard library only.

    /usr/bin/python3 make_drum.py [--radius 0.075] [--length 0.065] [--facets 180] [--out drum.stl]

A facet's chord sits inside the circle: the mantle's inscribed radius is R cos(pi / N)
(0.99985 R at 180 facets, 11 um at R = 75 mm, under 1 % of a 3 mm ball).
"""
import argparse
import math
import struct


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--radius", type=float, default=0.075)
    ap.add_argument("--length", type=float, default=0.065)
    ap.add_argument("--facets", type=int, default=180)
    ap.add_argument("--out", default="drum.stl")
    a = ap.parse_args()
    R, L, n = a.radius, a.length, a.facets
    tris = []
    for k in range(n):
        a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        p0 = (R * math.cos(a0), R * math.sin(a0), -L / 2)
        p1 = (R * math.cos(a1), R * math.sin(a1), -L / 2)
        q0, q1 = (p0[0], p0[1], L / 2), (p1[0], p1[1], L / 2)
        tris += [(p0, q0, p1), (p1, q0, q1)]  # normals towards the axis
    with open(a.out, "wb") as f:
        f.write(b"granula rotating_drum mantle".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            f.write(struct.pack("<12fH", 0, 0, 0, *[c for p in t for c in p], 0))
    print("%s: %d triangles, R = %g m, L = %g m" % (a.out, len(tris), R, L))


if __name__ == "__main__":
    main()
