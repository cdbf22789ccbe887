#!/usr/bin/python3
"""The seed tray at stiffer contacts, with and without a dashpot, and at smaller steps: do the
observables a user reads from the default job depend on the choices the paper leaves open?
The base is cases/seed_tray_dashpot.toml (k = 1e4 N/m, zeta = 0.3, dt = 2e-5 s); zeta = 0 at
dt = 5e-6 s is the default job, cases/seed_tray.toml.

Each variant replaces, in a temporary copy of the case, the material's `stiffness`, its
`damping_ratio`, its `viscosity`, the step `dt` and the `seed`, writes the contacts of every
5th frame, and runs `granula run COPY --until T`. The step follows the stiffness at a fixed
number of steps per binary contact (dt = dt_1e4 sqrt(1e4 / k)) unless a variant gives it.

Observables (over the steady part t >= --steady-from, default 0.5 s; definitions as in
bench/paper_claims.py, whose estimators this reuses):
  rate        outflow rate per hole and in all (least-squares slope of the counters), grains/s
  phi         packing fraction of the bed away from the walls and the holes' funnels
  com_amp     the bed's horizontal centre-of-mass motion in the tray's frame: sqrt(2) x the
              standard deviation of x_com - x_tray over the frames (the amplitude of a
              sinusoid), mm; and com_y, its mean height, mm
  temp        the bed's granular temperature: the mean over grains of |v - v_com|^2 / 2, J/kg
              (the agitation the tray keeps up, without the tray's own motion)
  overlap     the largest overlap of the run (its summary line, over every step and contact)
              and the 99th percentile of all contacts' overlaps pooled over the steady
              contact frames, in shells (the thinner shell of the pair; a wall contact: the
              grain's)
  wall_s      the run's wall time

The spread quoted for each variant is the standard error of the mean over the seeds.

Writes bench/results/stiffness_convergence.csv (a row per run; --append adds the rows to the
file there instead of replacing it) and prints one table of means +- standard errors per
variant (one seed: no error). The variants are named on the command line
(--variants), or all of VARIANTS below.
"""
import argparse
import csv
import math
import os
import re
import shutil
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
sys.path.insert(0, HERE)
import granula  # noqa: E402  (python/granula)
from paper_claims import packing, read_counters, run_all, slope, TRAY_LEN  # noqa: E402

CASE = "cases/seed_tray_dashpot.toml"
DT_1E4 = 2.0e-5  # the case's step at k = 1e4 N/m: 24 steps per binary contact

# name: stiffness k (N/m), damping_ratio zeta, viscosity eta (1/s; None: the case's), step dt
# (s; None: DT_1E4 sqrt(1e4 / k)), friction law (None: the case's regularised one)
def V(k, zeta=0.3, eta=None, dt=None, friction=None):
    return {"k": k, "zeta": zeta, "eta": eta, "dt": dt, "friction": friction}


VARIANTS = {
    "k1e4": V(1.0e4),
    "k1e5": V(1.0e5),
    "k1e6": V(1.0e6),
    "k2e6": V(2.0e6),
    "k1e4_dt1e-5": V(1.0e4, dt=1.0e-5),
    "k1e4_dt5e-6": V(1.0e4, dt=5.0e-6),
    "paper_k1e4_dt5e-6": V(1.0e4, zeta=0.0, dt=5.0e-6),   # the paper's model: no dashpot
    "paper_k1e4_dt2.5e-6": V(1.0e4, zeta=0.0, dt=2.5e-6),
    "paper_k1e5_dt1.6e-6": V(1.0e5, zeta=0.0, dt=1.6e-6),
    # the paper's model near the stiff limit (check: RK2 with eta stable below 3.08e-7 s)
    "paper_k1e6_dt2.5e-7": V(1.0e6, zeta=0.0, dt=2.5e-7),
    # impacts within about a shell (check: 1.07 shells at 3.9 m/s; RK2 stable below 1.94e-7 s)
    "paper_k2e6_dt1.6e-7": V(2.0e6, zeta=0.0, dt=1.6e-7),
    # Coulomb's law capped at the force that stops the slip within the step (friction = "capped")
    "capped_k1e4": V(1.0e4, friction="capped"),
    "capped_k1e4_dt5e-6": V(1.0e4, dt=5.0e-6, friction="capped"),
    "capped_k1e5": V(1.0e5, friction="capped"),
    "capped_k2e6": V(2.0e6, friction="capped"),
    "capped_paper_k1e4_dt5e-6": V(1.0e4, zeta=0.0, dt=5.0e-6, friction="capped"),
}


def sub1(pattern, repl, text, what):
    new, n = re.subn(pattern, repl, text, count=1, flags=re.M)
    if n != 1:
        raise SystemExit("%s: no line for %s" % (CASE, what))
    return new


