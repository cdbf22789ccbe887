#!/usr/bin/python3
"""features: what each feature of the contact model costs, on the bed3d scene (Verlet).

Variants of the dense monodisperse bed (bench/_bedlib.py), each against the full model:
  full          regularized Coulomb friction, normal dashpot (zeta 0.3), open-top box
  no_friction   [contact] friction = "none"
  no_damping    damping_ratio = 0
  bare          no friction and no damping (the spring alone)
  floor_only    a plane y = 0 instead of the box (the side faces of the lattice, pre-stressed
                by 0.001 d, spring loose: the bed spreads from its sides over the timed steps)
  no_walls      no wall at all: the bed falls freely; with nothing holding its pre-stress the
                lattice unloads within the timed steps (an elastic wave crosses it in ~0.5 ms)
                so most contacts open: this is the cost of grains with few or no contacts
  poly3         radii uniform in [0.5, 1.5] mm (bed3d_poly's packing, ~2 contacts per grain,
                its own smaller dt)
cost = full / variant - 1 would be the saving; the table gives the speed ratio
variant / full (> 1: the feature costs that much). Median of --repeats, all variants run
back to back in each repeat. Writes bench/results/features.csv.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402

VARIANTS = [
    ("full", {}),
    ("no_friction", {"friction": False}),
    ("no_damping", {"damping": False}),
    ("bare", {"friction": False, "damping": False}),
    ("floor_only", {"walls": "floor"}),
    ("no_walls", {"walls": "none"}),
    ("poly3", {"poly": (0.5e-3, 1.5e-3)}),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10_000, choices=sorted(k for k in B.SIZES if k > 8))
    ap.add_argument("--integrator", default="verlet", choices=["verlet", "rk2"])
    ap.add_argument("--settle", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="features-")
    mono = B.mono_bed(a.n)
    dt_mono = B.dt_for(B.D / 2)
    cases = {}
    for name, opt in VARIANTS:
        opt = dict(opt)
        poly = opt.pop("poly", None)
        bed = B.poly_bed(a.n, *poly) if poly else mono
        dt = B.dt_for(min(bed.rad)) if poly else dt_mono
        cases[name] = (bed, B.granula_case(bed, os.path.join(tmp, name + ".toml"), integrator=a.integrator, dt=dt,
                                           **opt))
    print("features: %s; granula %s; N = %d, %s; settle %d + timed %d steps; median of %d; %s"
          % (B.stamp(), exe, a.n, a.integrator, a.settle, a.steps, a.repeats, B.machine()))
    res = {name: [] for name in cases}
    for _ in range(a.repeats):
        for name, (bed, case) in cases.items():
            res[name].append(B.timed_rate(exe, case, a.n, a.settle, a.steps))
    full = [r["rate"] for r in res["full"]]
    header = ["variant", "N", "contacts_per_grain_at_start", "grain_steps_per_s", "speed_vs_full",
              "nl_builds_timed"]
    rows = []
    for name, (bed, case) in cases.items():
        rates = [r["rate"] for r in res[name]]
        rows.append([name, a.n, bed.contacts_per_grain, B.median(rates),
                     B.median([x / y for x, y in zip(rates, full)]), int(B.median([r["builds"] for r in res[name]]))])
    B.print_table(header, rows)
    print("speed_vs_full: median over repeats of variant / full, measured back to back")
    print("wrote", B.write_csv("features.csv", header + ["integrator", "date"],
                               [r + [a.integrator, B.stamp()] for r in rows]))


if __name__ == "__main__":
    main()
