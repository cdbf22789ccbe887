#!/usr/bin/python3
"""chung_ooi_lammps: granula's Hertz-Mindlin against LAMMPS `pair_style granular` on the same
two-sphere impacts (Chung & Ooi 2011 tests 7 and 8, and an oblique impact of two spheres).

Where the Hertz-Mindlin impact has no closed form (the spring partly sticking, partly sliding),
the reference is another code running the same model. Both codes run it with velocity Verlet
(granula `integrator = "verlet"`, LAMMPS `fix nve/sphere`) at --steps steps a contact (Hertz's
duration), and the sphere's velocity and spin after the impact are compared.

The model, term by term (LAMMPS 20220106, Debian's `lmp`):
  normal   F = (4/3) E* sqrt(R* delta) delta, 1/E* = sum (1 - nu^2) / E, R* = r_i r_j / (r_i + r_j):
           granula `normal = "hertz"` from `youngs_modulus`, `poisson_ratio`; LAMMPS `hertz/material`.
  dashpot  c = 2 zeta sqrt(m* dF/d delta) (granula, zeta solved for the restitution given: Tsuji's
           form) against LAMMPS `damping tsuji`, c = alpha(e_L) sqrt(m* (4/3) E* sqrt(R* delta)),
           alpha Tsuji's polynomial fit of e: LAMMPS is given the e_L whose alpha is sqrt(6) zeta,
           so that both run the same dashpot (its restitution then differs from e_L by the fit's error).
  tangent  Mindlin's k_t = 8 G* sqrt(R* delta), 1/G* = sum 2 (2 - nu)(1 + nu) / E, on the
           displacement stored since the contact began, rotated into the tangent plane, no
           tangential dashpot: granula `friction = "spring"`; LAMMPS `tangential mindlin NULL 0.0 mu`.
  limit    granula truncates the spring at mu |F_e| (the elastic normal force), LAMMPS at mu |F_n|
           with the dashpot: the same without a dashpot, so each impact runs twice, without a
           dashpot (e = 1: the models are equal, the figure to meet is 1e-3) and with the test's
           restitution (the difference is the truncation's).
Spheres only: LAMMPS 20220106's `fix wall/gran granular hertz/material` takes E* = E / (2 (1 - nu))
for a wall (measured here from the contact time of a normal impact, 7.42e-6 s for alumina at
3.9 m/s against 6.10e-6 for a rigid plane; see lammps/lammps issue 4141), not a rigid plane.

    /usr/bin/python3 bench/chung_ooi_lammps.py              # tests 7, 8 and the oblique pair
    /usr/bin/python3 bench/chung_ooi_lammps.py --steps 200 --only 7

Prints one row per point: the sweep value, granula's and LAMMPS's tangential velocity (or e_t)
and spin after, and their differences relative to the tangential speed scale (v_t before, or
w R). Writes bench/results/chung_ooi_lammps.csv. If lmp is missing it says so and exits 0.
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

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
sys.path.insert(0, HERE)
import granula  # noqa: E402
from chung_ooi import MATERIALS, zeta_for  # noqa: E402


def tsuji_alpha(e):
    """LAMMPS' damping tsuji: alpha(e), the polynomial fit of Tsuji et al. (1992)."""
    return (1.2728 - 4.2783 * e + 11.087 * e ** 2 - 22.348 * e ** 3 + 27.467 * e ** 4 - 18.022 * e ** 5
            + 4.8218 * e ** 6)


def lammps_e_for(alpha):
    """The e_L whose Tsuji alpha is alpha (alpha falls monotonically on 0.05 .. 1)."""
    lo, hi = 0.05, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if tsuji_alpha(mid) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def hertz_duration(m_eff, r_eff, e_star, v):
    d = (15 * m_eff * v * v / (16 * e_star * math.sqrt(r_eff))) ** 0.4
    return d / v * 0.8 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)


# Each scene: two spheres (radius, position, velocity, spin); sphere 1 at the origin, sphere 2 along
# +x just out of contact. name: (material, e, mu, sweep, label, make(s) -> (r1, r2, v1, v2, w1, w2))
def scenes():
    def t7(w):  # test 7: identical spheres head-on at 0.2 m/s each, spinning in the same sense
        return 0.1, 0.1, (0.2, 0, 0), (-0.2, 0, 0), (0, 0, w), (0, 0, w)

    def t8(w):  # test 8: a spinning sphere at 0.2 m/s on a free one five times larger, at rest
        return 0.1, 0.5, (0.2, 0, 0), (0, 0, 0), (0, 0, w), (0, 0, 0)

    def oblique(deg):  # two alumina spheres, one at rest, the other at 3.9 m/s deg off the line of centres
        a = math.radians(deg)
        return 0.0025, 0.0025, (3.9 * math.cos(a), 3.9 * math.sin(a), 0), (0, 0, 0), (0, 0, 0), (0, 0, 0)

    return {
        "7": ("aluminium_alloy", 0.5, 0.4, [0.05, 0.2, 0.5, 1, 2, 4, 8, 16], "w (rad/s)", t7),
        "8": ("aluminium_alloy", 0.5, 0.4, [0.05, 0.2, 0.5, 1, 2, 4, 8, 16], "w (rad/s)", t8),
        "pair": ("aluminium_oxide", 0.98, 0.092, [5, 10, 20, 30, 40, 50, 60, 70, 85], "angle (deg)", oblique),
    }


