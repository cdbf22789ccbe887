#!/usr/bin/python3
"""The paper's claim on the seed tray, measured: "polydisperse media pack more densely under
vibration and flow out of the holes more slowly". Each medium runs over several seeds; the
outflow per hole over time, the outflow rates in grains, volume and mass per second, and the
packing fraction of the bed, settled (the tray at rest) and shaken.

The media (all with the normal dashpot of cases/seed_tray_dashpot.toml, one case each):
  mono       cases/seed_tray_dashpot.toml       2D, disks of r = 0.4 cm
  poly       cases/seed_tray_polydisperse.toml  2D, r uniform in 0.3-0.5 cm, two densities
  ratio3     cases/seed_tray_ratio3.toml        2D, r uniform in 0.2-0.6 cm (1:3)
  mono3d     cases/seed_tray_3d.toml            3D, balls of r = 0.4 cm in a 5 cm deep tray
  poly3d     cases/seed_tray_3d_polydisperse.toml  3D, r uniform in 0.3-0.5 cm
  ratio3_3d  cases/seed_tray_3d_ratio3.toml     3D, r uniform in 0.2-0.6 cm (1:3)

Each run is `granula run CASE --until T` on a temporary copy of the case whose [simulation]
seed is replaced; the settled runs also replace the tray's motion by `type = "static"` and
run --settle seconds (default 0.5). The frames are read through the granula Python module.

Definitions
-----------
outflow rate   least-squares slope of the cumulative outflow against time over the steady
               part t >= --steady-from (default 0.5 s): in grains (the hole counters), and
               in volume and mass (the grains that leave between two frames, by their
               radius and density; a 2D "volume" is the disks' area, their mass that of a
               cylinder 2r long, as the cases weigh them).
packing        phi = (sum of the volumes of the grains whose centres lie in W) / |W|, with the
fraction       window W = { 0.05 <= x <= 0.45, 2.5 d <= y <= H - 2 d } (and the tray's whole
               depth in 3D; d the largest diameter) minus the vertical bands |x - x_hole| <
               0.036 above each hole. H, the free surface, is the median over columns 2 d
               wide (the holes' bands left out) of each column's highest grain centre in
               the tray (0 <= x <= 0.5, below the hopper: 2D y < 0.55, 3D below its outlet
               less 1 cm), robust to the hopper's stream and to splashes. The box moves
               with the tray's offset. Shaken: the mean over the frames with t >=
               --steady-from; settled: over the frames of the settled run with t >= 0.8
               --settle.
spread         the standard error of the mean over the seeds.

Writes bench/results/paper_claims.csv (one row per medium and seed, then mean and standard
error rows), bench/results/paper_claims_outflow.csv (cumulative counts over time, mean over
seeds) and bench/results/paper_claims.png (cumulative outflow against time).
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
import tomllib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
import granula  # noqa: E402  (python/granula)
CASES = {
    "mono": "cases/seed_tray_dashpot.toml",
    "poly": "cases/seed_tray_polydisperse.toml",
    "ratio3": "cases/seed_tray_ratio3.toml",
    "mono3d": "cases/seed_tray_3d.toml",
    "poly3d": "cases/seed_tray_3d_polydisperse.toml",
    "ratio3_3d": "cases/seed_tray_3d_ratio3.toml",
}
HOLES_X = [0.125, 0.25, 0.375]  # every case
TRAY_LEN = 0.5


def seeded_copy(case_path, seed, tmp, settled=False, dt=None):
    text = open(case_path).read()
    new, n = re.subn(r"(?m)^seed\s*=\s*\d+", "seed = %d" % seed, text)
    if n != 1:
        raise SystemExit("%s: expected one 'seed = N' line in [simulation]" % case_path)
    tag = ""
    if dt is not None:
        new, n = re.subn(r"(?m)^dt\s*=\s*[-+0-9.eE]+", "dt = %r" % dt, new)
        if n != 1:
            raise SystemExit("%s: expected one 'dt = ...' line in [simulation]" % case_path)
        tag = "_dt%g" % dt
    if settled:
        new, n = re.subn(r"(?m)^motion\s*=\s*\{[^}]*\}", 'motion = { type = "static" }', new)
        if n != 1:
            raise SystemExit("%s: expected one 'motion = { ... }' line in [tray]" % case_path)
        tag += "_settled"
    out = os.path.join(tmp, "%s_seed%d%s.toml" % (os.path.splitext(os.path.basename(case_path))[0], seed, tag))
    with open(out, "w") as f:
        f.write(new)
    return out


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


def grain_volume(r, dim):
    return math.pi * r ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * r ** 3


def free_surface(px, py, bin_width):
    """The bed's free surface: the median over columns bin_width wide across the window (the
    holes' bands left out) of each column's highest centre. Robust to a hopper's stream and
    to splashes, which reach above a few columns only."""
    tops = []
    for a in np.arange(0.05, 0.45, bin_width):
        b = a + bin_width
        if any(abs(0.5 * (a + b) - hx) < 0.036 for hx in HOLES_X):
            continue
        sel = (px >= a) & (px < b)
        if sel.sum():
            tops.append(float(py[sel].max()))
    return float(np.median(tops)) if tops else float("nan")


def packing(d, steady_from, depth=None, y_cut=0.55):
    """phi over the frames at t >= steady_from (and the free surfaces); 3D needs the tray's depth.
    Grains above y_cut (the hopper's) are not in the bed."""
    phis, surfaces = [], []
    for fr in granula.open(d).frames:
        if fr.time < steady_from:
            continue
        x, r = fr.position, fr.radius
        dim = x.shape[1]
        off = fr.wall_offset[0] if "wall_offset" in fr else np.zeros(dim)
        px = x[:, 0] - off[0]  # in the tray's frame (the floor is wall 0)
        py = x[:, 1] - off[1]
        in_tray = (px >= 0) & (px <= TRAY_LEN) & (py >= 0) & (py < y_cut)
        if in_tray.sum() < 50:
            continue
        dmax = 2 * float(r.max())
        H = free_surface(px[in_tray], py[in_tray], 2 * dmax)
        # (at least 2.5 largest diameters from the floor and 2 below the surface: their layering)
        y0, y1, x0, x1, band = 2.5 * dmax, H - 2 * dmax, 0.05, 0.45, 0.036
        if not (y1 > y0 + dmax):
            continue
        inw = (px >= x0) & (px <= x1) & (py >= y0) & (py <= y1)
        for hx in HOLES_X:
            inw &= np.abs(px - hx) >= band
        width = (x1 - x0) - sum(max(0.0, min(x1, hx + band) - max(x0, hx - band)) for hx in HOLES_X)
        size = width * (y1 - y0) * (depth if dim == 3 else 1.0)
        phis.append(float(np.sum(grain_volume(r[inw], dim)) / size))
        surfaces.append(H)
    return phis, surfaces


def densities(case_file):
    """Per grain id, its material's density: the [[particles]] blocks take consecutive ids in
    their order (checked against the first frame's positions by the caller)."""
    c = tomllib.load(open(case_file, "rb"))
    rho = {m.get("name", "material%d" % i): float(m["density"]) for i, m in enumerate(c["material"])}
    first = float(c["material"][0]["density"])
    out, blocks = [], []
    for b in c.get("particles", []):
        n = int(b.get("count", len(b.get("positions", []))))
        out += [rho.get(b.get("material"), first)] * n
        blocks.append(b)
    return np.array(out), blocks, c


def outflow_volume_mass(d, case_file, dim):
    """Cumulative volume and mass of the grains gone from the tray at each frame time."""
    rho, blocks, c = densities(case_file)
    res = granula.open(d)
    frames = list(res.frames)
    f0 = frames[0]
    # The id order of the blocks: each block's ids start where the previous ones end (check
    # a block with a region: its grains' centres lie in it).
    start = 0
    for b in blocks:
        n = int(b.get("count", len(b.get("positions", []))))
        reg = b.get("region")
        if reg:
            ids = f0["id"]
            sel = (ids >= start) & (ids < start + n)
            lo, hi = np.array(reg["min"]), np.array(reg["max"])
            p = f0.position[sel]
            if sel.sum() and not np.all((p >= lo - 1e-9) & (p <= hi + 1e-9)):
                raise SystemExit("%s: the ids of a [[particles]] block are not consecutive: no per-grain density" % d)
        start += n
    t, vol, mass = [f0.time], [0.0], [0.0]
    prev_ids, prev_r = f0["id"], f0.radius
    for fr in frames[1:]:
        gone = ~np.isin(prev_ids, fr["id"])
        v = grain_volume(prev_r[gone], dim)
        m = rho[prev_ids[gone]] * v * (2 * prev_r[gone] if dim == 2 else 1.0)
        t.append(fr.time)
        vol.append(vol[-1] + float(v.sum()))
        mass.append(mass[-1] + float(m.sum()))
        prev_ids, prev_r = fr["id"], fr.radius
    return np.array(t), np.array(vol), np.array(mass), c


def run_all(exe, jobs, n_jobs, wall):
    """Runs (key, seed, case, out dir, until) jobs n_jobs at a time; records each run's wall
    time in wall[(key, seed)] and in DIR/wall_s, and its output in DIR/run.log."""
    pending, running = list(jobs), []
    while pending or running:
        while pending and len(running) < n_jobs:
            key, s, case, d, until = pending.pop(0)
            cmd = [exe, "run", case, "--out", d, "--overwrite", "--until", repr(until), "--no-progress"]
            print("running %s seed %d for %g s ..." % (key, s, until), flush=True)
            running.append(((key, s, d), time.time(), subprocess.Popen(cmd, stdout=subprocess.PIPE,
                                                                          stderr=subprocess.STDOUT, text=True)))
        time.sleep(0.5)
        for item in list(running):
            (key, s, d), t0, p = item
            if p.poll() is None:
                continue
            out = p.stdout.read()
            if p.returncode != 0:
                sys.stderr.write(out)
                raise SystemExit("granula failed (%d) for %s seed %d" % (p.returncode, key, s))
            wall[(key, s)] = time.time() - t0
            with open(os.path.join(d, "run.log"), "w") as f:
                f.write(out)
            with open(os.path.join(d, "wall_s"), "w") as f:
                f.write("%.3f\n" % wall[(key, s)])
            print("  %s seed %d done in %.0f s" % (key, s, wall[(key, s)]), flush=True)
            running.remove(item)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.environ.get("GRANULA") or os.path.join(ROOT, "build", "granula"))
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--duration", type=float, default=2.0, help="simulated seconds per shaken run (default 2)")
    ap.add_argument("--settle", type=float, default=1.0, help="simulated seconds per settled run (default 1; 0: none)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--steady-from", type=float, default=0.5, help="start of the steady part, s (default 0.5)")
    ap.add_argument("--dt", type=float, help="every case's step replaced by this one (its runs are kept apart)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--results", default=os.path.join(HERE, "results"))
    ap.add_argument("--keep", help="keep the run directories under this folder")
    ap.add_argument("--reuse", action="store_true", help="with --keep: analyse the runs already there")
    a = ap.parse_args()
    if not os.access(a.exe, os.X_OK):
        raise SystemExit("no granula executable at %s (build it, or pass --exe)" % a.exe)
    os.makedirs(a.results, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="paper_claims_")
    work = a.keep or tmp

    # ---- run ----
    jobs, cases = [], {}
    sfx = "_dt%g" % a.dt if a.dt else ""
    for key in a.cases:
        for s in a.seeds:
            cases[(key, s)] = seeded_copy(os.path.join(ROOT, CASES[key]), s, tmp, dt=a.dt)
            jobs.append((key, s, cases[(key, s)], os.path.join(work, "%s_seed%d%s" % (key, s, sfx)), a.duration))
            if a.settle > 0:
                jobs.append((key + "@settled", s, seeded_copy(os.path.join(ROOT, CASES[key]), s, tmp, True, a.dt),
                             os.path.join(work, "%s_seed%d%s_settled" % (key, s, sfx)), a.settle))
    wall = {}
    todo = []
    for j in jobs:
        if a.reuse and os.path.exists(os.path.join(j[3], "wall_s")):
            wall[(j[0], j[1])] = float(open(os.path.join(j[3], "wall_s")).read())
        else:
            todo.append(j)
    # the longest first (the 3D cases), so that the two cores stay busy to the end
    todo.sort(key=lambda j: ("3d" not in j[0], "@settled" in j[0]))
    run_all(a.exe, todo, a.jobs, wall)

    # ---- analyse ----
    rows, series = [], {}
    for key in a.cases:
        for s in a.seeds:
            d = os.path.join(work, "%s_seed%d%s" % (key, s, sfx))
            t, c = read_counters(d)
            steady = t >= a.steady_from
            tot = c.sum(axis=1)
            tf, vol, mass, cfg = outflow_volume_mass(d, cases[(key, s)], cfg_dim(cases[(key, s)]))
            dim = int(cfg["simulation"]["dimension"])
            depth = float(cfg["tray"].get("depth", 0.0)) if dim == 3 else None
            y_cut = 0.55 if dim == 2 else float(cfg["hopper"][0]["outlet_y"]) - 0.01
            sf = tf >= a.steady_from
            phis, surf = packing(d, a.steady_from, depth, y_cut)
            settled = float("nan")
            if a.settle > 0:
                ps, _ = packing(os.path.join(work, "%s_seed%d%s_settled" % (key, s, sfx)), 0.8 * a.settle, depth, y_cut)
                settled = float(np.mean(ps)) if ps else float("nan")
            rows.append({
                "case": key, "seed": s, "dimension": dim, "duration_s": a.duration, "wall_s": round(wall[(key, s)], 1),
                **{"hole_%d_total" % (h + 1): int(c[-1, h]) for h in range(c.shape[1])},
                "total": int(tot[-1]),
                "rate_grains_per_s": slope(t[steady], tot[steady]),
                "rate_volume_per_s": slope(tf[sf], vol[sf]),
                "rate_mass_per_s": slope(tf[sf], mass[sf]),
                "phi_shaken": float(np.mean(phis)) if phis else float("nan"),
                "phi_settled": settled,
                "surface_m": float(np.mean(surf)) if surf else float("nan"),
            })
            series[(key, s)] = (t, c)

    fields = list(rows[0].keys())
    summary = []
    for key in a.cases:
        rs = [r for r in rows if r["case"] == key]
        n = len(rs)
        for stat, fn in (("mean", np.mean),
                         ("se", lambda v: np.std(v, ddof=1) / math.sqrt(len(v)) if len(v) > 1 else math.nan)):
            row = {"case": key, "seed": stat}
            for f in fields[2:]:
                row[f] = float(fn([r[f] for r in rs]))
            row["seeds"] = n
            summary.append(row)
    with open(os.path.join(a.results, "paper_claims.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields + ["seeds"])
        w.writeheader()
        for r in rows + summary:
            # (one seed: no standard error, an empty cell)
            w.writerow({k: (("" if math.isnan(v) else "%.6g" % v) if isinstance(v, float) else v) for k, v in r.items()})
    with open(os.path.join(a.results, "paper_claims_outflow.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "time", "hole_1", "hole_2", "hole_3", "total"])
        for key in a.cases:
            n = min(len(series[(key, s)][0]) for s in a.seeds)
            t0 = series[(key, a.seeds[0])][0]
            mean = np.mean([series[(key, s)][1][:n] for s in a.seeds], axis=0)
            for i in range(n):
                w.writerow([key, "%.4f" % t0[i]] + ["%.2f" % v for v in mean[i]] + ["%.2f" % mean[i].sum()])

    # ---- print ----
    one = len(a.seeds) == 1  # (one seed: no standard error)
    print("\n%g s shaken and %g s settled per run, seeds %s, steady part t >= %g s; %s"
          % (a.duration, a.settle, a.seeds, a.steady_from,
             "1 seed: its values, no error" if one else "mean +- standard error over seeds"))
    print("| medium | case | grains/s | volume/s | mass/s | phi settled | phi shaken |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for key in a.cases:
        m = next(r for r in summary if r["case"] == key and r["seed"] == "mean")
        se = next(r for r in summary if r["case"] == key and r["seed"] == "se")
        unit = "m^2" if m["dimension"] == 2 else "m^3"

        def pm(f, fm, fs, u=""):  # mean +- standard error (and the unit); one seed has none
            return (fm % m[f]) + ("" if one else " +- " + (fs % se[f])) + u

        print("| %s | %s | %s | %s | %s | %s | %s |" % (
            key, CASES[key], pm("rate_grains_per_s", "%.1f", "%.1f"),
            pm("rate_volume_per_s", "%.3e", "%.1e", " " + unit), pm("rate_mass_per_s", "%.3e", "%.1e", " kg"),
            pm("phi_settled", "%.4f", "%.4f"), pm("phi_shaken", "%.4f", "%.4f")))

    # ---- plot ----
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(a.cases), figsize=(3.6 * len(a.cases), 3.8), sharey=False, squeeze=False)
    colors = ["tab:blue", "tab:orange", "tab:green"]
    for ax, key in zip(axes[0], a.cases):
        for s in a.seeds:
            t, c = series[(key, s)]
            for h in range(c.shape[1]):
                ax.plot(t, c[:, h], color=colors[h % 3], alpha=0.5, lw=0.8, label="hole %d" % (h + 1) if s == a.seeds[0] else None)
            ax.plot(t, c.sum(axis=1), color="k", alpha=0.6, lw=1.0, label="all holes" if s == a.seeds[0] else None)
        ax.set_title("%s, %d seeds" % (key, len(a.seeds)), fontsize=9)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("grains counted (cumulative)")
    axes[0][0].legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(a.results, "paper_claims.png"), dpi=110)
    print("\nwrote %s/paper_claims.csv, paper_claims_outflow.csv, paper_claims.png" % a.results)
    if not a.keep:
        shutil.rmtree(tmp, ignore_errors=True)


def cfg_dim(case_file):
    return int(tomllib.load(open(case_file, "rb"))["simulation"]["dimension"])


if __name__ == "__main__":
    main()