def variant_case(name, seed, tmp):
    v = VARIANTS[name]
    dt = v["dt"] if v["dt"] is not None else DT_1E4 * math.sqrt(1.0e4 / v["k"])
    text = open(os.path.join(ROOT, CASE)).read()
    text = sub1(r"^seed\s*=\s*\d+", "seed = %d" % seed, text, "seed")
    text = sub1(r"^stiffness\s*=\s*[-+0-9.eE]+", "stiffness = %r" % v["k"], text, "stiffness")
    text = sub1(r"^damping_ratio\s*=\s*[-+0-9.eE]+", "damping_ratio = %r" % v["zeta"], text, "damping_ratio")
    text = sub1(r"^dt\s*=\s*[-+0-9.eE]+", "dt = %r" % dt, text, "dt")
    if v["eta"] is not None:
        text = sub1(r"^viscosity\s*=\s*[-+0-9.eE]+", "viscosity = %r" % v["eta"], text, "viscosity")
    if v["friction"] is not None:
        text = sub1(r'^friction\s*=\s*"[a-z]+"', 'friction = "%s"' % v["friction"], text, "[contact] friction")
    if v["zeta"] == 0:  # (a [departures] dashpot needs one)
        text = re.sub(r"(?m)^dashpot\s*=.*$", "", text)
    text = sub1(r"^\[output\]", "[output]\ncontacts = 5", text, "[output]")
    path = os.path.join(tmp, "%s_seed%d.toml" % (name, seed))
    with open(path, "w") as f:
        f.write(text)
    return path, dt


def tray_frame(fr):
    x = fr.position
    off = fr.wall_offset[0] if "wall_offset" in fr else np.zeros(2)
    px, py = x[:, 0] - off[0], x[:, 1] - off[1]
    return px, py, (px >= 0) & (px <= TRAY_LEN) & (py >= 0) & (py < 0.55)


def bed_motion(d, steady_from):
    """The bed's centre of mass in the tray's frame and its granular temperature."""
    xs, ys, temps, ts = [], [], [], []
    for fr in granula.open(d).frames:
        if fr.time < steady_from:
            continue
        px, py, bed = tray_frame(fr)
        if bed.sum() < 50:
            continue
        m = fr.radius[bed] ** 2  # 2D disks of one density: mass ~ r^2 (x 2r for cylinders: r^3)
        m = m * fr.radius[bed]
        v = fr.velocity[bed]
        vc = (m[:, None] * v).sum(axis=0) / m.sum()
        temps.append(float(np.mean(0.5 * np.sum((v - vc) ** 2, axis=1))))
        xs.append(float((m * px[bed]).sum() / m.sum()))
        ys.append(float((m * py[bed]).sum() / m.sum()))
        ts.append(fr.time)
    return np.array(ts), np.array(xs), np.array(ys), np.array(temps)


def overlaps(d, steady_from):
    """Largest overlap over all contact frames, and the 99th percentile of the steady ones, in
    shells."""
    largest, pooled = 0.0, []
    shell_frac = 0.01  # the case's shell = 0.01 r
    for fr in granula.open(d).frames:
        c = fr.contacts
        if c is None or len(c) == 0:
            continue
        ids, r = fr["id"], fr.radius
        order = np.argsort(ids)
        rid = lambda q: r[order[np.searchsorted(ids[order], q)]]
        ri = rid(c["i"])
        j = c["j"]
        rj = np.where(j >= 0, rid(np.where(j >= 0, j, ids[order][0])), np.inf)
        shell = shell_frac * np.minimum(ri, rj)
        s = np.asarray(c["overlap"]) / shell
        if s.size:
            largest = max(largest, float(s.max()))
            if fr.time >= steady_from:
                pooled.append(s)
    p99 = float(np.percentile(np.concatenate(pooled), 99)) if pooled else float("nan")
    return largest, p99


