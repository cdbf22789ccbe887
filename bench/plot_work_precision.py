#!/usr/bin/python3
"""Log-log work-precision plot (error vs CPU time, one curve per integrator and scene) from
bench/results/work_precision.csv; prints the observed order (slope of log error against log
step) of each fixed-step integrator per scene and the cheapest integrator at 1e-2, 1e-4, 1e-6."""
import csv, math, sys
from collections import defaultdict
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

path = sys.argv[1] if len(sys.argv) > 1 else "bench/results/work_precision.csv"
rows = list(csv.DictReader(open(path)))
data = defaultdict(list)
for r in rows:
    data[(r["scene"], r["integrator"])].append((float(r["param"]), int(r["steps"]), float(r["cpu_s"]), float(r["error"])))
scenes = sorted({s for s, _ in data})
fig, axes = plt.subplots(1, len(scenes), figsize=(4 * len(scenes), 4), squeeze=False)
for ax, sc in zip(axes[0], scenes):
    for integ in ("rk2", "verlet", "rk4", "rk2_adaptive", "rk2_sampled", "verlet_sampled", "rk2_matched", "verlet_matched"):
        pts = sorted(data.get((sc, integ), []), key=lambda p: p[1])
        pts = [p for p in pts if p[3] > 0 and math.isfinite(p[3])]
        if not pts:
            continue
        # CPU time below the clock's resolution: use the step count x evaluations as work
        ax.loglog([max(p[2], 1e-4) for p in pts], [p[3] for p in pts], "x--" if "sampled" in integ else ("s:" if "matched" in integ else "o-"), label=integ)
    ax.set_title(sc); ax.set_xlabel("CPU s"); ax.set_ylabel("error"); ax.grid(True, which="both", alpha=.3)
axes[0][0].legend()
fig.tight_layout()
fig.savefig(path.replace(".csv", ".png"), dpi=90)
for sc in scenes:
    for integ in ("rk2", "verlet", "rk4", "rk2_sampled", "verlet_sampled", "rk2_matched", "verlet_matched"):
        pts = sorted(data.get((sc, integ), []))
        if not pts:
            continue
        sl = [math.log(b[3] / a[3]) / math.log(b[0] / a[0]) for a, b in zip(pts, pts[1:]) if a[3] > 0 and b[3] > 0 and b[3] < 1 and a[3] < 1]
        print(f"order {sc:18s} {integ:7s} " + " ".join(f"{s:5.2f}" for s in sl))
    for lvl in (1e-2, 1e-4, 1e-6):
        best = None
        for integ in ("rk2", "verlet", "rk4", "rk2_adaptive", "rk2_matched", "verlet_matched"):
            ok = [p for p in data.get((sc, integ), []) if p[3] <= lvl]
            if ok:
                w = min(p[1] * (4 if integ == "rk4" else 1 if integ.startswith("verlet") else 2) for p in ok)
                if best is None or w < best[1]:
                    best = (integ, w)
        print(f"cheapest {sc:18s} at {lvl:.0e}: {best[0] if best else 'none'} ({best[1] if best else '-'} force evaluations)")
