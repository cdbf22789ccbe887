"""Shared helpers for the bed benchmarks (bed3d.py, bed3d_poly.py, features.py, peer_lammps.py).

Standard library only (Debian's /usr/bin/python3 has no numpy).

The scene: a dense bed of balls in a box open at the top, under gravity.
  mono: a lattice with spacing 0.999 d in x and z (every ball overlaps its 4 horizontal
        neighbours, and the side walls, by 0.001 d = 0.2 shell; the walls hold this pre-stress)
        and 0.9999 d in y (the vertical contacts are just closed: 0.02 shell; gravity adds
        at most m g n_layers / k, below 0.02 shell here). Every ball touches its 6 neighbours.
  poly: columns on a square grid of spacing 0.999 d_max; in each column the balls are
        stacked so that each touches the one below (overlap 0.0001 d of the pair). Radii
        uniform in [r_lo, r_hi]. Horizontal contacts only where neighbours are large enough:
        the poly bed has fewer contacts per grain than the mono one (counted and printed).

Timing: `granula run` prints 'done: N steps in ... (S steps/s, ...)'; that loop time
includes the final frame's write. Each figure is therefore the difference of two runs,
SETTLE and SETTLE + TIMED steps: rate = TIMED * N / (t(SETTLE+TIMED) - t(SETTLE)); the set-up,
the settle steps and the final frame cancel.
"""
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")

D = 1.0e-3          # m, mono diameter
RHO = 2500.0        # kg/m^3
K = 1.0e4           # N/m
MU = 0.5
ZETA = 0.3
G = 9.81
SHELL = 0.01        # fraction of r (granula's default)
SX = 0.999          # horizontal spacing / d
SY = 0.9999         # vertical spacing / d

SIZES = {10_000: (25, 16, 25), 100_000: (50, 40, 50), 1_000_000: (125, 64, 125), 8: (2, 2, 2)}


def default_granula():
    for p in (os.environ.get("GRANULA"), os.path.join(ROOT, "build", "granula")):
        if p and os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    raise SystemExit("granula binary not found: build it (scripts/bootstrap.sh, or cmake --build build --target "
                     "granula) or set GRANULA")


def mass(r):
    return RHO * 4.0 / 3.0 * math.pi * r ** 3


def dt_for(r_min, k=K, per_contact=50):
    """dt = contact time of the two lightest grains / per_contact."""
    meff = mass(r_min) / 2
    return math.pi / math.sqrt(k / meff) / per_contact


def machine():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return "%s, %d cores visible" % (cpu, os.cpu_count() or 0)


# ---- scenes -------------------------------------------------------------------------------

class Bed:
    """Positions, radii and the box of a bed. box = (lo, hi) 3-vectors."""

    def __init__(self, pos, rad, lo, hi, contacts_per_grain, lattice=None):
        self.pos, self.rad, self.lo, self.hi = pos, rad, lo, hi
        self.contacts_per_grain = contacts_per_grain
        # The same positions as granula's lattice generator places them (region, spacing per
        # axis, radius), or None: the case lists them.
        self.lattice = lattice

    @property
    def n(self):
        return len(self.rad)


def mono_bed(n):
    nx, ny, nz = SIZES[n]
    r = D / 2
    ov = (1 - SX) * D                      # overlap with a horizontal neighbour and a side wall
    sx, sy = SX * D, SY * D
    x0 = r - ov                            # centre - wall = r - ov
    y0 = r - (1 - SY) * D
    pos = [(x0 + i * sx, y0 + j * sy, x0 + k * sx) for j in range(ny) for k in range(nz) for i in range(nx)]
    lo = (0.0, 0.0, 0.0)
    hi = (2 * x0 + (nx - 1) * sx, y0 + (ny - 1) * sy + 10 * D, 2 * x0 + (nz - 1) * sx)
    # contacts per grain, walls counted: interior 6
    pairs = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)
    walls = 2 * ny * nz + 2 * nx * ny + nx * nz
    # granula's lattice generator: site = region_min + r + index * spacing, y slowest, then z,
    # then x (the order of pos), as many per axis as fit: the region ends half a spacing
    # past the last site.
    rmin = (x0 - r, y0 - r, x0 - r)
    sp = (sx, sy, sx)
    counts = (nx, ny, nz)
    lattice = dict(region_min=rmin, spacing=sp, radius=r, count=len(pos),
                   region_max=tuple(rmin[d] + 2 * r + (counts[d] - 0.5) * sp[d] for d in range(3)))
    return Bed(pos, [r] * len(pos), lo, hi, (2 * pairs + walls) / len(pos), lattice)


