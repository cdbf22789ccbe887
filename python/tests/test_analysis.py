"""The analysis helpers against independent expectations: lattices' packing fractions and
coordination numbers, closed-form areas and volumes, an ideal gas's g(r) = 1, analytic
velocity profiles, known force distributions."""
import math

import numpy as np
import pytest

import granula
from granula import analysis


class Fake:
    """A frame of given arrays (the helpers read attributes, as of a Frame)."""

    def __init__(self, **kw):
        self.__dict__.update(kw)

    def get(self, k, default=None):
        return self.__dict__.get(k, default)


def square_lattice(n, a, dim, origin=0.0):
    g = np.arange(n) * a + origin
    mesh = np.meshgrid(*([g] * dim), indexing="ij")
    return np.stack([m.reshape(-1) for m in mesh], axis=1)


# ---- packing fraction -----------------------------------------------------------------------


@pytest.mark.parametrize("dim,phi", [(2, math.pi / 4), (3, math.pi / 6)])
def test_packing_of_touching_square_lattice(dim, phi):
    """Disks (balls) of radius r on a square (cubic) lattice of spacing 2r fill pi/4 (pi/6) of
    any box spanning a whole number of periods, wherever the box cuts the grains (exact
    method); the centre rule gives it when no centre lies on the box's faces."""
    r = 0.5
    x = square_lattice(12 if dim == 2 else 8, 2 * r, dim, origin=0.0)
    rad = np.full(len(x), r)
    for off in (0.0, 0.37, 1.21):
        lo = np.full(dim, 1.0 + off)
        hi = lo + 2 * r * np.array([5, 3, 4][:dim])
        assert granula.packing_fraction(x, lo, hi, radius=rad) == pytest.approx(phi, rel=1e-12)
    lo = np.full(dim, 1.0 + 0.37)
    hi = lo + 2 * r * np.array([5, 3, 4][:dim])
    assert granula.packing_fraction(x, lo, hi, radius=rad, method="centre") == pytest.approx(
        phi, rel=1e-14
    )


def test_packing_of_touching_hexagonal_lattice():
    r = 1.0
    rows = []
    for j in range(14):
        for i in range(14):
            rows.append([2 * r * i + (r if j % 2 else 0.0), math.sqrt(3) * r * j])
    x = np.array(rows)
    lo = np.array([3.3, 2.9])
    hi = lo + np.array([2 * r * 6, 2 * math.sqrt(3) * r * 4])  # whole periods
    phi = granula.packing_fraction(x, lo, hi, radius=np.full(len(x), r))
    assert phi == pytest.approx(math.pi / (2 * math.sqrt(3)), rel=1e-12)


def segment(d, r):
    """The area of a disk of radius r beyond a line at distance d from its centre."""
    return r * r * math.acos(d / r) - d * math.sqrt(r * r - d * d)


def test_disk_box_area_closed_forms():
    r = 0.7
    lo, hi = (0.0, 0.0), (2.0, 3.0)
    disk = math.pi * r * r
    cases = [
        ((0.0, 0.0), disk / 4),  # at a corner
        ((2.0, 3.0), disk / 4),
        ((1.0, 0.0), disk / 2),  # on an edge
        ((1.0, 1.5), disk),  # inside
        ((1.0, 0.2), disk - segment(0.2, r)),  # cut by one edge
        ((-0.3, 1.5), segment(0.3, r)),  # centre outside: a segment inside
        ((2.3, 1.5), segment(0.3, r)),
        ((0.3, 6.0), 0.0),
    ]  # outside
    c = np.array([p for p, _ in cases])
    got = granula.disk_box_area(c, np.full(len(c), r), lo, hi)
    for g, (_, expect) in zip(got, cases):
        assert g == pytest.approx(expect, rel=1e-12, abs=1e-15)
    lo, hi = (0.0, 0.0), (2.0, 1.0)
    got = granula.disk_box_area([[1.0, 0.5]], [r], lo, hi)[0]  # cut by both long edges
    assert got == pytest.approx(disk - 2 * segment(0.5, r), rel=1e-12)
    # Two orthogonal cuts at general distances, against a fine quadrature of the chord lengths.
    c = np.array([[0.25, 0.9]])
    xs = np.linspace(-r, r, 2_000_001)
    half = np.sqrt(np.maximum(r * r - xs * xs, 0))
    px = c[0, 0] + xs
    chord = np.clip(np.minimum(c[0, 1] + half, 1.0) - np.maximum(c[0, 1] - half, 0.0), 0, None) * (
        px >= 0
    )
    quad = np.trapz(chord, xs)
    assert granula.disk_box_area(c, [r], lo, hi)[0] == pytest.approx(quad, rel=1e-6)


