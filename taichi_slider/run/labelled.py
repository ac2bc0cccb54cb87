"""Labelled data: a :class:`~taichi_slider.Run` and a sweep's table as xarray datasets.

Every variable carries ``units``, ``long_name`` and ``description`` attributes; the
datasets' attributes carry the scene and the summary (JSON text, so that they
survive netCDF).  Units are the model's scaled ones (docs/MODEL.md, eq. 5): time in
``sqrt(m/k)``, displacement in ``f_s/k``, velocity in ``f_s/sqrt(k m)``, energy in
``f_s^2/k``; ``1`` marks a pure number, and words and flags have no ``units``.

xarray is optional (the ``analysis`` extra): it is imported only when a dataset is
built, and its absence is one line of ``ImportError``.  The attribute tables below
need no xarray; those of the scene fields come from the field table
(:data:`taichi_slider.model.fields.FIELDS`).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..model.fields import DISPLACEMENT, ENERGY, FIELDS, TIME, VELOCITY, labelled_attrs

if TYPE_CHECKING:
    import xarray as xr


class Run(Protocol):
    """What the labelled data read of a run: the metrics' run's arrays, its
    ``Cs_f`` and its summary (a :class:`~taichi_slider.run.result.Run`; structural,
    so that this module, which the run's class calls, does not import it)."""

    scene: Any
    t: np.ndarray
    stuck_fraction: np.ndarray
    energy: np.ndarray
    state: Any
    work: np.ndarray | None
    dissipated: np.ndarray | None

    @property
    def cs_f(self) -> np.ndarray: ...

    def summary(self) -> dict[str, Any]: ...


__all__ = [
    "COLUMN_ATTRS",
    "SCENE_ATTRS",
    "run_dataset",
    "scene_attrs",
    "sweep_dataset",
    "xarray",
]


def _attrs(units: str, long_name: str, description: str) -> dict[str, str]:
    """CF-style attributes; no ``units`` for words and flags (``units=""``)."""
    attrs = {"units": units} if units else {}
    return {**attrs, "long_name": long_name, "description": description}


def scene_attrs() -> dict[str, dict[str, str]]:
    """Attributes of the scene fields, as sweep axes and coordinates: from the field
    table (:data:`taichi_slider.model.fields.FIELDS`), as it is now."""
    return {name: labelled_attrs(f) for name, f in FIELDS.items()}


#: Attributes of the scene fields, as sweep axes and coordinates.
SCENE_ATTRS: dict[str, dict[str, str]] = scene_attrs()

#: Attributes of the columns of a sweep's table (``results.nc``).
COLUMN_ATTRS: dict[str, dict[str, str]] = {
    "key": _attrs("", "point", "the point's run directory under points/"),
    "realizations": _attrs("1", "R", "ensemble size of the point"),
    "cs_f_mean": _attrs(
        "1",
        "Cs_f",
        "steady stuck fraction, mean over realizations (from the steady time where "
        "the criterion held, else over the last quarter of the record)",
    ),
    "cs_f_std": _attrs("1", "std of Cs_f", "standard deviation over realizations"),
    "mean_cluster_size": _attrs(
        "blocks",
        "mean cluster size",
        "mean size of the final clusters of slipping blocks, over all clusters of all "
        "realizations (pooled)",
    ),
    "transient_length": _attrs(
        TIME, "transient length", "time until the stuck fraction is steady"
    ),
    "steady_reached": _attrs(
        "", "steady reached", "whether the steady-state criterion held ([sweep.steady])"
    ),
    "energy_change": _attrs(
        "1",
        "energy change",
        "end-point change: max over realizations of |E(T_end)/E(0) - 1| (sweeps "
        "begun before energy_change_end and energy_change_max)",
    ),
    "energy_change_end": _attrs(
        "1",
        "end-point energy change",
        "max over realizations of |E(T_end)/E(0) - 1|",
    ),
    "energy_change_max": _attrs(
        "1",
        "largest energy balance",
        "max over realizations and recorded times of |E - E(0) - W + D| / E(0)",
    ),
    "wall_seconds": _attrs("s", "wall time", "wall-clock time of the point's run"),
}

_SERIES_ATTRS: dict[str, dict[str, str]] = {
    "stuck_fraction": _attrs("1", "Cs", "fraction of stuck blocks Cs(T)"),
    "energy": _attrs(ENERGY, "E", "total energy (springs, kinetic, plate), float64"),
    "work": _attrs(ENERGY, "W", "work done by the driver plate since T = 0"),
    "dissipated": _attrs(ENERGY, "D", "energy dissipated by dynamic friction since T = 0"),
}

_STATE_ATTRS: dict[str, dict[str, str]] = {
    "displacement": _attrs(DISPLACEMENT, "X", "final displacement of each block"),
    "velocity": _attrs(VELOCITY, "V", "final velocity of each block"),
    "slipping": _attrs("", "slipping", "final flag: true where the block slips"),
}


def xarray() -> Any:
    """The ``xarray`` module, or ``ImportError`` in one line saying how to get it."""
    try:
        import xarray as xr
    except ImportError:
        raise ImportError(
            "labelled data needs xarray: pip install xarray (or taichi-slider[analysis])"
        ) from None
    return xr


def run_dataset(run: Run) -> xr.Dataset:
    """A run as an :class:`xarray.Dataset` (:meth:`taichi_slider.Run.to_xarray`).

    Parameters
    ----------
    run : Run

    Returns
    -------
    xarray.Dataset
        Coordinates ``time`` (nT,), ``realization`` (R,), and ``block`` (N,) for a
        chain or ``row`` and ``column`` (L,) for an array.  Variables:
        ``stuck_fraction`` and ``energy`` (and ``work``, ``dissipated`` where the
        scene has a plate or friction), shape (R, nT); ``cs_f`` (R,); the final
        ``displacement``, ``velocity`` and ``slipping`` (bool), shape (R, N) or
        (R, L, L).  Attributes: ``scene`` and ``summary`` (JSON text, as in
        ``summary.json``), and the main numbers as plain scalars.
    """
    from .summary import summary_json

    xr = xarray()
    scene = run.scene
    lattice = ("block",) if scene.dim == 1 else ("row", "column")
    coords: dict[str, Any] = {
        "time": ("time", np.asarray(run.t), _attrs(TIME, "T", "recorded time")),
        "realization": (
            "realization",
            np.arange(scene.realizations),
            _attrs("1", "realization", "index r of the realization (seed [seed, r])"),
        ),
    }
    for name in lattice:
        coords[name] = (name, np.arange(scene.size), _attrs("1", name, "block index"))
    series = {
        name: (("realization", "time"), values, _SERIES_ATTRS[name])
        for name, values in (
            ("stuck_fraction", run.stuck_fraction),
            ("energy", run.energy),
            ("work", run.work),
            ("dissipated", run.dissipated),
        )
        if values is not None
    }
    state = {
        name: (("realization", *lattice), np.asarray(values), _STATE_ATTRS[name])
        for name, values in (
            ("displacement", run.state.x),
            ("velocity", run.state.v),
            ("slipping", np.asarray(run.state.slipping, dtype=bool)),
        )
    }
    summary = json.loads(summary_json(run.summary()))
    cs_f = (
        ("realization",),
        run.cs_f,
        _attrs(
            "1", "Cs_f", f"steady stuck fraction per realization ({summary['cs_f_from']})"
        ),
    )
    attrs = {
        "title": f"taichi-slider run: {describe(scene)}",
        "scene": json.dumps(scene.to_dict()),
        "summary": json.dumps(summary),
        **{
            k: summary[k]
            for k in ("version", "cs_f_mean", "cs_f_std", "energy_relative_change")
            if summary.get(k) is not None
        },
    }
    return xr.Dataset({**series, "cs_f": cs_f, **state}, coords=coords, attrs=attrs)


def describe(scene: Any) -> str:
    """A scene in brief: ``1D periodic N=4096, μ=2, verlet dt=0.025``."""
    lattice = f"N={scene.size}" if scene.dim == 1 else f"{scene.size}x{scene.size}"
    extra = "".join(
        f", {name}={getattr(scene, name):g}"
        for name in ("k_plate", "v_plate", "f_dynamic")
        if getattr(scene, name)
    )
    return (
        f"{scene.dim}D {scene.bc} {lattice}, μ={scene.mu:g}, "
        f"{scene.integrator} dt={scene.dt:g}{extra}"
    )


def sweep_dataset(
    rows: Sequence[dict[str, Any]],
    names: Sequence[str],
    axes: dict[str, list] | None = None,
    attrs: dict[str, Any] | None = None,
    columns: Sequence[str] | None = None,
) -> xr.Dataset:
    """A sweep's table as a dataset: over the grid's axes, or over its points.

    Parameters
    ----------
    rows : sequence of dict
        One row per point (:func:`taichi_slider.sweep.point_row`): the swept fields,
        ``key`` and the :data:`COLUMN_ATTRS` columns.
    names : sequence of str
        The swept fields.
    axes : dict of str to list, optional
        The grid's axes (name to values, in the sweep file's order).  Without them
        (a list of points) the dataset has one dimension, ``point``.
    attrs : dict, optional
        The dataset's attributes.
    columns : sequence of str, optional
        The table's columns besides the swept fields and ``key`` (each one of
        :data:`COLUMN_ATTRS`); default: those of :data:`COLUMN_ATTRS` that every row
        has (a sweep's columns depend on its metrics version).

    Returns
    -------
    xarray.Dataset
        Each column with its own dtype (counts int, ``steady_reached`` bool, the rest
        float), and ``units``, ``long_name`` and ``description`` attributes.  A
        grid's variables have shape ``(len(axis) for axis in axes)``, with the
        point's directory name in ``key``; a list's have shape (points,), over the
        coordinate ``point`` (the keys), with the swept fields as coordinates.
    """
    xr = xarray()
    if columns is None:
        columns = [c for c in COLUMN_ATTRS if c != "key" and all(c in row for row in rows)]
    table = xr.Dataset(
        {
            name: ("point", _column(rows, name), COLUMN_ATTRS[name])
            for name in ["key", *columns]
        },
        coords={
            name: ("point", [r[name] for r in rows], SCENE_ATTRS.get(name, {}))
            for name in names
        },
        attrs=attrs or {},
    )
    if not axes:
        return table.assign_coords(point=table["key"].values).drop_vars("key")
    if len(axes) == 1:
        grid = table.swap_dims(point=next(iter(axes)))
    else:
        grid = table.set_index(point=list(axes)).unstack("point")
    grid = grid.reindex({name: list(values) for name, values in axes.items()})
    for name in axes:
        grid[name].attrs.update(SCENE_ATTRS.get(name, {}))
    return grid


def _column(rows: Sequence[dict[str, Any]], name: str) -> np.ndarray:
    """A column with its dtype: bool flags, integer counts, floats otherwise."""
    values = [r[name] for r in rows]
    if name == "steady_reached":
        return np.array(values, dtype=bool)
    if name == "realizations":
        return np.array(values, dtype=np.int64)
    if name == "key":
        return np.array(values, dtype=str)
    return np.array(values, dtype=np.float64)
