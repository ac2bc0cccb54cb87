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
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import itertools
import json
import logging
import math
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .io.outputs import (
    OutputError,
    check_output,
    check_path,
    foreign_entries,
    is_run_dir,
    is_sweep_dir,
    marked,
    protected,
    remove_path,
    remove_stale_temporaries,
    replace_atomically,
    set_aside,
    write_marker,
    write_text_atomically,
    writing,
)
from .model.checks import is_number
from .model.files import read_toml, scene_fields
from .model.scene import MAX_STEPS, Scene, did_you_mean
from .run import metrics
from .run.checkpoint import finished_run_problem
from .run.record import UntilSteady
from .run.result import Run
from .run.simulate import simulate
from .run.workers import run_on_dask, run_on_pool

_LOG = logging.getLogger(__name__)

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
    from .model.initial import file_state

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


# ---------------------------------------------------------------------- one point
@dataclass(frozen=True)
class Task:
    """What a worker needs to run one point (picklable)."""

    out: str
    key: str
    scene: dict
    until: dict | None
    checkpoint_interval: float | None
    arch: str


def run_point(task: Task) -> dict:
    """Run one point (or find it done) and return its table row.

    Runs in whichever process executes it: Taichi is initialised there once (later
    points reuse it).  A finished point whose files do not load (or belong to another
    scene) is set aside and run again; a damaged checkpoint is set aside and the point
    restarts.  The run is saved atomically; its checkpoint is removed after.
    """
    from .solvers.taichi.runtime import ensure_initialized

    out = Path(task.out)
    done = out / "points" / task.key
    scene = Scene.from_dict(task.scene)
    if done.exists() or done.is_symlink():
        why = _finished_point_problem(done, scene)
        if why is None:
            return {"key": task.key, "status": "skipped"}
        set_aside(done, why)
    if scene.integrator != "exact":
        ensure_initialized(task.arch)
    checkpoint = out / "checkpoints" / f"{task.key}.npz"
    until = UntilSteady(**task.until) if task.until else None
    run = simulate(
        scene,
        until_steady=until,
        checkpoint=checkpoint,
        checkpoint_every=task.checkpoint_interval,
    )
    resumed = run.info.get("resumed_from_checkpoint", False)
    run.info["sweep_point"] = task.key
    run.save(done)
    checkpoint.unlink(missing_ok=True)
    return {"key": task.key, "status": "resumed" if resumed else "ran"}


def _finished_point_problem(done: Path, scene: Scene) -> str | None:
    """Why a point's run directory cannot be used as finished, or None."""
    if done.is_symlink() or not done.is_dir():
        return "not a run directory"
    try:
        run = Run.load(done)
    except ValueError as error:
        return f"damaged run ({' '.join(str(error).split())})"
    if run.scene != scene:
        return "a run of another scene"
    return finished_run_problem(run)


def point_row(point: Point, run: Run, metrics_version: int = METRICS_VERSION) -> dict:
    """The table row of a finished point: the swept fields, ``key`` and the columns
    of ``metrics_version`` (:data:`COLUMNS_BY_VERSION`), each with its definition in
    :mod:`taichi_slider.run.metrics`."""
    per = metrics.cs_f(run)
    steady = run.info.get("steady")
    values = {
        "realizations": point.scene.realizations,
        "cs_f_mean": float(per.mean()),
        "cs_f_std": float(per.std()),
        "mean_cluster_size": metrics.mean_cluster_size_pooled(run),
        "transient_length": metrics.transient_length(run),
        "steady_reached": bool(steady and steady.get("reached")),
        "energy_change": metrics.energy_change_end(run),
        "energy_change_end": metrics.energy_change_end(run),
        "energy_change_max": metrics.energy_change_max(run),
        "wall_seconds": run.wall_seconds,
    }
    row = {
        name: point.values.get(name, getattr(point.scene, name)) for name in point.values
    }
    row["key"] = point.key
    row.update((name, values[name]) for name in COLUMNS_BY_VERSION[metrics_version])
    return row


