#!/usr/bin/python3
"""periodic_cost: the cost of periodic boundaries on the dense 3D bed (bench/_bedlib.py's mono bed).

Three runs of the same bed (Verlet, the same dt, steps and grains), interleaved back to back:
  box:        the box of plane walls (open at the top: 5 planes), bed3d's case;
  box_domain: the same with the periodic case's domain box ([simulation] domain_min/max: a
              grain leaving it is an error, a scan of every grain each step that the periodic
              case pays along y);
  periodic:   periodic in x and z with the period of the lattice (nx spacings: every ball keeps
              its 4 horizontal neighbours, those across the faces as images), a floor plane only.
Per run: grain-steps/s over --steps after --settle (the difference of two runs, _bedlib), by the
loop's wall-clock time and by the process's user CPU time, and the ratio of each to the box's.
The target (granula issue 28, item 6): periodic <= 1.05x the box (of the same size: its domain
box is the box_domain row's). Writes
bench/results/periodic_cost.csv.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402


def domain_of(bed):
    la = bed.lattice
    sx = la["spacing"][0]
    nx, _, nz = B.SIZES[bed.n]
    x0 = la["region_min"][0] + la["radius"]  # the first site
    lo = (x0 - sx / 2, -0.01, x0 - sx / 2)
    hi = (lo[0] + nx * sx, bed.hi[1] + 0.01, lo[2] + nz * sx)
    return ("domain_min = [%.17g, %.17g, %.17g]\ndomain_max = [%.17g, %.17g, %.17g]\n" % (lo + hi))


def box_domain_variant(box_case, path, bed):
    lo_hi = domain_of(bed)
    # (the box's walls reach 0 .. 2 x0 + (n - 1) sx: the domain box must hold the grains only)
    text = open(box_case).read().replace("seed = 1\n", "seed = 1\n" + lo_hi, 1)
    with open(path, "w") as f:
        f.write(text)
    return path


def periodic_variant(box_case, path, bed):
    text = open(box_case).read()
    start, end = text.index("[[wall]]"), text.index("[[particles]]")
    sim = domain_of(bed) + 'periodic = ["x", "z"]\n'
    text = text[:start] + '[[wall]]\ntype = "plane"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 1.0, 0.0]\n\n' + text[end:]
    text = text.replace("seed = 1\n", "seed = 1\n" + sim, 1)
    with open(path, "w") as f:
        f.write(text)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--settle", type=int, default=100)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="periodic-cost-")
    bed = B.mono_bed(a.n)
    dt = B.dt_for(B.D / 2)
    box = B.granula_case(bed, os.path.join(tmp, "box.toml"), integrator="verlet", dt=dt)
    per = periodic_variant(box, os.path.join(tmp, "periodic.toml"), bed)
    boxd = box_domain_variant(box, os.path.join(tmp, "box_domain.toml"), bed)
    cases = {"box": box, "box_domain": boxd, "periodic": per}
    print("periodic_cost: %s; granula %s; N %d; settle %d + timed %d steps; median of %d; %s"
          % (B.stamp(), exe, a.n, a.settle, a.steps, a.repeats, B.machine()), flush=True)
    res = B.compare_rates(exe, cases, a.n, a.settle, a.steps, a.repeats, "box")
    rows = []
    for k in cases:
        rate, vs, crate, cvs = res[k]
        rows.append([k, a.n, rate, vs, crate, cvs])
        print("%-10s %.4g grain-steps/s, time %.3fx the box's; by CPU time %.4g, %.3fx" % (k, rate, vs, crate, cvs))
    print("wrote", B.write_csv("periodic_cost.csv", ["walls", "N", "grain_steps_per_s", "time_vs_box",
                                                     "cpu_grain_steps_per_s", "cpu_time_vs_box"], rows))


if __name__ == "__main__":
    main()
