#!/usr/bin/python3
"""mesh_walls: the cost of mesh walls on the dense 3D bed (bench/_bedlib.py's mono bed).

Three runs of the same bed (Verlet, the same dt, steps and grains), back to back:
  planes: the box of plane walls (open at the top: 5 planes), bed3d's case;
  stl12:  the same box as ONE mesh wall, a closed STL box of 12 triangles (its lid 10 d above
          the bed, never touched);
  fine:   the box's floor as a mesh of about 100 000 triangles (a tessellated plane, binary
          STL) and its four sides as planes.
Per run: grain-steps/s over --steps after --settle (the difference of two runs, _bedlib), by
the loop's wall-clock time and by the process's user CPU time (/usr/bin/time -v: on a shared
machine the CPU time is the steadier figure), and the ratio of each to the planes'. The targets (granula issue 28, item 6): stl12 <= 1.1x,
fine <= 1.5x. Writes bench/results/mesh_walls.csv.
"""
import argparse
import os
import struct
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402


def write_binary_stl(path, tris):
    with open(path, "wb") as f:
        f.write(b"granula bench mesh".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        for t in tris:
            f.write(struct.pack("<12fH", 0, 0, 0, *[c for p in t for c in p], 0))


def box_tris(lo, hi):
    c = [(hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]) for i in range(8)]
    quads = [(0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)]
    out = []
    for q in quads:
        out.append((c[q[0]], c[q[1]], c[q[2]]))
        out.append((c[q[0]], c[q[2]], c[q[3]]))
    return out


def floor_tris(lo, hi, n):
    """The plane y = lo.y over the box's x-z extent in n x n squares, two triangles each."""
    out = []
    hx, hz = (hi[0] - lo[0]) / n, (hi[2] - lo[2]) / n
    y = lo[1]
    for i in range(n):
        for k in range(n):
            x0, x1, z0, z1 = lo[0] + i * hx, lo[0] + (i + 1) * hx, lo[2] + k * hz, lo[2] + (k + 1) * hz
            if i == n - 1:
                x1 = hi[0]
            if k == n - 1:
                z1 = hi[2]
            out.append(((x0, y, z0), (x1, y, z0), (x1, y, z1)))
            out.append(((x0, y, z0), (x1, y, z1), (x0, y, z1)))
    return out


def variant(base_case, path, walls_text):
    text = open(base_case).read()
    start = text.index("[[wall]]")
    end = text.index("[[particles]]")
    with open(path, "w") as f:
        f.write(text[:start] + walls_text + "\n" + text[end:])
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--settle", type=int, default=100)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fine", type=int, default=224, help="floor squares a side (2 n^2 triangles)")
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="mesh-walls-")
    bed = B.mono_bed(a.n)
    dt = B.dt_for(B.D / 2)
    planes = B.granula_case(bed, os.path.join(tmp, "planes.toml"), integrator="verlet", dt=dt)
    write_binary_stl(os.path.join(tmp, "box12.stl"), box_tris(bed.lo, bed.hi))
    stl12 = variant(planes, os.path.join(tmp, "stl12.toml"), '[[wall]]\ntype = "mesh"\nname = "box"\nfile = "box12.stl"\n')
    fine_t = floor_tris(bed.lo, bed.hi, a.fine)
    write_binary_stl(os.path.join(tmp, "floor.stl"), fine_t)
    sides = ('[[wall]]\ntype = "box"\nmin = [%.12g, %.12g, %.12g]\nmax = [%.12g, %.12g, %.12g]\n'
             'open = ["+y", "-y"]\n\n' % (bed.lo + bed.hi))
    fine = variant(planes, os.path.join(tmp, "fine.toml"),
                   sides + '[[wall]]\ntype = "mesh"\nname = "floor"\nfile = "floor.stl"\n')
    cases = {"planes": planes, "stl12": stl12, "fine": fine}
    print("mesh_walls: %s; granula %s; N %d; settle %d + timed %d steps; median of %d; fine floor %d "
          "triangles; %s" % (B.stamp(), exe, a.n, a.settle, a.steps, a.repeats, len(fine_t), B.machine()),
          flush=True)
    res = B.compare_rates(exe, cases, a.n, a.settle, a.steps, a.repeats, "planes", width=6)
    rows = []
    for k in cases:
        rate, vs, crate, cvs = res[k]
        rows.append([k, a.n, len(fine_t) if k == "fine" else (12 if k == "stl12" else 0), rate, vs, crate, cvs])
        print("%-6s %.4g grain-steps/s, time %.3fx the planes'; by CPU time %.4g, %.3fx" % (k, rate, vs, crate, cvs))
    print("wrote", B.write_csv("mesh_walls.csv", ["walls", "N", "triangles", "grain_steps_per_s", "time_vs_planes",
                                                  "cpu_grain_steps_per_s", "cpu_time_vs_planes"], rows))


if __name__ == "__main__":
    main()