def poly_bed(n, r_lo, r_hi, seed=1):
    """Columns of touching balls (radii uniform in [r_lo, r_hi]) on a square grid."""
    rng = random.Random(seed)
    nx, ny, nz = SIZES[n]
    dmax = 2 * r_hi
    s = SX * dmax
    pos, rad = [], []
    top = 0.0
    cols = {}
    for k in range(nz):
        for i in range(nx):
            x, z = r_hi + i * s, r_hi + k * s
            y = None
            col = []
            prev = 0.0
            for j in range(ny):
                r = rng.uniform(r_lo, r_hi)
                y = r * (1 - 1e-4) if j == 0 else y + (prev + r) * (1 - 1e-4)
                prev = r
                pos.append((x, y, z))
                rad.append(r)
                col.append(len(rad) - 1)
                top = max(top, y + r)
            cols[(i, k)] = col
    hi = (2 * r_hi + (nx - 1) * s, top + 10 * dmax, 2 * r_hi + (nz - 1) * s)
    # count initial contacts (pairs + walls) with a cell grid
    cell = 2 * r_hi
    grid = {}
    for idx, (x, y, z) in enumerate(pos):
        grid.setdefault((int(x / cell), int(y / cell), int(z / cell)), []).append(idx)
    nc = 0
    for (cx, cy, cz), members in grid.items():
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1):
                    other = grid.get((cx + dx, cy + dy, cz + dz))
                    if not other:
                        continue
                    for a in members:
                        xa, ya, za = pos[a]
                        ra = rad[a]
                        for b in other:
                            if b <= a:
                                continue
                            xb, yb, zb = pos[b]
                            rr = ra + rad[b]
                            d2 = (xa - xb) ** 2 + (ya - yb) ** 2 + (za - zb) ** 2
                            if d2 < rr * rr:
                                nc += 2
    for idx, (x, y, z) in enumerate(pos):
        r = rad[idx]
        nc += (x < r) + (hi[0] - x < r) + (z < r) + (hi[2] - z < r) + (y < r)
    return Bed(pos, rad, (0.0, 0.0, 0.0), hi, nc / len(pos))


# ---- granula cases ------------------------------------------------------------------------

