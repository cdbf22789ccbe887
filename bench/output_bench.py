#!/usr/bin/env python3
"""Output throughput of io::H5Writer next to dd, and the cost of frames in a run.

  python3 bench/output_bench.py [--dir /tmp] [--balls 1000000] [--frames 5] [--ranks 1,2]
      [--repeat 3] [--mpirun "mpirun --oversubscribe"] [--bed bench/cases/bed200k.toml]
      [--bed-steps 20] [--every 0.02] [--one-grain-repeat 5] [--only-one-grain]

1. For each rank count: bench/output_bench (a small C++ program) writes FRAMES frames of
   BALLS synthetic balls (id, radius, position, velocity, angular velocity: 88 bytes a
   ball) through io::H5Writer into DIR; MB/s = bytes / (frames + close + fdatasync), next to
   `dd if=/dev/zero of=DIR/dd.bin bs=16M count=N conv=fdatasync` with the same bytes, run
   alternately (medians of REPEAT). Goal: >= 70 % of dd.
2. The cost of frames every EVERY s of simulated time in a run of the 200 000-ball bed:
   the frame time (output_bench at 200 000 balls, 1 rank) over the run time between two
   frames (EVERY / dt steps x the bed's s/step from `granula run --steps BED_STEPS`). Goal < 5 %.
3. Frames of one grain (`granula run`, 60 000 steps of dt = 1e-5 s, one ball in a box): no
   frames (the first and the last), 1 000 and 3 000 frames; wall and CPU seconds (medians of
   ONE_GRAIN_REPEAT) and each over the frameless run. Goal: 3 000 frames <= 1.2x frameless.
   Then the start-up: `granula run --steps 0` of that case (set-up, one frame, close),
   `granula --version` (MPI_Init, MPI_Finalize) and, where mpicc is found, an empty
   MPI_Init/MPI_Finalize program run as a singleton, without and with the settings granula
   gives a singleton run. Goal: start-up < 0.15 s of wall time.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _mpilib as L  # noqa: E402

LINE = re.compile(r"output_bench: ranks (\d+) balls (\d+) frames (\d+) bytes (\S+) write_s (\S+) sync_s (\S+) frame_s (\S+)")


def writer_run(exe, mpirun, ranks, d, balls, frames):
    out = os.path.join(d, "h5")
    shutil.rmtree(out, ignore_errors=True)
    cmd = L.mpirun_prefix(mpirun, ranks) + [exe, out, str(balls), str(frames)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    m = LINE.search(p.stdout)
    if p.returncode or not m:
        raise RuntimeError("output_bench failed: %s\n%s%s" % (" ".join(cmd), p.stdout, p.stderr))
    size = os.path.getsize(os.path.join(out, "granula.h5"))
    shutil.rmtree(out, ignore_errors=True)
    nbytes, ws, ss = float(m.group(4)), float(m.group(5)), float(m.group(6))
    return {"bytes": nbytes, "file_bytes": size, "write_s": ws, "sync_s": ss, "frame_s": float(m.group(7)),
            "mbps": nbytes / (ws + ss) / 1e6, "mbps_cache": nbytes / ws / 1e6}


def dd_run(d, nbytes):
    count = max(1, int(round(nbytes / (16 << 20))))
    f = os.path.join(d, "dd.bin")
    t0 = time.time()
    p = subprocess.run(["dd", "if=/dev/zero", "of=" + f, "bs=16M", "count=%d" % count, "conv=fdatasync"],
                       capture_output=True, text=True)
    t = time.time() - t0
    os.unlink(f)
    m = re.search(r"(\d+) bytes .* copied, ([0-9.]+) s", p.stderr)
    b, s = (float(m.group(1)), float(m.group(2))) if m else (count * 16.0 * (1 << 20), t)
    return b / s / 1e6, count


ONE_GRAIN = """[simulation]
dimension = 3
dt = 1e-5
duration = 0.6

[[material]]
density = 1000.0
stiffness = 1e4
damping_ratio = 0.3

[[wall]]
type = "box"
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.1]

[[particles]]
generator = "lattice"
count = 1
radius = 0.01
region = { min = [0.0, 0.0, 0.0], max = [0.1, 0.1, 0.1] }

[output]
every = %s
progress = false
"""

EMPTY_MPI = "#include <mpi.h>\nint main(int c, char** v) { MPI_Init(&c, &v); MPI_Finalize(); return 0; }\n"

# Open MPI's settings that granula (src/app/main.cpp) gives a run without a launcher.
SINGLETON = {"OMPI_MCA_ess_singleton_isolated": "1", "OMPI_MCA_pml": "ob1"}


def timed(cmd, env=None, cwd=None):
    """Wall and CPU (user + system, its children included) seconds of CMD."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=cwd)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode()
    p.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError("failed: %s\n%s" % (" ".join(cmd), err))
    return wall, ru.ru_utime + ru.ru_stime