def cap(h, r):
    return math.pi * h * h * (3 * r - h) / 3


def test_ball_box_volume_closed_forms():
    r = 0.4
    lo, hi = (0.0, 0.0, 0.0), (2.0, 1.5, 1.0)
    v = 4 / 3 * math.pi * r**3
    cases = [
        ((0.0, 0.0, 0.0), v / 8),
        ((2.0, 1.5, 1.0), v / 8),
        ((1.0, 0.0, 0.0), v / 4),
        ((0.0, 0.7, 1.0), v / 4),
        ((1.0, 0.7, 0.0), v / 2),
        ((1.0, 1.5, 0.5), v / 2),
        ((1.0, 0.7, 0.5), v),
        ((1.0, 0.7, -0.5), 0.0),
        ((1.0, 0.7, 0.1), v - cap(r - 0.1, r)),  # cut by z = 0 at 0.1 from the centre
        ((-0.15, 0.7, 0.5), cap(r - 0.15, r)),
    ]  # centre outside, a cap inside
    c = np.array([p for p, _ in cases])
    got = granula.ball_box_volume(c, np.full(len(c), r), lo, hi)
    for g, (_, expect) in zip(got, cases):
        assert g == pytest.approx(expect, rel=1e-12, abs=1e-15 * v)


def test_ball_box_volume_against_monte_carlo():
    """Balls cut by one, two and three faces at general positions, against the fraction of 2e6
    random points of the ball that lie in the box (4 standard errors)."""
    rng = np.random.default_rng(11)
    lo, hi = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.8, 0.6])
    r = 0.3
    centres = np.array(
        [
            [0.1, 0.15, 0.3],
            [0.95, 0.05, 0.55],
            [0.5, 0.75, 0.08],
            [-0.1, 0.1, 0.1],
            [0.5, 0.4, 0.1],
        ]
    )
    got = granula.ball_box_volume(centres, np.full(len(centres), r), lo, hi)
    m = 2_000_000
    u = rng.normal(size=(m, 3))
    u *= (r * rng.random(m) ** (1 / 3) / np.linalg.norm(u, axis=1))[:, None]
    v = 4 / 3 * math.pi * r**3
    for c, g in zip(centres, got):
        p = u + c
        frac = np.mean(np.all((p >= lo) & (p <= hi), axis=1))
        se = math.sqrt(frac * (1 - frac) / m)
        assert abs(g / v - frac) < 4 * se + 1e-12
        assert 0 < g < v


def test_packing_on_a_real_lattice(exe, tmp_path):
    """granula's lattice generator (jitter 0) places disks of r = 4 mm at 1.025 x 2r: frame 0's
    packing fraction over whole periods is pi r^2 / s^2."""
    from test_run import small_bed

    case = small_bed()
    case["particles"][0]["jitter"] = 0.0
    f = granula.run(case, out=tmp_path, exe=exe, steps=0).frames[0]
    r, s = 0.004, 1.025 * 0.008
    x0 = f.position.min(axis=0)
    lo = x0 - s / 2 + 0.3 * s  # 11 disks a row, 3 full rows: 8 x 2 whole periods
    hi = lo + s * np.array([8, 2])
    expect = math.pi * r * r / (s * s)
    assert granula.packing_fraction(f, lo, hi) == pytest.approx(expect, rel=1e-12)
    assert granula.packing_fraction(f, lo, hi, method="centre") == pytest.approx(expect, rel=1e-12)


# ---- coordination -------------------------------------------------------------------------


def lattice_contacts(n, a=1.0, walls=False):
    """An n x n square lattice with its nearest-neighbour bonds (i < j) as contacts, and, with
    walls, one contact per grain and boundary it lies on (j = -1 - wall)."""
    x = square_lattice(n, a, 2)
    ids = np.arange(n * n, dtype=np.int64)
    ci, cj = [], []
    for p in range(n):
        for q in range(n):
            k = p * n + q
            if p + 1 < n:
                ci.append(k), cj.append(k + n)
            if q + 1 < n:
                ci.append(k), cj.append(k + 1)
            if walls:
                for w, on in enumerate((p == 0, p == n - 1, q == 0, q == n - 1)):
                    if on:
                        ci.append(k), cj.append(-1 - w)
    return x, ids, ci, cj


