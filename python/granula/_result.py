"""Reading a run's output directory: granula.h5, counters.csv, series.csv, walls.csv."""
import os
import tomllib

import h5py
import numpy as np

_SUM_MUL = np.uint64(0x9E3779B97F4A7C15)
_SUM_M1 = np.uint64(0xBF58476D1CE4E5B9)
_SUM_M2 = np.uint64(0x94D049BB133111EB)


def _sum64(raw):
    """io::sum64 of 8-byte elements (include/granula/io/h5_reader.hpp): each element's bits
    mixed with its index by splitmix64's finaliser, summed modulo 2^64."""
    z = np.ascontiguousarray(raw).reshape(-1).view(np.uint64)
    with np.errstate(over="ignore"):
        z = z ^ (np.arange(z.size, dtype=np.uint64) * _SUM_MUL)
        z = (z ^ (z >> np.uint64(30))) * _SUM_M1
        z = (z ^ (z >> np.uint64(27))) * _SUM_M2
        z = z ^ (z >> np.uint64(31))
        return int(np.sum(z, dtype=np.uint64))


def _checked(dset):
    """A dataset's values, checked against its "sum64" attribute where it has one (granula writes
    it for the frames' 8-byte datasets): a damaged file raises ValueError naming the dataset."""
    a = np.asarray(dset[()])
    if "sum64" in dset.attrs and a.dtype.itemsize == 8 and a.size:
        want = int(np.asarray(dset.attrs["sum64"]).reshape(-1)[0])
        if _sum64(a) != want:
            raise ValueError(
                "%s:%s fails its checksum (sum64): the file is damaged" % (dset.file.filename, dset.name)
            )
    return a


from ._tables import Counters, Walls, read_table

H5_NAME = "granula.h5"

# Frame datasets that are not per grain (io::Frame::globals): one row per wall / per hole.
_GLOBALS = ("wall_offset", "wall_force", "wall_torque", "hole_counts")


def _text(v):
    """An HDF5 string (bytes or str, null-padded) as str."""
    return (v.decode() if isinstance(v, bytes) else str(v)).rstrip("\0")


def _layout_grain_fields(text):
    """The per-grain fields named by a frame's `layout` attribute (H5Writer: "i:NAME;" and
    "d:NAME:COMPONENTS;"; the globals "g:..." and the sub-groups "G:...", "Gi:...", "Gd:..."
    are not per grain)."""
    grain = []
    for item in text.split(";"):
        kind, _, rest = item.partition(":")
        if kind in ("i", "d"):
            grain.append(rest.split(":")[0])
    return grain


def _sort_order(g):
    """The order that sorts a group's rows: by `id` when it has one, by (i, j) for contacts,
    else the file's order (None)."""
    if "id" in g:
        return np.argsort(_checked(g["id"]).reshape(-1), kind="stable")
    if "i" in g and "j" in g:
        i = _checked(g["i"]).reshape(-1)
        j = _checked(g["j"]).reshape(-1)
        return np.lexsort((j, i))
    return None


class Group:
    """A sub-group of a frame (`bodies` of rigid clumps, `contacts`, ...): its datasets as
    numpy arrays, rows sorted by `id` (or by (i, j) for contacts). `g.names` lists them;
    `g["position"]`, `g.position` and `g.get("position")` (None when absent) read one."""

    def __init__(self, path, name, data, count):
        self._path = path
        self.name = name
        self._data = data
        self.count = count

    @property
    def names(self):
        return list(self._data.keys())

    def __contains__(self, key):
        return key in self._data

    def __getitem__(self, key):
        try:
            return self._data[key]
        except KeyError:
            raise KeyError(
                "%s: no dataset '%s' (it has: %s)" % (self._path, key, ", ".join(self.names))
            ) from None

    def get(self, key, default=None):
        return self._data.get(key, default)

    def __getattr__(self, key):
        if key.startswith("_"):
            raise AttributeError(key)
        try:
            return self[key]
        except KeyError as e:
            raise AttributeError(str(e)) from None

    def __len__(self):
        return self.count

    def __repr__(self):
        return "<%s %s: %d rows, %s>" % (self.name, self._path, self.count, ", ".join(self.names))


class Contacts(Group):
    """A frame's `contacts` group: one row per contact, sorted by (i, j). `i`, `j` are grain
    ids; a wall contact has j = -1 - wall_index (`is_wall`, `wall`). Other datasets (point,
    normal, overlap, force_normal, force_tangential, sliding, ...) as the file has them."""

    @property
    def is_wall(self):
        return self["j"] < 0

    @property
    def wall(self):
        """The wall index of each contact, -1 for a grain-grain contact."""
        j = self["j"]
        return np.where(j < 0, -1 - j, -1)


