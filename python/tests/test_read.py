"""granula.open on real runs of the executable: what the module reads equals what h5py reads
from the file directly (sorted by id), the case equals the case file, the counters equal the
free-fall times of grains dropped through a hole."""
import math
import os
import subprocess
import tomllib

import h5py
import numpy as np
import pytest

import granula
from conftest import ROOT


def test_frames_equal_the_file_sorted_by_id(tray_run):
    r = tray_run
    assert r.dimension == 2
    assert len(r.frames) == 2
    with h5py.File(r.h5_path, "r") as f:
        names = sorted(f["frames"].keys())
        assert [fr.name for fr in r.frames] == names
        for fr, name in zip(r.frames, names):
            g = f["frames"][name]
            ids = g["id"][()]
            order = np.argsort(ids)
            assert fr.count == len(ids) == 2500
            assert np.all(np.diff(fr.id) > 0)  # sorted, unique
            assert fr.time == g.attrs["time"] and fr.step == g.attrs["step"]
            for key in ("id", "rank", "radius", "position", "velocity", "angular_velocity"):
                assert key in fr.fields
                np.testing.assert_array_equal(fr[key], g[key][()][order])
            # Globals are not per grain and keep the file's order: one row per wall.
            np.testing.assert_array_equal(fr.wall_offset.reshape(-1), g["wall_offset"][()])
            assert fr.wall_offset.shape[1] == 2
    # The file's order is not the id order (else sorting would be untested).
    with h5py.File(r.h5_path, "r") as f:
        assert np.any(np.diff(f["frames/000001/id"][()]) < 0)


def test_times_steps_and_case(tray_run):
    r = tray_run
    with open(os.path.join(ROOT, "cases", "seed_tray.toml"), "rb") as f:
        case = tomllib.load(f)
    assert r.case == case
    dt = case["simulation"]["dt"]
    np.testing.assert_array_equal(r.steps, [0, 200])
    np.testing.assert_allclose(r.times, r.steps * dt, rtol=1e-12, atol=0)
    assert r.frame_at(0.0039).step == 200
    # A slice of the frames is a sequence of frames for the helpers (pooled like a list).
    a = granula.velocity_profile(r.frames[:], axis=1, bins=5, range=(0.0, 0.8))
    b = granula.velocity_profile(list(r.frames), axis=1, bins=5, range=(0.0, 0.8))
    np.testing.assert_array_equal(a.mean, b.mean)
    assert a.count.sum() == 2 * 2500
    assert r.checkpoint is None


def test_missing_optional_outputs(tray_run, tmp_path, h5_writer):
    f = tray_run.frames[0]  # seed_tray asks for no grain fields and no contacts
    assert f.get("force") is None and f.contacts is None and f.bodies is None
    with pytest.raises(KeyError, match="no dataset 'force'.*position"):
        f["force"]
    with pytest.raises(AttributeError, match="force"):
        f.force
    with pytest.raises(ValueError, match="no contacts group"):
        granula.coordination_number(f)
    # A directory without series.csv, walls.csv, counters.
    h5_writer(
        tmp_path / "granula.h5", 2, [{"time": 0.0, "step": 0, "grain": {"id": np.arange(3)}}]
    )
    r = granula.open(tmp_path)
    assert r.series is None and r.walls is None and r.counters is None and r.checkpoint is None
    with pytest.raises(FileNotFoundError, match="series.csv"):
        r.require("series")
    with pytest.raises(FileNotFoundError, match="walls.csv"):
        r.require("walls")


def test_open_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="granula.h5"):
        granula.open(tmp_path)
    bad = tmp_path / "granula.h5"
    bad.write_text("not hdf5")
    with pytest.raises(OSError, match="cannot open as HDF5"):
        granula.open(tmp_path)


def test_open_refuses_a_file_whose_flush_a_kill_cut_short(exe, tmp_path, monkeypatch):
    # A real kill inside a flush (the test hook of src/io/undo_journal.cpp), then the roll-back.
    case = drop_case([0.05, 0.08], every=0.001, duration=0.02)
    case["checkpoint"] = {"every": 0.005}
    monkeypatch.setenv("GRANULA_TEST_KILL_IN_FLUSH", "2:1")
    with pytest.raises(granula.RunError):
        granula.run(case, out=tmp_path / "k", exe=exe)
    monkeypatch.delenv("GRANULA_TEST_KILL_IN_FLUSH")
    with pytest.raises(OSError, match="killed during a flush.*granula recover"):
        granula.open(tmp_path / "k")
    subprocess.run([exe, "recover", str(tmp_path / "k")], check=True, capture_output=True)
    f = granula.open(tmp_path / "k")
    assert [fr.step for fr in f.frames][-1] == 500  # (the frames up to the checkpoint at 0.005 s)


