#!/usr/bin/python3
"""Bit-identity check of a change that must keep the trajectory: the 15 cases.

Runs each case for a fixed number of steps with the given executable, then writes a digest
of every frame (ids, x, v, w, the counters) sorted by grain id into OUT/digests.txt. Two
builds agree bit for bit when their digest files are equal:

    /usr/bin/python3 bench/bitcheck.py --exe /tmp/base/granula --out /tmp/bc-base
    /usr/bin/python3 bench/bitcheck.py --exe build/granula --out /tmp/bc-new --against /tmp/bc-base

--against fails (exit 1) where a digest differs, where a digest of the reference is missing from
the new run (a frame or a counter not written), where the new run has one the reference lacks,
and where a case of the reference was not run; with --only, only the cases named are compared.
--exe defaults to $GRANULA, else build/granula.

The cases: the 2D tray (RK2 and Verlet), the polydisperse, 3D, dipole and 5-hole trays, the
clump bed, both all-options decks, the 10 000-ball bed (Verlet and RK2) and the silo; and the
contact history: the 10 000-ball bed with the tangential spring (Verlet with the tangential
dashpot, RK2) and the shear cell (Verlet, spring, periodic in x and z, moving plates).
"""
import argparse
import hashlib
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import _bedlib  # noqa: E402


def variant(src, dst, replace):
    text = open(src).read()
    for a, b in replace:
        if a not in text:
            raise SystemExit(f"bitcheck: '{a}' not in {src}")
        text = text.replace(a, b, 1)
    open(dst, "w").write(text)
    return dst


def cases(tmp):
    c = os.path.join(ROOT, "cases")
    b = os.path.join(ROOT, "bench", "cases")
    out = [
        ("tray_rk2", os.path.join(b, "tray_plain.toml"), 2000),
        ("tray_verlet", variant(os.path.join(b, "tray_plain.toml"), os.path.join(tmp, "tray_verlet.toml"),
                                [('integrator = "rk2"', 'integrator = "verlet"')]), 2000),
        ("seed_tray_poly", os.path.join(c, "seed_tray_polydisperse.toml"), 1500),
        ("seed_tray_3d", os.path.join(c, "seed_tray_3d.toml"), 600),
        ("seed_tray_dipoles", os.path.join(c, "seed_tray_dipoles.toml"), 1500),
        ("seed_tray_5holes", os.path.join(c, "seed_tray_5holes.toml"), 1500),
        ("bed3d_clumps", os.path.join(c, "bed3d_clumps.toml"), 400),
        ("all_options", os.path.join(c, "all_options.toml"), 400),
        ("all_options_2d", os.path.join(c, "all_options_2d.toml"), 400),
        ("silo", os.path.join(b, "silo_discharge.toml"), 600),
    ]
    bed = _bedlib.mono_bed(10000)
    for integ in ("verlet", "rk2"):
        path = os.path.join(tmp, f"bed10k_{integ}.toml")
        _bedlib.granula_case(bed, path, integrator=integ)
        out.append((f"bed10k_{integ}", path, 200))
    for integ, extra in (("verlet", "\ntangential_damping = true"), ("rk2", "")):
        path = os.path.join(tmp, f"bed10k_spring_{integ}.toml")
        _bedlib.granula_case(bed, path, integrator=integ)
        variant(path, path, [('friction = "regularized"', 'friction = "spring"' + extra)])
        out.append((f"bed10k_spring_{integ}", path, 300))
    out.append(("shear_cell", os.path.join(c, "shear_cell", "shear_cell.toml"), 3000))
    return out


