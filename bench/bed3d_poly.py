#!/usr/bin/python3
"""bed3d_poly: the bed3d scene with polydisperse balls, against the monodisperse bed.

Radii uniform in [0.5, 1.5] mm ("poly3": r_max / r_min = 3) and in [0.25, 2.5] mm
("poly10": 10), taken literally as radii (so the mean ball is larger than bed3d's
d = 1 mm; what is compared is the cost per grain-step, which does not depend on the scale).
Packing (bench/_bedlib.poly_bed): columns on a square grid of spacing 0.999 d_max, each ball
resting on the one below from the start (so the bed carries its weight at once, no long
settling); horizontal contacts only between neighbours large enough to meet: the table gives
the contacts per grain at the start (mono: 5.9). Same k, mu, zeta, gravity, open-top box.
dt = the contact time of the two lightest grains / 50 (so the poly beds take smaller steps;
the cost per step is what is compared). Verlet; the same N for all beds (--n).

ratio = poly grain-steps/s / mono grain-steps/s, per repeat, the three beds run back to back;
median of --repeats. Writes bench/results/bed3d_poly.csv.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402

BEDS = [("mono", None), ("poly3", (0.5e-3, 1.5e-3)), ("poly10", (0.25e-3, 2.5e-3))]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="*", default=[10_000, 100_000], choices=sorted(k for k in B.SIZES if k > 8),
                    metavar="N", help="10000, 100000 or 1000000 (the beds' lattices; no other N; default 10000 100000)")
    ap.add_argument("--integrator", default="verlet", choices=["verlet", "rk2"])
    ap.add_argument("--settle", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="bed3d-poly-")
    print("bed3d_poly: %s; granula %s; %s; settle %d + timed %d steps; median of %d; %s"
          % (B.stamp(), exe, a.integrator, a.settle, a.steps, a.repeats, B.machine()))
    header = ["N", "bed", "r_min_mm", "r_max_mm", "dt_s", "contacts_per_grain", "grain_steps_per_s",
              "ratio_to_mono", "nl_builds_timed", "bytes_per_grain_rss"]
    rows = []
    for n in a.n:
        beds = {}
        for name, rr in BEDS:
            bed = B.mono_bed(n) if rr is None else B.poly_bed(n, *rr)
            dt = B.dt_for(min(bed.rad))
            beds[name] = (bed, dt, B.granula_case(bed, os.path.join(tmp, "%s_%d.toml" % (name, n)),
                                                 integrator=a.integrator, dt=dt))
        res = {name: [] for name in beds}
        for _ in range(a.repeats):
            for name, (bed, dt, case) in beds.items():
                res[name].append(B.timed_rate(exe, case, n, a.settle, a.steps))
        mono = [r["rate"] for r in res["mono"]]
        for name, (bed, dt, case) in beds.items():
            rates = [r["rate"] for r in res[name]]
            ratio = B.median([x / y for x, y in zip(rates, mono)])
            rss = max(r["rss_kb"] for r in res[name])
            rows.append([n, name, min(bed.rad) * 1e3, max(bed.rad) * 1e3, dt, bed.contacts_per_grain,
                         B.median(rates), ratio, int(B.median([r["builds"] for r in res[name]])),
                         rss * 1024.0 / n])
        print("  N = %d done" % n, file=sys.stderr)
    B.print_table(header, rows)
    print("bytes_per_grain_rss: whole-process peak RSS / N (no baseline subtracted; see bed3d for that)")
    print("wrote", B.write_csv("bed3d_poly.csv", header + ["date"], [r + [B.stamp()] for r in rows]))


if __name__ == "__main__":
    main()
