#!/usr/bin/python3
"""Chung & Ooi (2011) tests 4-6 through the executable: the sweeps and their table.

Test 4: a sphere on a rigid plane at 3.9 m/s and incident angles 5 .. 85 deg (alumina or
aluminium alloy, e 0.98, mu 0.092); test 5: at a normal speed of 5 m/s and tangential speeds
0.1 .. 70 m/s (steel or polyethylene, e 1, mu 0.3); test 6: at 0.2 m/s normal, spinning at
0.175 .. 21 rad/s (aluminium alloy or nylon, e 0.5, mu 0.4). Each point is a run of
cases/chung_ooi/test{4,5,6}_*.toml with its velocity (or spin), step and material changed, read
back from the last frame of its granula.h5. Printed for each point: the normalised incident
angle psi_1 = 2 u_0 / (mu (1 + e) v_n) (u_0 the contact point's slip before, e the measured
normal restitution), the tangential restitution of the centre e_t = v_t' / v_t, the spin after
w' and the rebound angle of the contact point atan(u' / v_n'), each next to the theory:

  slide   Coulomb's impulse, mu (1 + e) m v_n, throughout the contact (exact where it slides
          throughout: psi_1 above the rigid-body bound 2 (1 + 1/K) = 7 and a margin);
  stick   the rigid-body sticking impact (the contact point leaves at rest: rolling);
  no-slip the Hertz-Mindlin impact without slip (Mindlin's k_t = 8 G* a never truncated),
          u' = f u_0 with f from the two ODEs of the normal and the tangential motion (the
          small-angle limit of Mindlin-Deresiewicz's theory, Maw et al. 1976); here the
          contact point leaves with about the slip it came with (f = 0.92 .. 1.01).

Between the branches the model's spring, truncated at mu |F_e| without microslip, is not
Mindlin-Deresiewicz's partial slip, and no closed form is printed.

    /usr/bin/python3 bench/chung_ooi.py                       # test 4, alumina, rk2
    /usr/bin/python3 bench/chung_ooi.py --test 5 --material polyethylene --integrator verlet
"""
import argparse
import math
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
import granula  # noqa: E402

# name: (E, nu, rho)
MATERIALS = {
    "aluminium_oxide": (3.8e11, 0.23, 4000.0),
    "aluminium_alloy": (7.0e10, 0.33, 2700.0),
    "steel": (2.08e11, 0.30, 7850.0),
    "polyethylene": (1.0e9, 0.40, 1400.0),
    "nylon": (2.5e9, 0.40, 1000.0),
}
# test: (case, materials, R, e, mu, sweep, what the sweep is)
TESTS = {
    4: ("test4_oblique_angle.toml", ("aluminium_oxide", "aluminium_alloy"), 0.0025, 0.98, 0.092,
        [5, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 75, 80, 85], "angle (deg)"),
    5: ("test5_oblique_tangential.toml", ("steel", "polyethylene"), 1e-5, 1.0, 0.3,
        [0.1, 0.3, 0.5, 1, 2, 3, 5, 7, 10, 15, 20, 30, 40, 50, 70], "v_t (m/s)"),
    6: ("test6_spin_plane.toml", ("aluminium_alloy", "nylon"), 0.1, 0.5, 0.4,
        [0.175, 0.3, 0.5, 0.7, 1, 1.5, 2, 3, 4, 5, 7, 9, 12, 16, 21], "w (rad/s)"),
}
K = 0.4  # J / (m R^2), a solid ball


def hertz_duration(m, R, E, nu, v):
    es = E / (1 - nu * nu)
    d = (15 * m * v * v / (16 * es * math.sqrt(R))) ** 0.4
    return d / v * 0.8 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)


def no_slip(kappa, zeta, h=1e-4):
    """u'/u_0 of the no-slip Hertz-Mindlin impact, and its restitution (units m* = k = v_n = 1):
    d'' = -d^1.5 - 2 zeta sqrt(1.5) d^0.25 d', x'' = -1.5 kappa sqrt(d) x (the test's ODEs)."""
    def f(y):
        d = max(y[0], 0.0)
        return (y[1], -d * math.sqrt(d) - 2 * zeta * math.sqrt(1.5) * d ** 0.25 * y[1], y[3],
                -kappa * 1.5 * math.sqrt(d) * y[2])
    y = (0.0, 1.0, 0.0, 1.0)
    n = 0
    while True:
        k1 = f(y)
        k2 = f(tuple(a + 0.5 * h * b for a, b in zip(y, k1)))
        k3 = f(tuple(a + 0.5 * h * b for a, b in zip(y, k2)))
        k4 = f(tuple(a + h * b for a, b in zip(y, k3)))
        yn = tuple(a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4))
        n += 1
        if n > 10 and yn[0] <= 0:
            a = y[0] / (y[0] - yn[0])
            return y[3] + a * (yn[3] - y[3]), -(y[1] + a * (yn[1] - y[1]))
        y = yn


def zeta_for(e):
    """The dashpot ratio that gives e (bisection on no_slip's restitution)."""
    if e >= 1:
        return 0.0
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if no_slip(1.0, mid, 4e-4)[1] > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def set_line(text, key, value, count=1):
    new, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=count, flags=re.M)
    if n == 0:
        raise SystemExit(f"chung_ooi.py: no '{key} =' line in the case")
    return new


