#!/usr/bin/python3
"""bed3d: granula's speed on a dense 3D bed of monodisperse balls, Verlet and RK2.

Scene (bench/_bedlib.py): d = 1 mm, density 2500, linear k = 1e4 N/m, mu = 0.5 (regularized),
zeta = 0.3, gravity, a box open at the top; a simple-cubic lattice (0.999 d in x, z; 0.9999 d
in y) so every ball touches its 6 neighbours from the start (overlap 0.2 shell at most).
dt = contact time of a pair / 50. N = 10 000 and 100 000 (--big: also 1 000 000).

Per N and integrator: grain-steps/s over --steps steps after --settle steps (difference of
two runs, see _bedlib), per core (granula runs serially here: 1 core), neighbour-list builds
in the timed steps, and peak memory per grain = (peak RSS of the run - peak RSS of an
8-grain run) / N, from /usr/bin/time -v. Median of --repeats.

Writes bench/results/bed3d.csv.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--big", action="store_true", help="also N = 1 000 000")
    ap.add_argument("--sizes", type=int, nargs="*", choices=sorted(k for k in B.SIZES if k > 8), metavar="N",
                    help="override the N list: 10000, 100000 and 1000000 (the beds' lattices; no other N)")
    ap.add_argument("--settle", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    sizes = a.sizes or ([10_000, 100_000] + ([1_000_000] if a.big else []))
    tmp = tempfile.mkdtemp(prefix="bed3d-")

    # baseline RSS: an 8-grain bed
    tiny = B.granula_case(B.mono_bed(8), os.path.join(tmp, "tiny.toml"))
    base_kb = B.median([B.run_granula(exe, tiny, 10)["rss_kb"] for _ in range(3)])

    print("bed3d: %s; granula %s; settle %d + timed %d steps; median of %d; %s"
          % (B.stamp(), exe, a.settle, a.steps, a.repeats, B.machine()))
    header = ["N", "integrator", "dt_s", "grain_steps_per_s_per_core", "spread_min", "spread_max",
              "nl_builds_timed", "peak_rss_MB", "bytes_per_grain", "contacts_per_grain"]
    rows = []
    for n in sizes:
        bed = B.mono_bed(n)
        dt = B.dt_for(B.D / 2)
        cases = {ig: B.granula_case(bed, os.path.join(tmp, "bed%d_%s.toml" % (n, ig)), integrator=ig, dt=dt)
                 for ig in ("verlet", "rk2")}
        res = {ig: [] for ig in cases}
        for _ in range(a.repeats):          # interleaved: Verlet and RK2 back to back
            for ig, c in cases.items():
                res[ig].append(B.timed_rate(exe, c, n, a.settle, a.steps))
        for ig in cases:
            rates = [r["rate"] for r in res[ig]]
            rss = max(r["rss_kb"] for r in res[ig])
            rows.append([n, ig, dt, B.median(rates), min(rates), max(rates),
                         int(B.median([r["builds"] for r in res[ig]])), rss / 1024.0,
                         (rss - base_kb) * 1024.0 / n, bed.contacts_per_grain])
        print("  N = %d done" % n, file=sys.stderr)
    print("(tiny-run peak RSS %.1f MB subtracted)" % (base_kb / 1024.0))
    B.print_table(header, rows)
    for n in sizes:
        v = [r[3] for r in rows if r[0] == n and r[1] == "verlet"][0]
        k = [r[3] for r in rows if r[0] == n and r[1] == "rk2"][0]
        print("N = %d: RK2 / Verlet speed = %.3f (a step of RK2 evaluates the forces twice)" % (n, k / v))
    print("wrote", B.write_csv("bed3d.csv", header + ["date"], [r + [B.stamp()] for r in rows]))


if __name__ == "__main__":
    main()
