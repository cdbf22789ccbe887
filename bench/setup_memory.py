#!/usr/bin/python3
"""setup_memory: peak memory per grain of the bed3d bed by the form its case gives the grains.

The same monodisperse bed (bench/_bedlib.py mono_bed) written three ways: granula's lattice
generator (a few lines), a CSV grain file (generator = "file"), and an explicit TOML list
(generator = "list"). Each runs --steps Verlet steps; peak memory per grain = (peak RSS - peak
RSS of an 8-grain run) / N, from /usr/bin/time -v. The list's TOML document tree is the set-up's
peak; the file is read straight into the block's arrays.
"""
import argparse
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _bedlib as B  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="*", default=[100_000, 1_000_000])
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--forms", nargs="*", default=["lattice", "file", "list"])
    ap.add_argument("--granula", default=None)
    a = ap.parse_args()
    exe = a.granula or B.default_granula()
    tmp = tempfile.mkdtemp(prefix="setup-memory-")
    tiny = B.granula_case(B.mono_bed(8), os.path.join(tmp, "tiny.toml"))
    base_kb = B.median([B.run_granula(exe, tiny, 10)["rss_kb"] for _ in range(3)])
    rows = []
    for n in a.sizes:
        bed = B.mono_bed(n)
        for form in a.forms:
            case = B.granula_case(bed, os.path.join(tmp, "%s_%d.toml" % (form, n)),
                                  listed=form == "list", grain_file=form == "file")
            r = B.run_granula(exe, case, a.steps)
            rows.append([n, form, r["rss_kb"] / 1024.0, (r["rss_kb"] - base_kb) * 1024.0 / n])
            print("N %d %-7s peak RSS %.1f MB, %.0f B/grain" % tuple(rows[-1]), flush=True)
    B.print_table(["N", "form", "peak RSS MB", "bytes/grain"], rows)
    B.write_csv("setup_memory.csv", ["n", "form", "rss_mb", "bytes_per_grain"], rows)


if __name__ == "__main__":
    main()
