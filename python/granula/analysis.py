"""Analysis helpers on frames (numpy only).

Each helper takes a Frame of granula.open(...) or plain arrays. Lengths in metres, as the
output. The definitions, and how edges are handled, are in python/README.md.
"""
import warnings
from collections import namedtuple

import numpy as np

from ._result import Frame, Group

__all__ = [
    "packing_fraction",
    "disk_box_area",
    "ball_box_volume",
    "contact_numbers",
    "coordination_number",
    "velocity_profile",
    "rdf",
    "force_distribution",
    "unwrapped",
    "displacement",
    "Profile",
    "RDF",
    "ForceDistribution",
]

Profile = namedtuple("Profile", "centre mean count edges")
RDF = namedtuple("RDF", "r g edges pairs references density")
ForceDistribution = namedtuple("ForceDistribution", "centre pdf edges mean forces")


def _grains(frame, position=None, radius=None):
    """(positions n x D, radii n) of a Frame, or the arrays given."""
    if frame is not None and hasattr(frame, "position"):
        position = frame.position if position is None else position
        radius = frame.radius if radius is None else radius
    elif frame is not None:
        position = frame
    x = np.asarray(position, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise ValueError("positions must be n x 2 or n x 3, not %s" % (x.shape,))
    r = None if radius is None else np.asarray(radius, dtype=np.float64).reshape(-1)
    if r is not None and len(r) != len(x):
        raise ValueError("%d radii for %d positions" % (len(r), len(x)))
    return x, r


def _frame_list(frames):
    """One frame (a Frame, a contacts group, an array of positions, an object with frame
    attributes) as a list of one; a sequence of them (a list, r.frames[-10:]) as a list."""
    if isinstance(frames, (Frame, Group, np.ndarray, dict)) or not hasattr(frames, "__iter__"):
        return [frames]
    return list(frames)


def _box(lo, hi, dim):
    lo = np.asarray(lo, dtype=np.float64).reshape(-1)
    hi = np.asarray(hi, dtype=np.float64).reshape(-1)
    if lo.shape != (dim,) or hi.shape != (dim,):
        raise ValueError(
            "the box needs %d components in lo and hi (got %s, %s)"
            % (dim, lo.tolist(), hi.tolist())
        )
    if np.any(hi <= lo):
        raise ValueError(
            "the box's hi %s must exceed lo %s in every component" % (hi.tolist(), lo.tolist())
        )
    return lo, hi


# ---- packing fraction -----------------------------------------------------------------------


def _p(x, r):
    """Antiderivative of sqrt(r^2 - x^2) on [-r, r]."""
    s = np.sqrt(np.maximum(r * r - x * x, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(r > 0, x / np.where(r > 0, r, 1.0), 0.0)
    return 0.5 * (x * s + r * r * np.arcsin(np.clip(u, -1.0, 1.0)))


def _quadrant(a, b, r):
    """Area of the disk of radius r at the origin with x < a and y < b (exact, vectorised):
    the integral over x in [-r, min(a, r)] of s + clip(b, -s, s), s = sqrt(r^2 - x^2)."""
    A = np.clip(a, -r, r)
    bb = np.clip(b, -r, r)
    c = np.sqrt(np.maximum(r * r - bb * bb, 0.0))
    s_tot = _p(A, r) - _p(-r, r)
    ac = np.clip(A, -c, c)
    s_in = _p(ac, r) - _p(-c, r)
    return s_tot + bb * (ac + c) + np.sign(bb) * (s_tot - s_in)


def disk_box_area(centre, radius, lo, hi):
    """Exact area of each disk (centres n x 2, radii n) inside the rectangle [lo, hi]."""
    c = np.asarray(centre, dtype=np.float64).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(c),))
    lo, hi = _box(lo, hi, 2)
    dx0, dx1 = lo[0] - c[:, 0], hi[0] - c[:, 0]
    dy0, dy1 = lo[1] - c[:, 1], hi[1] - c[:, 1]
    a = (
        _quadrant(dx1, dy1, r)
        - _quadrant(dx0, dy1, r)
        - _quadrant(dx1, dy0, r)
        + _quadrant(dx0, dy0, r)
    )
    inside = (dx0 <= -r) & (dx1 >= r) & (dy0 <= -r) & (dy1 >= r)
    outside = (dx0 >= r) | (dx1 <= -r) | (dy0 >= r) | (dy1 <= -r)
    a = np.where(inside, np.pi * r * r, np.maximum(a, 0.0))
    return np.where(outside, 0.0, a)


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(24)


def ball_box_volume(centre, radius, lo, hi):
    """Volume of each ball (centres n x 3, radii n) inside the box [lo, hi].

    Balls wholly inside or outside are exact, so is a ball cut by one face only (the ball less
    a spherical cap). A ball at an edge or a corner is integrated over slices normal to z, each
    slice's disk-rectangle area exact (disk_box_area's formula); the z range is split where a
    slice's disk meets an edge or a corner of the rectangle, and each piece is integrated by
    24-point Gauss-Legendre after z = a + (b - a)(1 - cos t) / 2, which makes the square-root
    behaviour at those points smooth: the result agrees with the closed forms
    (half, quarter and eighth balls, spherical caps) to about 1e-12 of the ball's volume."""
    c = np.asarray(centre, dtype=np.float64).reshape(-1, 3)
    r = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(c),)).copy()
    lo, hi = _box(lo, hi, 3)
    d0, d1 = lo - c, hi - c  # n x 3
    inside = np.all(d0 <= -r[:, None], axis=1) & np.all(d1 >= r[:, None], axis=1)
    outside = np.any(d0 >= r[:, None], axis=1) | np.any(d1 <= -r[:, None], axis=1)
    out = np.where(inside, 4.0 / 3.0 * np.pi * r**3, 0.0)
    # Signed distances from the centre to the six faces, positive inside.
    sd = np.concatenate([-d0, d1], axis=1)
    faces = np.sum(sd < r[:, None], axis=1)
    one = np.nonzero(~inside & ~outside & (faces == 1))[0]
    if len(one):
        h = r[one] - np.min(sd[one], axis=1)  # the height of the cap beyond the face
        out[one] = 4.0 / 3.0 * np.pi * r[one] ** 3 - np.pi * h * h * (3 * r[one] - h) / 3
    cut = np.nonzero(~inside & ~outside & (faces > 1))[0]
    if len(cut) == 0:
        return out
    cc, rr = c[cut], r[cut]
    e0, e1 = d0[cut], d1[cut]
    zlo = np.maximum(e0[:, 2], -rr)  # relative to the centre
    zhi = np.minimum(e1[:, 2], rr)
    # Where the slice radius sqrt(r^2 - z^2) equals the distance to an edge or a corner.
    ex = np.stack([e0[:, 0], e1[:, 0]], axis=1)
    ey = np.stack([e0[:, 1], e1[:, 1]], axis=1)
    dist = [np.abs(ex[:, 0]), np.abs(ex[:, 1]), np.abs(ey[:, 0]), np.abs(ey[:, 1])]
    for i in range(2):
        for j in range(2):
            dist.append(np.hypot(ex[:, i], ey[:, j]))
    dist = np.stack(dist, axis=1)
    zb = np.sqrt(np.maximum(rr[:, None] ** 2 - dist**2, 0.0))
    pts = np.concatenate([zlo[:, None], zhi[:, None], zb, -zb], axis=1)
    pts = np.sort(np.clip(pts, zlo[:, None], zhi[:, None]), axis=1)
    a, b = pts[:, :-1], pts[:, 1:]  # pieces (m x P), some of zero length
    t = 0.5 * np.pi * (_GL_NODES + 1.0)  # nodes on [0, pi]
    w = 0.5 * np.pi * _GL_WEIGHTS
    half = 0.5 * (b - a)
    z = a[..., None] + half[..., None] * (1.0 - np.cos(t))  # m x P x Q
    jac = half[..., None] * np.sin(t)
    rho = np.sqrt(np.maximum(rr[:, None, None] ** 2 - z**2, 0.0))
    m, P, Q = z.shape
    xy = np.repeat(cc[:, :2], P * Q, axis=0)
    area = disk_box_area(xy, rho.reshape(-1), (lo[0], lo[1]), (hi[0], hi[1])).reshape(m, P, Q)
    vol = np.sum(area * jac * w, axis=(1, 2))
    out[cut] = np.clip(vol, 0.0, 4.0 / 3.0 * np.pi * rr**3)
    return out


