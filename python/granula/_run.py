"""granula.run: write a case, run the executable, open its output."""
import fcntl
import os
import shutil
import subprocess
import tempfile

from ._result import H5_NAME, open as open_result

_HERE = os.path.dirname(os.path.abspath(__file__))
# python/granula/ -> the repository's build/granula
_REPO_EXE = os.path.normpath(os.path.join(_HERE, "..", "..", "build", "granula"))


class RunError(RuntimeError):
    """granula exited non-zero: `returncode`, `command`, `stdout`, `stderr`."""

    def __init__(self, returncode, command, stdout, stderr):
        self.returncode = returncode
        self.command = command
        self.stdout = stdout
        self.stderr = stderr
        tail = (stderr or "").strip() or (stdout or "").strip()[-4000:]
        super().__init__("granula exited %d: %s\n%s" % (returncode, " ".join(command), tail))


class DirectoryInUse(RuntimeError):
    """Another run holds the output directory's lock (DIR/.granula.lock)."""


LOCK_NAME = ".granula.lock"


def _lock_holder(out):
    """The holder of OUT/.granula.lock ("process N") when another process holds it, else None
    (granula's DirLock::held_elsewhere: the probe takes and drops the flock)."""
    try:
        fd = os.open(os.path.join(out, LOCK_NAME), os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.pread(fd, 32, 0).decode(errors="replace").strip()
            return "process %s" % pid if pid else "another process"
        return None
    finally:
        os.close(fd)


def find_exe(exe=None):
    """The granula executable: exe, else $GRANULA_EXE, else the repository's build/granula,
    else `granula` on PATH. Raises FileNotFoundError naming where it looked."""
    tried = []
    for cand, where in (
        (exe, "exe="),
        (os.environ.get("GRANULA_EXE"), "GRANULA_EXE"),
        (_REPO_EXE, "the repository"),
        (shutil.which("granula"), "PATH"),
    ):
        if not cand:
            continue
        tried.append("%s (%s)" % (cand, where))
        if os.path.isfile(cand) and os.access(cand, os.X_OK):
            return os.path.abspath(cand)
        if where in ("exe=", "GRANULA_EXE"):
            raise FileNotFoundError("no granula executable at %s (given by %s)" % (cand, where))
    raise FileNotFoundError(
        "no granula executable: build it (cmake --build build --target granula) or pass exe= "
        "or set GRANULA_EXE; looked at %s" % (", ".join(tried) or _REPO_EXE)
    )


def dumps(case):
    """A case dict as TOML text (tomli_w, Debian's python3-tomli-w)."""
    try:
        import tomli_w
    except ImportError:
        raise ImportError(
            "granula.run with a case dict needs tomli_w (Debian: apt-get install python3-tomli-w)"
        ) from None
    return tomli_w.dumps(_plain(case))


def _plain(v, key="case"):
    """numpy arrays and scalars in a case dict as the lists and numbers TOML takes (positions
    made with numpy); any other value tomli_w cannot write is a TypeError naming its key."""
    if isinstance(v, dict):
        return {k: _plain(x, "%s.%s" % (key, k)) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x, "%s[%d]" % (key, i)) for i, x in enumerate(v)]
    if hasattr(v, "tolist") and type(v).__module__ == "numpy":
        return _plain(v.tolist(), key)
    if v is None or not isinstance(v, (str, bool, int, float)):
        raise TypeError("granula.run: the case's key '%s' holds %r (%s), which a case file cannot hold"
                        % (key, v, type(v).__name__))
    return v


def mpirun_prefix(ranks, mpirun=None):
    """The mpirun words for `ranks` ranks: --oversubscribe (more ranks than cores is allowed)
    and, as root, --allow-run-as-root."""
    mpirun = (
        mpirun
        or os.environ.get("GRANULA_MPIRUN")
        or shutil.which("mpirun")
        or shutil.which("mpiexec")
    )
    if not mpirun:
        raise FileNotFoundError("ranks > 1 needs mpirun (Debian: apt-get install openmpi-bin)")
    cmd = [mpirun, "-np", str(int(ranks)), "--oversubscribe"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd


def run(
    case,
    out=None,
    ranks=1,
    exe=None,
    until=None,
    steps=None,
    overwrite=True,
    args=(),
    timeout=None,
    mpirun=None,
):
    """Runs granula on a case and returns its opened output (granula.open(out)).

    case       a dict (written as OUT/case.toml) or the path of a case file (run where it is,
               so its relative grain files resolve as on the command line)
    out        the output directory (default: a new temporary directory)
    ranks      MPI ranks (> 1: through mpirun --oversubscribe, --allow-run-as-root as root)
    exe        the executable (default: $GRANULA_EXE, the repository's build/granula, PATH)
    until      --until SECONDS; steps: --steps N
    overwrite  --overwrite (remove an earlier run's outputs in OUT); when False and OUT holds
               files, FileExistsError before anything is written
    A directory another run holds raises DirectoryInUse before anything is written.
    args       further command-line words for `granula run`
    Raises RunError with the program's stderr when it exits non-zero. The result's `log`
    holds the program's standard output.
    """
    exe = find_exe(exe)
    if out is None:
        out = tempfile.mkdtemp(prefix="granula-run-")
    out = os.fspath(out)
    # Refuse what granula would refuse before OUT/case.toml is written over.
    holder = _lock_holder(out)
    if holder:
        raise DirectoryInUse(
            "output directory %s is in use by %s (it holds %s); wait for that run to end"
            % (out, holder, os.path.join(out, LOCK_NAME))
        )
    if not overwrite and os.path.isdir(out) and any(e != LOCK_NAME for e in os.listdir(out)):
        raise FileExistsError(
            "%s holds files (an earlier run?); pass overwrite=True to replace its outputs" % out
        )
    if isinstance(case, dict):
        text = dumps(case)
        os.makedirs(out, exist_ok=True)
        path = os.path.join(out, "case.toml")
        with open(path, "w") as f:
            f.write(text)
    else:
        path = os.fspath(case)
        if not os.path.isfile(path):
            raise FileNotFoundError("no case file %s" % path)
    cmd = [exe, "run", path, "--out", out, "--no-progress"]
    if overwrite:
        cmd.append("--overwrite")
    if until is not None:
        cmd += ["--until", repr(float(until))]
    if steps is not None:
        cmd += ["--steps", str(int(steps))]
    cmd += [str(a) for a in args]
    if ranks is not None and int(ranks) > 1:
        cmd = mpirun_prefix(ranks, mpirun) + cmd
    env = dict(os.environ)
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
        env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if p.returncode != 0:
        raise RunError(p.returncode, cmd, p.stdout, p.stderr)
    res = open_result(out)
    res.log = p.stdout
    res.command = cmd
    return res
