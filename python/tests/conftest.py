"""Shared fixtures: the granula executable, a short real run, and a writer of synthetic
granula.h5 files in the layout of src/io/h5_writer.cpp (frames as /frames/NNNNNN groups with
attributes time, step, count; per-grain datasets; globals; sub-groups with a count)."""
import os
import sys

import h5py
import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.dirname(HERE))

import granula  # noqa: E402


@pytest.fixture(scope="session")
def exe():
    """The executable (ctest passes GRANULA_EXE; by hand: the repository's build/granula)."""
    try:
        return granula.find_exe()
    except FileNotFoundError as e:
        if os.environ.get("GRANULA_EXE"):
            raise
        pytest.skip(str(e))


@pytest.fixture(scope="session")
def tray_run(exe, tmp_path_factory):
    """cases/seed_tray.toml for 200 steps (two frames: step 0 and step 200)."""
    out = tmp_path_factory.mktemp("seed_tray")
    return granula.run(os.path.join(ROOT, "cases", "seed_tray.toml"), out=out, steps=200, exe=exe)


def write_h5(path, dimension, frames, case_text=None, layout=True):
    """Writes a granula.h5 of the given frames. Each frame: dict(time, step, grain={name:
    array}, globals={name: array}, groups={name: {name: array}}). The per-grain arrays are
    written in the order given (a reader must sort them by id)."""
    with h5py.File(path, "w") as f:
        f.attrs["dimension"] = np.int32(dimension)
        f.attrs["granula_version"] = np.bytes_("test")
        if case_text is not None:
            f.create_dataset("case", data=np.bytes_(case_text))
        fr = f.create_group("frames")
        for k, d in enumerate(frames):
            g = fr.create_group("%06d" % k)
            grain = d.get("grain", {})
            n = len(grain["id"]) if "id" in grain else 0
            g.attrs["time"] = np.float64(d["time"])
            g.attrs["step"] = np.int64(d["step"])
            g.attrs["count"] = np.uint64(n)
            sig = ""
            for name, a in grain.items():
                a = np.asarray(a)
                g.create_dataset(name, data=a)
                if a.dtype.kind in "iu":
                    sig += "i:%s;" % name
                else:
                    sig += "d:%s:%d;" % (name, 1 if a.ndim == 1 else a.shape[1])
            for name, a in d.get("globals", {}).items():
                g.create_dataset(name, data=np.asarray(a, dtype=np.float64))
                sig += "g:%s:%d;" % (name, np.asarray(a).size)
            for gname, datasets in d.get("groups", {}).items():
                sub = g.create_group(gname)
                m = len(next(iter(datasets.values()))) if datasets else 0
                sub.attrs["count"] = np.uint64(m)
                sig += "G:%s;" % gname
                for name, a in datasets.items():
                    sub.create_dataset(name, data=np.asarray(a))
            if layout:
                g.attrs["layout"] = np.bytes_(sig)
    return path


@pytest.fixture
def h5_writer():
    return write_h5