# ---------------------------------------------------------------------- the sweep
def run_sweep(
    sweep: Sweep,
    out: str | os.PathLike,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    arch: str = "cpu",
    progress: bool = False,
    log: Callable[[str], None] | None = None,
    overwrite: bool = False,
    security: Any = None,
) -> list[dict]:
    """Run every unfinished point of ``sweep`` into ``out`` and write the results.

    Parameters
    ----------
    sweep : Sweep
    out : path
        Sweep directory (created; reused to resume).  A folder that is not empty and
        not a sweep directory is refused; so is a sweep directory of another sweep
        (a point of the same name with another scene, or other steady-state rules),
        unless ``overwrite``.
    workers : int
        Local worker processes (1: run here, sequentially).  The workers end when
        this process ends, whatever ends it.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:port``, or
        ``tls://host:port`` with ``security``); the points become tasks on its
        workers, which must see ``out`` (a shared filesystem).  Run the workers with
        one thread each (``dask worker --nthreads 1``).  Traffic to a ``tcp://``
        scheduler is neither encrypted nor authenticated: anyone who reaches its port
        can run code on the workers.
    arch : str
        Taichi backend of every worker.
    progress : bool
        A progress bar over the points.
    log : callable, optional
        Called with one line per finished point (default: an INFO record of the
        ``taichi_slider.sweep`` logger, which the command line prints above the bar).
    overwrite : bool
        Replace ``out`` (a sweep directory) by a fresh run of ``sweep``: the new
        sweep runs in a hidden sibling, which replaces ``out`` once complete.
    security : distributed.Security, optional
        Dask's TLS settings for a ``tls://`` scheduler (default: Dask's configuration).

    Returns
    -------
    list of dict
        The table, one row per point (also written to ``results.csv``).

    Raises
    ------
    OutputError
        ``out`` may not be used (see above).
    KeyboardInterrupt
        On Ctrl-C (or SIGTERM turned into it by the CLI): the workers are stopped,
        temporaries removed; finished points and checkpoints stay.
    """
    final = check_sweep_output(sweep, out, overwrite)
    if not overwrite:
        _repair_record(sweep, final)
    with contextlib.ExitStack() as stack:
        client = stack.enter_context(_connect(scheduler, security)) if scheduler else None
        return _run_into(
            sweep,
            final,
            _target(sweep, final, overwrite, prepare=True),
            client=client,
            workers=workers,
            arch=arch,
            progress=progress,
            log=log,
            how={"workers": workers, "scheduler": scheduler, "arch": arch},
        )


def check_sweep_output(sweep: Sweep, out: str | os.PathLike, overwrite: bool) -> Path:
    """Check, before anything is written, that ``sweep`` may run into ``out``
    (:class:`~taichi_slider.io.outputs.OutputError` otherwise); return it as a Path.

    A folder of ours whose ``sweep.json`` is damaged (:func:`_damaged_record`) is
    accepted: the run sets the record aside and rebuilds it (or, with
    ``overwrite``, replaces the whole folder)."""
    if _damaged_record(Path(out)) is None:
        final = check_output(out, overwrite=overwrite, kind="sweep")
        _target(sweep, final, overwrite)
        return final
    final = check_path(out)
    why = protected(final)
    if why:
        raise OutputError(f"{final} {why}: refusing to write there")
    strangers = foreign_entries(final, "sweep")
    if overwrite and strangers:
        raise OutputError(
            f"{final} holds files taichi-slider did not write "
            f"({', '.join(strangers[:5])}): move them away first; --overwrite "
            f"replaces only what it wrote"
        )
    if overwrite:
        _target(sweep, final, overwrite)
    return final


