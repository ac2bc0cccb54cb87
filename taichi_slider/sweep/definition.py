"""A sweep's definition: its file read into a grid or a list of points, each a
validated :class:`~taichi_slider.Scene` (:class:`Sweep`).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model.checks import is_number
from ..model.files import read_toml, scene_fields
from ..model.scene import MAX_STEPS, Scene, did_you_mean
from ..run.record import UntilSteady

_LOG = logging.getLogger("taichi_slider.sweep")

SWEEP_KEYS = {"points", "checkpoint_interval", "steady"}
STEADY_KEYS = {f.name for f in dataclasses.fields(UntilSteady)}
RESULTS_CSV = "results.csv"
RESULTS_NC = "results.nc"
SWEEP_JSON = "sweep.json"
#: The version of the definitions behind the table's columns (the metrics of
#: :mod:`taichi_slider.run.metrics`), recorded in ``sweep.json`` as
#: ``metrics_version``: a folder resumes with the version it was begun with, and one
#: without the record (begun before it) with version 1.
METRICS_VERSION = 2
#: Columns of the table besides the swept fields, by metrics version.  Version 1's
#: ``energy_change`` is the end-point change; version 2 names it
#: ``energy_change_end`` and adds the largest energy balance, ``energy_change_max``.
#: ``mean_cluster_size`` is the pooled mean (over all clusters of all realizations:
#: Fig. 9's n-bar) in both.
COLUMNS_BY_VERSION = {
    1: (
        "realizations",
        "cs_f_mean",
        "cs_f_std",
        "mean_cluster_size",
        "transient_length",
        "steady_reached",
        "energy_change",
        "wall_seconds",
    ),
    2: (
        "realizations",
        "cs_f_mean",
        "cs_f_std",
        "mean_cluster_size",
        "transient_length",
        "steady_reached",
        "energy_change_end",
        "energy_change_max",
        "wall_seconds",
    ),
}
#: Columns of the table of a sweep begun now.
COLUMNS = COLUMNS_BY_VERSION[METRICS_VERSION]
#: The most points a sweep may have (a grid's, counted from its axes' lengths before
#: any point is built, or a list's).
MAX_POINTS = 100_000
#: A sweep of this many points or more says so while its points are built.
MANY_POINTS = 5_000


class SweepError(ValueError):
    """A bad sweep file: one line naming what is wrong."""


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its key (directory name), overrides and scene."""

    key: str
    values: dict
    scene: Scene


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base scene and the points; see the module docstring."""

    base: dict
    axes: dict  # name -> list of values (grid), empty for a list sweep
    points: tuple  # of Point
    until: UntilSteady | None = None
    checkpoint_interval: float | None = None
    source: str = ""

    @property
    def names(self) -> list[str]:
        """The swept fields, in order."""
        if self.axes:
            return list(self.axes)
        return list(dict.fromkeys(k for p in self.points for k in p.values))

    @classmethod
    def from_toml(cls, path: str | os.PathLike, progress: bool = False) -> Sweep:
        """The sweep of a sweep file (see :meth:`from_dict`)."""
        path = Path(path)
        if not path.is_file():
            raise SweepError(f"{path}: no such sweep file")
        try:
            data = read_toml(path)
        except ValueError as error:
            raise SweepError(str(error)) from None
        return cls.from_dict(
            _resolve_initial_files(data, path.parent), source=str(path), progress=progress
        )

    @classmethod
    def from_dict(cls, data: dict, source: str = "sweep", progress: bool = False) -> Sweep:
        """Validate everything before anything runs; :class:`SweepError` otherwise.

        At most :data:`MAX_POINTS` points (a grid's counted before they are built).
        A sweep of :data:`MANY_POINTS` or more says so in an INFO record before its
        points are built and checked, and with ``progress`` shows a bar over them.
        """
        unknown = sorted(set(data) - {"scene", "sweep"})
        if unknown:
            shown = ", ".join(
                did_you_mean(name.lower(), ("scene", "sweep"), f"[{name}]")
                for name in unknown
            )
            raise SweepError(
                f"{source}: unknown table(s) or key(s) {shown}; "
                f"a sweep file has [scene] and [sweep]"
            )
        for table in ("scene", "sweep"):
            if table in data and not isinstance(data[table], dict):
                raise SweepError(f"{source}: {table} = {data[table]!r}: must be a table")
        base = dict(data.get("scene", {}))
        spec = dict(data.get("sweep", {}))
        if not spec:
            raise SweepError(f"{source}: no [sweep] table: nothing to sweep")
        for name in base:
            if name not in SCENE_FIELDS:
                raise SweepError(f"{source}: [scene] has unknown field {_unknown(name)}")
        try:  # a table or an array where one value belongs
            scene_fields(base, source, "[scene]")
        except ValueError as error:
            raise SweepError(str(error)) from None
        until = _until(spec.pop("steady", None), source)
        interval = _interval(spec.pop("checkpoint_interval", None), source)
        listed = spec.pop("points", None)
        axes = _axes(spec, source)
        combos = _combinations(axes, listed, source)
        many = len(combos) >= MANY_POINTS
        if many:
            _LOG.info("%s: building and checking %d points", source, len(combos))
        bar = _points_bar(len(combos), progress and many, "checking points")
        points = []
        try:
            for i, values in enumerate(combos):
                try:
                    scene = Scene.from_dict({**base, **values})
                except (TypeError, ValueError) as error:
                    raise SweepError(
                        f"{source}: point {i} ({_describe(values)}): {error}"
                    ) from None
                points.append(Point(_key(i, values), values, scene))
                if bar is not None and i % 1000 == 999:
                    bar.update(1000)
            if bar is not None:
                bar.update(len(combos) % 1000)
        finally:
            if bar is not None:
                bar.close()
        _refuse_duplicates(points, source)
        _check_cap(points, until, source)
        _check_initial_files(points, source)
        return cls(
            base=base,
            axes=axes,
            points=tuple(points),
            until=until,
            checkpoint_interval=interval,
            source=source,
        )


SCENE_FIELDS = {f.name for f in dataclasses.fields(Scene)}


def _unknown(name: str) -> str:
    """An unknown field's name, quoted, with the closest scene field (difflib)."""
    return did_you_mean(name, SCENE_FIELDS, repr(name))


def _axes(spec: dict, source: str) -> dict[str, list]:
    """The grid's axes: every remaining ``[sweep]`` key, a non-empty list of values."""
    axes = {}
    for name, values in spec.items():
        if name not in SCENE_FIELDS and isinstance(values, dict):
            # A table [sweep.NAME]: steady is the only one (read before the axes).
            hint = (
                " (did you mean [sweep.steady]?)"
                if did_you_mean(name, ["steady"], "")
                else ""
            )
            raise SweepError(
                f"{source}: unknown table [sweep.{name}]{hint}: a sweep file has the "
                f"tables [scene], [sweep] and [sweep.steady]"
            )
        if name not in SCENE_FIELDS:
            raise SweepError(
                f"{source}: [sweep] has unknown field {_unknown(name)} "
                f"(scene fields: {', '.join(sorted(SCENE_FIELDS))})"
            )
        if not isinstance(values, list):
            raise SweepError(
                f"{source}: [sweep] {name} = {values!r}: must be a list "
                f"of values (an axis of the grid)"
            )
        if not values:
            raise SweepError(f"{source}: [sweep] {name} = []: empty grid")
        axes[name] = values
    return axes


def _combinations(axes: dict[str, list], listed: Any, source: str) -> list[dict]:
    """The points' overrides: the grid's Cartesian product, or the listed points."""
    if listed is not None and axes:
        raise SweepError(
            f"{source}: [sweep] has both points and grid axes ({', '.join(axes)}): use one"
        )
    if listed is None and not axes:
        raise SweepError(f"{source}: [sweep] names no field to sweep")
    if listed is None:
        count = math.prod(len(values) for values in axes.values())
        if count > MAX_POINTS:
            sizes = " x ".join(f"{len(v)} ({name})" for name, v in axes.items())
            raise SweepError(
                f"{source}: [sweep] a grid of {sizes} = {count} points: more than "
                f"{MAX_POINTS}; split it into several sweep files"
            )
        return [dict(zip(axes, values)) for values in itertools.product(*axes.values())]
    if (
        not isinstance(listed, list)
        or not listed
        or not all(isinstance(p, dict) for p in listed)
    ):
        raise SweepError(
            f"{source}: [sweep] points must be a non-empty list of "
            f"tables, e.g. points = [{{mu = 2}}, {{mu = 4}}]"
        )
    if len(listed) > MAX_POINTS:
        raise SweepError(
            f"{source}: [sweep] points lists {len(listed)} points: more than "
            f"{MAX_POINTS}; split it into several sweep files"
        )
    for i, p in enumerate(listed):
        for name in p:
            if name not in SCENE_FIELDS:
                raise SweepError(f"{source}: point {i} has unknown field {_unknown(name)}")
    return [dict(p) for p in listed]


def _until(steady: Any, source: str) -> UntilSteady | None:
    """The ``[sweep.steady]`` table as :class:`UntilSteady` (None without one)."""
    if steady is None:
        return None
    if not isinstance(steady, dict):
        raise SweepError(f"{source}: [sweep.steady] must be a table")
    bad = sorted(set(steady) - STEADY_KEYS)
    if bad:
        raise SweepError(
            f"{source}: [sweep.steady] has unknown key(s) "
            f"{', '.join(bad)}; known: {', '.join(sorted(STEADY_KEYS))}"
        )
    try:
        until = UntilSteady(**steady)
    except (TypeError, ValueError) as error:
        raise SweepError(f"{source}: [sweep.steady]: {error}") from None
    if not math.isfinite(until.t_cap):
        raise SweepError(
            f"{source}: [sweep.steady] t_cap: required, a finite time at which a point "
            f"that is not steady by then stops (e.g. t_cap = {20 * until.window:g}, "
            f"20 windows)"
        )
    if until.window > until.t_cap:
        raise SweepError(
            f"{source}: [sweep.steady] window = {until.window:g}: longer than "
            f"t_cap = {until.t_cap:g}: no point could be found steady before the cap"
        )
    return until


def _check_cap(points: list[Point], until: UntilSteady | None, source: str) -> None:
    """A point that runs on to ``t_cap`` stays within the bound on its steps."""
    if until is None:
        return
    for i, point in enumerate(points):
        if until.t_cap / point.scene.dt > MAX_STEPS:
            raise SweepError(
                f"{source}: [sweep.steady] t_cap = {until.t_cap:g}: point {i} "
                f"({_describe(point.values)}) would take t_cap / dt = "
                f"{until.t_cap / point.scene.dt:.0e} steps of dt = {point.scene.dt:g}: "
                f"more than {MAX_STEPS:.0e}; use a shorter t_cap"
            )


def _interval(interval: Any, source: str) -> float | None:
    """``checkpoint_interval``: a finite time > 0, or None."""
    if interval is not None and not (is_number(interval) and interval > 0):
        raise SweepError(
            f"{source}: [sweep] checkpoint_interval = {interval!r}: must "
            f"be a finite number > 0"
        )
    return interval


def _resolve_initial_files(data: dict, folder: Path) -> dict:
    """A relative ``initial_file`` (in ``[scene]`` or a point) is the sweep file's
    neighbour, as in a scene file."""

    def resolved(table):
        name = table.get("initial_file") if isinstance(table, dict) else None
        if isinstance(name, str) and name and not Path(name).is_absolute():
            return dict(table, initial_file=str(folder / name))
        return table

    data = dict(data)
    if isinstance(data.get("scene"), dict):
        data["scene"] = resolved(data["scene"])
    spec = data.get("sweep")
    if isinstance(spec, dict):
        spec = dict(spec)
        if isinstance(spec.get("initial_file"), list):
            spec["initial_file"] = [
                resolved({"initial_file": v})["initial_file"] for v in spec["initial_file"]
            ]
        if isinstance(spec.get("points"), list):
            spec["points"] = [resolved(p) for p in spec["points"]]
        data["sweep"] = spec
    return data


def _refuse_duplicates(points: list[Point], source: str) -> None:
    """Two points with the same scene would run twice and collide in the tables."""
    seen: dict[tuple, int] = {}
    for i, point in enumerate(points):
        key = tuple(point.scene.to_dict().values())  # scalars, in the fields' order
        if key in seen:
            raise SweepError(
                f"{source}: points {seen[key]} ({_describe(points[seen[key]].values)}) "
                f"and {i} ({_describe(point.values)}) are the same scene: "
                f"list each value once"
            )
        seen[key] = i


def _check_initial_files(points: list[Point], source: str) -> None:
    """Every ``initial = "file"`` point's file loads and fits its scene, now."""
    from ..model.initial import file_state

    for i, point in enumerate(points):
        if point.scene.initial == "file":
            try:
                file_state(point.scene)
            except (OSError, ValueError) as error:
                raise SweepError(
                    f"{source}: point {i} ({_describe(point.values)}): {error}"
                ) from None


def _describe(values: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in values.items())


def _key(index: int, values: dict) -> str:
    text = "-".join(f"{k}{v}" for k, v in values.items())
    return f"p{index:03d}-" + re.sub(r"[^A-Za-z0-9._=+-]", "_", text)[:80]


def _points_bar(total: int, enabled: bool, label: str):
    """The bar over the points, labelled with the sweep's name."""
    from ..io.progress import bar

    return bar(total, desc=label, unit="point", enabled=enabled)
