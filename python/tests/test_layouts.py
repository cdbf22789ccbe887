"""The readers of the optional outputs, on small files written here in their layouts:
series.csv, walls.csv (2D and 3D), extra per-grain datasets (force, torque, contact_count,
stress), the contacts group, rigid bodies, periodic images."""
import numpy as np
import pytest

import granula


def shuffled(n, seed=1):
    return np.random.default_rng(seed).permutation(n).astype(np.int64)


def test_series_csv_by_header(tmp_path, h5_writer):
    h5_writer(tmp_path / "granula.h5", 2, [])
    cols = [
        "time",
        "step",
        "grains",
        "ke_trans",
        "ke_rot",
        "elastic",
        "wall_work",
        "dissipated",
        "contacts",
        "coordination",
        "max_overlap_shells",
        "some_new_column",
    ]
    rows = [
        [
            0.01 * k,
            100 * k,
            50,
            1.5 / (k + 1),
            0.1 * k,
            2e-3,
            -1e-4 * k,
            3e-4 * k,
            70 + k,
            2.8,
            0.25,
            1e300,
        ]
        for k in range(5)
    ]
    with open(tmp_path / "series.csv", "w") as f:
        f.write(",".join(cols) + "\n")
        for r in rows:
            f.write(",".join(repr(v) for v in r) + "\n")
    s = granula.open(tmp_path).series
    assert s.columns == cols and s.rows == 5
    for c, name in enumerate(cols):
        np.testing.assert_array_equal(s[name], [r[c] for r in rows])
    assert s["step"].dtype == np.int64 and s["time"].dtype == np.float64
    st = s.structured()
    assert st.dtype.names == tuple(cols)
    np.testing.assert_array_equal(st["ke_trans"], s["ke_trans"])
    late = s.select(s["time"] > 0.015)
    np.testing.assert_array_equal(late["step"], [200, 300, 400])


def test_series_csv_bad_row_names_the_line(tmp_path, h5_writer):
    h5_writer(tmp_path / "granula.h5", 2, [])
    (tmp_path / "series.csv").write_text("time,step\n0,0\n0.1,10,7\n")
    with pytest.raises(ValueError, match=r"series.csv:3: 3 fields, the header has 2"):
        granula.open(tmp_path).series


@pytest.mark.parametrize("dim", [2, 3])
def test_walls_csv_per_wall(tmp_path, h5_writer, dim):
    h5_writer(tmp_path / "granula.h5", dim, [])
    comps = ["fx", "fy", "tz"] if dim == 2 else ["fx", "fy", "fz", "tx", "ty", "tz"]
    names = ["floor", "left", "right"]
    lines = ["time,step,wall,name," + ",".join(comps)]
    expect = {w: [] for w in range(3)}
    for k in range(4):
        for w in (2, 0, 1):  # not sorted by wall
            vals = [float(10 * w + k + 0.5 * c) for c in range(len(comps))]
            expect[w].append(vals)
            lines.append(
                "%r,%d,%d,%s," % (0.01 * k, 10 * k, w, names[w]) + ",".join(repr(v) for v in vals)
            )
    (tmp_path / "walls.csv").write_text("\n".join(lines) + "\n")
    walls = granula.open(tmp_path).walls
    assert len(walls) == 3 and walls.names == names
    for w in range(3):
        s = walls[w]
        assert walls[names[w]] is s and s.index == w and s.name == names[w]
        np.testing.assert_array_equal(s.time, [0.0, 0.01, 0.02, 0.03])
        np.testing.assert_array_equal(s["step"], [0, 10, 20, 30])
        e = np.array(expect[w])
        np.testing.assert_array_equal(s.force, e[:, :dim])
        np.testing.assert_array_equal(s.torque, e[:, dim:])
        assert s.torque.shape == (4, 1 if dim == 2 else 3)
    with pytest.raises(KeyError, match="no wall named 'roof'"):
        walls["roof"]