def one_grain(gran, d, repeat):
    """Section 3: the rows (frames, frames written, wall, cpu, wall / frameless, cpu / frameless)
    and the start-up rows (what, wall, cpu)."""
    rows = []
    for every, label in (("0.0", 0), ("0.0006", 1000), ("0.0002", 3000)):
        case = os.path.join(d, "one_%d.toml" % label)
        with open(case, "w") as f:
            f.write(ONE_GRAIN % every)
        runs = [timed([gran, "run", case, "--out", os.path.join(d, "one"), "--overwrite", "--quiet"])
                for _ in range(repeat)]
        rows.append([label, L.median([w for w, _ in runs]), L.median([c for _, c in runs])])
    for r in rows:
        r += [r[1] / rows[0][1], r[2] / rows[0][2]]
    env0 = dict(os.environ)
    for k in ("OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE", "PMI_FD"):
        env0.pop(k, None)
    case0 = os.path.join(d, "one_0.toml")
    start = [["granula run --steps 0", [gran, "run", case0, "--out", os.path.join(d, "one"), "--overwrite",
                                        "--quiet", "--steps", "0"], env0],
             ["granula --version", [gran, "--version"], env0]]
    mpicc = shutil.which("mpicc")
    if mpicc:
        src, exe = os.path.join(d, "empty.c"), os.path.join(d, "empty_mpi")
        with open(src, "w") as f:
            f.write(EMPTY_MPI)
        subprocess.run([mpicc, "-O2", src, "-o", exe], check=True)
        start.append(["empty MPI program", [exe], env0])
        start.append(["empty MPI program, singleton settings", [exe], dict(env0, **SINGLETON)])
    out = []
    for what, cmd, env in start:
        runs = [timed(cmd, env=env) for _ in range(repeat)]
        out.append([what, L.median([w for w, _ in runs]), L.median([c for _, c in runs])])
    return rows, out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", default=tempfile.gettempdir())
    ap.add_argument("--balls", type=int, default=1_000_000)
    ap.add_argument("--frames", type=int, default=5)
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mpirun", default="mpirun --oversubscribe")
    ap.add_argument("--bed", default=os.path.join(L.HERE, "cases", "bed200k.toml"))
    ap.add_argument("--bed-steps", type=int, default=20)
    ap.add_argument("--every", type=float, default=0.02)
    ap.add_argument("--skip-bed", action="store_true")
    ap.add_argument("--one-grain-repeat", type=int, default=5)
    ap.add_argument("--only-one-grain", action="store_true", help="section 3 only")
    a = ap.parse_args()
    d = tempfile.mkdtemp(prefix="granula-out-", dir=a.dir)
    df = subprocess.run(["df", "-h", d], capture_output=True, text=True).stdout.strip().splitlines()[-1]
    if a.only_one_grain:
        one_grain_section(a, d, df)
        shutil.rmtree(d, ignore_errors=True)
        return
    exe = L.find_exe("output_bench", "OUTPUT_BENCH")
    print("# output: %s into %s (%s); load average %s" % (exe, d, df, " ".join(L.load())))
    header = ["ranks", "balls", "frames", "MB", "h5_MB_s", "h5_MB_s_no_sync", "dd_MB_s", "h5_over_dd", "frame_s"]
    rows = []
    for p in [int(r) for r in a.ranks.split(",")]:
        h5, dd = [], []
        for _ in range(a.repeat):
            r = writer_run(exe, a.mpirun, p, d, a.balls, a.frames)
            h5.append(r)
            dd.append(dd_run(d, r["bytes"])[0])
        mb = L.median([x["mbps"] for x in h5])
        rows.append([p, a.balls, a.frames, h5[0]["bytes"] / 1e6, mb, L.median([x["mbps_cache"] for x in h5]),
                     L.median(dd), mb / L.median(dd), L.median([x["frame_s"] for x in h5])])
        print("  " + "  ".join(L.fmt(v) for v in rows[-1]), flush=True)
    L.print_table(header, rows)
    print("csv:", L.write_csv("output.csv", header, rows))

    if not a.skip_bed:
        fr = [writer_run(exe, a.mpirun, 1, d, 200_000, a.frames) for _ in range(a.repeat)]
        t_frame = L.median([(x["write_s"] + x["sync_s"]) / a.frames for x in fr])
        gran = L.find_exe("granula", "GRANULA")
        run = L.run_case(gran, a.bed, 1, a.bed_steps, a.mpirun)
        dt = float(re.search(r"^dt\s*=\s*([0-9.eE+-]+)", open(a.bed).read(), re.M).group(1))
        steps_per_frame = a.every / dt
        between = steps_per_frame * run["s_per_step"]
        print("frame cost: 200 000 balls, a frame %.4g s (written + fdatasync); a run step %.4g s; a frame every "
              "%g s = %.0f steps = %.4g s of run: frames cost %.3g %% of the run" %
              (t_frame, run["s_per_step"], a.every, steps_per_frame, between, 100 * t_frame / (between + t_frame)))
    one_grain_section(a, d, df)
    shutil.rmtree(d, ignore_errors=True)


def one_grain_section(a, d, df):
    gran = L.find_exe("granula", "GRANULA")
    print("# frames of one grain: %s, 60 000 steps, into %s (%s); medians of %d; load average %s" %
          (gran, d, df, a.one_grain_repeat, " ".join(L.load())))
    rows, start = one_grain(gran, d, a.one_grain_repeat)
    header = ["frames", "wall_s", "cpu_s", "wall_over_frameless", "cpu_over_frameless"]
    L.print_table(header, rows)
    print("csv:", L.write_csv("output_one_grain.csv", header, rows))
    print("goal: 3 000 frames <= 1.2x frameless: wall %.3gx, cpu %.3gx" % (rows[-1][3], rows[-1][4]))
    L.print_table(["start-up", "wall_s", "cpu_s"], start)
    print("goal: start-up (granula run --steps 0) < 0.15 s wall: %.3g s" % start[0][1])


if __name__ == "__main__":
    main()