GRANULA_CASE = """[simulation]
dimension = 3
dt = {dt:.17g}
duration = {T:.17g}
integrator = "verlet"
gravity = [0.0, 0.0, 0.0]

[contact]
normal = "hertz"
friction = "spring"

[[material]]
name = "m"
density = {rho:.17g}
youngs_modulus = {E:.17g}
poisson_ratio = {nu:.17g}
restitution = {e:.17g}
friction = {mu:.17g}

[[particles]]
generator = "list"
material = "m"
positions = [[0.0, 0.0, 0.0], [{x2:.17g}, 0.0, 0.0]]
radii = [{r1:.17g}, {r2:.17g}]
velocities = [[{v1[0]:.17g}, {v1[1]:.17g}, {v1[2]:.17g}], [{v2[0]:.17g}, {v2[1]:.17g}, {v2[2]:.17g}]]
angular_velocities = [[{w1[0]:.17g}, {w1[1]:.17g}, {w1[2]:.17g}], [{w2[0]:.17g}, {w2[1]:.17g}, {w2[2]:.17g}]]

[output]
every = 0.0
progress = false
"""

LAMMPS_DECK = """units si
atom_style sphere
atom_modify map array
dimension 3
boundary f f f
newton off
comm_modify vel yes
region box block {lo:.17g} {hi:.17g} {lo:.17g} {hi:.17g} {lo:.17g} {hi:.17g}
create_box 1 box
create_atoms 1 single 0.0 0.0 0.0
create_atoms 1 single {x2:.17g} 0.0 0.0
set atom 1 diameter {d1:.17g}
set atom 2 diameter {d2:.17g}
set type 1 density {rho:.17g}
set atom 1 vx {v1[0]:.17g} vy {v1[1]:.17g} vz {v1[2]:.17g} omega {w1[0]:.17g} {w1[1]:.17g} {w1[2]:.17g}
set atom 2 vx {v2[0]:.17g} vy {v2[1]:.17g} vz {v2[2]:.17g} omega {w2[0]:.17g} {w2[1]:.17g} {w2[2]:.17g}
pair_style granular
pair_coeff * * hertz/material {E:.17g} {damp:.17g} {nu:.17g} tangential mindlin NULL 0.0 {mu:.17g} damping {dstyle}{limit}
fix 1 all nve/sphere
neighbor {skin:.17g} bin
neigh_modify every 1 delay 0 check yes
timestep {dt:.17g}
thermo {steps}
dump d all custom {steps} {dump} id vx vy vz omegax omegay omegaz
dump_modify d format float %.17g
run {steps}
"""