def test_extra_grain_datasets_and_contacts_sorted(tmp_path, h5_writer):
    n, dim = 40, 3
    rng = np.random.default_rng(4)
    ids = shuffled(n)
    x = rng.random((n, dim))
    force = rng.normal(size=(n, dim))
    torque = rng.normal(size=(n, 3))
    cc = rng.integers(0, 6, n).astype(np.int64)
    stress = rng.normal(size=(n, dim * dim))
    # Contacts in no particular order; wall contacts j = -1 - wall.
    m = 30
    ci = rng.integers(0, n, m).astype(np.int64)
    cj = np.where(rng.random(m) < 0.3, -1 - rng.integers(0, 2, m), rng.integers(0, n, m)).astype(
        np.int64
    )
    pairs = {(a, b) for a, b in zip(ci, cj)}  # keep (i, j) unique
    ci = np.array([p[0] for p in pairs], dtype=np.int64)
    cj = np.array([p[1] for p in pairs], dtype=np.int64)
    m = len(ci)
    perm = rng.permutation(m)
    ci, cj = ci[perm], cj[perm]
    contacts = {
        "i": ci,
        "j": cj,
        "point": rng.random((m, dim)),
        "normal": rng.normal(size=(m, dim)),
        "overlap": rng.random(m),
        "force_normal": rng.normal(size=(m, dim)),
        "force_tangential": rng.normal(size=(m, dim)),
        "sliding": rng.integers(0, 2, m).astype(np.int8),
    }
    grain = {
        "id": ids,
        "radius": rng.random(n),
        "position": x,
        "force": force,
        "torque": torque,
        "contact_count": cc,
        "stress": stress,
    }
    h5_writer(
        tmp_path / "granula.h5",
        dim,
        [
            {
                "time": 0.5,
                "step": 7,
                "grain": grain,
                "globals": {"wall_offset": np.zeros(2 * dim)},
                "groups": {"contacts": contacts},
            }
        ],
    )
    f = granula.open(tmp_path).frames[0]
    order = np.argsort(ids)
    assert set(f.fields) == set(grain)
    for k, a in grain.items():
        np.testing.assert_array_equal(f[k], np.asarray(a)[order])
    assert f.wall_offset.shape == (2, dim)
    c = f.contacts
    assert len(c) == m and set(c.names) == set(contacts)
    key = sorted(range(m), key=lambda q: (ci[q], cj[q]))
    for k, a in contacts.items():
        np.testing.assert_array_equal(c[k], np.asarray(a)[key])
    np.testing.assert_array_equal(c.is_wall, c.j < 0)
    np.testing.assert_array_equal(c.wall[c.j < 0], -1 - c.j[c.j < 0])
    assert np.all(c.wall[c.j >= 0] == -1)


def test_grain_datasets_without_layout(tmp_path, h5_writer):
    """A frame without the layout attribute: per-grain datasets are those with a row per grain,
    the globals keep their shape."""
    ids = shuffled(6, seed=3)
    x = np.arange(12.0).reshape(6, 2)
    h5_writer(
        tmp_path / "granula.h5",
        2,
        [
            {
                "time": 0.0,
                "step": 0,
                "grain": {"id": ids, "position": x, "torque": np.arange(6.0)},
                "globals": {"wall_offset": np.arange(6.0), "hole_counts": [1.0, 2.0]},
            }
        ],
        layout=False,
    )
    f = granula.open(tmp_path).frames[0]
    assert set(f.fields) == {"id", "position", "torque"}
    assert set(f.globals) == {"wall_offset", "hole_counts"}
    np.testing.assert_array_equal(f.position, x[np.argsort(ids)])
    np.testing.assert_array_equal(f.torque, np.arange(6.0)[np.argsort(ids)])
    np.testing.assert_array_equal(f.wall_offset, np.arange(6.0).reshape(3, 2))
    np.testing.assert_array_equal(f.hole_counts, [1.0, 2.0])


