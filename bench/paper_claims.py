#!/usr/bin/python3
"""The paper's claims on the seed tray, measured: outflow per hole over time, the outflow
rate over the steady part, and the packing fraction of the bed, for the monodisperse
(cases/seed_tray_dashpot.toml) and the polydisperse (cases/seed_tray_polydisperse.toml) media,
both with the normal dashpot, over several seeds.

Each run is `granula run CASE --until T` on a temporary copy of the case whose
[simulation] seed is replaced. It reads the hole counters at every frame and the frames'
positions, radii and wall offsets through the granula Python module (python/granula).

Definitions
-----------
outflow rate   least-squares slope of the cumulative count (per hole, and all holes
               together) against time over the steady part t >= --steady-from (default
               0.5 s: the grains that sat over the holes at t = 0 have dropped out by then).
packing        phi = (sum of pi r^2 of the disks whose centres lie in W) / |W|, with the
fraction       window W = { 0.05 <= x <= 0.45, 0.05 <= y <= H - 0.04 } (at least 6 grain
               diameters from the side walls and the floor) minus the vertical bands
               |x - x_hole| < 0.036 (1.5 hole widths) above each hole, where the drainage
               funnels are. H, the free surface, is the 99th percentile of the centre heights
               of the grains in the tray (0 <= x <= 0.5, y < 0.55: below the hopper).
               The box moves with the tray's offset (wall_offset of the floor). The estimator
               is unbiased for a statistically uniform bed whatever the window's shape.
               phi is averaged over the frames with t >= --steady-from; the spread quoted is
               over seeds (sample standard deviation).

Writes bench/results/paper_claims.csv (one row per case and seed, then mean and std rows),
bench/results/paper_claims_outflow.csv (cumulative counts over time, mean over seeds) and
bench/results/paper_claims.png (cumulative outflow against time, both media).
"""
import argparse
import csv
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
import granula  # noqa: E402  (python/granula)
CASES = {"mono": "cases/seed_tray_dashpot.toml", "poly": "cases/seed_tray_polydisperse.toml"}
HOLES_X = [0.125, 0.25, 0.375]  # both cases
TRAY_LEN = 0.5


def seeded_copy(case_path, seed, tmp):
    text = open(case_path).read()
    new, n = re.subn(r"(?m)^seed\s*=\s*\d+", "seed = %d" % seed, text)
    if n != 1:
        raise SystemExit("%s: expected one 'seed = N' line in [simulation]" % case_path)
    out = os.path.join(tmp, "%s_seed%d.toml" % (os.path.splitext(os.path.basename(case_path))[0], seed))
    with open(out, "w") as f:
        f.write(new)
    return out


def run_case(exe, case, out_dir, until):
    t0 = time.time()
    cmd = [exe, "run", case, "--out", out_dir, "--overwrite", "--until", repr(until), "--no-progress"]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        sys.stderr.write(p.stdout)
        raise SystemExit("granula failed (%d): %s" % (p.returncode, " ".join(cmd)))
    return time.time() - t0, p.stdout


def read_counters(d):
    c = granula.open(d).counters
    if c is None:
        raise SystemExit("%s: no hole counters (the case has no tray holes)" % d)
    return c.time, c.counts


def slope(t, y):
    if len(t) < 2:
        return float("nan")
    a = np.vstack([t, np.ones_like(t)]).T
    return float(np.linalg.lstsq(a, y, rcond=None)[0][0])