def run_granula(exe, tmp, k, p):
    case = os.path.join(tmp, f"g{k}.toml")
    out = os.path.join(tmp, f"g{k}")
    open(case, "w").write(GRANULA_CASE.format(**p))
    subprocess.run([exe, "run", case, "--out", out, "--overwrite", "--quiet", "--no-progress"], check=True,
                   env=dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1"))
    f = granula.open(out).frames[-1]
    order = sorted(range(len(f.id)), key=lambda i: f.id[i])
    return [(tuple(f.velocity[i]), tuple(f.angular_velocity[i])) for i in order]


def run_lammps(tmp, k, p):
    deck = os.path.join(tmp, f"l{k}.in")
    dump = os.path.join(tmp, f"l{k}.dump")
    open(deck, "w").write(LAMMPS_DECK.format(dump=dump, **p))
    r = subprocess.run(["lmp", "-in", deck, "-log", "none", "-screen", "none"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"chung_ooi_lammps.py: lmp failed on {deck}:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    lines = open(dump).read().splitlines()
    last = max(i for i, s in enumerate(lines) if s.startswith("ITEM: ATOMS"))
    rows = sorted((list(map(float, s.split())) for s in lines[last + 1:last + 3]), key=lambda q: q[0])
    return [(tuple(q[1:4]), tuple(q[4:7])) for q in rows]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=float, default=1600, help="steps a contact (Hertz's duration), default 1600")
    ap.add_argument("--only", choices=sorted(scenes()), help="one scene")
    ap.add_argument("--limit-damping", action="store_true",
                    help="LAMMPS' limit_damping: no attractive normal force from the dashpot")
    ap.add_argument("--granula", "--exe", dest="exe",
                    default=os.environ.get("GRANULA", os.path.join(ROOT, "build", "granula")))
    a = ap.parse_args()
    if shutil.which("lmp") is None:
        print("chung_ooi_lammps.py: no `lmp` on PATH (apt install lammps): nothing compared")
        return
    rows = []
    worst = {}
    print(f"# granula {a.exe} against LAMMPS `pair_style granular` (hertz/material, mindlin, tsuji), "
          f"velocity Verlet, {a.steps:g} steps a contact")
    with tempfile.TemporaryDirectory() as tmp:
        k = 0
        for name, (mat, e_case, mu, sweep, label, make) in scenes().items():
            if a.only and name != a.only:
                continue
            E, nu, rho = MATERIALS[mat]
            for e in (1.0, e_case):
                zeta = zeta_for(e)
                damped = zeta > 0
                e_l = lammps_e_for(math.sqrt(6) * zeta) if damped else 0.0
                print(f"\n## scene {name}: {mat} (E {E:.3g}, nu {nu}, rho {rho:g}), mu {mu}, restitution {e}"
                      + (f" (zeta {zeta:.6f}; LAMMPS damping tsuji with e_L {e_l:.6f}, alpha {tsuji_alpha(e_l):.6f})"
                         if damped else " (no dashpot; LAMMPS damping velocity 0)"))
                print(f"{label:>11}  {'vt1 granula':>12} {'vt1 LAMMPS':>12} {'w1 granula':>12} {'w1 LAMMPS':>12} "
                      f"{'vn1 granula':>12} {'vn1 LAMMPS':>12}  {'d(vt)/s':>9} {'d(Rw)/s':>9} {'d(vn)/s':>9}")
                for s in sweep:
                    r1, r2, v1, v2, w1, w2 = make(s)
                    m1 = rho * 4 / 3 * math.pi * r1 ** 3
                    m2 = rho * 4 / 3 * math.pi * r2 ** 3
                    m_eff, r_eff = m1 * m2 / (m1 + m2), r1 * r2 / (r1 + r2)
                    e_star = E / (2 * (1 - nu * nu))
                    vn = v1[0] - v2[0]
                    tc = hertz_duration(m_eff, r_eff, e_star, vn)
                    dt = tc / a.steps
                    gap = 2.5 * vn * dt
                    p = dict(dt=dt, T=2.5 * dt + 1.3 * tc, rho=rho, E=E, nu=nu, e=e, mu=mu, r1=r1, r2=r2,
                             d1=2 * r1, d2=2 * r2, x2=r1 + r2 + gap, v1=v1, v2=v2, w1=w1, w2=w2,
                             lo=-2 * (r1 + r2), hi=3 * (r1 + r2), skin=0.1 * r1,
                             damp=e_l if damped else 0.0, dstyle="tsuji" if damped else "velocity",
                             limit=" limit_damping" if a.limit_damping else "")
                    p["steps"] = int(math.ceil(p["T"] / dt))
                    p["T"] = p["steps"] * dt
                    g = run_granula(a.exe, tmp, k, p)
                    lm = run_lammps(tmp, k, p)
                    k += 1
                    # The scale: the contact point's slip speed before (at least the normal speed's 1e-3).
                    u0 = math.hypot(v1[1] - v2[1], v1[2] - v2[2]) + abs(w1[2] * r1 + w2[2] * r2)
                    scale = max(u0, 1e-3 * vn)
                    dvt = (g[0][0][1] - lm[0][0][1]) / scale
                    dw = (g[0][1][2] - lm[0][1][2]) * r1 / scale
                    dvn = (g[0][0][0] - lm[0][0][0]) / vn
                    print(f"{s:11g}  {g[0][0][1]:12.6g} {lm[0][0][1]:12.6g} {g[0][1][2]:12.6g} {lm[0][1][2]:12.6g} "
                          f"{g[0][0][0]:12.6g} {lm[0][0][0]:12.6g}  {dvt:+9.2e} {dw:+9.2e} {dvn:+9.2e}")
                    key = (name, e)
                    worst[key] = max(worst.get(key, 0.0), abs(dvt), abs(dw), abs(dvn))
                    rows.append([name, mat, e, mu, s, a.steps, g[0][0][1], lm[0][0][1], g[0][1][2], lm[0][1][2],
                                 g[0][0][0], lm[0][0][0], dvt, dw, dvn])
    print("\n# the largest |difference| over each sweep (relative to the slip speed before, or to v_n):")
    for (name, e), d in worst.items():
        print(f"#   scene {name}, restitution {e}: {d:.2e}")
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    path = os.path.join(HERE, "results", "chung_ooi_lammps.csv")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scene", "material", "restitution", "mu", "sweep", "steps_a_contact", "vt1_granula",
                    "vt1_lammps", "w1_granula", "w1_lammps", "vn1_granula", "vn1_lammps", "d_vt", "d_Rw", "d_vn"])
        w.writerows(rows)
    print("wrote", path)


if __name__ == "__main__":
    main()
