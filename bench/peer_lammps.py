#!/usr/bin/python3
"""peer_lammps: granula against LAMMPS (Debian's `lmp`, GRANULAR package) on the same scenes.

3D bed (as bed3d, N = --n, default 10 000): the same lattice, box and dt.
  LAMMPS: units si, atom_style sphere, read_data of the very positions granula gets,
  pair_style gran/hooke Kn Kt gamma_n gamma_t xmu dampflag with Kn = k, Kt = 0 (gran/hooke
  keeps no shear history, Kt is unused), gamma_n = 2 zeta sqrt(k / m_eff), m_eff = m/2 (the
  LAMMPS normal dashpot is m_eff gamma_n v_n, granula's 2 zeta sqrt(k m_eff) v_n: equal),
  gamma_t = NULL (gamma_n / 2), xmu = 0.5, dampflag 1; walls: fix wall/gran hooke with
  gamma_n = 2 zeta sqrt(k / m) (a wall's m_eff = m), xplane, zplane and a floor
  (yplane 0 NULL); fix nve/sphere (velocity Verlet); comm_modify vel yes; neighbor skin
  0.3 r (granula's default), bin, every step with check.
  granula: integrator verlet (one force evaluation per step, as nve/sphere), and rk2 (two
  evaluations a step; its ratio is to LAMMPS's one-evaluation Verlet step; --no-rk2 skips it).
  Not identical: LAMMPS' tangential force is -m_eff gamma_t v_t capped at mu F_n; granula's is
  -mu F_n v_t / max(|v_t|, v_eps). Both are history-free, one sqrt and a few flops per contact.
  Timing: LAMMPS 'Loop time' of a `run --steps` after a `run --settle`; granula by the
  difference of two runs (_bedlib). Both at 1 and 2 MPI ranks (mpirun --oversubscribe).
  --pin CPU runs the 1-rank runs of both codes on that CPU (taskset); not by default: on this
  VM, whose two cores run at speeds up to 1.4x apart that trade places within minutes, three
  invocations at 100 000 balls gave Verlet ratios 1.39 (pinned to CPU 1), 1.84 (not pinned) and
  1.95 (CPU 0), no steadier than unpinned ones.

2D tray (--tray): LAMMPS 2 400 disks d = 8 mm, k = 1e4 N/m, dt = 2e-5 s, rho 1200 (LAMMPS
  2D: mass of a ball, as granula's disk_thickness = 0), a 0.5 m x 0.8 m box whose walls
  wiggle in x (amplitude 0.01 m, period 1/9 s), one simulated second, against granula on
  bench/cases/tray_plain.toml (cases/seed_tray.toml stripped to a plain closed box of the
  same size and motion: no holes, no hopper, no hopper load) and, for reference, on
  cases/seed_tray_dashpot.toml (the seed tray with its dashpot at 2e-5 s, as these figures were
  first measured: holes + hopper + 100 grains more: not like for like).
  The tray uses viscosity 0.5 1/s in granula's case; LAMMPS has no such damping here
  (0 in the stripped case too, to match). granula uses rk2 as the seed tray does, and verlet.

--history: the bed with the tangential spring instead, granula `friction = "spring"` (k_t =
  2/7 k, no tangential dashpot) against `pair_style gran/hooke/history Kn Kt gamma_n 0 xmu 1`
  and `fix wall/gran hooke/history` with Kt = 2/7 Kn and gamma_t = 0 (the same force law; LAMMPS
  caps the spring at mu |F_n| with the dashpot, granula at mu |F_e|). Writes
  bench/results/peer_lammps_history.csv.
--history hertz: the same bed with Hertz-Mindlin, granula `normal = "hertz"` from E and nu
  (nu 0.3, E* such that 2 E* sqrt(R* delta) = k at delta = 1e-6 m: E = 5.76e8 Pa), Mindlin's k_t,
  the damping ratio 0.3 (Tsuji's form), against `gran/hertz/history Kn Kt gamma_n 0 xmu 1` with
  Kn = 4/3 E*, Kt = 8 G* (the same elastic law: LAMMPS multiplies both by sqrt(R* delta)),
  gamma_n the linear bed's at delta = 1e-6 m (LAMMPS's dashpot grows as sqrt(delta), granula's
  as delta^(1/4): not the same damping, the same cost). Writes
  bench/results/peer_lammps_hertz_history.csv.

Per-core rate = grain-steps/s / ranks. Writes bench/results/peer_lammps.csv (N = 10 000),
peer_lammps_100k.csv (100 000), peer_lammps_1m.csv (1 000 000), or with --history the names
above whatever N; --csv PATH writes there instead.
If lmp is missing it says so and exits 0.
"""
import argparse
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402