def granula_case(bed, path, integrator="verlet", dt=None, friction=True, damping=True, walls="box",
                 duration=1.0, listed=False, grain_file=False):
    """walls: 'box' (open top), 'floor' (a plane y = 0 only) or 'none' (free fall).
    A lattice bed (mono_bed) is written as granula's lattice generator unless listed: an
    explicit list of a million positions costs the TOML parser ~280 bytes a grain at set-up
    (its document tree), more than the run itself, and would be the figure bed3d measures.
    grain_file: the grains in a CSV table beside the case (generator = "file") instead."""
    if dt is None:
        dt = dt_for(min(bed.rad))
    with open(path, "w") as f:
        f.write("# generated by bench/_bedlib.py: %d grains\n" % bed.n)
        f.write("[simulation]\ndimension = 3\ndt = %.9g\nduration = %.9g\nintegrator = \"%s\"\nseed = 1\n"
                "gravity = [0.0, %.6g, 0.0]\n\n" % (dt, duration, integrator, -G))
        f.write("[contact]\nnormal = \"linear\"\nfriction = \"%s\"\n\n" % ("regularized" if friction else "none"))
        f.write("[[material]]\nname = \"glass\"\ndensity = %g\nstiffness = %g\nshell = %g\nfriction = %g\n"
                "viscosity = 0.0\ndamping_ratio = %g\n\n" % (RHO, K, SHELL, MU, ZETA if damping else 0.0))
        if walls == "box":
            f.write("[[wall]]\ntype = \"box\"\nmin = [%.12g, %.12g, %.12g]\nmax = [%.12g, %.12g, %.12g]\n"
                    "open = [\"+y\"]\n\n" % (bed.lo + bed.hi))
        elif walls == "floor":
            f.write("[[wall]]\ntype = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\n")
        if bed.lattice is not None and not listed and not grain_file:
            la = bed.lattice
            f.write("[[particles]]\ngenerator = \"lattice\"\ncount = %d\nradius = %.17g\n" % (la["count"], la["radius"]))
            f.write("spacing = [%.17g, %.17g, %.17g]\n" % la["spacing"])
            f.write("region = { min = [%.17g, %.17g, %.17g], max = [%.17g, %.17g, %.17g] }\n"
                    % (la["region_min"] + la["region_max"]))
            f.write("\n[output]\nevery = 0.0\nprogress = false\n")
            return path
        if grain_file:
            table = os.path.splitext(path)[0] + ".csv"
            with open(table, "w") as t:
                t.write("x,y,z,radius\n")
                for (x, y, z), r in zip(bed.pos, bed.rad):
                    t.write("%.17g,%.17g,%.17g,%.17g\n" % (x, y, z, r))
            f.write("[[particles]]\ngenerator = \"file\"\nfile = \"%s\"\n" % os.path.basename(table))
            f.write("\n[output]\nevery = 0.0\nprogress = false\n")
            return path
        f.write("[[particles]]\ngenerator = \"list\"\n")
        mono = len(set(bed.rad)) == 1
        if mono:
            f.write("radius = %.12g\n" % bed.rad[0])
        f.write("positions = [\n")
        for (x, y, z) in bed.pos:
            f.write("[%.10g,%.10g,%.10g],\n" % (x, y, z))
        f.write("]\n")
        if not mono:
            f.write("radii = [\n")
            for i in range(0, bed.n, 8):
                f.write(",".join("%.10g" % r for r in bed.rad[i:i + 8]) + ",\n")
            f.write("]\n")
        f.write("\n[output]\nevery = 0.0\nprogress = false\n")
    return path


DONE = re.compile(r"done: (\d+) steps in \S+ \(([0-9.e+-]+) steps/s, ([0-9.e+-]+) grain-steps/s\), (\d+) neighbour-list builds")
RSS = re.compile(r"Maximum resident set size \(kbytes\): (\d+)")


# A CPU that 1-rank runs are pinned to (taskset), or None. On a VM whose cores run at different
# speeds (this project's 2-core VM: up to 1.4x apart at times), two codes compared back to back
# then run on the same core.
PIN = None


def pinned(ranks):
    """The taskset prefix for a run of `ranks` ranks (PIN, 1 rank only), else []."""
    if PIN is None or ranks > 1 or shutil.which("taskset") is None:
        return []
    return ["taskset", "-c", str(PIN)]


