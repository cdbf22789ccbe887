"""The module on a real run's measurements ([output] fields, contacts, energy, stress_region:
series.csv, walls.csv, the frames' per-grain fields and contacts): what the program computed
its own way (per-grain force, count and stress; the series' coordination and region stress;
the walls' loads) against what the module rebuilds from the contacts table, which exercises
the readers' sorting of grains by id and of contacts by (i, j).

A build older than these outputs refuses the [output] keys that ask for them (an unknown
key): the tests skip then, saying so."""
import math
import os

import numpy as np
import pytest

import granula
from test_run import small_bed

REGION = [[0.02, 0.0], [0.08, 0.03]]


@pytest.fixture(scope="module")
def measured(exe, tmp_path_factory):
    case = small_bed(8)
    case["simulation"]["duration"] = 0.05
    case["output"] = {
        "every": 0.01,
        "fields": ["force", "torque", "contact_count", "stress"],
        "contacts": True,
        "energy": True,
        "series_every": 0.005,
        "stress_region": REGION,
    }
    out = tmp_path_factory.mktemp("measured")
    try:
        return granula.run(case, out=out, exe=exe)
    except granula.RunError as e:
        if e.returncode == 2 and "key 'output." in e.stderr and "unknown key" in e.stderr:
            pytest.skip("%s writes no measurements: %s" % (exe, e.stderr.strip()))
        raise


def test_the_resolved_output_keys(measured, tray_run):
    # /case's resolved_output: the keys the case gave, and the defaults it did not.
    o = measured.output
    assert o["fields"] == ["force", "torque", "contact_count", "stress"]
    assert o["contacts"] == 1 and o["energy"] is True and o["series_every"] == 0.005
    assert o["stress_region"] == REGION
    assert o["floor_cells"] == 40 and o["meshes"] is True and o["flush"] == "checkpoint"
    d = tray_run.output  # (cases/seed_tray.toml: no fields, every frame a series row)
    assert d["fields"] == [] and d["contacts"] == 0 and d["series_every"] == d["every"]


def test_files_and_datasets(measured):
    r = measured
    f = r.frames[-1]
    assert {"force", "torque", "contact_count", "stress"} <= set(f.fields)
    assert f.force.shape == (64, 2) and f.torque.shape == (64,) and f.stress.shape == (64, 4)
    assert f.contacts is not None and len(f.contacts) > 0
    assert r.series is not None and r.walls is not None
    assert r.walls.names == ["wall[0]-x", "wall[0]+x", "wall[0]-y"]  # the open box's faces
    # The series has a row at every frame's step.
    for fr in r.frames:
        assert fr.step in r.series["step"]