def packing_fraction(frame, lo, hi, method="exact", position=None, radius=None):
    """The packing fraction of the box region [lo, hi]: in 2D the area fraction of the disks,
    in 3D the volume fraction of the balls.

    method "exact": each grain contributes the part of its disk / ball inside the region
    (disk_box_area, ball_box_volume). method "centre": each grain whose centre lies in
    [lo, hi) contributes its whole area / volume (unbiased on average for a uniform bed, noisier).
    Overlaps between grains (soft contacts, clump members) are counted twice, as in LIGGGHTS'
    and Yade's porosity. frame: a Frame, or positions (n x D) with radius= given."""
    x, r = _grains(frame, position, radius)
    if r is None:
        raise ValueError("packing_fraction needs the radii (a Frame, or radius=)")
    dim = x.shape[1]
    lo, hi = _box(lo, hi, dim)
    region = float(np.prod(hi - lo))
    if method == "centre":
        inside = np.all((x >= lo) & (x < hi), axis=1)
        size = np.pi * r**2 if dim == 2 else 4.0 / 3.0 * np.pi * r**3
        return float(np.sum(size[inside]) / region)
    if method != "exact":
        raise ValueError("method must be 'exact' or 'centre', not %r" % (method,))
    part = disk_box_area(x, r, lo, hi) if dim == 2 else ball_box_volume(x, r, lo, hi)
    return float(np.sum(part) / region)


