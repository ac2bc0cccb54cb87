"""Running a sweep: each point resumably in its run directory, in turn, on a
process pool or on a Dask scheduler, into a folder checked before any work.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..io.outputs import (
    OutputError,
    check_output,
    check_path,
    foreign_entries,
    is_sweep_dir,
    protected,
    remove_path,
    remove_stale_temporaries,
    replace_atomically,
    set_aside,
    write_marker,
)
from ..model.scene import Scene
from ..run import metrics
from ..run.checkpoint import finished_run_problem
from ..run.record import UntilSteady
from ..run.result import Run
from ..run.simulate import simulate
from ..run.workers import run_on_dask, run_on_pool
from .definition import (
    COLUMNS_BY_VERSION,
    METRICS_VERSION,
    Point,
    Sweep,
    SweepError,
    _points_bar,
)
from .results import (
    _conflict,
    _damaged_record,
    _repair_record,
    _write_definition,
    write_results,
)

_LOG = logging.getLogger("taichi_slider.sweep")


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
    from ..solvers.taichi.runtime import ensure_initialized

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