def _record_problem(out: Path) -> str | None:
    """Why ``out/sweep.json`` cannot be this folder's record, or None (it is usable,
    or there is none): it must be a JSON object whose points are a list of tables,
    with a scene for each (``point_scenes``, where recorded) under its key, and each
    other entry of the type the sweep writes."""
    path = out / SWEEP_JSON
    if not (path.exists() or path.is_symlink()):
        return None
    if path.is_symlink() or not path.is_file():
        return "not a file"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        return "not UTF-8 text"
    except ValueError as error:
        return f"not JSON: {' '.join(str(error).split())}"
    if not isinstance(meta, dict):
        return f"a JSON {type(meta).__name__}, not an object"
    points = meta.get("points")
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        return "its points are not a list of tables"
    types: dict[str, type | tuple[type, ...]] = {
        "point_scenes": dict,
        "until_steady": (dict, type(None)),
        "invocations": list,
        "plots": list,
        "fits": dict,
        "dataset": (str, type(None)),
        "metrics_version": int,
    }
    for name, kind in types.items():
        if name in meta and (
            not isinstance(meta[name], kind) or isinstance(meta[name], bool)
        ):
            return f"its {name} is a {type(meta[name]).__name__}"
    scenes = meta.get("point_scenes")
    if scenes is not None:
        keys = [_key(i, values) for i, values in enumerate(points)]
        if sorted(keys) != sorted(scenes) or not all(
            isinstance(v, dict) for v in scenes.values()
        ):
            return f"its {len(points)} points do not match its {len(scenes)} point scenes"
    if not points and _finished_runs(out):
        return "it lists no points, and points/ holds finished runs"
    return None


def _finished_runs(out: Path) -> list[Path]:
    """The run folders of ours in ``out/points``."""
    folder = out / "points"
    if folder.is_symlink() or not folder.is_dir():
        return []
    return [p for p in sorted(folder.iterdir()) if is_run_dir(p)]


def _damaged_record(out: Path) -> str | None:
    """Why ``out``'s ``sweep.json`` is damaged, where ``out`` is otherwise a sweep
    folder of ours (our mark, or nothing we did not write and finished runs of ours
    in ``points/``); None otherwise (then :func:`check_output` judges the folder)."""
    if out.is_symlink() or not out.is_dir():
        return None
    problem = _record_problem(out)
    if problem is None:
        return None
    if marked(out, "sweep") or (not foreign_entries(out, "sweep") and _finished_runs(out)):
        return problem
    return None


def _repair_record(sweep: Sweep, out: Path) -> None:
    """Set a damaged ``sweep.json`` aside (one warning line); the run rebuilds it,
    and every finished point is checked as it is found."""
    problem = _damaged_record(out)
    if problem is None:
        return
    write_marker(out, "sweep")  # first: a kill after leaves a folder still ours
    set_aside(
        out / SWEEP_JSON,
        f"damaged sweep record ({problem}); rebuilt from {sweep.source}, the "
        f"finished points kept (each checked)",
    )


def _connect(scheduler: str, security: Any):
    """A Dask client of ``scheduler`` (OSError if it cannot be reached in 5 s)."""
    from dask.distributed import Client

    if security is not None and not scheduler.startswith("tls://"):
        raise SweepError(f"scheduler {scheduler!r}: TLS settings need a tls:// address")
    return Client(scheduler, security=security, timeout="5s")


def _run_into(
    sweep: Sweep,
    final: Path,
    target: Path,
    *,
    client: Any,
    workers: int,
    arch: str,
    progress: bool,
    log: Callable[[str], None] | None,
    how: dict,
) -> list[dict]:
    """Run the points into ``target``, write the results, and put ``target`` at
    ``final`` if it is a staging folder."""
    target.mkdir(parents=True, exist_ok=True)
    write_marker(target, "sweep")  # first: whatever follows is in a folder of ours
    _remove_temporaries(target)
    (target / "points").mkdir(exist_ok=True)
    version = _write_definition(sweep, target)
    tasks = [
        Task(
            str(target),
            p.key,
            p.scene.to_dict(explicit_only=True),  # the worker resolves the level again
            dataclasses.asdict(sweep.until) if sweep.until else None,
            sweep.checkpoint_interval,
            arch,
        )
        for p in sweep.points
    ]
    log = log or _LOG.info
    bar = _points_bar(len(tasks), progress, Path(sweep.source).stem or "sweep")
    started = time.perf_counter()

    def finished(result):
        log(f"{result['key']}: {result['status']}")
        if bar is not None:
            bar.update(1)

    try:
        if client is not None:
            keys = [f"taichi-slider-{t.key}" for t in tasks]
            run_on_dask(run_point, tasks, keys, client, finished)
        elif workers > 1:
            run_on_pool(run_point, tasks, workers, arch, finished)
        else:
            for task in tasks:
                finished(run_point(task))
    except BaseException:
        _remove_temporaries(target)
        raise
    finally:
        if bar is not None:
            bar.close()
    rows = [
        point_row(p, Run.load(target / "points" / p.key), version) for p in sweep.points
    ]
    seconds = time.perf_counter() - started
    write_results(sweep, target, rows, seconds=seconds, how=how, metrics_version=version)
    if target != final:
        replace_atomically(target, final)
    return rows