class Frame:
    """One output frame: attributes `time`, `step`, `count`, `index`, `name`; the per-grain
    datasets sorted by grain id (`id`, `radius` (n), `position`, `velocity` (n x D),
    `angular_velocity` (n in 2D, n x 3 in 3D), `rank`, and whatever else the frame holds:
    `force`, `torque`, `contact_count`, `stress`, `image`, `clump`); the walls' `wall_offset`
    and `wall_force` (walls x D), `wall_torque` (walls in 2D, walls x 3 in 3D); `hole_counts`;
    sub-groups (`contacts`, `bodies`).

    `f["force"]` raises KeyError naming the file and the datasets present, `f.get("force")`
    gives None; `f.fields` lists the per-grain datasets. Data are read from the file on first
    use and kept; the file is not held open between reads (a run may write it again).
    """

    def __init__(self, result, index, name, time, step, count, off_grid):
        self._result = result
        self.index = index
        self.name = name
        self.time = time
        self.step = step
        self.count = count
        self.off_grid = off_grid
        self._scanned = False
        self._grain = None  # per-grain dataset names
        self._globals = None
        self._groups = None
        self._order = None
        self._cache = {}
        self._group_cache = {}

    # ---- file access ----
    @property
    def path(self):
        return "%s:/frames/%s" % (self._result.h5_path, self.name)

    def _h5(self):
        return h5py.File(self._result.h5_path, "r")

    def _scan(self):
        if self._scanned:
            return
        with self._h5() as f:
            g = f["frames"][self.name]
            datasets = [k for k in g.keys() if isinstance(g[k], h5py.Dataset)]
            groups = [k for k in g.keys() if isinstance(g[k], h5py.Group)]
            grain = None
            if "layout" in g.attrs:
                grain = _layout_grain_fields(_text(g.attrs["layout"]))
                grain = [k for k in grain if k in datasets]
            # Datasets the layout does not name (or no layout): per grain when they have a row
            # per grain and are not one of the known globals.
            extra = [
                k
                for k in datasets
                if k not in (grain or [])
                and k not in _GLOBALS
                and g[k].ndim >= 1
                and g[k].shape[0] == self.count
            ]
            self._grain = (grain or []) + extra
            self._globals = [k for k in datasets if k not in self._grain]
            self._groups = groups
            if "id" in g and g["id"].shape[0] == self.count:
                self._order = np.argsort(_checked(g["id"]).reshape(-1), kind="stable")
        self._scanned = True

    def _finish(self, key, a):
        """Sorts a per-grain array by id; shapes the walls' globals as walls x D (wall_offset,
        wall_force) and walls x 3 (wall_torque in 3D)."""
        if key in self._grain:
            return a[self._order] if self._order is not None else a
        d = self._result.dimension
        cols = {"wall_offset": d, "wall_force": d, "wall_torque": 3 if d == 3 else 0}.get(key)
        if cols and a.size % cols == 0:
            return a.reshape(-1, cols)
        return a

    def _read(self, key):
        with self._h5() as f:
            a = _checked(f["frames"][self.name][key])
        return self._finish(key, a)

    # ---- datasets ----
    @property
    def fields(self):
        """The per-grain datasets of this frame."""
        self._scan()
        return list(self._grain)

    @property
    def globals(self):
        """The frame's datasets that are not per grain (wall_offset, hole_counts)."""
        self._scan()
        return list(self._globals)

    @property
    def groups(self):
        """The frame's sub-groups (contacts, bodies)."""
        self._scan()
        return list(self._groups)

    def __contains__(self, key):
        self._scan()
        return key in self._grain or key in self._globals or key in self._groups

    def __getitem__(self, key):
        self._scan()
        if key in self._cache:
            return self._cache[key]
        if key in self._groups:
            return self.group(key)
        if key not in self._grain and key not in self._globals:
            raise KeyError(
                "%s: no dataset '%s' (it has: %s)"
                % (self.path, key, ", ".join(self._grain + self._globals + self._groups))
            )
        a = self._read(key)
        self._cache[key] = a
        return a

    def get(self, key, default=None):
        return self[key] if key in self else default

    def __getattr__(self, key):
        if key.startswith("_"):
            raise AttributeError(key)
        try:
            return self[key]
        except KeyError as e:
            raise AttributeError(str(e)) from None

    def group(self, name):
        """A sub-group as a Group (Contacts for `contacts`), rows sorted by id or (i, j)."""
        self._scan()
        if name in self._group_cache:
            return self._group_cache[name]
        if name not in self._groups:
            raise KeyError(
                "%s: no group '%s' (groups: %s)"
                % (self.path, name, ", ".join(self._groups) or "none")
            )
        with self._h5() as f:
            g = f["frames"][self.name][name]
            order = _sort_order(g)
            data = {}
            count = int(g.attrs["count"]) if "count" in g.attrs else None
            for k in g.keys():
                if not isinstance(g[k], h5py.Dataset):
                    continue
                a = _checked(g[k])
                if order is not None and a.ndim >= 1 and a.shape[0] == len(order):
                    a = a[order]
                data[k] = a
            if count is None:
                count = (
                    len(order)
                    if order is not None
                    else (len(next(iter(data.values()))) if data else 0)
                )
        cls = Contacts if name == "contacts" else Group
        grp = cls("%s/%s" % (self.path, name), name, data, count)
        self._group_cache[name] = grp
        return grp

    @property
    def contacts(self):
        """The frame's contacts (Contacts), or None when the frame has none written."""
        self._scan()
        return self.group("contacts") if "contacts" in self._groups else None

    @property
    def bodies(self):
        """The rigid clump bodies (Group, sorted by body id), or None."""
        self._scan()
        return self.group("bodies") if "bodies" in self._groups else None

    @property
    def dimension(self):
        return self._result.dimension

    def load(self):
        """Reads every per-grain dataset and global now (one pass over the file); returns self."""
        self._scan()
        missing = [k for k in self._grain + self._globals if k not in self._cache]
        if missing:
            with self._h5() as f:
                g = f["frames"][self.name]
                raw = {k: _checked(g[k]) for k in missing}
            for k in missing:
                self._cache[k] = self._finish(k, raw[k])
        return self

    def __repr__(self):
        return "<frame %s: t = %.9g s, step %d, %d grains>" % (
            self.name,
            self.time,
            self.step,
            self.count,
        )


