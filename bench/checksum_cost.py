#!/usr/bin/env python3
"""The cost of the checksums (bench/notes/checksums.md): checkpoint write and read time
(bench/checkpoint_bench) and frame write time (bench/output_bench) of a build without them
(BASE: a directory holding its checkpoint_bench and output_bench) against this build's
(NEW, default build/bench), alternating BASE / NEW, medians over the repeats.

    BASE=/tmp/base NEW=build/bench python3 bench/checksum_cost.py [--balls 200000] [--ranks 1,2]
        [--repeat 7] [--dir /tmp/checksum_cost]
"""
import argparse
import os
import re
import statistics
import subprocess
import sys


def run(cmd, env):
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return {k: float(v) for k, v in re.findall(r"(\w+_s) ([0-9.e+-]+)", out)}, out.strip()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--balls", type=int, default=200000)
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--dir", default="/tmp/checksum_cost")
    a = ap.parse_args()
    base, new = os.environ.get("BASE"), os.environ.get("NEW", "build/bench")
    for tag, d in (("BASE", base), ("NEW", new)):
        if not d or not all(os.access(os.path.join(d, x), os.X_OK) for x in ("checkpoint_bench", "output_bench")):
            print("checksum_cost: %s. BASE must be a directory with a build's bench binaries without the "
                  "checksums (its build/bench: checkpoint_bench, output_bench), NEW this build's (default "
                  "build/bench), e.g.\n    BASE=/tmp/base/build/bench python3 bench/checksum_cost.py [--balls 200000]"
                  % ("%s=%s holds no checkpoint_bench and output_bench" % (tag, d) if d else tag + " is not set"),
                  file=sys.stderr)
            sys.exit(2)
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OMPI_MCA_btl="self,vader")
    print("ranks,balls,what,base_s,new_s,new/base")
    for ranks in [int(r) for r in a.ranks.split(",")]:
        pre = ["mpirun", "-n", str(ranks), "--oversubscribe"] if ranks > 1 else []
        figs = {}
        for _ in range(a.repeat):
            for tag, d in (("base", base), ("new", new)):
                ck, _ = run(pre + [os.path.join(d, "checkpoint_bench"), a.dir + "/ck", str(a.balls), "3"], env)
                fr, _ = run(pre + [os.path.join(d, "output_bench"), a.dir + "/fr", str(a.balls), "3"], env)
                for k, v in (("checkpoint write", ck["write_s"]), ("checkpoint read", ck["read_s"]),
                             ("frame write", fr["frame_s"])):
                    figs.setdefault((k, tag), []).append(v)
        for k in ("checkpoint write", "checkpoint read", "frame write"):
            b, n = statistics.median(figs[(k, "base")]), statistics.median(figs[(k, "new")])
            print(f"{ranks},{a.balls},{k},{b:.4f},{n:.4f},{n / b:.2f}")


if __name__ == "__main__":
    main()