def drop_case(heights, x_hole=0.05, x_rest=0.15, every=0.01, duration=0.1):
    """Grains dropped from rest at the given heights above a tray's floor with one hole
    (x_hole), and one grain resting beside it (x_rest): no contacts on the way down."""
    r = 0.004
    pos = [[x_hole, h] for h in heights] + [[x_rest, r]]
    return {
        "simulation": {
            "dimension": 2,
            "dt": 1e-5,
            "duration": duration,
            "integrator": "verlet",
            "gravity": [0.0, -9.81],
        },
        "material": [{"name": "m", "density": 1000.0, "stiffness": 1e4, "damping_ratio": 0.3}],
        "tray": {
            "origin": [0.0, 0.0],
            "length": 0.2,
            "height": 0.2,
            "hole": [{"x": x_hole, "width": 0.03}],
        },
        "particles": [{"generator": "list", "positions": pos, "radius": r}],
        "output": {"every": every},
    }


def test_counters_count_free_fall(exe, tmp_path):
    heights = [0.01, 0.03, 0.02]
    r = granula.run(drop_case(heights), out=tmp_path, exe=exe)
    c = r.counters
    assert c is not None and c.holes == 1 and c.names == ["hole_1"]
    # A grain's centre reaches the floor at t = sqrt(2 h / g).
    t_cross = np.sqrt(2 * np.asarray(heights) / 9.81)
    expect = np.array([np.sum(t_cross <= t) for t in c.time])
    assert expect[-1] == 3 and expect[0] == 0  # the test spans the three crossings
    np.testing.assert_array_equal(c.counts[:, 0], expect)
    np.testing.assert_array_equal(c.total, expect)
    # counters.csv (written at every frame) and /counters (at the end) agree; so do the frames.
    csv = granula.read_table(os.path.join(tmp_path, "counters.csv"))
    np.testing.assert_allclose(csv["time"], c.time, rtol=1e-8)
    np.testing.assert_array_equal(csv["hole_1"], c["hole_1"])
    np.testing.assert_allclose(r.times, c.time, rtol=0, atol=0)
    for fr, n in zip(r.frames, c.counts[:, 0]):
        assert fr.hole_counts.tolist() == [n]
    assert not any(math.isnan(t) for t in r.times)


def test_clump_bodies_of_a_real_run(exe, tmp_path):
    """cases/bed3d_clumps.toml (3D): the bodies group sorted by body id equals h5py's rows in
    that order; every member's `clump` names a body, every body has members."""
    r = granula.run(
        os.path.join(ROOT, "cases", "bed3d_clumps.toml"), out=tmp_path, steps=2, exe=exe
    )
    assert r.dimension == 3
    f = r.frames[-1]
    b = f.bodies
    assert f.position.shape == (f.count, 3) and f.angular_velocity.shape == (f.count, 3)
    with h5py.File(r.h5_path, "r") as h:
        g = h["frames"][f.name]["bodies"]
        order = np.argsort(g["id"][()])
        assert len(b) == len(order) == g.attrs["count"]
        for key in ("id", "position", "orientation", "velocity", "angular_velocity"):
            np.testing.assert_array_equal(b[key], g[key][()][order])
    assert np.all(np.diff(b.id) > 0) and b.orientation.shape == (len(b), 4)
    members = f.clump[f.clump >= 0]
    assert set(members.tolist()) == set(b.id.tolist())
    assert np.all(np.isin(b.id, f.id))  # a body's id is its member 0's


def test_table_columns_keep_their_kind_whatever_the_values(tmp_path):
    """A real quantity that is 0 throughout a run (2D ke_rot without spin) stays float64; the
    counts are int64; a name stays str."""
    from granula._tables import read_table

    p = tmp_path / "series.csv"
    p.write_text("time,step,grains,ke_rot,contacts,name\n0,0,4,0,0,floor\n0.5,10,4,0,2,floor\n")
    t = read_table(str(p))
    assert t["ke_rot"].dtype == np.float64 and t["time"].dtype == np.float64
    assert t["step"].dtype == np.int64 and t["grains"].dtype == np.int64 and t["contacts"].dtype == np.int64
    assert t["name"].dtype.kind == "U"
    assert list(t["step"]) == [0, 10]


def test_a_damaged_frame_fails_its_checksum(tray_run, tmp_path):
    """A frame dataset whose bytes changed on disk (one bit) raises ValueError naming it, as the
    executable's reader does (its sum64 attribute); the undamaged ones still read."""
    import shutil

    damaged = tmp_path / "damaged"
    shutil.copytree(tray_run.dir, damaged)
    h5 = damaged / "granula.h5"
    with h5py.File(h5, "r") as f:
        name = sorted(f["frames"].keys())[-1]
        offset = f["frames"][name]["velocity"].id.get_offset()
    with open(h5, "r+b") as out:
        out.seek(offset + 8 * 101)
        byte = out.read(1)
        out.seek(offset + 8 * 101)
        out.write(bytes([byte[0] ^ 0x04]))
    r = granula.open(str(damaged))
    with pytest.raises(ValueError, match="velocity fails its checksum"):
        r.frames[-1].velocity
    assert np.array_equal(r.frames[-1].position, tray_run.frames[-1].position)
    assert np.array_equal(r.frames[0].velocity, tray_run.frames[0].velocity)
