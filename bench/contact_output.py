#!/usr/bin/python3
"""The cost of what users measure: a frame of the 100 000-ball bed with the contact table (and
the per-grain fields) against the frame without, and the energy balance's per-step observation.

    /usr/bin/python3 bench/contact_output.py [--n 100000] [--steps 40] [--repeat 3]

Runs the mono bed (bench/_bedlib.py) for STEPS steps with a frame every STEPS / 4 steps, once
plain, once with `contacts = true` and `fields = ["force", "torque", "contact_count",
"stress"]`, once with `energy = true`; prints the wall time of each (medians of REPEAT, one
after the other) and the extra time a frame, a step; writes bench/results/contact_output.csv.
"""
import argparse
import os
import re
import subprocess
import tempfile
import time

import _bedlib as bl


def run(exe, case, steps, out):
    t0 = time.perf_counter()
    subprocess.run([exe, "run", case, "--steps", str(steps), "--out", out, "--overwrite", "--quiet"], check=True)
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    exe = bl.default_granula()
    bed = bl.mono_bed(a.n)
    tmp = tempfile.mkdtemp(prefix="granula_contact_output_")
    plain = bl.granula_case(bed, os.path.join(tmp, "plain.toml"))
    text = open(plain).read()
    dt = float(re.search(r"dt = ([0-9.e+-]+)", text).group(1))
    every = dt * a.steps / 4
    base = text.replace("[output]\nevery = 0.0", "[output]\nevery = %.17g" % every)
    variants = {
        "plain": base,
        "contacts+fields": base + 'contacts = true\nfields = ["force", "torque", "contact_count", "stress"]\n',
        "energy": base + "energy = true\n",
    }
    times = {}
    for name, body in variants.items():
        path = os.path.join(tmp, name + ".toml")
        with open(path, "w") as f:
            f.write(body)
        ts = sorted(run(exe, path, a.steps, os.path.join(tmp, name)) for _ in range(a.repeat))
        times[name] = ts[len(ts) // 2]
    frames = 5  # (the first and the 4 on the grid)
    extra_frame = (times["contacts+fields"] - times["plain"]) / frames
    extra_step = (times["energy"] - times["plain"]) / a.steps
    h5 = os.path.join(tmp, "contacts+fields", "granula.h5")
    size = os.path.getsize(h5) / frames / 1e6
    rows = [["plain", "%.3f" % times["plain"], "", ""],
            ["contacts+fields", "%.3f" % times["contacts+fields"], "%.4f s a frame" % extra_frame, "%.1f MB a frame" % size],
            ["energy", "%.3f" % times["energy"], "%.4f s a step" % extra_step, ""]]
    bl.print_table(["variant", "wall s (%d steps, %d balls)" % (a.steps, bed.n), "extra", "file"], rows)
    bl.write_csv("contact_output.csv", ["variant", "wall_s", "extra", "file"], rows)
    subprocess.run(["rm", "-rf", tmp])


if __name__ == "__main__":
    main()