def frame_of(x, ids, ci, cj, fn=None):
    ci, cj = np.array(ci, dtype=np.int64), np.array(cj, dtype=np.int64)
    c = {"i": ci, "j": cj}
    if fn is not None:
        c["force_normal"] = np.asarray(fn, dtype=np.float64)
    return Fake(id=np.asarray(ids, dtype=np.int64), position=x, contacts=c, dimension=x.shape[1])


def test_coordination_of_a_square_lattice():
    n = 7
    x, ids, ci, cj = lattice_contacts(n)
    f = frame_of(x, ids, ci, cj)
    assert granula.coordination_number(f) == pytest.approx(4 * (n - 1) / n, rel=1e-15)
    counts = granula.contact_numbers(f)
    assert counts.reshape(n, n)[0, 0] == 2 and counts.reshape(n, n)[3, 3] == 4
    x, ids, ci, cj = lattice_contacts(n, walls=True)
    f = frame_of(x, ids, ci, cj)
    assert granula.coordination_number(f, walls=True) == 4.0
    assert granula.coordination_number(f, walls=False) == pytest.approx(4 * (n - 1) / n, rel=1e-15)


def test_coordination_without_rattlers():
    """Walled square lattice (Z = 4) plus an isolated grain and a chain of three hanging from a
    corner: with rattlers Z counts them; without (fewer than 2 contacts, removed until none
    is left: the chain goes grain by grain) Z is the lattice's 4."""
    n = 5
    x, ids, ci, cj = lattice_contacts(n, walls=True)
    N = n * n
    extra = np.array([[10.0, 10.0], [-1.0, -1.0], [-2.0, -2.0], [-3.0, -3.0]])
    x = np.vstack([x, extra])
    ids = np.arange(N + 4, dtype=np.int64)
    ci += [0, N + 1, N + 2]  # corner 0 - B1 - B2 - B3; grain N is isolated
    cj += [N + 1, N + 2, N + 3]
    perm = np.random.default_rng(0).permutation(len(ids))  # the frame's order does not matter
    f = frame_of(x[perm], ids[perm], ci, cj)
    total = 4 * N + 2 * 3
    assert granula.coordination_number(f, walls=True) == pytest.approx(total / (N + 4), rel=1e-15)
    assert granula.coordination_number(f, walls=True, rattlers=False, min_contacts=2) == 4.0
    # D + 1 = 3 by default: the walled lattice's corners have 2 + 2 = 4, so it stays whole.
    assert granula.coordination_number(f, walls=True, rattlers=False) == 4.0
    # Without the walls the lattice itself unravels from its corners (k-core of 3 is empty).
    with pytest.warns(RuntimeWarning, match="left no grain"):
        assert math.isnan(granula.coordination_number(f, walls=False, rattlers=False))


def test_coordination_min_force():
    x, ids, ci, cj = lattice_contacts(4)
    fn = np.zeros((len(ci), 2))
    fn[::2, 1] = 1.0  # every other contact carries a force
    f = frame_of(x, ids, ci, cj, fn)
    expect = 2 * len(ci[::2]) / 16
    assert granula.coordination_number(f, min_force=0.0) == pytest.approx(expect, rel=1e-15)


def test_contacts_naming_an_absent_grain():
    x, ids, ci, cj = lattice_contacts(3)
    f = frame_of(x, ids, ci + [0], cj + [99])
    with pytest.raises(ValueError, match="grain 99"):
        granula.contact_numbers(f)


# ---- velocity profile -----------------------------------------------------------------------


def test_linear_shear_profile():
    """v_x = gamma y with grains placed symmetrically in each bin: the bin means are gamma
    times the bin centres."""
    gamma, h, bins = 3.0, 1.0, 10
    w = h / bins
    ys = np.concatenate(
        [(k + 0.5) * w + np.array([-0.3, -0.1, 0.1, 0.3]) * w for k in range(bins)]
    )
    x = np.stack([np.random.default_rng(1).random(len(ys)), ys], axis=1)
    v = np.stack([gamma * ys, np.zeros_like(ys)], axis=1)
    f = Fake(position=x, velocity=v, radius=np.full(len(ys), 0.01))
    p = granula.velocity_profile(f, axis=1, component=0, bins=bins, range=(0.0, h))
    np.testing.assert_allclose(p.centre, (np.arange(bins) + 0.5) * w, rtol=1e-14)
    np.testing.assert_allclose(p.mean, gamma * p.centre, rtol=1e-13)
    np.testing.assert_array_equal(p.count, 4)


