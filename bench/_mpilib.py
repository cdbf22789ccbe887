"""Shared helpers for the MPI benchmarks (strong_scaling.py, slabs_vs_metis.py, output_bench.py).

Standard library only. `granula run` prints, on several ranks, a summary line
  domain: <describe>; S s/step, halo exchange H% (max over ranks), imbalance I (max M),
          B rebalances, ghosts/rank G (max GM), halo X bytes/step
  comm per step (max over ranks): R reductions, E sparse exchanges (Y bytes sent), M messages (Z bytes sent)
(the second read by scaling_model.py)and, with GRANULA_TIMERS=1, one 'granula timers (...)' line per rank on stderr.
"""
import os
import re
import shlex
import shutil
import subprocess
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RESULTS = os.path.join(HERE, "results")

NUM = r"([-+0-9.eE]+|nan|inf)"
DONE = re.compile(r"done: (\d+) steps in \S+ \(" + NUM + r" steps/s")
DOMAIN = re.compile(r"domain: (.*?); " + NUM + r" s/step, halo exchange " + NUM + r"% \(max over ranks\), imbalance "
                    + NUM + r" \(max " + NUM + r"\), (\d+) rebalances, ghosts/rank " + NUM + r" \(max " + NUM
                    + r"\), halo " + NUM + r" bytes/step")
COMM = re.compile(r"comm per step \(max over ranks\): " + NUM + r" reductions, " + NUM + r" sparse exchanges \("
                  + NUM + r" bytes sent\), " + NUM + r" messages \(" + NUM + r" bytes sent\)")
TIMER = re.compile(r"granula timers \((\w+)\), rank (\d+)/(\d+):.*?; (\d+) ghosts, sends to (\d+) ranks, (\d+) bytes sent")


def find_exe(name, env):
    for p in (os.environ.get(env), os.path.join(ROOT, "build", name), os.path.join(ROOT, "build", "bench", name)):
        if p and os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    raise SystemExit("%s not found: build it (cmake --build BUILD --target %s) or set %s" % (name, name, env))


def mpirun_prefix(mpirun, ranks, extra=""):
    """The launcher: MPIRUN words, --allow-run-as-root only as root, -np P, then EXTRA words."""
    cmd = shlex.split(mpirun)
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd + ["-np", str(ranks)] + shlex.split(extra)


def _toml_value(v):
    if re.fullmatch(r"[-+]?[0-9.]+([eE][-+]?[0-9]+)?|true|false|\[.*\]", v):
        return v
    return '"%s"' % v.strip('"')


def variant(case, sets, tmpdir):
    """A copy of CASE with KEY = VALUE set in [simulation] (replaced or added), in tmpdir.
    sets: list of 'key=value' ('[output] every=0' targets another table)."""
    if not sets:
        return case
    lines = open(case).read().split("\n")
    for kv in sets:
        table = "simulation"
        m = re.match(r"\s*\[(\w+)\]\s*(.*)", kv)
        if m:
            table, kv = m.group(1), m.group(2)
        key, val = [s.strip() for s in kv.split("=", 1)]
        val = _toml_value(val)
        start = next((i for i, l in enumerate(lines) if l.strip() == "[%s]" % table), None)
        if start is None:
            lines += ["", "[%s]" % table, "%s = %s" % (key, val)]
            continue
        end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")), len(lines))
        hit = next((i for i in range(start + 1, end) if re.match(r"\s*%s\s*=" % re.escape(key), lines[i])), None)
        if hit is None:
            lines.insert(start + 1, "%s = %s" % (key, val))
        else:
            lines[hit] = "%s = %s" % (key, val)
    path = os.path.join(tmpdir, "%x-%s" % (abs(hash(tuple(sets))), os.path.basename(case)))
    with open(path, "w") as f:
        f.write("\n".join(lines))
    return path


def run_case(exe, case, ranks, steps, mpirun="mpirun", extra="", timers=False, timeout=3600):
    """One `granula run` under mpirun. Returns a dict of the summary's figures."""
    out = tempfile.mkdtemp(prefix="granula-mpibench-")
    env = dict(os.environ)
    if timers:
        env["GRANULA_TIMERS"] = "1"
    cmd = mpirun_prefix(mpirun, ranks, extra) + [exe, "run", case, "--steps", str(steps), "--out", out,
                                                  "--overwrite", "--no-progress"]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    text = p.stdout + p.stderr
    m = DONE.search(text)
    if p.returncode != 0 or not m:
        raise RuntimeError("granula failed (rc %d): %s\n%s" % (p.returncode, " ".join(cmd), text[-3000:]))
    steps_done = int(m.group(1))
    r = {"ranks": ranks, "steps": steps_done, "s_per_step": 1.0 / float(m.group(2)), "halo_share": 0.0,
         "imbalance": 1.0, "max_imbalance": 1.0, "ghosts_mean": 0.0, "ghosts_max": 0.0, "halo_bytes": 0.0,
         "rebalances": 0, "describe": "serial", "text": text, "cmd": " ".join(cmd)}
    d = DOMAIN.search(text)
    if d:
        r.update(describe=d.group(1), s_per_step=float(d.group(2)), halo_share=float(d.group(3)) / 100,
                 imbalance=float(d.group(4)), max_imbalance=float(d.group(5)), rebalances=int(d.group(6)),
                 ghosts_mean=float(d.group(7)), ghosts_max=float(d.group(8)), halo_bytes=float(d.group(9)))
    c = COMM.search(text)
    r.update(reductions=float(c.group(1)) if c else float("nan"), messages=float(c.group(4)) if c else float("nan"))
    r["timers"] = [dict(kind=t.group(1), rank=int(t.group(2)), ghosts=int(t.group(4)), partners=int(t.group(5)),
                        bytes=int(t.group(6))) for t in TIMER.finditer(text)]
    return r


def median(xs):
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def load():
    try:
        return open("/proc/loadavg").read().split()[:3]
    except OSError:
        return ["?"] * 3


def print_table(header, rows):
    cells = [header] + [[fmt(v) for v in r] for r in rows]
    w = [max(len(c[i]) for c in cells) for i in range(len(header))]
    for k, c in enumerate(cells):
        print("  ".join(s.rjust(w[i]) for i, s in enumerate(c)))
        if k == 0:
            print("  ".join("-" * x for x in w))


def fmt(v):
    if isinstance(v, float):
        return "%.4g" % v
    return str(v)


def write_csv(name, header, rows):
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, name)
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(fmt(v) for v in r) + "\n")
    return path
