#!/usr/bin/python3
"""dipoles_vs_balls: the outflow of cases/seed_tray_dipoles (Fig. 6) against the ball tray of
the same grain volume.

The ball tray is the dipole case with each dipole replaced by one disk of the same volume
(in 2D the same area: r = r_member * sqrt(2) for two equal members), the same count, the
same lattice and hopper regions, the same everything else. Both run for --until seconds
(default: the case's 5 s); the table gives the grains counted through each hole at every
second and the share of the grains that left. Writes bench/results/dipoles_vs_balls.csv.
"""
import argparse
import csv
import math
import os
import re
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
import granula  # noqa: E402  (python/granula)


def ball_variant(text):
    m = re.search(r"dipole\s*=\s*\{\s*radii\s*=\s*\[\s*([0-9.eE+-]+)\s*,\s*([0-9.eE+-]+)\s*\]", text)
    if not m:
        sys.exit("dipoles_vs_balls: no dipole template in the case")
    r1, r2 = float(m.group(1)), float(m.group(2))
    r = math.sqrt(r1 * r1 + r2 * r2)  # equal area in 2D
    out = re.sub(r'clump\s*=\s*"dipole"', "radius = %.6g" % r, text)
    # drop the [[clump]] block (a template no block uses is fine, but keep the case plain)
    out = re.sub(r"^\[\[clump\]\].*?(?=^\[)", "", out, flags=re.MULTILINE | re.DOTALL)
    return out, r1, r2, r


def run(exe, case, out, until):
    """Runs the case; returns the counters' header (time, hole_1, ...) and rows."""
    c = granula.run(case, out=out, until=until, exe=exe).counters
    head = ["time"] + c.names
    body = [[float(t)] + [float(n) for n in row] for t, row in zip(c.time, c.counts)]
    return head, body


def at(body, t):
    best = body[0]
    for r in body:
        if r[0] <= t + 1e-9:
            best = r
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--until", type=float, default=None, help="simulated seconds (default: the case's duration)")
    ap.add_argument("--granula", default=os.environ.get("GRANULA") or os.path.join(ROOT, "build", "granula"))
    a = ap.parse_args()
    src = os.path.join(ROOT, "cases", "seed_tray_dipoles.toml")
    text = open(src).read()
    balls, r1, r2, r = ball_variant(text)
    tmp = tempfile.mkdtemp(prefix="dipoles-vs-balls-")
    ball_case = os.path.join(tmp, "seed_tray_dipole_volume_balls.toml")
    open(ball_case, "w").write(balls)
    n = sum(int(x) for x in re.findall(r"count\s*=\s*(\d+)", text))
    print("dipoles_vs_balls: %d grains each; dipoles of two disks r = %g, %g m vs disks r = %.4g m (same area)"
          % (n, r1, r2, r))
    res = {}
    for name, case in (("dipoles", src), ("balls", ball_case)):
        res[name] = run(a.granula, case, os.path.join(tmp, name), a.until)
    head = res["dipoles"][0]
    t_end = min(res["dipoles"][1][-1][0], res["balls"][1][-1][0])
    times = [t for t in range(1, int(t_end + 1e-9) + 1)] or [t_end]
    if times[-1] < t_end - 1e-9:
        times.append(t_end)
    holes = head[1:]
    print("%6s | %-28s | %-28s" % ("t [s]", "dipoles: " + " ".join(holes), "balls: " + " ".join(holes)))
    rows = []
    for t in times:
        d, b = at(res["dipoles"][1], t), at(res["balls"][1], t)
        sd, sb = sum(d[1:]), sum(b[1:])
        print("%6.2f | %-28s | %-28s" % (t, " ".join("%d" % x for x in d[1:]) + "  (%d, %.0f%%)" % (sd, 100 * sd / n),
                                        " ".join("%d" % x for x in b[1:]) + "  (%d, %.0f%%)" % (sb, 100 * sb / n)))
        rows.append([t] + d[1:] + [sd] + b[1:] + [sb])
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    with open(os.path.join(HERE, "results", "dipoles_vs_balls.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time"] + ["dipoles_" + h for h in holes] + ["dipoles_total"] + ["balls_" + h for h in holes]
                   + ["balls_total"])
        w.writerows(rows)
    print("grains per hole: counted bodies (a dipole once, when its centre passes); wrote bench/results/dipoles_vs_balls.csv")


if __name__ == "__main__":
    main()