def test_parabolic_profile_of_random_grains():
    """v_x = a (1 - (y/h)^2), y uniform in [-h, h], two frames pooled: a bin's mean is the
    parabola's mean over the bin, a (1 - (y_c^2 + w^2 / 12) / h^2), within 4 standard errors."""
    rng = np.random.default_rng(3)
    a, h, bins, n = 0.2, 0.05, 8, 40000
    frames = []
    for _ in range(2):
        y = rng.uniform(-h, h, n)
        v = a * (1 - (y / h) ** 2) + rng.normal(scale=0.01, size=n)
        frames.append(
            Fake(
                position=np.stack([np.zeros(n), y, np.zeros(n)], axis=1),
                velocity=np.stack([v, np.zeros(n), np.zeros(n)], axis=1),
                radius=np.full(n, 1e-3),
            )
        )
    p = granula.velocity_profile(frames, axis=1, component=0, bins=bins, range=(-h, h))
    w = 2 * h / bins
    expect = a * (1 - (p.centre**2 + w * w / 12) / h**2)
    # The spread within a bin: the noise and the parabola's variation over the bin.
    spread = np.sqrt(
        0.01**2
        + (a * 2 * np.abs(p.centre) / h**2 * w) ** 2 / 12
        + (a * w * w / h**2) ** 2 / 180
    )
    assert np.sum(p.count) == 2 * n
    assert np.all(np.abs(p.mean - expect) < 4 * spread / np.sqrt(p.count))


def test_mass_weighted_profile_and_empty_bins():
    x = np.array([[0.0, 0.1, 0.0], [0.0, 0.15, 0.0], [0.0, 0.9, 0.0]])
    v = np.array([[1.0, 0, 0], [4.0, 0, 0], [2.0, 0, 0]])
    r = np.array([1.0, 2.0, 1.0])
    f = Fake(position=x, velocity=v, radius=r)
    p = granula.velocity_profile(f, axis=1, bins=4, range=(0.0, 1.0), weight="mass")
    assert p.mean[0] == pytest.approx((1 * 1.0 + 8 * 4.0) / 9, rel=1e-15)
    assert math.isnan(p.mean[1]) and math.isnan(p.mean[2]) and p.mean[3] == 2.0
    p = granula.velocity_profile(f, axis=1, bins=4, range=(0.0, 1.0))
    assert p.mean[0] == 2.5


# ---- radial distribution function ---------------------------------------------------------


@pytest.mark.parametrize("dim,periodic", [(2, False), (3, False), (2, True), (3, True)])
def test_rdf_of_an_ideal_gas_is_one(dim, periodic):
    """Uniform random points (100 in 2D, 150 in 3D) in 300 boxes, pooled: g(r) = 1 in every bin
    and over all bins within 4 standard errors (a ratio estimator's, from the boxes' spread);
    g is the pooled pairs per reference over (n - 1) / V times the shell, computed here."""
    rng = np.random.default_rng(dim * 10 + periodic)
    n, M, r_max, bins = (100 if dim == 2 else 150), 300, 0.2, 8
    lo, hi = np.zeros(dim), np.array([1.0, 0.8, 0.9][:dim])
    V = np.prod(hi - lo)
    boxes = [lo + rng.random((n, dim)) * (hi - lo) for _ in range(M)]
    res = granula.rdf(boxes, lo, hi, r_max=r_max, bins=bins, periodic=periodic)
    each = [granula.rdf(x, lo, hi, r_max=r_max, bins=bins, periodic=periodic) for x in boxes]
    c = np.array([e.pairs for e in each], dtype=np.float64)  # boxes x bins
    k = np.array([e.references for e in each], dtype=np.float64)
    np.testing.assert_array_equal(c.sum(axis=0), res.pairs)
    assert res.references == k.sum()
    assert res.references == M * n if periodic else res.references < M * n
    # The ideal gas: (n - 1) / V x the shell's area (volume) other points per reference.
    e = np.linspace(0, r_max, bins + 1)
    shell = np.pi * np.diff(e**2) if dim == 2 else 4 / 3 * np.pi * np.diff(e**3)
    ideal = (n - 1) / V * shell
    R = c.sum(axis=0) / k.sum()  # pairs per reference, pooled
    np.testing.assert_allclose(res.g, R / ideal, rtol=1e-12)
    # delta method: var(sum c / sum k) = var(c - R k) / (M kbar^2)
    err = np.std(c - R * k[:, None], axis=0, ddof=1) / (np.sqrt(M) * k.mean()) / ideal
    assert np.all(np.abs(res.g - 1) < 4 * err), (res.g, err)
    ct = c.sum(axis=1)
    Rt = ct.sum() / k.sum()
    g_all = Rt / ideal.sum()
    err_all = np.std(ct - Rt * k, ddof=1) / (np.sqrt(M) * k.mean()) / ideal.sum()
    assert abs(g_all - 1) < 4 * err_all, (g_all, err_all)