def digest(h5path):
    """One line per frame: its name, count and the sha256 of (id, x, v, w) sorted by id."""
    lines = []
    with h5py.File(h5path, "r") as f:
        for name in sorted(f["frames"].keys()):
            g = f["frames"][name]
            ids = np.asarray(g["id"][...])
            order = np.argsort(ids, kind="stable")
            h = hashlib.sha256()
            h.update(ids[order].tobytes())
            for key in ("position", "velocity", "angular_velocity"):
                if key in g:
                    h.update(np.ascontiguousarray(np.asarray(g[key][...])[order]).tobytes())
            if "wall_offset" in g:  # per wall, not per grain
                h.update(np.asarray(g["wall_offset"][...]).tobytes())
            lines.append(f"{name} n={len(ids)} {h.hexdigest()[:32]}")
        if "counters" in f:
            c = f["counters"]
            for key in sorted(c.keys()):
                if isinstance(c[key], h5py.Dataset):
                    lines.append(f"counters/{key} " + hashlib.sha256(np.asarray(c[key][...]).tobytes()).hexdigest()[:32])
    return lines


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exe", default=os.environ.get("GRANULA") or os.path.join(ROOT, "build", "granula"))
    ap.add_argument("--out", required=True)
    ap.add_argument("--against", help="a digest folder to compare with")
    ap.add_argument("--only", nargs="*", help="case names to run")
    a = ap.parse_args()
    if not os.access(a.exe, os.X_OK):
        raise SystemExit(f"bitcheck: no granula executable at {a.exe} (build it, or pass --exe or set GRANULA)")
    ref_path = os.path.join(a.against, "digests.txt") if a.against else None
    if ref_path and not os.path.isfile(ref_path):
        raise SystemExit(f"bitcheck: no {ref_path} (--against: a folder written by bitcheck.py --out)")
    os.makedirs(a.out, exist_ok=True)
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    report, ran = [], []
    with tempfile.TemporaryDirectory() as tmp:
        all_cases = cases(tmp)
        known = [name for name, _, _ in all_cases]
        unknown = [name for name in a.only or [] if name not in known]
        if unknown:
            print(f"bitcheck: unknown case{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}; "
                  f"the cases: {' '.join(known)}", file=sys.stderr)
            sys.exit(1)
        for name, case, steps in all_cases:
            if a.only and name not in a.only:
                continue
            run = os.path.join(a.out, name)
            cmd = [a.exe, "run", case, "--steps", str(steps), "--out", run, "--overwrite", "--quiet", "--no-progress"]
            r = subprocess.run(cmd, capture_output=True, text=True, env=env)
            if r.returncode != 0:
                raise SystemExit(f"bitcheck: {name} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
            lines = digest(os.path.join(run, "granula.h5"))
            report += [f"{name} {l}" for l in lines]
            ran.append(name)
            print(f"{name}: {len(lines)} digests", flush=True)
    with open(os.path.join(a.out, "digests.txt"), "w") as f:
        f.write("\n".join(report) + "\n")
    if a.against:
        ref = [l for l in open(ref_path).read().splitlines() if l.strip()]
        not_run = sorted({l.split()[0] for l in ref} - set(ran)) if not a.only else []
        ref = [l for l in ref if l.split()[0] in ran]  # (with --only: the cases run)
        key = lambda l: l.rsplit(" ", 1)[0]  # noqa: E731  (case, frame and count, or case and counter)
        ref_map, new_map = {key(l): l for l in ref}, {key(l): l for l in report}
        missing = [l for l in ref if key(l) not in new_map]
        extra = [l for l in report if key(l) not in ref_map]
        bad = [l for l in report if key(l) in ref_map and ref_map[key(l)] != l]
        failed = False
        for what, ls in (("differ", bad), ("of the reference missing from this run", missing),
                         ("of this run not in the reference", extra)):
            if ls:
                print(f"DIFFERENT: {len(ls)} digests {what}, first: {ls[0]}")
                failed = True
        if not_run:
            print(f"DIFFERENT: cases of the reference not run: {' '.join(not_run)}")
            failed = True
        if failed:
            sys.exit(1)
        print(f"bit-identical: {len(report)} digests in {len(ran)} cases")


if __name__ == "__main__":
    main()