def test_contacts_rebuild_the_grain_fields(measured):
    """force = the sum of the contact forces on the grain (a row's force acts on i, its
    opposite on j); contact_count = its contacts, walls included; stress = the sum of
    (point - x) (x) force over the grain's volume (pi r^2 2r: a disk of disk_thickness 0 is
    as thick as it is wide)."""
    f = measured.frames[-1]
    c = f.contacts
    k = {g: n for n, g in enumerate(f.id)}
    force = np.zeros_like(f.force)
    virial = np.zeros((f.count, 2, 2))
    for i, j, p, fn, ft in zip(c.i, c.j, c.point, c.force_normal, c.force_tangential):
        for g, sign in ((i, 1.0), (j, -1.0)):
            if g < 0:
                continue
            fc = sign * (fn + ft)
            force[k[g]] += fc
            virial[k[g]] += np.outer(p - f.position[k[g]], fc)
    scale = np.abs(f.force).max()
    np.testing.assert_allclose(f.force, force, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(f.contact_count, granula.contact_numbers(f, walls=True))
    vol = math.pi * f.radius**2 * 2 * f.radius
    stress = (virial / vol[:, None, None]).reshape(-1, 4)
    np.testing.assert_allclose(f.stress, stress, rtol=0, atol=1e-12 * np.abs(f.stress).max())


def test_series_against_the_frames(measured):
    """At each frame: the series' contacts, wall contacts and coordination (2 C / N of the
    grain pairs) are those of the contacts table, its region stress the grains' virials with
    centres in the region over its area."""
    r = measured
    s = r.series
    lo, hi = np.array(REGION[0]), np.array(REGION[1])
    for f in r.frames[1:]:
        row = int(np.nonzero(s["step"] == f.step)[0][0])
        c = f.contacts
        assert s["contacts"][row] == len(c)
        assert s["wall_contacts"][row] == np.sum(c.is_wall)
        assert s["coordination"][row] == pytest.approx(granula.coordination_number(f), rel=1e-15)
        assert s["grains"][row] == f.count
        inside = np.all((f.position >= lo) & (f.position < hi), axis=1)
        assert s["region_grains"][row] == np.sum(inside)
        vol = 2 * math.pi * f.radius[inside] ** 3
        bulk = np.sum(f.stress[inside] * vol[:, None], axis=0) / np.prod(hi - lo)
        got = [s["stress_" + a + b][row] for a in "xy" for b in "xy"]
        np.testing.assert_allclose(got, bulk, rtol=0, atol=1e-12 * np.abs(bulk).max())


def test_walls_against_the_grains(measured):
    """Newton's third law at each frame: the loads on the walls (wall_force) balance the wall
    contacts' forces on the grains; walls.csv has a row per wall at each frame after the
    first."""
    r = measured
    for f in r.frames[1:]:
        c = f.contacts
        on_grains = np.zeros((3, 2))
        for w, fn, ft in zip(
            c.wall[c.is_wall], c.force_normal[c.is_wall], c.force_tangential[c.is_wall]
        ):
            on_grains[w] += fn + ft
        wf = f.wall_force
        assert wf.shape == (3, 2) and f.wall_torque.shape == (3,)
        np.testing.assert_allclose(wf, -on_grains, rtol=0, atol=1e-12 * np.abs(wf).max())
        np.testing.assert_allclose(
            f.force.sum(axis=0),
            -wf.sum(axis=0),
            rtol=0,
            atol=1e-12 * np.abs(f.force).max() * f.count,
        )
    for w in r.walls:
        np.testing.assert_array_equal(w["step"], r.steps[1:])
        np.testing.assert_allclose(w.time, r.times[1:], rtol=1e-12)
        assert w.force.shape == (len(r.frames) - 1, 2) and w.torque.shape == (len(r.frames) - 1, 1)


def test_a_mesh_walls_pressure_map(exe, tmp_path):
    # 8 balls resting in a mesh bin (the 12-triangle cube of cases/meshes): each frame's
    # mesh_K group (triangles, pressure) and mesh_K_vertices (position); pressure x area summed
    # over the triangles is the frame's wall_force on the mesh (its y component, negated).
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    case = {
        "simulation": {"dimension": 3, "dt": 1e-5, "duration": 0.02},
        "material": [{"density": 1000.0, "stiffness": 1e4, "damping_ratio": 0.3}],
        "wall": [{"type": "mesh", "name": "bin", "file": os.path.join(root, "cases", "meshes", "unit_cube.stl"),
                  "scale": 0.1}],
        "particles": [{"generator": "lattice", "count": 8, "radius": 0.01,
                       "region": {"min": [0.0, 0.0, 0.0], "max": [0.1, 0.04, 0.1]}}],
        "output": {"every": 0.01},
    }
    r = granula.run(case, out=tmp_path / "mesh", exe=exe)
    assert os.path.isfile(tmp_path / "mesh" / "meshes.xdmf")
    f = r.frames[-1]
    tri, p = f.group("mesh_0")["triangles"], f.group("mesh_0")["pressure"]
    x = f.group("mesh_0_vertices")["position"]
    assert tri.shape == (12, 3) and x.shape == (8, 3) and p.shape == (12,)
    area = 0.5 * np.linalg.norm(np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]]), axis=1)
    load = float((p * area).sum())
    weight = 8 * 1000.0 * 4.0 / 3.0 * math.pi * 0.01**3 * 9.81
    assert load == pytest.approx(-f["wall_force"][0][1], rel=1e-12)
    assert load == pytest.approx(weight, rel=0.05)  # (at rest on the bottom, 0.02 s after the start)