def run_point(exe, template, mat, R, e, mu, vt, vn, w, steps, integ, tmp, k):
    E, nu, rho = MATERIALS[mat]
    m = rho * 4 / 3 * math.pi * R ** 3
    tc = hertz_duration(m, R, E, nu, vn)
    dt = tc / steps
    text = open(template).read()
    text = set_line(text, "dt", f"{dt:.17g}")
    text = set_line(text, "duration", f"{2.5 * dt + 1.3 * tc:.17g}")
    text = set_line(text, "integrator", f'"{integ}"')
    old = re.search(r'^name = "([^"]*)"$', text, flags=re.M).group(1)  # the sphere's, the first material
    text = text.replace(f'"{old}"', f'"{mat}"')
    text = set_line(text, "density", f"{rho:.17g}")
    text = set_line(text, "youngs_modulus", f"{E:.17g}")
    text = set_line(text, "poisson_ratio", f"{nu:.17g}")
    text = re.sub(r"^restitution = .*$", f"restitution = {e:.17g}", text, flags=re.M)
    text = re.sub(r"^friction = [0-9.eE+-]+$", f"friction = {mu:.17g}", text, flags=re.M)
    text = set_line(text, "positions", f"[[0.0, {R + 2.5 * vn * dt:.17g}, 0.0]]")
    text = set_line(text, "radius", f"{R:.17g}")
    text = set_line(text, "velocities", f"[[{vt:.17g}, {-vn:.17g}, 0.0]]")
    text = set_line(text, "angular_velocities", f"[[0.0, 0.0, {w:.17g}]]")
    case = os.path.join(tmp, f"point{k}.toml")
    out = os.path.join(tmp, f"out{k}")
    open(case, "w").write(text)
    subprocess.run([exe, "run", case, "--out", out, "--overwrite", "--quiet", "--no-progress"], check=True,
                   env=dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1"))
    f = granula.open(out).frames[-1]
    return f.velocity[0], f.angular_velocity[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--test", type=int, choices=sorted(TESTS), default=4)
    ap.add_argument("--material", help="default: the test's first")
    ap.add_argument("--integrator", default="rk2", choices=["rk2", "verlet", "rk4"])
    ap.add_argument("--steps", type=float, default=100, help="steps a contact (Hertz's duration), default 100")
    ap.add_argument("--exe", default=os.environ.get("GRANULA") or os.path.join(ROOT, "build", "granula"))
    a = ap.parse_args()
    case, mats, R, e_set, mu, sweep, what = TESTS[a.test]
    mat = a.material or mats[0]
    if mat not in MATERIALS:
        raise SystemExit(f"chung_ooi.py: --material is one of {', '.join(MATERIALS)}")
    E, nu, rho = MATERIALS[mat]
    kappa = (1 + 1 / K) * 2 * (1 - nu) / (2 - nu)  # Mindlin's k_t / Hertz's dF/d delta x m* / m_t
    f_ns, _ = no_slip(kappa, zeta_for(e_set))
    template = os.path.join(ROOT, "cases", "chung_ooi", case)
    print(f"# Chung & Ooi test {a.test}, {mat} (E {E:.3g} Pa, nu {nu}, rho {rho:g} kg/m^3), R {R:g} m, "
          f"e {e_set}, mu {mu}; {a.integrator}, {a.steps:g} steps a contact")
    print(f"# no-slip solution: kappa = {kappa:.4f}, u'/u_0 = {f_ns:+.5f}")
    tq = "v_t'" if a.test == 6 else "e_t"
    print(f"# {'v_t: the tangential velocity after (m/s)' if a.test == 6 else 'e_t = v_t after / before'}, "
          f"w' (rad/s), angle = the contact point's rebound angle atan(u'/v_n') (deg); model | slide | stick | no-slip")
    hdr = (f"{what:>11} {'psi_1':>7} {'e_n':>6}   {tq:>7} {'slide':>7} {'stick':>7} {'no-slip':>7}   "
           f"{'w_after':>9} {'slide':>9} {'stick':>9} {'no-slip':>9}   {'angle':>6} {'slide':>6} {'stick':>6} "
           f"{'no-slip':>7}  {'psi_2':>7}")
    print(hdr)
    with tempfile.TemporaryDirectory() as tmp:
        for k, s in enumerate(sweep):
            if a.test == 4:
                vt, vn, w0 = 3.9 * math.sin(math.radians(s)), 3.9 * math.cos(math.radians(s)), 0.0
            elif a.test == 5:
                vt, vn, w0 = s, 5.0, 0.0
            else:
                vt, vn, w0 = 0.0, 0.2, s
            v, w = run_point(a.exe, template, mat, R, e_set, mu, vt, vn, w0, a.steps, a.integrator, tmp, k)
            e = v[1] / vn
            u0 = vt + w0 * R
            u1 = v[0] + w[2] * R

            def after(du):  # the centre's v_t and spin after a slip change du = u_0 - u'
                return vt - K / (1 + K) * du, w0 - du / ((1 + K) * R)
            theories = [after(mu * (1 + e) * vn * (1 + K) / K), after(u0), after(u0 * (1 - f_ns))]
            us = [u0 - mu * (1 + e) * vn * (1 + K) / K, 0.0, f_ns * u0]
            et = [t[0] / vt if vt else t[0] for t in theories]
            ang = [math.degrees(math.atan2(u, e * vn)) for u in us]
            psi1 = 2 * u0 / (mu * (1 + e) * vn)
            psi2 = 2 * u1 / (mu * (1 + e) * vn)
            et_m = v[0] / vt if vt else v[0]
            print(f"{s:11g} {psi1:7.3f} {e:6.4f}   {et_m:7.4f} {et[0]:7.4f} {et[1]:7.4f} {et[2]:7.4f}   "
                  f"{w[2]:9.3f} {theories[0][1]:9.3f} {theories[1][1]:9.3f} {theories[2][1]:9.3f}   "
                  f"{math.degrees(math.atan2(u1, v[1])):6.2f} {ang[0]:6.2f} {ang[1]:6.2f} {ang[2]:7.2f}  "
                  f"{psi2:7.3f}")


if __name__ == "__main__":
    main()
