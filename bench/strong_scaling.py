#!/usr/bin/env python3
"""Strong scaling of `granula run`: one case at several rank counts.

  python3 bench/strong_scaling.py CASE [CASE ...] [--ranks 1,2] [--steps 100] [--repeat 3]
      [--mpirun "mpirun --oversubscribe"] [--mpi-args "--bind-to core"] [--mpi-args "..."]
      [--set integrator=rk2] [--granula EXE]

For every case, every --mpi-args variant (default: none) and every rank count it runs
`MPIRUN [--allow-run-as-root if root] -np P MPI_ARGS granula run CASE --steps N` REPEAT
times, interleaved (rep 1: P = 1, 2, ...; rep 2: ...), and prints the medians: time per
step (the run loop's wall time / steps, including the last frame), speedup and parallel
efficiency against 1 rank of the same variant, imbalance (max/mean owned grains at the
last rebalance check) and the share of the loop spent in halo exchange (update_ghosts +
build_ghosts, max over ranks; it includes waiting for a slower rank) from the run summary's
'domain:' line, and the reductions and point-to-point messages a step of the busiest rank from
its 'comm per step' line (a 1-rank run has none: "-", an empty CSV cell). The same command
works on a cluster (give --mpirun your launcher).
CSV: bench/results/strong_scaling.csv.
"""
import argparse
import math
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _mpilib as L  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", default=[os.path.join(L.ROOT, "cases", "seed_tray_dashpot.toml")])
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mpirun", default="mpirun --oversubscribe")
    ap.add_argument("--mpi-args", action="append", default=None,
                    help="extra mpirun words after -np P; repeat for variants ('' = none)")
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE in the case's [simulation]")
    ap.add_argument("--granula", default=None)
    ap.add_argument("--csv", default="strong_scaling.csv")
    a = ap.parse_args()
    exe = a.granula or L.find_exe("granula", "GRANULA")
    ranks = [int(r) for r in a.ranks.split(",")]
    variants = a.mpi_args or [""]
    tmp = tempfile.mkdtemp(prefix="granula-scaling-")
    print("# strong scaling: %s; load average before %s; %d cores visible" % (exe, " ".join(L.load()), os.cpu_count()))
    header = ["case", "mpi_args", "ranks", "s_per_step", "speedup", "efficiency", "imbalance", "halo_share",
              "ghosts_per_rank", "halo_bytes_per_step", "reductions_per_step", "messages_per_step", "runs"]
    rows = []
    for case in a.cases:
        path = L.variant(case, a.set, tmp)
        name = os.path.basename(case) + ("[" + ",".join(a.set) + "]" if a.set else "")
        for var in variants:
            res = {p: [] for p in ranks}
            for _ in range(a.repeat):
                for p in ranks:
                    r = L.run_case(exe, path, p, a.steps, a.mpirun, var)
                    res[p].append(r)
                    print("  %s  %-28s P=%d  %.4g s/step  halo %.1f%%  imbalance %.3f" %
                          (name, var or "-", p, r["s_per_step"], 100 * r["halo_share"], r["imbalance"]), flush=True)
            base = L.median([r["s_per_step"] for r in res[ranks[0]]]) * ranks[0]
            for p in ranks:
                t = L.median([r["s_per_step"] for r in res[p]])
                comm = [L.median([r[k] for r in res[p]]) for k in ("reductions", "messages")]
                comm = ["-" if math.isnan(v) else v for v in comm]  # (no 'comm per step' line: 1 rank)
                rows.append([name, var or "-", p, t, base / t, base / t / p,
                             L.median([r["imbalance"] for r in res[p]]),
                             L.median([r["halo_share"] for r in res[p]]),
                             L.median([r["ghosts_mean"] for r in res[p]]),
                             L.median([r["halo_bytes"] for r in res[p]])] + comm + [len(res[p])])
    print("# load average after %s" % " ".join(L.load()))
    L.print_table(header, rows)
    print("csv:", L.write_csv(a.csv, header, [r[:10] + ["" if v == "-" else v for v in r[10:12]] + r[12:]
                                              for r in rows]))


if __name__ == "__main__":
    main()
