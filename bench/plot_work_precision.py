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
    # steps: the accepted steps plus the rejected ones (each costs its evaluations too)
    data[(r["scene"], r["integrator"])].append((float(r["param"]), int(r["steps"]) + int(r["rejected"]), float(r["cpu_s"]), float(r["error"])))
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

# rk2_adaptive against fixed rk2 at equal error: each curve's work (force evaluations, rejected
# steps included; and CPU seconds) interpolated log-log at a few errors inside both ranges.
def at_error(pts, e, idx):
    for a, b in zip(pts, pts[1:]):
        if (a[3] - e) * (b[3] - e) <= 0 and a[3] != b[3] and a[3] > 0 and b[3] > 0:
            t = math.log(e / a[3]) / math.log(b[3] / a[3])
            return math.exp(math.log(a[idx]) + t * (math.log(b[idx]) - math.log(a[idx])))
    return None
for sc in scenes:
    fixed = sorted(((p[0], 2 * p[1], p[2], p[3]) for p in data.get((sc, "rk2"), [])), key=lambda p: p[1])
    adap = sorted(((p[0], 2 * p[1], p[2], p[3]) for p in data.get((sc, "rk2_adaptive"), [])), key=lambda p: p[1])
    if not fixed or not adap:
        continue
    lo = max(min(p[3] for p in fixed), min(p[3] for p in adap))
    hi = min(max(p[3] for p in fixed), max(p[3] for p in adap))
    if not (lo < 0.5 * hi):  # no common range (the chaotic 0.2 s bed: every error ~2 r)
        continue
    out = []
    for k in range(5):
        e = math.exp(math.log(hi) + (math.log(lo) - math.log(hi)) * (k + 0.5) / 5)
        ef, ea = at_error(fixed, e, 1), at_error(adap, e, 1)
        cf, ca = at_error(fixed, e, 2), at_error(adap, e, 2)
        if ef and ea and cf and ca:
            out.append(f"{e:.1e}: {ef / ea:.2f}x evals, {cf / ca:.2f}x cpu")
    print(f"rk2 / rk2_adaptive {sc:18s} " + "; ".join(out))