MPIRUN = ["mpirun", "--allow-run-as-root", "--oversubscribe", "-np"]
LOOP = re.compile(r"Loop time of ([0-9.e+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
NEIGH = re.compile(r"Neighbor list builds = (\d+)")


def lmp_data(bed, path):
    with open(path, "w") as f:
        f.write("granula bed3d\n\n%d atoms\n1 atom types\n\n" % bed.n)
        pad = 2 * max(bed.rad)
        f.write("%.12g %.12g xlo xhi\n%.12g %.12g ylo yhi\n%.12g %.12g zlo zhi\n\nAtoms # sphere\n\n"
                % (bed.lo[0] - pad, bed.hi[0] + pad, bed.lo[1] - pad, bed.hi[1] + pad, bed.lo[2] - pad, bed.hi[2] + pad))
        for i, ((x, y, z), r) in enumerate(zip(bed.pos, bed.rad)):
            f.write("%d 1 %.12g %.12g %.12g %.12g %.12g\n" % (i + 1, 2 * r, B.RHO, x, y, z))


# The Hertz bed (--history hertz): E* = E / (2 (1 - nu^2)) chosen so that Hertz's dF/d delta of a
# pair, 2 E* sqrt(R* delta), is the linear bed's k at delta = 1e-6 m (the lattice's overlap).
HERTZ_NU = 0.3
HERTZ_DELTA = 1.0e-6


def hertz_material():
    """(E, E*, G*) of the Hertz bed's material (a pair of it)."""
    r_star = B.D / 4
    e_star = B.K / (2 * math.sqrt(r_star * HERTZ_DELTA))
    e = 2 * (1 - HERTZ_NU ** 2) * e_star
    g_star = e / (4 * (2 - HERTZ_NU) * (1 + HERTZ_NU))
    return e, e_star, g_star


def lmp_bed_input(bed, data, dt, settle, steps, path, history=None):
    """history "hooke": gran/hooke/history with Kt = 2/7 Kn (granula's default k_t) and gamma_t = 0
    (granula's spring has no tangential dashpot by default), pairs and walls. "hertz":
    gran/hertz/history, F = sqrt(R* delta) (Kn delta - m* gamma_n v_n) with Kn = (4/3) E* and
    Kt = 8 G* (Mindlin's k_t = 8 G* sqrt(R* delta), granula's for a material given by E and nu),
    gamma_n the linear bed's dashpot at delta = 1e-6 m, gamma_t = 0."""
    r = bed.rad[0]
    m = B.mass(r)
    gn_pair = 2 * B.ZETA * math.sqrt(B.K / (m / 2))
    gn_wall = 2 * B.ZETA * math.sqrt(B.K / m)
    skin = 0.3 * r
    if history == "hertz":
        _, e_star, g_star = hertz_material()
        kn, kt = 4.0 / 3.0 * e_star, 8 * g_star
        gh_pair = gn_pair / math.sqrt(r / 2 * HERTZ_DELTA)
        gh_wall = gn_wall / math.sqrt(r * HERTZ_DELTA)
        wall = "fix %%s all wall/gran hertz/history %.8g %.8g %.8g 0 %g 1 %%s" % (kn, kt, gh_wall, B.MU)
        pair = "gran/hertz/history %.8g %.8g %.8g 0 %g 1" % (kn, kt, gh_pair, B.MU)
    elif history:
        kt = 2.0 / 7.0 * B.K
        wall = "fix %%s all wall/gran hooke/history %g %.8g %.8g 0 %g 1 %%s" % (B.K, kt, gn_wall, B.MU)
        pair = "gran/hooke/history %g %.8g %.8g 0 %g 1" % (B.K, kt, gn_pair, B.MU)
    else:
        wall = "fix %%s all wall/gran hooke %g 0 %.8g NULL %g 1 %%s" % (B.K, gn_wall, B.MU)
        pair = "gran/hooke %g 0 %.8g NULL %g 1" % (B.K, gn_pair, B.MU)
    with open(path, "w") as f:
        f.write("""units si
atom_style sphere
dimension 3
boundary f f f
atom_modify map array
newton off
comm_modify vel yes
read_data %s
pair_style %s
pair_coeff * *
neighbor %.8g bin
neigh_modify delay 0 every 1 check yes
timestep %.9g
fix g all gravity %g vector 0 -1 0
fix i all nve/sphere
%s
%s
%s
thermo %d
run %d
run %d
""" % (data, pair, skin, dt, B.G, wall % ("wx", "xplane %.12g %.12g" % (bed.lo[0], bed.hi[0])),
            wall % ("wz", "zplane %.12g %.12g" % (bed.lo[2], bed.hi[2])), wall % ("wy", "yplane %.12g NULL" % bed.lo[1]),
            settle + steps, settle, steps))
    return path


def run_lmp(inp, ranks, cwd):
    cmd = (MPIRUN + [str(ranks)] if ranks > 1 else B.pinned(ranks)) + ["lmp", "-in", inp, "-log", "none"]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=3600)
    text = p.stdout + p.stderr
    loops = LOOP.findall(text)
    neigh = NEIGH.findall(text)
    if p.returncode != 0 or not loops:
        raise RuntimeError("lmp failed (rc %d): %s\n%s" % (p.returncode, " ".join(cmd), text[-3000:]))
    t, procs, steps, atoms = loops[-1]
    return {"seconds": float(t), "steps": int(steps), "atoms": int(atoms), "builds": int(neigh[-1]) if neigh else -1,
            "rate": int(steps) * int(atoms) / float(t), "text": text}