def analyse(name, seed, d, steady_from, wall, dt):
    t, c = read_counters(d)
    steady = t >= steady_from
    tot = c.sum(axis=1)
    phis, _ = packing(d, steady_from)
    ts, xs, ys, temps = bed_motion(d, steady_from)
    _, p99 = overlaps(d, steady_from)
    m = re.search(r"largest overlap: ([0-9.eE+-]+) x", open(os.path.join(d, "run.log")).read())
    big = float(m.group(1)) if m else float("nan")  # the run's own, over every step
    v = VARIANTS[name]
    return {
        "variant": name, "seed": seed, "k": v["k"], "zeta": v["zeta"], "dt": dt,
        "friction": v["friction"] or "case",
        **{"rate_hole_%d" % (h + 1): slope(t[steady], c[steady, h]) for h in range(c.shape[1])},
        "rate_total": slope(t[steady], tot[steady]),
        "total": int(tot[-1]),
        "phi": float(np.mean(phis)) if phis else float("nan"),
        "com_amp_mm": 1e3 * math.sqrt(2) * float(np.std(xs)) if len(xs) else float("nan"),
        "com_y_mm": 1e3 * float(np.mean(ys)) if len(ys) else float("nan"),
        "temp_J_per_kg": float(np.mean(temps)) if len(temps) else float("nan"),
        "overlap_max_shells": big, "overlap_p99_shells": p99,
        "wall_s": wall,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.environ.get("GRANULA") or os.path.join(ROOT, "build", "granula"))
    ap.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run (default 3)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--steady-from", type=float, default=0.5)
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--results", default=os.path.join(HERE, "results"))
    ap.add_argument("--keep", help="keep the run directories under this folder")
    ap.add_argument("--reuse", action="store_true", help="with --keep: analyse the runs already there")
    ap.add_argument("--append", action="store_true",
                    help="add the rows to RESULTS/stiffness_convergence.csv (its header must be this script's) "
                         "instead of replacing the file")
    a = ap.parse_args()
    if not os.access(a.exe, os.X_OK):
        raise SystemExit("no granula executable at %s (build it, or pass --exe)" % a.exe)
    os.makedirs(a.results, exist_ok=True)
    out_csv = os.path.join(a.results, "stiffness_convergence.csv")
    old_header = None
    if a.append and os.path.exists(out_csv) and os.path.getsize(out_csv) > 0:
        with open(out_csv, newline="") as f:
            old_header = next(csv.reader(f), None)
        if not old_header or old_header[:2] != ["variant", "seed"]:  # (checked in full before writing)
            raise SystemExit("stiffness_convergence: --append: %s is not a stiffness_convergence CSV (header %s); "
                             "give another --results" % (out_csv, ",".join(old_header or [])))
    tmp = tempfile.mkdtemp(prefix="stiffness_")
    work = a.keep or tmp
    jobs = []
    for name in a.variants:
        for s in a.seeds:
            case, dt = variant_case(name, s, tmp)
            jobs.append((name, s, case, dt, os.path.join(work, "%s_seed%d" % (name, s))))
    wall, pending = {}, []
    for j in jobs:
        done = os.path.exists(os.path.join(j[4], "counters.csv")) and os.path.exists(os.path.join(j[4], "wall_s"))
        if a.reuse and done:
            wall[(j[0], j[1])] = float(open(os.path.join(j[4], "wall_s")).read())
        else:
            pending.append((j[0], j[1], j[2], j[4], a.duration))
    run_all(a.exe, pending, a.jobs, wall)

    rows = [analyse(n, s, d, a.steady_from, wall[(n, s)], dt) for n, s, _, dt, d in jobs]
    fields = list(rows[0].keys())
    if old_header is not None and old_header != fields:
        raise SystemExit("stiffness_convergence: --append: the header of %s differs from these rows':\n  %s\n  %s\n"
                         "nothing written (with --keep, --reuse analyses the runs again into another --results)"
                         % (out_csv, ",".join(old_header), ",".join(fields)))
    if old_header is not None:
        with open(out_csv, "rb") as f:
            f.seek(-1, os.SEEK_END)
            newline = f.read(1) == b"\n"
    with open(out_csv, "a" if a.append else "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        if old_header is None:
            w.writeheader()
        elif not newline:
            f.write("\r\n")
        for r in rows:
            w.writerow({k: (("%.6g" % v) if isinstance(v, float) else v) for k, v in r.items()})

    def ms(name, key):
        v = np.array([r[key] for r in rows if r["variant"] == name], dtype=float)
        se = np.std(v, ddof=1) / math.sqrt(len(v)) if len(v) > 1 else float("nan")
        return float(np.mean(v)), float(se)

    one = len(a.seeds) == 1  # (one seed: no standard error)
    print("\nseed tray, %g s simulated per run, seeds %s, steady part t >= %g s; %s"
          % (a.duration, a.seeds, a.steady_from,
             "1 seed: its values, no error" if one else "mean +- standard error over seeds"))
    cols = [("rate_total", "rate [1/s]", "%.1f"), ("rate_hole_1", "hole 1", "%.1f"), ("rate_hole_2", "hole 2", "%.1f"),
            ("rate_hole_3", "hole 3", "%.1f"), ("phi", "phi", "%.4f"), ("com_amp_mm", "com amp [mm]", "%.2f"),
            ("com_y_mm", "com y [mm]", "%.1f"), ("temp_J_per_kg", "temp [J/kg]", "%.2e"),
            ("overlap_max_shells", "max ovl [sh]", "%.2f"), ("overlap_p99_shells", "p99 ovl [sh]", "%.2f"),
            ("wall_s", "wall [s]", "%.0f")]
    print("| variant | k [N/m] | zeta | dt [s] | friction | " + " | ".join(c[1] for c in cols) + " |")
    print("|" + " --- |" * (5 + len(cols)))
    for name in a.variants:
        r0 = next(r for r in rows if r["variant"] == name)
        cells = []
        for key, _, fmt in cols:
            m, se = ms(name, key)
            cells.append((fmt % m) + ("" if one else " +- " + (fmt % se)))
        print("| %s | %.0e | %g | %.3g | %s | %s |" % (name, r0["k"], r0["zeta"], r0["dt"], r0["friction"],
                                                  " | ".join(cells)))
    print("\n%s %s" % ("appended %d row%s to" % (len(rows), "s" * (len(rows) != 1)) if a.append else "wrote", out_csv))
    if not a.keep:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
