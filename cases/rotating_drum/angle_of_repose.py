#!/usr/bin/python3
"""The dynamic angle of repose of a rotating drum run, from its granula.h5.

    /usr/bin/python3 angle_of_repose.py OUT/granula.h5 [--from 2.0] [--axis z]

For every frame at t >= --from: the balls projected on the plane normal to the drum's axis
(x-y for the z axis), the free surface as the highest ball centre in each of 24 bins across
the middle 60 % of the bed's width, a least-squares line through those, its angle to the
horizontal (gravity along -y). Prints each frame's angle and their mean and standard
deviation (degrees). Needs h5py and numpy (Debian: python3-h5py).
"""
import argparse
import math

import h5py
import numpy as np


def surface_angle(pos, bins=24, middle=0.6):
    x, y = pos[:, 0], pos[:, 1]
    lo, hi = np.percentile(x, 1), np.percentile(x, 99)
    c, w = 0.5 * (lo + hi), 0.5 * (hi - lo) * middle
    edges = np.linspace(c - w, c + w, bins + 1)
    xs, ys = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (x >= a) & (x < b)
        if sel.sum() < 3:
            continue
        xs.append(0.5 * (a + b))
        ys.append(np.max(y[sel]))
    if len(xs) < 4:
        return float("nan")
    slope = np.polyfit(np.array(xs), np.array(ys), 1)[0]
    return math.degrees(math.atan(abs(slope)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("h5")
    ap.add_argument("--from", dest="t0", type=float, default=2.0, help="s: skip the start-up")
    a = ap.parse_args()
    angles = []
    with h5py.File(a.h5, "r") as f:
        for name in sorted(f["frames"].keys()):
            g = f["frames"][name]
            t = float(g.attrs["time"])
            if t < a.t0 or "position" not in g:
                continue
            ang = surface_angle(np.asarray(g["position"]))
            angles.append(ang)
            print("t = %8.4f s  angle %6.2f deg" % (t, ang))
    if not angles:
        raise SystemExit("no frame at t >= %g s" % a.t0)
    v = np.array([x for x in angles if not math.isnan(x)])
    print("dynamic angle of repose: %.2f +- %.2f deg over %d frames" % (v.mean(), v.std(), len(v)))


if __name__ == "__main__":
    main()