def packing(d, steady_from):
    phis, surfaces = [], []
    for fr in granula.open(d).frames:
        if fr.time < steady_from:
            continue
        x, r = fr.position, fr.radius
        off = fr.wall_offset[0] if "wall_offset" in fr else np.zeros(2)
        px = x[:, 0] - off[0]  # in the tray's frame (the floor is wall 0)
        py = x[:, 1] - off[1]
        in_tray = (px >= 0) & (px <= TRAY_LEN) & (py >= 0) & (py < 0.55)
        if in_tray.sum() < 50:
            continue
        H = float(np.percentile(py[in_tray], 99))
        y0, y1, x0, x1, band = 0.05, H - 0.04, 0.05, 0.45, 0.036
        if y1 <= y0 + 0.02:
            continue
        inw = (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
        for hx in HOLES_X:
            inw &= np.abs(px - hx) >= band
        width = (x1 - x0) - sum(max(0.0, min(x1, hx + band) - max(x0, hx - band))
                                for hx in HOLES_X)
        phis.append(float(np.sum(math.pi * r[inw] ** 2) / (width * (y1 - y0))))
        surfaces.append(H)
    return phis, surfaces


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.path.join(ROOT, "build", "granula"))
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run (default 2)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--steady-from", type=float, default=0.5, help="start of the steady part, s (default 0.5)")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (default 1)")
    ap.add_argument("--results", default=os.path.join(HERE, "results"))
    ap.add_argument("--keep", help="keep the run directories under this folder")
    ap.add_argument("--reuse", action="store_true",
                    help="with --keep: analyse the runs already there (same duration) instead of running them")
    a = ap.parse_args()
    if not os.access(a.exe, os.X_OK):
        raise SystemExit("no granula executable at %s (build it, or pass --exe)" % a.exe)
    os.makedirs(a.results, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="paper_claims_")
    work = a.keep or tmp

    # ---- run ----
    jobs = []
    for key, rel in CASES.items():
        for s in a.seeds:
            case = seeded_copy(os.path.join(ROOT, rel), s, tmp)
            jobs.append((key, s, case, os.path.join(work, "%s_seed%d" % (key, s))))
    wall = {}
    pending = list(jobs)
    if a.reuse:
        if not a.keep:
            raise SystemExit("--reuse needs --keep DIR")
        for j in list(pending):
            if os.path.exists(os.path.join(j[3], "granula.h5")) and os.path.exists(os.path.join(j[3], "counters.csv")):
                wall[(j[0], j[1])] = float("nan")
                pending.remove(j)
    running = []
    while pending or running:
        while pending and len(running) < a.jobs:
            key, s, case, d = pending.pop(0)
            cmd = [a.exe, "run", case, "--out", d, "--overwrite", "--until", repr(a.duration), "--no-progress"]
            print("running %s seed %d for %g s ..." % (key, s, a.duration), flush=True)
            running.append(((key, s), time.time(), subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)))
        time.sleep(0.5)
        for item in list(running):
            ks, t0, p = item
            if p.poll() is None:
                continue
            out = p.stdout.read()
            if p.returncode != 0:
                sys.stderr.write(out)
                raise SystemExit("granula failed (%d) for %s seed %d" % (p.returncode, ks[0], ks[1]))
            wall[ks] = time.time() - t0
            print("  %s seed %d done in %.0f s" % (ks[0], ks[1], wall[ks]), flush=True)
            running.remove(item)

    # ---- analyse ----
    rows, series = [], {}
    for key, s, case, d in jobs:
        t, c = read_counters(d)
        steady = t >= a.steady_from
        tot = c.sum(axis=1)
        rates = [slope(t[steady], c[steady, h]) for h in range(c.shape[1])]
        phis, surf = packing(d, a.steady_from)
        rows.append({
            "case": key, "seed": s, "duration_s": a.duration, "wall_s": round(wall[(key, s)], 1),
            **{"hole_%d_total" % (h + 1): int(c[-1, h]) for h in range(c.shape[1])},
            "total": int(tot[-1]),
            **{"rate_hole_%d_per_s" % (h + 1): rates[h] for h in range(c.shape[1])},
            "rate_total_per_s": slope(t[steady], tot[steady]),
            "phi": float(np.mean(phis)) if phis else float("nan"),
            "phi_frame_std": float(np.std(phis)) if phis else float("nan"),
            "frames_used": len(phis),
            "surface_m": float(np.mean(surf)) if surf else float("nan"),
        })
        series[(key, s)] = (t, c)

    fields = list(rows[0].keys())
    summary = []
    for key in CASES:
        rs = [r for r in rows if r["case"] == key]
        for stat, fn in (("mean", np.mean), ("std", lambda v: np.std(v, ddof=1) if len(v) > 1 else 0.0)):
            row = {"case": key, "seed": stat}
            for f in fields[2:]:
                row[f] = float(fn([r[f] for r in rs]))
            summary.append(row)
    with open(os.path.join(a.results, "paper_claims.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows + summary:
            w.writerow({k: (("%.6g" % v) if isinstance(v, float) else v) for k, v in r.items()})

    # Cumulative counts over time (mean over seeds, on the common frame times).
    with open(os.path.join(a.results, "paper_claims_outflow.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "time", "hole_1", "hole_2", "hole_3", "total"])
        for key in CASES:
            ts = [series[(key, s)][0] for s in a.seeds]
            n = min(len(x) for x in ts)
            mean = np.mean([series[(key, s)][1][:n] for s in a.seeds], axis=0)
            for i in range(n):
                w.writerow([key, "%.4f" % ts[0][i]] + ["%.2f" % v for v in mean[i]] + ["%.2f" % mean[i].sum()])

    # ---- print ----
    print("\nduration %g s simulated per run, seeds %s, steady part t >= %g s" % (a.duration, a.seeds, a.steady_from))
    print("\ncumulative outflow per hole (mean over seeds):")
    for key in CASES:
        t, _ = series[(key, a.seeds[0])]
        n = min(len(series[(key, s)][0]) for s in a.seeds)
        mean = np.mean([series[(key, s)][1][:n] for s in a.seeds], axis=0)
        print("  %s:   t[s]  hole_1  hole_2  hole_3   total" % key)
        step = max(1, int(round(0.25 / (t[1] - t[0])))) if n > 1 else 1
        for i in list(range(0, n, step)) + ([n - 1] if (n - 1) % step else []):
            print("        %5.2f  %6.1f  %6.1f  %6.1f  %6.1f" % (t[i], *mean[i], mean[i].sum()))
    print("\nper seed:")
    for r in rows:
        print("  %-4s seed %d: counts %s  rate %.1f grains/s (holes %s)  phi %.4f (+- %.4f over %d frames)  surface %.3f m  [%.0f s wall]" % (
            r["case"], r["seed"], [r["hole_%d_total" % (h + 1)] for h in range(3)], r["rate_total_per_s"],
            ", ".join("%.1f" % r["rate_hole_%d_per_s" % (h + 1)] for h in range(3)), r["phi"], r["phi_frame_std"],
            r["frames_used"], r["surface_m"], r["wall_s"]))
    print("\nmean +- std over seeds:")
    for key in CASES:
        m = next(r for r in summary if r["case"] == key and r["seed"] == "mean")
        sd = next(r for r in summary if r["case"] == key and r["seed"] == "std")
        print("  %-4s outflow rate %.1f +- %.1f grains/s (holes: %s); packing fraction %.4f +- %.4f" % (
            key, m["rate_total_per_s"], sd["rate_total_per_s"],
            ", ".join("%.1f +- %.1f" % (m["rate_hole_%d_per_s" % (h + 1)], sd["rate_hole_%d_per_s" % (h + 1)]) for h in range(3)),
            m["phi"], sd["phi"]))

    # ---- plot ----
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    colors = ["tab:blue", "tab:orange", "tab:green"]
    for ax, key in zip(axes, CASES):
        for s in a.seeds:
            t, c = series[(key, s)]
            for h in range(c.shape[1]):
                ax.plot(t, c[:, h], color=colors[h], alpha=0.6, lw=1, label="hole %d" % (h + 1) if s == a.seeds[0] else None)
            ax.plot(t, c.sum(axis=1), color="k", alpha=0.6, lw=1.2, label="all holes" if s == a.seeds[0] else None)
        ax.set_title("%s (%s), %d seeds" % (key, CASES[key], len(a.seeds)))
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("grains counted (cumulative)")
    axes[0].legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(os.path.join(a.results, "paper_claims.png"), dpi=120)
    print("\nwrote %s/paper_claims.csv, paper_claims_outflow.csv, paper_claims.png" % a.results)
    if not a.keep:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
