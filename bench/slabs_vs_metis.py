#!/usr/bin/env python3
"""Slabs vs METIS: the decomposition counters of `granula run` at several rank counts.

  python3 bench/slabs_vs_metis.py [CASE ...] [--ranks 2,4,8] [--steps 50]
      [--mpirun "mpirun --oversubscribe"] [--set KEY=VALUE] [--granula EXE]

Runs each case with decomposition = "slabs" and = "metis" (oversubscribed: the times are
not the point) with GRANULA_TIMERS=1 and prints, per run: the imbalance (max/mean owned
grains at the last check, and the largest seen), the ghosts per rank (mean and max over
the ranks), the ranks each rank sends ghosts to (max), the halo bytes sent per step (all
ranks: x, v, w of every ghost, times the force evaluations per step) and the halo share.
Default cases: cases/seed_tray_dashpot.toml (the hopper over the tray, the dashpot tray) and bench/cases/bed200k.toml.
CSV: bench/results/slabs_vs_metis.csv.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _mpilib as L  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", default=[os.path.join(L.ROOT, "cases", "seed_tray_dashpot.toml"),
                                                 os.path.join(L.HERE, "cases", "bed200k.toml")])
    ap.add_argument("--ranks", default="2,4,8")
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--mpirun", default="mpirun --oversubscribe")
    ap.add_argument("--mpi-args", default="")
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or L.find_exe("granula", "GRANULA")
    tmp = tempfile.mkdtemp(prefix="granula-svm-")
    print("# slabs vs METIS: %s; load average %s" % (exe, " ".join(L.load())))
    header = ["case", "ranks", "decomposition", "imbalance", "max_imbalance", "ghosts_mean", "ghosts_max",
              "partners_max", "halo_bytes_per_step", "halo_share", "s_per_step", "rebalances"]
    rows = []
    for case in a.cases:
        for p in [int(r) for r in a.ranks.split(",")]:
            for dec in ("slabs", "metis"):
                path = L.variant(case, a.set + ["decomposition=" + dec], tmp)
                r = L.run_case(exe, path, p, a.steps, a.mpirun, a.mpi_args, timers=True)
                partners = max([t["partners"] for t in r["timers"]] or [0])
                rows.append([os.path.basename(case), p, dec, r["imbalance"], r["max_imbalance"], r["ghosts_mean"],
                             r["ghosts_max"], partners, r["halo_bytes"], r["halo_share"], r["s_per_step"],
                             r["rebalances"]])
                print("  " + "  ".join(L.fmt(v) for v in rows[-1]), "|", r["describe"], flush=True)
    L.print_table(header, rows)
    print("csv:", L.write_csv("slabs_vs_metis.csv", header, rows))


if __name__ == "__main__":
    main()
