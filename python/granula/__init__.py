"""granula: read and analyse the output of the granula DEM simulator, and run it.

    import granula
    r = granula.open("out")            # DIR/granula.h5 and the CSV files beside it
    f = r.frames[-1]                   # per-grain arrays sorted by id
    phi = granula.packing_fraction(f, lo=(0.05, 0.05), hi=(0.45, 0.3))
    r = granula.run(case_dict, out="out2", ranks=2, until=0.1)

See python/README.md.
"""
from ._result import Contacts, Frame, Frames, Group, Result, open  # noqa: A004
from ._run import DirectoryInUse, RunError, dumps, find_exe, run
from ._tables import Counters, Table, Walls, WallSeries, read_table
from .analysis import (
    ForceDistribution,
    Profile,
    RDF,
    ball_box_volume,
    contact_numbers,
    coordination_number,
    disk_box_area,
    displacement,
    force_distribution,
    packing_fraction,
    rdf,
    unwrapped,
    velocity_profile,
)

__version__ = "0.1.0"

__all__ = [
    "open",
    "run",
    "find_exe",
    "dumps",
    "read_table",
    "RunError",
    "DirectoryInUse",
    "Result",
    "Frame",
    "Frames",
    "Group",
    "Contacts",
    "Counters",
    "Table",
    "Walls",
    "WallSeries",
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