# ---- 2D tray ------------------------------------------------------------------------------

TRAY_L, TRAY_H, TRAY_R, TRAY_RHO, TRAY_K, TRAY_DT = 0.5, 0.8, 0.004, 1200.0, 1.0e4, 2.0e-5


def tray_positions(seed=1):
    """2 400 disks on a lattice in [0.0005, 0.4995] x [0.0005, 0.36], jitter: granula's own
    generator decides granula's; LAMMPS gets a lattice of the same rows (62 per row,
    spacing 1.025 d, granula's default), jittered by 0.5 of the half gap."""
    rng = random.Random(seed)
    s = 1.025 * 2 * TRAY_R
    per_row = int((0.4995 - 0.0005) / s)
    pos = []
    j = 0
    while len(pos) < 2400:
        for i in range(per_row):
            if len(pos) == 2400:
                break
            g = 0.5 * (s - 2 * TRAY_R) / 2
            pos.append((0.0005 + TRAY_R + i * s + rng.uniform(-g, g), 0.0005 + TRAY_R + j * s + rng.uniform(-g, g)))
        j += 1
    return pos


import random  # noqa: E402


def lmp_tray(tmp, ranks, steps):
    pos = tray_positions()
    data = os.path.join(tmp, "tray.data")
    with open(data, "w") as f:
        f.write("tray\n\n%d atoms\n1 atom types\n\n%g %g xlo xhi\n%g %g ylo yhi\n-0.005 0.005 zlo zhi\n\nAtoms # sphere\n\n"
                % (len(pos), -0.05, TRAY_L + 0.05, -0.05, TRAY_H + 0.05))
        for i, (x, y) in enumerate(pos):
            f.write("%d 1 %g %g %.12g %.12g 0\n" % (i + 1, 2 * TRAY_R, TRAY_RHO, x, y))
    m = TRAY_RHO * 4.0 / 3.0 * math.pi * TRAY_R ** 3
    gn_pair = 2 * 0.3 * math.sqrt(TRAY_K / (m / 2))
    gn_wall = 2 * 0.3 * math.sqrt(TRAY_K / m)
    inp = os.path.join(tmp, "tray.in")
    w = "fix %%s all wall/gran hooke %g 0 %.8g NULL 0.5 1 %%s wiggle x 0.01 0.111111" % (TRAY_K, gn_wall)
    with open(inp, "w") as f:
        f.write("""units si
atom_style sphere
dimension 2
boundary f f p
atom_modify map array
newton off
comm_modify vel yes
read_data %s
set type 1 mass %.10g
pair_style gran/hooke %g 0 %.8g NULL 0.5 1
pair_coeff * *
neighbor %.8g bin
neigh_modify delay 0 every 1 check yes
timestep %g
fix g all gravity 9.81 vector 0 -1 0
fix i all nve/sphere disc
fix e all enforce2d
%s
%s
thermo %d
run %d
""" % (data, m, TRAY_K, gn_pair, 0.3 * TRAY_R, TRAY_DT, w % ("wx", "xplane 0 %g" % TRAY_L), w % ("wy", "yplane 0 %g" % TRAY_H),
            steps, steps))
    return run_lmp(inp, ranks, tmp)