# ---- contacts -------------------------------------------------------------------------------


def _contacts(frame):
    c = frame.contacts if hasattr(frame, "contacts") and not hasattr(frame, "is_wall") else frame
    if c is None:
        raise ValueError(
            "%s has no contacts group: the case did not ask for contacts in its output"
            % getattr(frame, "path", "the frame")
        )
    return c


def _active(c, min_force):
    keep = np.ones(len(c["i"]), dtype=bool)
    if min_force is not None:
        if "force_normal" not in c:
            raise ValueError("min_force needs force_normal in the contacts group")
        fn = np.asarray(c["force_normal"], dtype=np.float64)
        mag = np.linalg.norm(fn, axis=1) if fn.ndim == 2 else np.abs(fn)
        keep &= mag > min_force
    return keep


def contact_numbers(frame, walls=False, min_force=None, ids=None):
    """The number of contacts of each grain of the frame (aligned with frame.id, or with
    ids=): a grain-grain contact counts for both grains, a wall contact (j < 0) for its grain
    when walls is true. min_force: count only contacts whose normal force exceeds it."""
    c = _contacts(frame)
    ids = np.asarray(frame.id if ids is None else ids, dtype=np.int64)
    i = np.asarray(c["i"], dtype=np.int64)
    j = np.asarray(c["j"], dtype=np.int64)
    keep = _active(c, min_force)
    order = np.argsort(ids, kind="stable")
    sid = ids[order]

    def index(v):
        if len(v) == 0:
            return np.zeros(0, dtype=np.int64)
        k = np.searchsorted(sid, v)
        k = np.clip(k, 0, max(len(sid) - 1, 0))
        if len(sid) == 0 or np.any(sid[k] != v):
            bad = v[sid[k] != v] if len(sid) else v
            raise ValueError("contacts name grain %d, which is not in the frame" % int(bad[0]))
        return order[k]

    n = np.zeros(len(ids), dtype=np.int64)
    pair = keep & (j >= 0)
    np.add.at(n, index(i[pair]), 1)
    np.add.at(n, index(j[pair]), 1)
    if walls:
        wall = keep & (j < 0)
        np.add.at(n, index(i[wall]), 1)
    return n


