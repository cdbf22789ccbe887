"""granula.run: a case dict written as TOML and run; 2 ranks give the 1-rank arrays; errors
carry the program's message."""
import os

import numpy as np
import pytest

import granula
from conftest import ROOT


def small_bed(n_side=6):
    """A 2D bed of n_side^2 disks on a jittered lattice settling in a box."""
    return {
        "simulation": {"dimension": 2, "dt": 2e-5, "duration": 0.02, "seed": 7},
        "contact": {"normal": "linear", "friction": "regularized"},
        "material": [
            {
                "name": "m",
                "density": 1200.0,
                "stiffness": 1e4,
                "friction": 0.5,
                "damping_ratio": 0.3,
            }
        ],
        "wall": [{"type": "box", "min": [0.0, 0.0], "max": [0.1, 0.2], "open": ["+y"]}],
        "particles": [
            {
                "generator": "lattice",
                "count": n_side * n_side,
                "radius": 0.004,
                "jitter": 0.4,
                "region": {"min": [0.001, 0.001], "max": [0.099, 0.12]},
            }
        ],
        "output": {"every": 0.005},
    }


def test_case_dict_round_trip(exe, tmp_path):
    case = small_bed()
    r = granula.run(case, out=tmp_path, exe=exe)
    assert (tmp_path / "case.toml").exists()
    assert r.case == case  # the dict, written as TOML, read back from /case
    assert len(r.frames) == 5 and r.frames[-1].count == 36
    np.testing.assert_allclose(r.times, [0.0, 0.005, 0.01, 0.015, 0.02], rtol=1e-12)
    assert "done:" in r.log


def test_until_and_steps(exe, tmp_path):
    r = granula.run(small_bed(), out=tmp_path / "a", exe=exe, until=0.01)
    assert r.steps[-1] == 500
    r = granula.run(small_bed(), out=tmp_path / "b", exe=exe, steps=120)
    assert r.steps[-1] == 120


def test_two_ranks_equal_one(exe, tmp_path):
    """The program is rank-invariant: every per-grain array of every frame, sorted by id, is
    the same bits at 1 and 2 ranks (the file's order differs)."""
    path = os.path.join(ROOT, "cases", "seed_tray.toml")
    one = granula.run(path, out=tmp_path / "np1", exe=exe, steps=300)
    two = granula.run(path, out=tmp_path / "np2", exe=exe, steps=300, ranks=2)
    assert len(one.frames) == len(two.frames) == 2
    assert set(two.frames[-1].rank.tolist()) == {0, 1}
    for a, b in zip(one.frames, two.frames):
        assert a.time == b.time and a.step == b.step
        for key in ("id", "radius", "position", "velocity", "angular_velocity"):
            np.testing.assert_array_equal(a[key], b[key])
        np.testing.assert_array_equal(a.wall_offset, b.wall_offset)
    # Builds that write series.csv and walls.csv: the same numbers at 2 ranks.
    assert (one.series is None) == (two.series is None) and (one.walls is None) == (
        two.walls is None
    )
    if one.series is not None:
        assert one.series.columns == two.series.columns
        for k in one.series.columns:
            np.testing.assert_array_equal(one.series[k], two.series[k])
    if one.walls is not None:
        assert one.walls.names == two.walls.names
        for wa, wb in zip(one.walls, two.walls):
            np.testing.assert_array_equal(wa.force, wb.force)
            np.testing.assert_array_equal(wa.torque, wb.torque)


def test_failed_run_raises_with_stderr(exe, tmp_path):
    case = small_bed()
    case["material"][0]["stifness"] = 1.0  # misspelt key
    with pytest.raises(granula.RunError) as e:
        granula.run(case, out=tmp_path, exe=exe)
    assert e.value.returncode == 2
    assert "stifness" in e.value.stderr and "case.toml" in e.value.stderr
    assert "stifness" in str(e.value)


def test_no_overwrite_keeps_the_earlier_run(exe, tmp_path):
    first = granula.run(small_bed(), out=tmp_path, exe=exe, steps=10)
    before = (tmp_path / "case.toml").read_text()
    case = small_bed()
    case["simulation"]["seed"] = 8
    with pytest.raises(FileExistsError, match="overwrite=True"):
        granula.run(case, out=tmp_path, exe=exe, overwrite=False)
    assert (tmp_path / "case.toml").read_text() == before
    assert granula.open(tmp_path).frames[-1].step == first.frames[-1].step == 10