def test_bodies_sorted_by_body_id(tmp_path, h5_writer):
    ids = np.array([4, 0, 2], dtype=np.int64)
    bx = np.array([[4.0, 4.0], [0.0, 0.0], [2.0, 2.0]])
    h5_writer(
        tmp_path / "granula.h5",
        2,
        [
            {
                "time": 0.0,
                "step": 0,
                "grain": {
                    "id": np.arange(6, dtype=np.int64),
                    "clump": np.array([0, 0, 2, 2, 4, 4], dtype=np.int64),
                },
                "groups": {
                    "bodies": {"id": ids, "position": bx, "orientation": np.array([0.4, 0.0, 0.2])}
                },
            }
        ],
    )
    b = granula.open(tmp_path).frames[0].bodies
    np.testing.assert_array_equal(b.id, [0, 2, 4])
    np.testing.assert_array_equal(b.position, [[0, 0], [2, 2], [4, 4]])
    np.testing.assert_array_equal(b.orientation, [0.0, 0.2, 0.4])


def test_unwrapped_displacement_across_a_periodic_box(tmp_path, h5_writer):
    """Grains moving at constant velocity through a periodic box (x and y periodic): the file
    holds wrapped positions and image counts; the unwrapped path is x0 + v t exactly."""
    lo, hi = np.array([-0.1, 0.0, 0.0]), np.array([0.2, 0.1, 0.05])
    L = hi - lo
    case = (
        "[simulation]\ndimension = 3\ndt = 1e-4\nduration = 1.0\n"
        "domain_min = [-0.1, 0.0, 0.0]\ndomain_max = [0.2, 0.1, 0.05]\n"
    )
    rng = np.random.default_rng(2)
    n = 25
    ids = shuffled(n, seed=5)
    x0 = lo + rng.random((n, 3)) * L
    v = rng.normal(scale=0.4, size=(n, 3))
    v[:, 2] = 0.0  # z not periodic
    frames = []
    for k, t in enumerate([0.0, 0.3, 0.9]):
        x = x0 + v * t
        img = np.floor((x - lo) / L).astype(np.int64)
        img[:, 2] = 0
        wrapped = x - img * L
        frames.append(
            {"time": t, "step": k, "grain": {"id": ids, "position": wrapped, "image": img}}
        )
    h5_writer(tmp_path / "granula.h5", 3, frames, case_text=case)
    r = granula.open(tmp_path)
    order = np.argsort(ids)
    first, last = r.frames[0], r.frames[-1]
    assert np.any(last.image != 0)  # some grains crossed
    np.testing.assert_allclose(granula.unwrapped(last), (x0 + v * 0.9)[order], rtol=0, atol=1e-14)
    got_ids, d = granula.displacement(first, last)
    np.testing.assert_array_equal(got_ids, np.sort(ids))
    np.testing.assert_allclose(d, (v * 0.9)[order], rtol=0, atol=1e-14)
    # box= overrides the case; a frame without images is its positions.
    np.testing.assert_allclose(
        granula.unwrapped(last, box=(lo, hi)), (x0 + v * 0.9)[order], atol=1e-14
    )


def test_unwrapped_without_images_and_without_a_box(tmp_path, h5_writer):
    ids = np.array([1, 0], dtype=np.int64)
    x = np.array([[1.0, 2.0], [3.0, 4.0]])
    h5_writer(
        tmp_path / "granula.h5",
        2,
        [
            {"time": 0.0, "step": 0, "grain": {"id": ids, "position": x}},
            {
                "time": 1.0,
                "step": 1,
                "grain": {"id": ids, "position": x + 1, "image": np.ones((2, 2), dtype=np.int64)},
            },
        ],
        case_text="[simulation]\ndimension = 2\n",
    )
    r = granula.open(tmp_path)
    np.testing.assert_array_equal(granula.unwrapped(r.frames[0]), x[::-1])
    with pytest.raises(ValueError, match="no domain box"):
        granula.unwrapped(r.frames[1])