def coordination_number(frame, walls=False, rattlers=True, min_contacts=None, min_force=None):
    """The mean number of contacts per grain, Z.

    walls: count grain-wall contacts (default: grain-grain only, Z = 2 C / N).
    rattlers: when False, grains with fewer than min_contacts contacts (default D + 1, the
    fewest that hold a frictional grain in place) are removed, then again those that fall
    below it after their neighbours' removal, until none is left (as in Silbert et al. 2002);
    Z is the mean over the grains that remain, counting only contacts among them.
    Returns a float (nan, with a RuntimeWarning, when no grain is left)."""
    c = _contacts(frame)
    ids = np.asarray(frame.id, dtype=np.int64)
    if rattlers:
        n = contact_numbers(frame, walls=walls, min_force=min_force)
        return float(np.mean(n)) if len(n) else float("nan")
    dim = frame.position.shape[1] if hasattr(frame, "position") else int(frame.dimension)
    need = dim + 1 if min_contacts is None else int(min_contacts)
    i = np.asarray(c["i"], dtype=np.int64)
    j = np.asarray(c["j"], dtype=np.int64)
    keep = _active(c, min_force)
    if not walls:
        keep &= j >= 0
    i, j = i[keep], j[keep]
    alive = ids.copy()
    while True:
        sub = {"i": i, "j": j}
        n = contact_numbers(sub, walls=walls, ids=alive)
        if np.all(n >= need):
            break
        alive = alive[n >= need]
        inside = np.isin(i, alive) & ((j < 0) | np.isin(j, alive))
        i, j = i[inside], j[inside]
    if not len(n) and len(ids):
        warnings.warn(
            "coordination_number: removing the rattlers (grains with fewer than %d contacts, again and again "
            "as their neighbours go) left no grain, so Z is nan; a loose or frictional bed may hold no such "
            "core: give min_contacts (e.g. %d) or rattlers=True" % (need, max(need - 1, 1)),
            RuntimeWarning,
            stacklevel=2,
        )
    return float(np.mean(n)) if len(n) else float("nan")


def force_distribution(frames, bins=50, range=None, walls=False):  # noqa: A002 (numpy's name)
    """The distribution of the normal contact forces normalised by their mean, f = |F_n| / <|F_n|>.

    frames: a Frame, a Contacts group or a list of them; each frame is normalised by its own
    mean, then the values are pooled into one histogram. pdf = count / (all values x bin
    width): its integral is the share of the values inside `range` (1 with the default range,
    0 to the largest f), so a range cut short does not rescale it.
    walls: include the grain-wall contacts (default: grain-grain only). Returns
    ForceDistribution(centre, pdf, edges, mean (the mean |F_n| of each frame), forces (the
    normalised values))."""
    frames = _frame_list(frames)
    values, means = [], []
    for fr in frames:
        c = _contacts(fr)
        if "force_normal" not in c:
            raise ValueError(
                "%s: the contacts have no force_normal" % getattr(fr, "path", "contacts")
            )
        fn = np.asarray(c["force_normal"], dtype=np.float64)
        mag = np.linalg.norm(fn, axis=1) if fn.ndim == 2 else np.abs(fn)
        if not walls:
            mag = mag[np.asarray(c["j"]) >= 0]
        if len(mag) == 0:
            continue
        m = float(np.mean(mag))
        means.append(m)
        values.append(mag / m if m > 0 else mag)
    f = np.concatenate(values) if values else np.zeros(0)
    if range is None:
        range = (0.0, max(float(f.max()), 1.0) if len(f) else 1.0)
    counts, edges = np.histogram(f, bins=bins, range=range)
    pdf = counts / (max(len(f), 1) * np.diff(edges))
    return ForceDistribution(0.5 * (edges[1:] + edges[:-1]), pdf, edges, np.array(means), f)