def test_find_exe_errors(tmp_path, monkeypatch):
    with pytest.raises(FileNotFoundError, match="exe="):
        granula.find_exe(str(tmp_path / "nowhere"))
    monkeypatch.setenv("GRANULA_EXE", str(tmp_path / "nothing"))
    with pytest.raises(FileNotFoundError, match="GRANULA_EXE"):
        granula.find_exe()


def test_a_directory_in_use_is_refused_before_anything_is_written(exe, tmp_path):
    """A lock held on OUT/.granula.lock (as a running granula holds it, its pid inside):
    granula itself refuses the directory (exit 2, naming the pid), and granula.run refuses it
    before it writes OUT/case.toml."""
    import fcntl
    import subprocess

    (tmp_path / "case.toml").write_text("# the other run's case\n")
    fd = os.open(tmp_path / ".granula.lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"%d\n" % os.getpid())
        p = subprocess.run(
            [
                exe,
                "run",
                os.path.join(ROOT, "cases", "seed_tray.toml"),
                "--out",
                str(tmp_path),
                "--overwrite",
                "--steps",
                "1",
            ],
            capture_output=True,
            text=True,
        )
        assert p.returncode == 2 and "in use by process %d" % os.getpid() in p.stderr
        with pytest.raises(granula.DirectoryInUse, match="in use by process %d" % os.getpid()):
            granula.run(small_bed(), out=tmp_path, exe=exe)
        assert (tmp_path / "case.toml").read_text() == "# the other run's case\n"
    finally:
        os.close(fd)
    r = granula.run(small_bed(), out=tmp_path, exe=exe, steps=5)  # free again
    assert r.frames[-1].step == 5


def test_periodic_run_unwraps_to_the_straight_line(exe, tmp_path):
    """A real periodic run ([simulation] periodic, x and y of a 0.1 m box), no gravity: 9 disks
    in lanes 11 mm apart, each at its own speed along x and all at 1 m/s along y (so they never
    meet). The frames hold wrapped positions (inside the box) and image counters; unwrapped,
    every path is x0 + v t (to the grid's rounding), over several periods, at 1 and 2 ranks
    alike."""
    vx = [3.0, -2.5, 1.0, 0.3, -1.7, 2.9, -3.3, 0.0, 1.5]
    v = [[u, 1.0] for u in vx]
    x0 = [[0.05, 0.006 + 0.011 * k] for k in range(9)]
    case = {
        "simulation": {"dimension": 2, "dt": 1e-5, "duration": 0.2, "gravity": [0.0, 0.0],
                       "domain_min": [0.0, 0.0], "domain_max": [0.1, 0.1], "periodic": ["x", "y"]},
        "material": [{"name": "m", "density": 1200.0, "stiffness": 1e4}],
        "particles": [{"generator": "list", "positions": x0, "radii": [0.002] * 9, "velocities": v}],
        "output": {"every": 0.05},
    }
    for ranks in (1, 2):
        r = granula.run(case, out=tmp_path / ("np%d" % ranks), exe=exe, ranks=ranks)
        last = r.frames[-1]
        assert last.time == pytest.approx(0.2)
        pos = np.asarray(last.position)
        assert np.all(pos >= 0.0) and np.all(pos < 0.1)  # the frames hold them wrapped
        assert np.all(np.asarray(last.image)[:, 1] == 2)  # 0.2 m along y: two periods
        ids, d = granula.analysis.displacement(r.frames[0], last)
        # (each of the 2e4 steps' moves rounded to the grid, q = 2^-53 m here: at most 1.1e-12 m)
        np.testing.assert_allclose(d, np.asarray(v)[ids] * last.time, rtol=0, atol=1.2e-12)


def test_a_case_dict_with_numpy_values_runs_and_a_bad_value_names_its_key(tmp_path):
    """numpy arrays and scalars (positions made with numpy) are written as TOML lists and
    numbers; a value no case file can hold is a TypeError naming its key."""
    from granula._run import dumps

    case = small_bed(3)
    case["particles"] = [
        {
            "generator": "list",
            "material": "m",
            "positions": np.array([[0.03, 0.02], [0.07, 0.02]]),
            "radius": np.float64(0.004),
        }
    ]
    case["simulation"]["seed"] = np.int64(7)
    text = dumps(case)
    assert "positions = [" in text and "0.03" in text and "radius = 0.004" in text
    r = granula.run(case, out=str(tmp_path / "np"), steps=20)
    assert r.frames[-1].position.shape == (2, 2)
    case["particles"][0]["radius"] = object()
    with pytest.raises(TypeError, match=r"case\.particles\[0\]\.radius"):
        dumps(case)