def _points_bar(total: int, enabled: bool, label: str):
    """The bar over the points, labelled with the sweep's name."""
    from .io.progress import bar

    return bar(total, desc=label, unit="point", enabled=enabled)


def _remove_temporaries(target: Path) -> None:
    """What interrupted writers left: temporary checkpoints, runs and tables."""
    for folder in (target, target / "points", target / "checkpoints"):
        remove_stale_temporaries(folder)


def _target(sweep: Sweep, out: Path, overwrite: bool, prepare: bool = False) -> Path:
    """The folder to run into: ``out`` itself, or with ``overwrite`` a hidden sibling
    that replaces it at the end (``prepare``: a stale one of another sweep is
    removed).  A sweep directory of another sweep is refused."""
    fresh = not out.exists() or not any(out.iterdir())
    if fresh:
        return out
    if overwrite:
        stage = out.parent / f".{out.name}.overwrite"
        if stage.is_symlink() or (stage.exists() and not _empty_folder(stage)):
            strangers = foreign_entries(stage, "sweep") if is_sweep_dir(stage) else None
            if strangers is None or strangers:
                raise OutputError(
                    f"{stage} (where --overwrite stages the new sweep) is not a "
                    f"sweep of ours, or holds files it did not write"
                    f"{' (' + ', '.join(strangers[:5]) + ')' if strangers else ''}: "
                    f"move it away first"
                )
            if prepare and _conflict(sweep, stage):
                remove_path(stage)
        return stage
    conflict = _conflict(sweep, out)
    if conflict:
        raise OutputError(
            f"{out} holds another sweep ({conflict}): use another --out, "
            f"or --overwrite to replace it"
        )
    return out