class Frames:
    """The frames of a run in order (a sequence: `frames[0]`, `frames[-1]`, slices, `len`)."""

    def __init__(self, frames):
        self._frames = frames

    def __len__(self):
        return len(self._frames)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return Frames(self._frames[k])
        return self._frames[k]

    def __iter__(self):
        return iter(self._frames)

    @property
    def time(self):
        return np.array([f.time for f in self._frames], dtype=np.float64)

    @property
    def step(self):
        return np.array([f.step for f in self._frames], dtype=np.int64)

    def __repr__(self):
        return "<%d frames>" % len(self._frames)


class Result:
    """A run's output directory, opened by granula.open(DIR).

    frames      the frames in order (Frames of Frame), `times`, `steps` over them
    case        the resolved case (/case in granula.h5) as a dict (tomllib); `case_text` the text
    output      the [output] keys as the run resolved them (defaults filled in), a dict
    dimension   2 or 3
    counters    the hole counters (Counters) or None without holes
    series      DIR/series.csv as a Table of columns, or None when absent
    walls       DIR/walls.csv per wall (Walls), or None when absent
    checkpoint  the path of DIR/checkpoint.h5, or None when absent
    """

    def __init__(self, path):
        path = os.fspath(path)
        self._case = None
        self._series = False
        self._walls = False
        self._counters = False
        self.log = None  # granula.run: the program's standard output
        self.command = None
        if os.path.isdir(path):
            self.dir = path
            self.h5_path = os.path.join(path, H5_NAME)
        else:
            self.dir = os.path.dirname(path) or "."
            self.h5_path = path
        if not os.path.exists(self.h5_path):
            raise FileNotFoundError("%s: no granula output (%s is missing)" % (path, self.h5_path))
        _refuse_unfinished_flush(self.h5_path)
        try:
            f = h5py.File(self.h5_path, "r")
        except OSError as e:
            raise OSError("%s: cannot open as HDF5: %s" % (self.h5_path, e)) from None
        with f:
            if "frames" not in f:
                raise ValueError("%s: no /frames group: not a granula output" % self.h5_path)
            self.dimension = int(f.attrs["dimension"]) if "dimension" in f.attrs else None
            v = f.attrs.get("granula_version")
            self.version = _text(v) if v is not None else None
            self.case_text = _text(f["case"][()]) if "case" in f else None
            ro = f["case"].attrs.get("resolved_output") if "case" in f else None
            self._resolved_output = _text(ro) if ro is not None else None
            names = sorted(f["frames"].keys(), key=lambda s: (len(s), s))
            frames = []
            for k, name in enumerate(names):
                g = f["frames"][name]
                a = g.attrs
                frames.append(
                    Frame(
                        self,
                        k,
                        name,
                        float(a["time"]) if "time" in a else float("nan"),
                        int(a["step"]) if "step" in a else -1,
                        int(a["count"])
                        if "count" in a
                        else (g["id"].shape[0] if "id" in g else 0),
                        bool(a.get("off_grid", 0)),
                    )
                )
            self.frames = Frames(frames)
            self._h5_counters = None
            if "counters" in f and "time" in f["counters"] and "counts" in f["counters"]:
                c = f["counters"]
                t = np.asarray(c["time"][()], dtype=np.float64).reshape(-1)
                n = np.asarray(c["counts"][()]).reshape(len(t), -1) if len(t) else np.zeros((0, 0))
                self._h5_counters = (t, n)
        if self.dimension is None and self.case_text is not None:
            self.dimension = int(self.case.get("simulation", {}).get("dimension", 0)) or None

    # ---- the case ----
    @property
    def case(self):
        """The case as a dict (tomllib.loads of /case); {} when the file holds none."""
        if self._case is None:
            self._case = tomllib.loads(self.case_text) if self.case_text else {}
        return self._case

    @property
    def output(self):
        """The run's [output] with every key resolved, defaults included (the attribute
        resolved_output of /case, as a dict), e.g. `r.output["fields"]`; None for a file written
        before granula stored it."""
        if self._resolved_output is None:
            return None
        return tomllib.loads(self._resolved_output)["output"]

    @property
    def box(self):
        """(domain_min, domain_max) of [simulation] as arrays, or None when the case has none."""
        sim = self.case.get("simulation", {})
        if "domain_min" in sim and "domain_max" in sim:
            return np.asarray(sim["domain_min"], dtype=np.float64), np.asarray(
                sim["domain_max"], dtype=np.float64
            )
        return None

    # ---- frames ----
    @property
    def times(self):
        return self.frames.time

    @property
    def steps(self):
        return self.frames.step

    def frame_at(self, t):
        """The frame whose time is closest to t."""
        if not len(self.frames):
            raise IndexError("%s: no frames" % self.h5_path)
        return self.frames[int(np.argmin(np.abs(self.times - t)))]

    # ---- side files ----
    def _side(self, name):
        p = os.path.join(self.dir, name)
        return p if os.path.exists(p) else None

    @property
    def counters(self):
        """Hole counters: /counters of granula.h5 (written at the end of a run; exact times),
        else DIR/counters.csv (written at every frame: there after a run cut short); None
        without holes."""
        if self._counters is False:
            self._counters = None
            csv_path = self._side("counters.csv")
            if self._h5_counters is not None:
                t, n = self._h5_counters
                names = ["hole_%d" % (h + 1) for h in range(n.shape[1] if n.ndim == 2 else 0)]
                self._counters = Counters(
                    t, np.rint(n).astype(np.int64), names, self.h5_path + ":/counters"
                )
            elif csv_path:
                tab = read_table(csv_path)
                holes = [k for k in tab.columns if k != "time"]
                counts = (
                    np.stack([tab[h] for h in holes], axis=1) if holes else np.zeros((tab.rows, 0))
                )
                self._counters = Counters(tab["time"], counts, holes, csv_path)
        return self._counters

    @property
    def series(self):
        """DIR/series.csv as a Table (columns by name: time, step, grains, ke_trans, ...), or
        None when the run wrote none."""
        if self._series is False:
            p = self._side("series.csv")
            self._series = read_table(p) if p else None
        return self._series

    @property
    def walls(self):
        """DIR/walls.csv split per wall (Walls), or None when the run wrote none."""
        if self._walls is False:
            p = self._side("walls.csv")
            self._walls = Walls(read_table(p)) if p else None
        return self._walls

    @property
    def checkpoint(self):
        return self._side("checkpoint.h5")

    def require(self, what):
        """The series, walls or counters, raising FileNotFoundError (naming the file) when
        the run has none: `r.require("series")`."""
        v = getattr(self, what)
        if v is None:
            files = {
                "series": "series.csv",
                "walls": "walls.csv",
                "counters": "counters.csv or /counters",
            }
            raise FileNotFoundError(
                "%s: no %s in this run's output" % (self.dir, files.get(what, what))
            )
        return v

    def __repr__(self):
        return "<granula result %s: %sD, %d frames>" % (self.dir, self.dimension, len(self.frames))


_JOURNAL_HEADER = 32  # the header of an undo journal (src/io/undo_journal.cpp); more: saved bytes


def _refuse_unfinished_flush(h5_path):
    """A run killed during a flush leaves granula.h5 half rewritten and its undo journals
    (granula.h5.undo.RANK) holding the overwritten bytes: `granula recover DIR` (or a restart)
    writes them back. Until then the file is refused, naming the command."""
    d = os.path.dirname(h5_path) or "."
    prefix = os.path.basename(h5_path) + ".undo."
    for name in sorted(os.listdir(d)):
        p = os.path.join(d, name)
        if name.startswith(prefix) and os.path.isfile(p) and os.path.getsize(p) > _JOURNAL_HEADER:
            raise OSError(
                "%s: its run was killed during a flush (%s holds the bytes the flush overwrote): "
                "`granula recover %s` rolls it back to its last completed flush (a restart does too)"
                % (h5_path, p, d)
            )


def open(path):  # noqa: A001 (granula.open, like h5py.File / builtins.open)
    """Opens a run's output directory (or its granula.h5) as a Result."""
    return Result(path)
