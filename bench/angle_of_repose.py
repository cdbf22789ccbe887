#!/usr/bin/python3
"""The angle of repose of a heap on a floor (gravity -z), from granula's or LIGGGHTS' output.

    /usr/bin/python3 bench/angle_of_repose.py OUT/granula.h5 [more files] [--sectors 8]
    /usr/bin/python3 bench/angle_of_repose.py OUT/granula.h5 --last 5   (its last 5 frames)
    /usr/bin/python3 bench/angle_of_repose.py DIR/heap_150000.dump       (LIGGGHTS custom dump)

Input: a granula.h5 (its last frame, or --frame K; grains with `fixed` = 1 left out) or a
LIGGGHTS/LAMMPS text dump with columns id type x y z radius (its last snapshot; atoms of
--floor-type, default 2, left out).

Method (one stated recipe, the same for both codes):
  * floor level z0: the top of the fixed floor balls (their highest z + r); without any, the
    lowest bottom of a free grain;
  * heap axis: the mean x, y of the free grains whose top is more than 2 diameters above z0
    (the heap's body, not the grains scattered on the floor);
  * surface profile: around that axis, --sectors azimuthal sectors (default 8) and radial bins
    one mean diameter wide; in each (sector, bin) the surface height h is the highest grain
    top (z + r) minus z0;
  * heap radius R_h: where the azimuthal mean of h, from the axis out, first falls below one
    diameter (linear between the two bin centres around the crossing);
  * in each sector a least-squares line h(r) through the bins whose centres lie between 20 %
    and 80 % of R_h (--window); the sector's angle is atan(-slope).
Prints, per file: the angle as the mean over sectors +- its standard error (the standard
deviation over sectors / sqrt(sectors)), the standard deviation, the angle of the azimuthal
mean profile fitted the same way, R_h, the heap height H and atan(H / R_h) (a cone's angle, for
reference); with several measurements (files, or --last K frames) their mean and standard
deviation. --json writes each measurement's figures as one JSON object.
"""
import argparse
import json
import math
import sys

import numpy as np


def read_h5(path, frame=-1):
    import h5py
    with h5py.File(path, "r") as f:
        names = sorted(f["frames"].keys())
        g = f["frames"][names[frame]]
        pos = np.asarray(g["position"][...], dtype=float)
        rad = np.asarray(g["radius"][...], dtype=float)
        fixed = np.asarray(g["fixed"][...]) != 0 if "fixed" in g else np.zeros(len(rad), bool)
        t = float(g.attrs["time"])
    return pos, rad, fixed, "t = %.4g s (frame %s)" % (t, names[frame])


def read_dump(path, floor_type=2):
    with open(path) as f:
        lines = f.read().splitlines()
    starts = [i for i, s in enumerate(lines) if s.startswith("ITEM: TIMESTEP")]
    i0 = starts[-1]
    step = int(lines[i0 + 1])
    n = int(lines[i0 + 3])
    head = [i for i in range(i0, len(lines)) if lines[i].startswith("ITEM: ATOMS")][0]
    cols = lines[head].split()[2:]
    a = np.loadtxt(lines[head + 1:head + 1 + n], ndmin=2)
    c = {k: j for j, k in enumerate(cols)}
    pos = a[:, [c["x"], c["y"], c["z"]]]
    rad = a[:, c["radius"]]
    fixed = a[:, c["type"]].astype(int) == floor_type
    return pos, rad, fixed, "step %d" % step