def test_rdf_of_a_square_lattice():
    """A square lattice of spacing a: 4 neighbours at a, 4 at a sqrt 2, 4 at 2a per grain;
    with the guard zone every reference grain sees all of them."""
    a, n = 1.0, 15
    x = square_lattice(n, a, 2, origin=0.5)
    lo, hi = np.zeros(2), np.full(2, n * a)
    res = granula.rdf(x, lo, hi, r_max=2.2, bins=44)
    per_ref = res.pairs / res.references
    for dist in (a, math.sqrt(2) * a, 2 * a):
        assert per_ref[int(dist / 0.05)] == 4
    assert np.sum(per_ref) == 12  # the next, sqrt(5) a = 2.24, is beyond r_max
    assert res.references == (n - 4) ** 2  # the centres at least 2.2 from every face
    # g integrates to the neighbour count: sum of g rho dV over the first shell.
    k = int(a / 0.05)
    shell = np.pi * (res.edges[k + 1] ** 2 - res.edges[k] ** 2)
    assert res.g[k] * res.density * shell == pytest.approx(4, rel=1e-12)


def test_rdf_refuses_a_too_long_range():
    x = np.random.default_rng(0).random((10, 2))
    with pytest.raises(ValueError, match="half the periodic box"):
        granula.rdf(x, (0, 0), (1, 1), r_max=0.6, periodic=True)
    with pytest.raises(ValueError, match="no reference grains"):
        granula.rdf(x, (0, 0), (1, 1), r_max=0.5)


# ---- force distribution ---------------------------------------------------------------------


def test_force_distribution_normalised_by_the_mean():
    rng = np.random.default_rng(5)
    mags = np.array([1.0, 2.0, 3.0])
    dirs = rng.normal(size=(3, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    c = {
        "i": np.array([0, 0, 1, 2]),
        "j": np.array([1, 2, 2, -1]),
        "force_normal": np.vstack([mags[:, None] * dirs, [[0.0, 50.0, 0.0]]]),
    }  # a wall contact
    d = granula.force_distribution(Fake(contacts=c), bins=3, range=(0.25, 1.75))
    np.testing.assert_allclose(np.sort(d.forces), [0.5, 1.0, 1.5], rtol=1e-14)
    assert d.mean.tolist() == pytest.approx([2.0])
    np.testing.assert_allclose(d.pdf, [2 / 3] * 3, rtol=1e-14)  # one value per bin of width 0.5
    w = granula.force_distribution(Fake(contacts=c), walls=True)
    assert w.mean[0] == pytest.approx((6.0 + 50.0) / 4)


def test_force_distribution_of_exponential_forces():
    """Normal forces drawn from exp(-F / F0) (the tail of a static packing): P(f) = exp(-f),
    whatever F0, each frame with its own F0."""
    rng = np.random.default_rng(6)
    frames = []
    for f0 in (3.7, 0.02):
        m = 40000
        fn = np.zeros((m, 2))
        fn[:, 0] = rng.exponential(f0, m)
        frames.append(
            Fake(
                contacts={
                    "i": np.zeros(m, dtype=np.int64),
                    "j": np.ones(m, dtype=np.int64),
                    "force_normal": fn,
                }
            )
        )
    d = granula.force_distribution(frames, bins=20, range=(0.0, 4.0))
    assert np.sum(d.pdf * np.diff(d.edges)) == pytest.approx(np.mean(d.forces < 4.0), rel=1e-12)
    full = granula.force_distribution(frames, bins=20)  # to the largest f: integral 1
    assert np.sum(full.pdf * np.diff(full.edges)) == pytest.approx(1.0, rel=1e-12)
    width = d.edges[1] - d.edges[0]
    expect = (np.exp(-d.edges[:-1]) - np.exp(-d.edges[1:])) / width
    n = len(d.forces)
    se = np.sqrt(expect * width * n) / (n * width)
    assert np.all(np.abs(d.pdf - expect) < 5 * se + 0.01 * expect)  # 1 %: the means' own error
    assert len(d.mean) == 2 and d.mean[0] == pytest.approx(3.7, rel=0.03)


def test_force_distribution_needs_contacts():
    with pytest.raises(ValueError, match="no contacts group"):
        granula.force_distribution(Fake(contacts=None, path="x"))


def test_analysis_module_exports():
    for name in analysis.__all__:
        assert getattr(granula, name) is getattr(analysis, name)