# ---- velocity profile ---------------------------------------------------------------------


def _mass_weight(frame, dim):
    """A grain's mass up to a constant for grains of one density: r^3 (balls, and disks of
    the default disk_thickness = 0, as thick as wide: pi r^2 2r), r^2 for disks of a set
    thickness."""
    r = np.asarray(frame.radius, dtype=np.float64)
    res = getattr(frame, "_result", None)
    thick = res.case.get("simulation", {}).get("disk_thickness", 0) if res is not None else 0
    return r**2 if dim == 2 and thick else r**3


def velocity_profile(frames, axis=1, component=0, bins=20, range=None, weight=None):  # noqa: A002
    """The mean of velocity component `component` of the grains binned by their centre's
    coordinate along `axis` (0 x, 1 y, 2 z).

    frames: a Frame or a list of frames (pooled: a time average). weight: None (every grain
    counts once), "mass" (grains of one density: r^3, or r^2 for 2D disks of a set
    disk_thickness) or an array over the pooled grains.
    range: (min, max) of the bins (default: the grains' span). Returns Profile(centre, mean,
    count, edges); a bin without grains has mean nan."""
    frames = _frame_list(frames)
    xs, vs, ws = [], [], []
    for fr in frames:
        x = np.asarray(fr.position, dtype=np.float64)
        v = np.asarray(fr.velocity, dtype=np.float64)
        xs.append(x[:, axis])
        vs.append(v[:, component])
        if isinstance(weight, str):
            if weight != "mass":
                raise ValueError("weight must be None, 'mass' or an array, not %r" % (weight,))
            ws.append(_mass_weight(fr, x.shape[1]))
    x, v = np.concatenate(xs), np.concatenate(vs)
    if weight is None:
        w = np.ones_like(x)
    elif isinstance(weight, str):
        w = np.concatenate(ws)
    else:
        w = np.asarray(weight, dtype=np.float64).reshape(-1)
        if len(w) != len(x):
            raise ValueError("%d weights for %d grains" % (len(w), len(x)))
    if range is None:
        range = (float(x.min()), float(x.max())) if len(x) else (0.0, 1.0)
    sw, edges = np.histogram(x, bins=bins, range=range, weights=w)
    swv, _ = np.histogram(x, bins=bins, range=range, weights=w * v)
    count, _ = np.histogram(x, bins=bins, range=range)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(sw > 0, swv / np.where(sw > 0, sw, 1.0), np.nan)
    return Profile(0.5 * (edges[1:] + edges[:-1]), mean, count, edges)


# ---- radial distribution function --------------------------------------------------------