def csv_name(n, history):
    """The default CSV under bench/results/ (bench/README.md): the history beds' names whatever N
    (measured at 100 000), the plain bed's by N."""
    if history:
        return {"hooke": "peer_lammps_history.csv", "hertz": "peer_lammps_hertz_history.csv"}[history]
    return {10_000: "peer_lammps.csv", 100_000: "peer_lammps_100k.csv",
            1_000_000: "peer_lammps_1m.csv"}.get(n, "peer_lammps_%d.csv" % n)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10_000, choices=sorted(k for k in B.SIZES if k > 8))
    ap.add_argument("--settle", type=int, default=200)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ranks", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--no-tray", action="store_true", help="skip the 2D tray")
    ap.add_argument("--no-rk2", action="store_true", help="skip granula's RK2 run of the 3D bed")
    ap.add_argument("--tray-time", type=float, default=1.0, help="simulated seconds of the tray (default 1)")
    ap.add_argument("--tray-repeats", type=int, default=1, help="repeats of the tray (default 1: 50 000 steps each)")
    ap.add_argument("--granula", default=None)
    ap.add_argument("--history", nargs="?", const="hooke", choices=["hooke", "hertz"], default=None,
                    help="the bed with the tangential spring: granula friction = \"spring\" against LAMMPS "
                         "gran/hooke/history (Kt = 2/7 Kn, gamma_t = 0); hertz: granula's Hertz-Mindlin "
                         "(normal = \"hertz\" from E and nu) against gran/hertz/history")
    ap.add_argument("--csv", default=None,
                    help="the CSV to write (default: bench/results/peer_lammps.csv at N = 10 000, "
                         "peer_lammps_100k.csv, peer_lammps_1m.csv; with --history peer_lammps_history.csv, "
                         "peer_lammps_hertz_history.csv)")
    ap.add_argument("--pin", type=int, default=-1,
                    help="CPU that the 1-rank runs of both codes are pinned to (taskset; default -1: "
                         "not pinned)")
    a = ap.parse_args()
    B.PIN = a.pin if a.pin >= 0 else None
    if shutil.which("lmp") is None:
        print("peer_lammps: lmp not found on PATH (Debian package 'lammps'); nothing to compare, stopping.")
        return 0
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="peer-lammps-")
    print("peer_lammps: %s; granula %s; lmp %s; %s" % (B.stamp(), exe, shutil.which("lmp"), B.machine()))

    bed = B.mono_bed(a.n)
    dt = B.dt_for(B.D / 2)
    case = B.granula_case(bed, os.path.join(tmp, "bed.toml"), integrator="verlet", dt=dt)
    case_rk2 = B.granula_case(bed, os.path.join(tmp, "bed_rk2.toml"), integrator="rk2", dt=dt)
    if a.history:
        for c in (case, case_rk2):
            text = open(c).read().replace('friction = "regularized"', 'friction = "spring"')
            if a.history == "hertz":
                e, _, _ = hertz_material()
                text = text.replace('normal = "linear"', 'normal = "hertz"')
                text = text.replace("stiffness = %g\n" % B.K,
                                    "youngs_modulus = %.9g\npoisson_ratio = %g\n" % (e, HERTZ_NU))
                assert "youngs_modulus" in text and 'normal = "hertz"' in text
            open(c, "w").write(text)
    data = os.path.join(tmp, "bed.data")
    lmp_data(bed, data)
    inp = lmp_bed_input(bed, data, dt, a.settle, a.steps, os.path.join(tmp, "bed.in"), history=a.history)
    scene = {"hooke": "bed3d-history", "hertz": "bed3d-hertz-history"}.get(a.history, "bed3d")
    lname = {"hooke": "lammps-gran/hooke/history", "hertz": "lammps-gran/hertz/history"}.get(a.history,
                                                                                              "lammps-gran/hooke")
    header = ["scene", "N", "ranks", "code", "grain_steps_per_s_per_core", "spread_min", "spread_max",
              "nl_builds", "granula_over_lammps"]
    rows = []
    for ranks in a.ranks:
        g, g2, l = [], [], []
        for _ in range(a.repeats):  # back to back: granula Verlet, granula RK2, LAMMPS
            g.append(B.timed_rate(exe, case, a.n, a.settle, a.steps, ranks))
            if not a.no_rk2:
                g2.append(B.timed_rate(exe, case_rk2, a.n, a.settle, a.steps, ranks))
            l.append(run_lmp(inp, ranks, tmp))
        gr = [x["rate"] / ranks for x in g]
        lr = [x["rate"] / ranks for x in l]
        # ratio: median of the per-repeat ratios (each measured back to back)
        ratio = B.median([x / y for x, y in zip(gr, lr)])
        rows.append([scene, a.n, ranks, "granula-verlet", B.median(gr), min(gr), max(gr),
                     int(B.median([x["builds"] for x in g])), ratio])
        if g2:  # RK2 (two force evaluations a step) against LAMMPS's one-evaluation Verlet step
            gr2 = [x["rate"] / ranks for x in g2]
            rows.append([scene, a.n, ranks, "granula-rk2", B.median(gr2), min(gr2), max(gr2),
                         int(B.median([x["builds"] for x in g2])), B.median([x / y for x, y in zip(gr2, lr)])])
        rows.append([scene, a.n, ranks, lname, B.median(lr), min(lr), max(lr),
                     int(B.median([x["builds"] for x in l])), ""])
        print("  bed3d ranks = %d done" % ranks, file=sys.stderr)

    if not a.no_tray:
        steps = int(round(a.tray_time / TRAY_DT))
        plain = os.path.join(B.HERE, "cases", "tray_plain.toml")
        seed = os.path.join(B.ROOT, "cases", "seed_tray_dashpot.toml")
        for ranks in a.ranks:
            res = {"granula-rk2 tray_plain": [], "granula-verlet tray_plain": [], "granula-rk2 seed_tray": [],
                   "lammps tray": []}
            vcase = os.path.join(tmp, "tray_plain_verlet.toml")
            with open(plain) as f:
                open(vcase, "w").write(f.read().replace('integrator = "rk2"', 'integrator = "verlet"'))
            for _ in range(a.tray_repeats):
                for name, c in (("granula-rk2 tray_plain", plain), ("granula-verlet tray_plain", vcase),
                                ("granula-rk2 seed_tray", seed)):
                    r = B.run_granula(exe, c, steps, ranks)  # 'done' line: the loop (plus the final frame)
                    res[name].append({"rate": steps * r["grains"] / r["seconds"] / ranks, "builds": r["builds"]})
                x = lmp_tray(tmp, ranks, steps)
                res["lammps tray"].append({"rate": x["rate"] / ranks, "builds": x["builds"]})
            lm = [x["rate"] for x in res["lammps tray"]]
            for name, v in res.items():
                rates = [x["rate"] for x in v]
                ratio = "" if name.startswith("lammps") else B.median([p / q for p, q in zip(rates, lm)])
                rows.append(["tray2d", 2400 if "plain" in name or "lammps" in name else 2500, ranks, name,
                             B.median(rates), min(rates), max(rates), int(B.median([x["builds"] for x in v])), ratio])
            print("  tray ranks = %d done" % ranks, file=sys.stderr)

    B.print_table(header, rows)
    print("granula_over_lammps: median over repeats of (granula / LAMMPS), each pair run back to back;"
          " per core = total / ranks")
    name = csv_name(a.n, a.history)
    if a.csv:  # (an absolute path: write_csv's join under bench/results/ keeps it)
        name = os.path.abspath(a.csv)
        os.makedirs(os.path.dirname(name), exist_ok=True)
    print("wrote", B.write_csv(name, header + ["date"], [r + [B.stamp()] for r in rows]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