def angle(pos, rad, fixed, sectors=8, lo=0.2, hi=0.8):
    free = ~fixed
    p, r = pos[free], rad[free]
    top = p[:, 2] + r
    z0 = float(np.max(pos[fixed, 2] + rad[fixed])) if fixed.any() else float(np.min(p[:, 2] - r))
    d = 2.0 * float(np.mean(r))
    body = top - z0 > 2 * d
    cx, cy = np.mean(p[body, 0]), np.mean(p[body, 1])
    dx, dy = p[:, 0] - cx, p[:, 1] - cy
    rho = np.hypot(dx, dy)
    phi = np.mod(np.arctan2(dy, dx), 2 * math.pi)
    nb = int(np.ceil(rho.max() / d)) + 1
    ib = np.minimum((rho / d).astype(int), nb - 1)
    isec = np.minimum((phi / (2 * math.pi) * sectors).astype(int), sectors - 1)
    h = np.full((sectors, nb), np.nan)
    for s in range(sectors):
        for b in range(nb):
            sel = (isec == s) & (ib == b)
            if sel.any():
                h[s, b] = np.max(top[sel]) - z0
    hz = np.where(np.isnan(h), 0.0, h)   # an empty cell: no grain above the floor
    mean = hz.mean(axis=0)
    rc = (np.arange(nb) + 0.5) * d
    below = np.nonzero(mean < d)[0]
    if len(below) == 0:
        R = float(nb * d)
    elif below[0] == 0:
        R = float(rc[0])
    else:   # between the last bin centre above one diameter and the first below, linearly
        b = below[0]
        R = float(rc[b - 1] + (mean[b - 1] - d) / (mean[b - 1] - mean[b]) * d)
    win = (rc >= lo * R) & (rc <= hi * R)
    angles = []
    for s in range(sectors):
        ok = win & ~np.isnan(h[s])
        if ok.sum() < 3:
            continue
        slope = np.polyfit(rc[ok], h[s, ok], 1)[0]
        angles.append(math.degrees(math.atan(-slope)))
    angles = np.array(angles)
    slope_mean = np.polyfit(rc[win], mean[win], 1)[0]
    H = float(np.max(top) - z0)
    return {
        "grains": int(free.sum()), "floor_balls": int(fixed.sum()), "diameter": d,
        "axis": [float(cx), float(cy)], "z0": z0, "radius": R, "height": H,
        "window": [lo * R, hi * R], "bins_in_window": int(win.sum()),
        "sectors": len(angles), "sector_angles": [round(float(a), 3) for a in angles],
        "angle": float(angles.mean()), "std": float(angles.std(ddof=1)),
        "stderr": float(angles.std(ddof=1) / math.sqrt(len(angles))),
        "angle_mean_profile": math.degrees(math.atan(-slope_mean)),
        "cone_angle": math.degrees(math.atan(H / R)),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+")
    ap.add_argument("--sectors", type=int, default=8)
    ap.add_argument("--frame", type=int, default=-1, help="granula.h5 frame index (default -1: the last)")
    ap.add_argument("--last", type=int, default=1, help="granula.h5: measure each of its last K frames")
    ap.add_argument("--floor-type", type=int, default=2, help="dump atom type of the floor balls")
    ap.add_argument("--window", type=float, nargs=2, default=(0.2, 0.8), metavar=("LO", "HI"),
                    help="the fit's radial window, fractions of the heap radius (default 0.2 0.8)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    todo = []
    for path in a.files:
        if path.endswith(".h5"):
            frames = [a.frame] if a.last <= 1 else list(range(-a.last, 0))
            todo += [(path, k) for k in frames]
        else:
            todo.append((path, None))
    got = []
    for path, k in todo:
        if k is not None:
            pos, rad, fixed, when = read_h5(path, k)
        else:
            pos, rad, fixed, when = read_dump(path, a.floor_type)
        res = angle(pos, rad, fixed, a.sectors, *a.window)
        res["file"], res["when"] = path, when
        got.append(res["angle"])
        if a.json:
            print(json.dumps(res))
            continue
        print("%s (%s): %d grains on %d floor balls" % (path, when, res["grains"], res["floor_balls"]))
        print("  axis (%.4f, %.4f) m, floor top %.4f m, heap radius %.4f m, height %.4f m; fit %.4f-%.4f m (%d bins)"
              % (res["axis"][0], res["axis"][1], res["z0"], res["radius"], res["height"],
                 res["window"][0], res["window"][1], res["bins_in_window"]))
        print("  sectors: " + " ".join("%.2f" % x for x in res["sector_angles"]))
        print("  angle of repose %.2f +- %.2f deg (std over %d sectors %.2f); mean profile %.2f; atan(H/R) %.2f"
              % (res["angle"], res["stderr"], res["sectors"], res["std"], res["angle_mean_profile"], res["cone_angle"]))
    if len(got) > 1 and not a.json:
        g = np.array(got)
        print("mean of the %d measurements: %.2f deg, std %.2f, range %.2f .. %.2f"
              % (len(g), g.mean(), g.std(ddof=1), g.min(), g.max()))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
