"""CSV tables of a run: a header line of column names, then one row per sample."""
import csv
import os

import numpy as np


class Table(dict):
    """Columns of a CSV file as numpy arrays, keyed by the header's names, in file order.

    granula's counts (the columns `step`, `grains`, `contacts`, `wall_contacts`,
    `region_grains`, `wall`, `total` and `hole_K`) are int64 where every entry is a whole
    number; every other numeric column is float64 (a real quantity stays float64 in a run where
    it happens to be 0 throughout); any other (a wall's name) an array of str. `len(t)` is the
    number of columns; `t.rows` the number of rows.
    """

    def __init__(self, columns, path=None):
        super().__init__(columns)
        self.path = path

    @property
    def columns(self):
        return list(self.keys())

    @property
    def rows(self):
        for v in self.values():
            return len(v)
        return 0

    def select(self, mask):
        """The rows where mask (a boolean array over the rows, or indices) holds."""
        return Table({k: v[mask] for k, v in self.items()}, self.path)

    def structured(self):
        """The table as a numpy structured array (one record a row)."""
        dtype = [(k, v.dtype) for k, v in self.items()]
        out = np.empty(self.rows, dtype=dtype)
        for k, v in self.items():
            out[k] = v
        return out

    def __repr__(self):
        name = os.path.basename(self.path) if self.path else "Table"
        return "<%s: %d rows, columns %s>" % (name, self.rows, ", ".join(self.keys()))


_COUNTS = {"step", "grains", "contacts", "wall_contacts", "region_grains", "wall", "total"}


def _is_count(name):
    return name in _COUNTS or (name.startswith("hole_") and name[5:].isdigit())


def _column(values, name=None):
    if name is None or _is_count(name):
        try:
            return np.array([int(v) for v in values], dtype=np.int64)
        except ValueError:
            pass
    try:
        return np.array([float(v) for v in values], dtype=np.float64)
    except ValueError:
        return np.array(values, dtype=str)


def read_table(path):
    """Reads a CSV file with a header line into a Table. Raises FileNotFoundError when the
    file is absent and ValueError (naming the file and the line) when a row has another
    number of fields than the header."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows = [r for r in rows if r]  # a trailing empty line
    if not rows:
        raise ValueError("%s: empty file (no header line)" % path)
    head = [h.strip() for h in rows[0]]
    if len(set(head)) != len(head):
        raise ValueError("%s:1: repeated column names in the header %s" % (path, head))
    body = rows[1:]
    for k, r in enumerate(body):
        if len(r) != len(head):
            raise ValueError(
                "%s:%d: %d fields, the header has %d" % (path, k + 2, len(r), len(head))
            )
    cols = {}
    for c, name in enumerate(head):
        cols[name] = _column([r[c].strip() for r in body], name) if body else np.zeros(0)
    return Table(cols, path)


class WallSeries(Table):
    """One wall's rows of walls.csv, over time: columns time, step, fx, fy[, fz], then the
    torque tz (2D) or tx, ty, tz (3D); `force` (samples x D) and `torque` (samples x 1 or 3)
    stack them."""

    def __init__(self, columns, path, index, name):
        super().__init__(columns, path)
        self.index = index
        self.name = name

    @property
    def time(self):
        return self["time"]

    @property
    def force(self):
        keys = [k for k in ("fx", "fy", "fz") if k in self]
        return np.stack([self[k] for k in keys], axis=1)

    @property
    def torque(self):
        keys = [k for k in ("tx", "ty", "tz") if k in self]
        return np.stack([self[k] for k in keys], axis=1)

    def __repr__(self):
        return "<wall %d '%s': %d samples>" % (self.index, self.name, self.rows)


class Walls:
    """walls.csv (time, step, wall, name, forces and torques; one row per wall per sample),
    split per wall: `walls[0]`, `walls["floor"]` give a WallSeries, `len(walls)` the number of
    walls, `walls.names` their names by index."""

    def __init__(self, table):
        for k in ("wall", "time"):
            if k not in table:
                raise ValueError(
                    "%s: no column '%s' (columns: %s)" % (table.path, k, table.columns)
                )
        self.table = table
        self.path = table.path
        idx = np.asarray(table["wall"], dtype=np.int64)
        names = table["name"] if "name" in table else None
        self._series = []
        for w in np.unique(idx):
            rows = np.nonzero(idx == w)[0]
            rows = rows[np.argsort(table["time"][rows], kind="stable")]
            cols = {k: v[rows] for k, v in table.items() if k not in ("wall", "name")}
            name = str(names[rows[0]]) if names is not None and len(rows) else str(w)
            self._series.append(WallSeries(cols, table.path, int(w), name))

    @property
    def names(self):
        return [s.name for s in self._series]

    def __len__(self):
        return len(self._series)

    def __iter__(self):
        return iter(self._series)

    def __getitem__(self, key):
        if isinstance(key, str):
            hits = [s for s in self._series if s.name == key]
            if not hits:
                raise KeyError("%s: no wall named '%s' (walls: %s)" % (self.path, key, self.names))
            if len(hits) > 1:
                raise KeyError(
                    "%s: %d walls are named '%s'; index them by number (%s)"
                    % (self.path, len(hits), key, [s.index for s in hits])
                )
            return hits[0]
        for s in self._series:
            if s.index == key:
                return s
        raise KeyError(
            "%s: no wall %r (walls: %s)" % (self.path, key, [s.index for s in self._series])
        )

    def __repr__(self):
        return "<walls.csv: %d walls %s>" % (len(self), self.names)


class Counters:
    """The hole counters: `time` (samples), `counts` (samples x holes, grains counted through
    each hole so far), `names` (hole_1, ...), `total` (samples)."""

    def __init__(self, time, counts, names, source):
        self.time = np.asarray(time, dtype=np.float64).reshape(-1)
        self.counts = np.asarray(counts).reshape(len(self.time), -1)
        self.names = list(names)
        self.source = source

    @property
    def total(self):
        return self.counts.sum(axis=1)

    @property
    def holes(self):
        return self.counts.shape[1]

    def __getitem__(self, name):
        if name == "time":
            return self.time
        if name in self.names:
            return self.counts[:, self.names.index(name)]
        raise KeyError("no counter '%s' (counters: %s)" % (name, self.names))

    def __repr__(self):
        return "<counters from %s: %d samples, %d holes>" % (
            self.source,
            len(self.time),
            self.holes,
        )