def run_granula(exe, case, steps, ranks=1, out=None, timeout=3600):
    """One run. Returns dict(steps, seconds, builds, rss_kb, grains)."""
    tmp = out or tempfile.mkdtemp(prefix="granula-bench-")
    cmd = ["/usr/bin/time", "-v"] + pinned(ranks)
    if ranks > 1:
        cmd += ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np", str(ranks)]
    cmd += [exe, "run", case, "--steps", str(steps), "--out", tmp, "--overwrite", "--no-progress"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    text = p.stdout + p.stderr
    if not out:
        shutil.rmtree(tmp, ignore_errors=True)
    m = DONE.search(text)
    if p.returncode != 0 or not m:
        raise RuntimeError("granula failed (rc %d): %s\n%s" % (p.returncode, " ".join(cmd), text[-3000:]))
    sps = float(m.group(2))
    rss = RSS.search(text)
    g = re.search(r"— 3D, (\d+) grains", text) or re.search(r", (\d+) grains", text)
    return {"steps": int(m.group(1)), "seconds": int(m.group(1)) / sps, "builds": int(m.group(4)),
            "rss_kb": int(rss.group(1)) if rss else None, "grains": int(g.group(1)) if g else None,
            "text": text}


def timed_rate(exe, case, n, settle, steps, ranks=1):
    """grain-steps/s over `steps` steps after `settle`, by the difference of two runs."""
    a = run_granula(exe, case, settle, ranks)
    b = run_granula(exe, case, settle + steps, ranks)
    dtime = b["seconds"] - a["seconds"]
    if dtime <= 0:
        raise RuntimeError("non-positive time difference %g s (noise?)" % dtime)
    return {"rate": steps * n / dtime, "seconds": dtime, "builds": b["builds"] - a["builds"],
            "builds_total": b["builds"], "rss_kb": max(a["rss_kb"] or 0, b["rss_kb"] or 0)}


USER = re.compile(r"User time \(seconds\): ([0-9.]+)")


def timed_wall_cpu(exe, case, n, settle, steps):
    """timed_rate's difference of two runs, by wall-clock loop time and by user CPU time."""
    a = run_granula(exe, case, settle)
    b = run_granula(exe, case, settle + steps)
    ua, ub = (float(USER.search(r["text"]).group(1)) for r in (a, b))
    return {"rate": steps * n / (b["seconds"] - a["seconds"]), "cpu_rate": steps * n / (ub - ua)}


def compare_rates(exe, cases, n, settle, steps, repeats, base, width=10):
    """Times each case of {key: case file} `repeats` times, interleaved back to back (printing
    each run), and returns {key: (rate, time vs base, cpu rate, cpu time vs base)} from the
    medians, by wall-clock and by user CPU time."""
    res = {k: [] for k in cases}
    for _ in range(repeats):
        for k, c in cases.items():
            res[k].append(timed_wall_cpu(exe, c, n, settle, steps))
            print("  %-*s %.4g grain-steps/s, %.4g by CPU time" % (width, k, res[k][-1]["rate"], res[k][-1]["cpu_rate"]),
                  flush=True)
    b = median([r["rate"] for r in res[base]])
    cb = median([r["cpu_rate"] for r in res[base]])
    out = {}
    for k in cases:
        rate = median([r["rate"] for r in res[k]])
        crate = median([r["cpu_rate"] for r in res[k]])
        out[k] = (rate, b / rate, crate, cb / crate)
    return out


def median(xs):
    s = sorted(xs)
    m = len(s) // 2
    return s[m] if len(s) % 2 else 0.5 * (s[m - 1] + s[m])


def write_csv(name, header, rows):
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, name)
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(fmt_csv(v) for v in r) + "\n")
    return path


def fmt_csv(v):
    if isinstance(v, float):
        return "%.6g" % v
    return str(v)


def print_table(header, rows):
    cells = [[str(h) for h in header]] + [[fmt_cell(v) for v in r] for r in rows]
    w = [max(len(c[i]) for c in cells) for i in range(len(header))]
    for j, c in enumerate(cells):
        print("  ".join(x.rjust(w[i]) for i, x in enumerate(c)))
        if j == 0:
            print("  ".join("-" * x for x in w))
    sys.stdout.flush()


def fmt_cell(v):
    if isinstance(v, float):
        return "%.4g" % v
    return str(v)


def stamp():
    return time.strftime("%Y-%m-%d %H:%M")
