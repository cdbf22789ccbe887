#!/usr/bin/python3
"""clump_bed: a 3D bed of N rigid clumps (half dipoles, half 4-ball tetrahedra) against the same
bed of single balls.

The clump bed: member balls of d = 1 mm (bench/_bedlib.py's material, k = 1e4 N/m, mu 0.5,
zeta 0.3, gravity, a box open at the top); dipoles of two touching balls, tetrahedra of four
touching balls (edge 1 mm); placed by the lattice generator at random orientations (dipoles
in the lower region, tetrahedra above). The ball bed: every member ball of the clump bed's
first frame as a free ball, same position, radius, material, step and integrator (the
members touch, they do not overlap, so the ball bed starts at rest too). Both are timed as in
_bedlib.timed_rate (difference of SETTLE and SETTLE + TIMED steps). Prints member-ball steps
per second for each and their ratio; writes bench/results/clump_bed.csv. Reads the first frame
through the granula Python module (python/granula; python3-h5py).
"""
import argparse
import math
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "python"))
import _bedlib as B  # noqa: E402
import granula  # noqa: E402  (python/granula)

R = B.D / 2


def clump_case(n, path, integrator, dt):
    nd = n // 2
    nt = n - nd
    # tetrahedron of edge d, centroid at the origin
    h = math.sqrt(2.0 / 3.0) * B.D
    pts = [(0.0, 0.0, 0.0), (B.D, 0.0, 0.0), (B.D / 2, math.sqrt(3) / 2 * B.D, 0.0),
           (B.D / 2, math.sqrt(3) / 6 * B.D, h)]
    c = [sum(p[k] for p in pts) / 4 for k in range(3)]
    pts = [tuple(p[k] - c[k] for k in range(3)) for p in pts]
    rb_d, rb_t = B.D, math.sqrt(sum(x * x for x in pts[0])) + R  # bounding radii
    side = 0.1
    sd, st = 1.025 * 2 * rb_d, 1.025 * 2 * rb_t  # the lattice generator's default spacing
    per_layer_d = math.floor(side / sd) ** 2
    per_layer_t = math.floor(side / st) ** 2
    yd = sd * (math.ceil(nd / per_layer_d) + 2)
    yt = st * (math.ceil(nt / per_layer_t) + 2)
    lo, hi = (0.0, 0.0, 0.0), (side, yd + yt + 0.01, side)
    with open(path, "w") as f:
        f.write("[simulation]\ndimension = 3\ndt = %.9g\nduration = 1.0\nintegrator = \"%s\"\nseed = 5\n"
                "gravity = [0.0, %.6g, 0.0]\n\n" % (dt, integrator, -B.G))
        f.write("[contact]\nnormal = \"linear\"\nfriction = \"regularized\"\n\n")
        f.write("[[material]]\nname = \"glass\"\ndensity = %g\nstiffness = %g\nshell = %g\nfriction = %g\n"
                "viscosity = 0.0\ndamping_ratio = %g\n\n" % (B.RHO, B.K, B.SHELL, B.MU, B.ZETA))
        f.write("[[wall]]\ntype = \"box\"\nmin = [%g, %g, %g]\nmax = [%g, %g, %g]\nopen = [\"+y\"]\n\n" % (lo + hi))
        f.write("[[clump]]\nname = \"dipole\"\nmaterial = \"glass\"\ndipole = { radii = [%g, %g], distance = %g }\n\n"
                % (R, R, B.D))
        f.write("[[clump]]\nname = \"tetra\"\nmaterial = \"glass\"\nmembers = [%s]\n\n" % ", ".join(
            "{ offset = [%.9g, %.9g, %.9g], radius = %g }" % (p + (R,)) for p in pts))
        eps = 1e-6
        f.write("[[particles]]\ngenerator = \"lattice\"\nmaterial = \"glass\"\nclump = \"dipole\"\ncount = %d\n"
                "region = { min = [%g, %g, %g], max = [%g, %g, %g] }\n\n" % (nd, eps, eps, eps, side - eps, yd, side - eps))
        f.write("[[particles]]\ngenerator = \"lattice\"\nmaterial = \"glass\"\nclump = \"tetra\"\ncount = %d\n"
                "region = { min = [%g, %g, %g], max = [%g, %g, %g] }\n\n"
                % (nt, eps, yd, eps, side - eps, yd + yt, side - eps))
        f.write("[output]\nevery = 0.0\nprogress = false\n")
    return lo, hi


def first_frame(out):
    """The member balls of frame 0 (the initial state), by grain id."""
    f = granula.open(out).frames[0]
    pos = [tuple(float(v) for v in p) for p in f.position]
    rad = [float(r) for r in f.radius]
    return pos, rad


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000, help="clumps (default 100000)")
    ap.add_argument("--integrator", default="verlet", choices=["verlet", "rk2"])
    ap.add_argument("--settle", type=int, default=20)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="clump-bed-")
    dt = B.dt_for(R)
    ccase = os.path.join(tmp, "clumps.toml")
    lo, hi = clump_case(a.n, ccase, a.integrator, dt)
    out0 = os.path.join(tmp, "frame0")
    B.run_granula(exe, ccase, 1, out=out0)  # frame 0 is the initial state
    pos, rad = first_frame(out0)
    members = len(pos)
    bed = B.Bed(pos, rad, lo, hi, None)
    bcase = B.granula_case(bed, os.path.join(tmp, "balls.toml"), integrator=a.integrator, dt=dt)
    print("clump_bed: %s; granula %s; %d clumps (%d dipoles, %d tetrahedra) = %d member balls; %s dt = %.3g s; "
          "settle %d + timed %d steps" % (B.machine(), exe, a.n, a.n // 2, a.n - a.n // 2, members, a.integrator, dt,
                                          a.settle, a.steps))
    c = B.timed_rate(exe, ccase, members, a.settle, a.steps)
    b = B.timed_rate(exe, bcase, members, a.settle, a.steps)
    rows = [["clumps", a.n, members, c["rate"], c["builds"], c["rss_kb"] * 1024.0 / members],
            ["balls", members, members, b["rate"], b["builds"], b["rss_kb"] * 1024.0 / members]]
    B.print_table(["bed", "bodies", "balls", "ball-steps/s/core", "rebuilds", "peak B/ball"], rows)
    print("clumps / balls speed: %.3f" % (c["rate"] / b["rate"]))
    B.write_csv("clump_bed.csv", ["bed", "bodies", "balls", "ball_steps_per_s", "rebuilds", "peak_bytes_per_ball"], rows)


if __name__ == "__main__":
    main()
