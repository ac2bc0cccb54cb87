"""Parameter sweeps: many scenes, run resumably, on one machine or a Dask cluster.

A sweep file is TOML::

    [scene]                    # the base scene (every Scene field)
    dim = 1
    size = 4096
    t_end = 2000
    realizations = 25          # one ensemble, one engine per point

    [sweep]
    mu = [2, 4, 8, 16, 32]     # every list is an axis of the grid (Cartesian product)
    # points = [{mu = 2, size = 1024}, {mu = 8}]   # or an explicit list instead
    checkpoint_interval = 500  # time between checkpoints of a running point

    [sweep.steady]             # optional: run each point on until steady (UntilSteady)
    window = 500
    t_cap = 20000

Each point is saved as a run directory (:meth:`taichi_slider.Run.save`) under
``DIR/points/<key>``; a point whose run directory exists is finished and skipped.  A
running point checkpoints into ``DIR/checkpoints/<key>.npz`` and resumes from it, bit
for bit.  When all points are done the sweep writes ``DIR/results.csv`` and
``DIR/results.nc`` (an xarray dataset over the grid's axes), the plots
``DIR/cs_f.png`` and ``DIR/cluster_size.png`` (with a fitted power law) and
``DIR/sweep.json`` (the sweep, the fits, how it ran, and ``metrics_version``: which
definitions of :mod:`taichi_slider.run.metrics` the table's columns are; a folder
resumes with the version it was begun with, :data:`COLUMNS_BY_VERSION`).

Execution: sequential, a local process pool (``workers``), or a Dask distributed
scheduler (``scheduler``); each worker process initialises Taichi once.

The package: :mod:`.definition` (the file read into points), :mod:`.execute`
(running them), :mod:`.results` (the record, the table, the dataset, the plots).
"""

from __future__ import annotations

from .definition import (
    COLUMNS,
    COLUMNS_BY_VERSION,
    MANY_POINTS,
    MAX_POINTS,
    METRICS_VERSION,
    RESULTS_CSV,
    RESULTS_NC,
    SCENE_FIELDS,
    STEADY_KEYS,
    SWEEP_JSON,
    SWEEP_KEYS,
    Point,
    Sweep,
    SweepError,
)
from .execute import (
    Task,
    check_sweep_output,
    point_row,
    run_point,
    run_sweep,
)
from .results import (
    power_law,
    write_results,
    written,
)

__all__ = [
    "COLUMNS",
    "COLUMNS_BY_VERSION",
    "MANY_POINTS",
    "MAX_POINTS",
    "METRICS_VERSION",
    "RESULTS_CSV",
    "RESULTS_NC",
    "SCENE_FIELDS",
    "STEADY_KEYS",
    "SWEEP_JSON",
    "SWEEP_KEYS",
    "Point",
    "Sweep",
    "SweepError",
    "Task",
    "check_sweep_output",
    "point_row",
    "power_law",
    "run_point",
    "run_sweep",
    "write_results",
    "written",
]