def rdf(frames, lo, hi, r_max, bins=50, periodic=False):
    """The radial distribution function g(r) of the grain centres in the box [lo, hi].

    g(r) = (pairs at distance in [r, r + dr) per reference grain) / (rho V_shell), with
    rho = (N - 1) / V (N the grains in the box, V its volume) and V_shell the area of the
    annulus (2D) or volume of the shell (3D): an ideal gas has g = 1 in expectation.
    Edges: along a periodic axis distances take the nearest image (r_max at most half the
    box); along the others only the grains at least r_max from both faces are reference grains
    (all grains in the box are neighbours), so no shell is cut by the box. periodic: a bool or
    one per axis. frames: a Frame, positions (n x D), or a list of them: the pairs and the
    references are pooled, g = sum of pairs / (sum of references x rho) / V_shell (a ratio
    whose bias falls as the references grow; the mean of each frame's g is biased by about
    1 / references). Pairs are counted by numpy in chunks, O(N x references) work.
    Returns RDF(r, g, edges, pairs, references, density) (density: the mean rho per
    reference)."""
    frames = _frame_list(frames)
    edges = np.linspace(0.0, r_max, bins + 1)
    counts = np.zeros(bins, dtype=np.int64)
    refs_total, rho_refs = 0, 0.0
    for fr in frames:
        x, _ = _grains(fr)
        dim = x.shape[1]
        lo_, hi_ = _box(lo, hi, dim)
        per = np.broadcast_to(np.asarray(periodic, dtype=bool), (dim,))
        L = hi_ - lo_
        if r_max <= 0:
            raise ValueError("r_max must be positive")
        if np.any(per & (r_max > 0.5 * L)):
            raise ValueError(
                "r_max %g exceeds half the periodic box %s" % (r_max, L[per].tolist())
            )
        if np.any(~per & (2 * r_max >= L)):
            raise ValueError(
                "r_max %g leaves no reference grains: the box %s is not wider than 2 r_max"
                % (r_max, L[~per].tolist())
            )
        x = x[np.all((x >= lo_) & (x <= hi_), axis=1)]
        n = len(x)
        ref_mask = np.ones(n, dtype=bool)
        for d in range(dim):
            if not per[d]:
                ref_mask &= (x[:, d] >= lo_[d] + r_max) & (x[:, d] <= hi_[d] - r_max)
        refs = np.nonzero(ref_mask)[0]
        chunk = max(1, int(2_000_000 // max(n, 1)))
        for s in range(0, len(refs), chunk):
            k = refs[s : s + chunk]
            dx = x[None, :, :] - x[k, None, :]
            for d in range(dim):
                if per[d]:
                    dx[:, :, d] -= L[d] * np.rint(dx[:, :, d] / L[d])
            dist = np.sqrt(np.sum(dx * dx, axis=2))
            dist[np.arange(len(k)), k] = np.inf  # not itself
            counts += np.histogram(dist[dist < r_max], bins=edges)[0]
        refs_total += len(refs)
        rho_refs += len(refs) * (n - 1) / float(np.prod(L))
    if dim == 2:
        shell = np.pi * (edges[1:] ** 2 - edges[:-1] ** 2)
    else:
        shell = 4.0 / 3.0 * np.pi * (edges[1:] ** 3 - edges[:-1] ** 3)
    g = counts / (rho_refs * shell) if rho_refs > 0 else np.full(bins, np.nan)
    rho = rho_refs / refs_total if refs_total else float("nan")
    return RDF(0.5 * (edges[1:] + edges[:-1]), g, edges, counts, refs_total, rho)


# ---- periodic boundaries -------------------------------------------------------------------


def _box_length(frame, box):
    if box is None:
        res = getattr(frame, "_result", None)
        b = res.box if res is not None else None
        if b is None:
            raise ValueError(
                "%s has periodic images but the case gives no domain box "
                "(simulation.domain_min / domain_max): pass box="
                % getattr(frame, "path", "the frame")
            )
        return b[1] - b[0]
    b = np.asarray(box, dtype=np.float64)
    if b.ndim == 2:  # (lo, hi)
        return b[1] - b[0]
    return b


def unwrapped(frame, box=None):
    """Unwrapped positions: position + image * L, L the box length per axis (from box=, a
    length per axis or (lo, hi), or the case's domain box). A frame without an `image` dataset
    (no periodic boundary) gives its positions unchanged."""
    x = np.asarray(frame.position, dtype=np.float64)
    img = frame.get("image") if hasattr(frame, "get") else None
    if img is None:
        return x.copy()
    L = _box_length(frame, box)
    return x + np.asarray(img, dtype=np.float64).reshape(x.shape) * L


def displacement(first, last, box=None):
    """The displacement of each grain from frame `first` to frame `last` in unwrapped
    coordinates (periodic crossings do not fold it). Returns (ids, displacements n x D) for the
    grains present in both frames, by id."""
    a, b = unwrapped(first, box), unwrapped(last, box)
    ids, ia, ib = np.intersect1d(
        np.asarray(first.id), np.asarray(last.id), assume_unique=True, return_indices=True
    )
    return ids, b[ib] - a[ia]