def _empty_folder(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink() and not any(path.iterdir())


def written(out: str | os.PathLike) -> str:
    """What the last run of the sweep in ``out`` wrote, for the line that says so:
    ``results.csv (3 points), results.nc, cs_f.png, cluster_size.png`` (the table
    and plots it did not write left out)."""
    out = Path(out)
    try:
        meta = json.loads((out / SWEEP_JSON).read_text())
    except (OSError, ValueError):
        meta = {}
    count = len(meta.get("points", []))
    names = [f"{RESULTS_CSV} ({count} points)"]
    if meta.get("dataset"):
        names.append(str(meta["dataset"]))
    names += [str(n) for n in meta.get("plots", [])]
    return ", ".join(names)


def _definition(sweep: Sweep, metrics_version: int) -> dict:
    return {
        "metrics_version": metrics_version,
        "source": sweep.source,
        "base": sweep.base,
        "axes": sweep.axes,
        "points": [p.values for p in sweep.points],
        "point_scenes": {p.key: p.scene.to_dict() for p in sweep.points},
        "until_steady": dataclasses.asdict(sweep.until) if sweep.until else None,
        "checkpoint_interval": sweep.checkpoint_interval,
    }


def _conflict(sweep: Sweep, out: Path) -> str | None:
    """How the sweep recorded in ``out`` differs from ``sweep`` where it matters (a
    point's scene, the steady-state rules), or None: then ``out`` is resumed."""
    if not (out / SWEEP_JSON).exists():
        return None  # interrupted before sweep.json: points checked one by one
    problem = _record_problem(out)
    if problem:
        return f"a damaged {SWEEP_JSON}: {problem}"
    try:
        old = json.loads((out / SWEEP_JSON).read_text())
    except (OSError, ValueError):
        return f"unreadable {SWEEP_JSON}"
    until = dataclasses.asdict(sweep.until) if sweep.until else None
    if json.loads(json.dumps(until)) != old.get("until_steady"):
        return "other [sweep.steady] rules"
    scenes = old.get("point_scenes", {})
    for point in sweep.points:
        if point.key in scenes and not point.scene.same_as(scenes[point.key]):
            return f"point {point.key} has another scene"
    return None


def _write_definition(sweep: Sweep, target: Path) -> int:
    """``sweep.json`` from the start: what the folder holds (results come at the
    end); returns the folder's metrics version (the one it records, 1 if it records
    none, :data:`METRICS_VERSION` for a new folder)."""
    path = target / SWEEP_JSON
    meta: dict = {}
    if path.exists():
        try:
            meta = json.loads(path.read_text())
        except ValueError:
            meta = {}
    version = meta.get("metrics_version", 1) if meta else METRICS_VERSION
    if version not in COLUMNS_BY_VERSION:
        raise OutputError(
            f"{path}: metrics_version = {version!r} is not one this version knows "
            f"({', '.join(map(str, COLUMNS_BY_VERSION))})"
        )
    meta.update(_definition(sweep, version))
    meta.setdefault("invocations", [])
    write_text_atomically(path, json.dumps(meta, indent=2, default=str) + "\n")
    return version


# ---------------------------------------------------------------------- outputs
def write_results(
    sweep: Sweep,
    out: Path,
    rows: list[dict],
    seconds: float,
    how: dict,
    metrics_version: int = METRICS_VERSION,
) -> None:
    """``results.csv``, ``results.nc``, the plots and ``sweep.json``; the columns
    are those of ``metrics_version`` (:data:`COLUMNS_BY_VERSION`)."""
    names = sweep.names
    columns = names + ["key"] + list(COLUMNS_BY_VERSION[metrics_version])
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomically(out / RESULTS_CSV, buffer.getvalue())
    dataset_written = _write_dataset(sweep, out, rows)
    plotted: list[str] = []
    fits = _plots(sweep, out, rows, plotted)
    # Every invocation (first run, resumptions, reruns that skip) is kept.
    invocations = []
    if (out / SWEEP_JSON).exists():
        try:
            invocations = json.loads((out / SWEEP_JSON).read_text()).get("invocations", [])
        except ValueError:
            invocations = []
    invocations.append(
        {"seconds": seconds, **how, "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    )
    meta = {
        **_definition(sweep, metrics_version),
        "fits": fits,
        "plots": plotted,
        "dataset": RESULTS_NC if dataset_written else None,
        "invocations": invocations,
    }
    write_text_atomically(out / SWEEP_JSON, json.dumps(meta, indent=2, default=str) + "\n")


def _write_dataset(sweep: Sweep, out: Path, rows: list[dict]) -> bool:
    """The table as an xarray dataset (netCDF), over the grid's axes or points, each
    column with its dtype, units and description
    (:func:`taichi_slider.run.labelled.sweep_dataset`)."""
    from ._version import __version__
    from .run.labelled import sweep_dataset

    try:
        dataset = sweep_dataset(
            rows,
            sweep.names,
            sweep.axes,
            attrs={
                "title": f"taichi-slider sweep {sweep.source}",
                "source": sweep.source,
                "base_scene": json.dumps(sweep.base),
                "version": __version__,
            },
        )
    except ImportError:
        print("(install xarray, or taichi-slider[sweep], for results.nc)", file=sys.stderr)
        return False
    with writing(out / RESULTS_NC, suffix=".nc") as tmp:
        dataset.to_netcdf(tmp, engine="scipy")
    return True


def power_law(x, y) -> dict | None:
    """Least-squares fit ``y = a x^b`` in log-log; None with fewer than 2 positive
    points."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return None
    b, log_a = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return {
        "prefactor": float(math.exp(log_a)),
        "exponent": float(b),
        "points": int(ok.sum()),
    }


def _plots(sweep: Sweep, out: Path, rows: list[dict], plotted: list[str]) -> dict:
    """``Cs_f`` and mean cluster size against the first numeric swept field
    (``mu`` when swept), one line per combination of the others; returns the power
    laws fitted to the cluster sizes; the names of the plots written are appended
    to ``plotted``.  Matplotlib's object API: no backend is set."""
    numeric = [
        n
        for n in sweep.names
        if all(
            isinstance(r.get(n), (int, float)) and not isinstance(r.get(n), bool)
            for r in rows
        )
    ]
    if not numeric:
        return {}
    x_name = "mu" if "mu" in numeric else numeric[0]
    others = [n for n in sweep.names if n != x_name]
    groups: dict = {}
    for row in rows:
        groups.setdefault(tuple(row.get(n) for n in others), []).append(row)
    lines = [_group_line(group, x_name, others, values) for values, group in groups.items()]
    fits = {line["label"] or "all": line["fit"] for line in lines}
    try:
        from matplotlib.figure import Figure
    except ImportError:
        print("(install matplotlib for the sweep's plots)", file=sys.stderr)
        return fits
    for name, plot in (("cs_f.png", _plot_cs_f), ("cluster_size.png", _plot_sizes)):
        with writing(out / name, suffix=".png") as tmp:
            plot(Figure(figsize=(5.5, 4)), lines, x_name).savefig(
                tmp, dpi=120, format="png"
            )
        plotted.append(name)
    return fits


def _group_line(group: list[dict], x_name: str, others: list[str], values) -> dict:
    """One line of the plots: x, Cs_f (mean, std), cluster size, label and fit."""
    group = sorted(group, key=lambda r: r[x_name])
    x = np.array([r[x_name] for r in group], dtype=float)
    size = np.array([r["mean_cluster_size"] for r in group])
    return {
        "x": x,
        "cs": np.array([r["cs_f_mean"] for r in group]),
        "cs_std": np.array([r["cs_f_std"] for r in group]),
        "size": size,
        "label": ", ".join(f"{n} = {v}" for n, v in zip(others, values)) or None,
        "fit": power_law(x, size),
    }


def _plot_cs_f(fig, lines: list[dict], x_name: str):
    from matplotlib.ticker import NullFormatter

    ax = fig.subplots()
    for line in lines:
        ax.errorbar(
            line["x"], line["cs"], line["cs_std"], fmt="o-", capsize=3, label=line["label"]
        )
    ax.set(
        xlabel="μ" if x_name == "mu" else x_name,
        ylabel="steady stuck fraction $C_{s,f}$ (mean, std)",
        xscale="log" if x_name == "mu" else "linear",
    )
    ax.xaxis.set_minor_formatter(NullFormatter())
    if len(lines) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _plot_sizes(fig, lines: list[dict], x_name: str):
    from matplotlib.ticker import NullFormatter

    ax = fig.subplots()
    for line in lines:
        x, fit = line["x"], line["fit"]
        (points,) = ax.plot(x, line["size"], "o", label=line["label"])
        if fit:
            grid = np.geomspace(x[x > 0].min(), x.max(), 50)
            ax.plot(
                grid,
                fit["prefactor"] * grid ** fit["exponent"],
                "-",
                color=points.get_color(),
                label=f"{fit['prefactor']:.3g} {'μ' if x_name == 'mu' else x_name}"
                f"^{fit['exponent']:.3f}",
            )
    ax.set(
        xlabel="μ" if x_name == "mu" else x_name,
        ylabel="mean cluster size (blocks)",
        xscale="log",
        yscale="log",
    )
    ax.xaxis.set_minor_formatter(NullFormatter())
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


__all__ = [
    "COLUMNS",
    "COLUMNS_BY_VERSION",
    "METRICS_VERSION",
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
