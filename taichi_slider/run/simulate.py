"""``simulate(scene) -> Run``: a recorded simulation, and its files.

A saved run is a directory with

``summary.json``
    the scene (every field), how and where it ran, and summary numbers (keys that
    other tools rely on: ``scene``, ``version``, ``stuck_fraction_final_mean``,
    ``stuck_fraction_final_std``, ``energy_relative_change``, ``wall_seconds``,
    ``block_updates_per_second``);
``series.npz``
    ``t`` (nT,), ``stuck_fraction`` (R, nT), ``energy`` (R, nT);
``state.npz``
    the final ``x``, ``v``, ``slipping`` of shape (R, N) or (R, L, L).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.outputs import (
    check_output,
    remove_path,
    remove_stale_temporaries,
    replace_atomically,
    temporary_sibling,
)
from ..model.checks import Checks
from ..model.clock import steps_in
from ..model.initial import State
from ..model.scene import Scene
from ..solvers.registry import make_engine
from .checkpoint import Checkpointer
from .summary import summary_json

SUMMARY = "summary.json"

#: A run whose energy moved by more than this fraction of E(0) is flagged: the time
#: step is too large for the scheme's accuracy (a stable run can still be garbage).
ENERGY_WARNING = 0.05


class AccuracyWarning(UserWarning):
    """The run conserved energy poorly: its numbers are not to be trusted."""


SERIES = "series.npz"
STATE = "state.npz"


def _version() -> str:
    from .._version import __version__

    return __version__


@dataclass
class Run:
    """The record of one simulation of an ensemble.

    Attributes
    ----------
    scene : Scene
    t : ndarray, shape (nT,)
        Recorded times (nondimensional), ``t[0] = 0`` and ``t[-1]`` the final time.
    stuck_fraction : ndarray, shape (R, nT)
        Fraction of stuck blocks ``Cs(T)`` per realization.
    energy : ndarray of float64, shape (R, nT)
        Total energy per realization (docs/MODEL.md's definition).
    state : State
        Final state.
    wall_seconds : float
        Whole run: engine set-up, compilation, stepping and recording.
    stepping_seconds : float
        Stepping alone (compilation and recording excluded).
    block_updates_per_second : float
        ``R * blocks * steps / stepping_seconds``.
    info : dict
        How the run was made: backend, stepping strategy, versions, date, command.
    work : ndarray of float64, shape (R, nT), optional
        Work done by the driver plate since T = 0 (scenes with a plate).
    dissipated : ndarray of float64, shape (R, nT), optional
        Energy dissipated by dynamic friction since T = 0 (scenes with friction).
    """

    scene: Scene
    t: np.ndarray
    stuck_fraction: np.ndarray
    energy: np.ndarray
    state: State
    wall_seconds: float
    stepping_seconds: float
    block_updates_per_second: float
    info: dict[str, Any] = field(default_factory=dict)
    work: np.ndarray | None = None
    dissipated: np.ndarray | None = None

    def __repr__(self) -> str:
        """One short line: the scene in brief, the shape, the final mean ``Cs`` and
        the energy change (the arrays are in the attributes)."""
        from .labelled import describe

        final = self.stuck_fraction[:, -1]
        return (
            f"<Run {describe(self.scene)}; R={final.size} x nT={self.t.size} to "
            f"T={self.t[-1]:g}; final Cs={final.mean():.4f}±{final.std():.4f}; "
            f"energy change {self.energy_relative_change:.2g}>"
        )

    # ------------------------------------------------------------------ summary
    @property
    def energy_relative_change(self) -> float:
        """Max over realizations of ``|E(t_end)/E(0) - 1|``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.max(np.abs(self.energy[:, -1] / self.energy[:, 0] - 1)))

    @property
    def energy_balance(self) -> np.ndarray:
        """``E(t) - E(0) - W(t) + D(t)`` per realization and sample, shape (R, nT):
        zero for exact dynamics (equal to ``E(t) - E(0)`` without plate or friction)."""
        balance = self.energy - self.energy[:, :1]
        if self.work is not None:
            balance = balance - self.work
        if self.dissipated is not None:
            balance = balance + self.dissipated
        return balance

    @property
    def energy_balance_error(self) -> float:
        """Max over realizations and samples of ``|balance| / E(0)``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.max(np.abs(self.energy_balance / self.energy[:, :1])))

    @property
    def energy_relative_excursion(self) -> float:
        """Max over realizations and recorded times of ``|E(t)/E(0) - 1|``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return float(np.max(np.abs(self.energy / self.energy[:, :1] - 1)))

    @property
    def cs_f(self) -> np.ndarray:
        """``Cs_f`` per realization, shape (R,): from the steady time on where the
        run's steady-state criterion held, else over the last quarter of the record
        (:func:`taichi_slider.observe.steady_stuck_fraction`, the one definition)."""
        from ..observe.steady import steady_stuck_fraction

        return steady_stuck_fraction(self.t, self.stuck_fraction, self._t_steady)

    @property
    def late_drift(self) -> dict[str, Any]:
        """What ``Cs`` still does at the end of the run: its slope per decade of T
        over the last half of the record, with the standard error, whether that is a
        drift, and the value at the horizon (:func:`taichi_slider.observe.late_drift`)."""
        from ..observe.steady import late_drift

        return late_drift(self.t, self.stuck_fraction)

    @property
    def _t_steady(self) -> float | None:
        steady = self.info.get("steady") or {}
        return steady.get("t_steady") if steady.get("reached") else None

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` content."""
        final = self.stuck_fraction[:, -1]
        cs_f = self.cs_f
        t_steady = self._t_steady
        return {
            "scene": self.scene.to_dict(),
            "version": self.info.get("version", _version()),
            "stuck_fraction_final_mean": float(final.mean()),
            "stuck_fraction_final_std": float(final.std()),
            "cs_f_mean": float(cs_f.mean()),
            "cs_f_std": float(cs_f.std()),
            "cs_f_from": (
                f"steady state, T >= {t_steady:g}"
                if t_steady is not None
                else "last quarter of the record"
            ),
            "late_drift": self.late_drift,
            "accuracy": self.scene.accuracy_report,
            "energy_relative_change": self.energy_relative_change,
            "energy_relative_excursion": self.energy_relative_excursion,
            "energy_initial_mean": float(self.energy[:, 0].mean()),
            "energy_balance_error": self.energy_balance_error,
            "wall_seconds": self.wall_seconds,
            "stepping_seconds": self.stepping_seconds,
            "block_updates_per_second": self.block_updates_per_second,
            "steps": steps_in(self.t[-1], self.scene.dt, at_least=0),
            "t_final": float(self.t[-1]),
            **{k: v for k, v in self.info.items() if k != "version"},
        }

    def to_xarray(self):
        """The run as an :class:`xarray.Dataset`, labelled and with units.

        Coordinates ``time`` (nT,) and ``realization`` (R,), and ``block`` (N,) or
        ``row``, ``column`` (L,); variables ``stuck_fraction``, ``energy`` (and
        ``work``, ``dissipated``) of shape (R, nT), ``cs_f`` (R,), and the final
        ``displacement``, ``velocity``, ``slipping`` of shape (R, N) or (R, L, L);
        the scene and :meth:`summary` in the attributes (JSON text).  Needs xarray
        (``ImportError`` in one line otherwise); see
        :func:`taichi_slider.run.labelled.run_dataset`.
        """
        from .labelled import run_dataset

        return run_dataset(self)

    # ------------------------------------------------------------------ files
    def save(self, directory: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write the run into ``directory``; atomic: a temporary sibling directory is
        filled, then renamed into place, so no half-written run is ever left, and an
        old run being replaced goes only once the new one is complete.

        Raises :class:`~taichi_slider.io.outputs.OutputError` if ``directory`` exists
        (and is not an empty folder), unless ``overwrite``; even then only a run
        directory of ours is replaced (never a folder or file of the user's, ``.``,
        a parent of the working folder or a symbolic link).
        """
        directory = check_output(directory, overwrite=overwrite, kind="run")
        directory.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(directory.parent, directory.name)
        tmp = temporary_sibling(directory)
        tmp.mkdir()
        try:
            (tmp / SUMMARY).write_text(summary_json(self.summary()))
            flows = {
                k: a
                for k, a in (("work", self.work), ("dissipated", self.dissipated))
                if a is not None
            }
            np.savez_compressed(
                tmp / SERIES,
                t=self.t,
                stuck_fraction=self.stuck_fraction,
                energy=self.energy,
                **flows,  # type: ignore[arg-type]
            )
            np.savez_compressed(
                tmp / STATE, x=self.state.x, v=self.state.v, slipping=self.state.slipping
            )
            replace_atomically(tmp, directory)
        except BaseException:
            remove_path(tmp)
            raise
        return directory

    @classmethod
    def load(cls, directory: str | os.PathLike) -> Run:
        """Read a run written by :meth:`save`.

        Raises :class:`RunFileError` (a ``ValueError``) naming the file when one is
        missing, truncated or inconsistent.
        """
        directory = Path(directory)
        try:
            summary = json.loads((directory / SUMMARY).read_text())
            scene = Scene.from_record(summary["scene"], summary.get("accuracy"))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise RunFileError(
                f"{directory / SUMMARY}: cannot read: {type(exc).__name__}: {exc}"
            ) from None
        try:
            with np.load(directory / SERIES) as series:
                t, stuck, energy = series["t"], series["stuck_fraction"], series["energy"]
                work = series["work"] if "work" in series.files else None
                dissipated = series["dissipated"] if "dissipated" in series.files else None
        except Exception as exc:  # numpy raises several kinds for damaged files
            raise RunFileError(
                f"{directory / SERIES}: cannot read: {type(exc).__name__}: {exc}"
            ) from None
        try:
            with np.load(directory / STATE) as state:
                final = State(state["x"], state["v"], state["slipping"])
        except Exception as exc:
            raise RunFileError(
                f"{directory / STATE}: cannot read: {type(exc).__name__}: {exc}"
            ) from None
        n_t = len(t)
        if (
            stuck.shape != (scene.realizations, n_t)
            or energy.shape != stuck.shape
            or final.x.shape != scene.shape
        ):
            raise RunFileError(
                f"{directory}: the series and state do not fit the scene "
                f"(R = {scene.realizations}, shape {scene.shape})"
            )
        known = {
            "scene",
            "version",
            "stuck_fraction_final_mean",
            "stuck_fraction_final_std",
            "accuracy",
            "cs_f_mean",
            "cs_f_std",
            "cs_f_from",
            "energy_relative_change",
            "energy_relative_excursion",
            "energy_initial_mean",
            "energy_balance_error",
            "wall_seconds",
            "stepping_seconds",
            "block_updates_per_second",
            "steps",
            "t_final",
        }
        info = {k: v for k, v in summary.items() if k not in known}
        info["version"] = summary.get("version")
        return cls(
            scene=scene,
            t=t,
            stuck_fraction=stuck,
            energy=energy,
            state=final,
            wall_seconds=summary.get("wall_seconds") or 0.0,
            stepping_seconds=summary.get("stepping_seconds") or 0.0,
            block_updates_per_second=summary.get("block_updates_per_second") or 0.0,
            info=info,
            work=work,
            dissipated=dissipated,
        )


class RunFileError(ValueError):
    """A run directory whose files are missing, damaged or inconsistent."""


def progress_bar(total: int, enabled: bool | str, desc: str | None = None):
    """A labelled step bar (:func:`taichi_slider.io.progress.bar`: a widget or a plain
    bar in a notebook, never tqdm's warning), or None.  ``enabled`` may be the label."""
    from ..io.progress import bar

    label = enabled if isinstance(enabled, str) else desc
    return bar(total, desc=label, enabled=bool(enabled))


def scene_label(scene: Scene) -> str:
    """A progress bar's label for a scene: ``1D 4096 μ=2``."""
    side = f"{scene.size}" if scene.dim == 1 else f"{scene.size}×{scene.size}"
    return f"{scene.dim}D {side} μ={scene.mu:g}"


@dataclass(frozen=True)
class UntilSteady:
    """Run on past ``t_end`` until the stuck fraction is steady (or ``t_cap``).

    The criterion is :func:`taichi_slider.observe.detect_steady_state` on the
    recorded stuck fraction and flag turnover (docs/STEADY.md): from some time
    ``t_s`` to the end, the ensemble's drift of ``Cs`` per decade of ``T`` is below
    ``tolerance`` by ``significance`` standard errors, the span is at least
    ``window`` and at least ``t_s`` long (so a run goes on to at least twice its
    transient), and the mean turnover is below ``turnover_tolerance``.  It is
    checked every ``check_every`` time units (default ``window / 4``) once ``t_end``
    is reached.
    """

    window: float
    tolerance: float = 0.01
    t_cap: float = float("inf")
    check_every: float | None = None
    turnover_tolerance: float = 0.1
    significance: float = 2.0

    def __post_init__(self):
        check = Checks("UntilSteady")
        for name in (
            "window",
            "tolerance",
            "check_every",
            "turnover_tolerance",
            "significance",
        ):
            value = getattr(self, name)
            if value is None and name == "check_every":
                continue
            object.__setattr__(self, name, check.number(name, value, above=0))
        t_cap = check.number("t_cap", self.t_cap, finite=False)  # inf: no cap
        object.__setattr__(
            self, "t_cap", check.number("t_cap", t_cap, above=0, finite=False)
        )


class Recorder:
    """The samples of a run: time, energy and stuck fraction per realization, the
    energy flows (scenes with a plate or friction) and the flag turnover (runs that
    go on until steady).  One :meth:`sample` per recorded time."""

    def __init__(
        self, scene: Scene, turnover: bool, on_record: Callable[[Any], None] | None = None
    ):
        self.scene = scene
        self.flows = scene.has_plate or scene.has_friction
        self.track_turnover = turnover
        self.on_record = on_record
        self.lists: dict[str, list] = {
            name: []
            for name in ("times", "energy", "stuck", "turnover", "work", "dissipated")
        }
        self._flags: np.ndarray | None = None

    def resume(self, record: dict[str, list], engine) -> None:
        """Continue the lists of a checkpoint."""
        for name in self.lists:
            self.lists[name] = list(record[name])
        if self.track_turnover:
            self._flags = engine.get_slipping()

    def sample(self, engine) -> None:
        """Record the engine's present state (raises SimulationError if not finite)."""
        e, c = engine.measure()
        engine.check_finite(e)
        lists = self.lists
        lists["times"].append(engine.time)
        lists["energy"].append(e)
        lists["stuck"].append(c)
        if self.flows:
            w, d = engine.energy_flows()
            lists["work"].append(w)
            lists["dissipated"].append(d)
        if self.track_turnover:
            from ..observe.steady import flag_turnover

            now = engine.get_slipping()
            lists["turnover"].append(
                np.full(self.scene.realizations, np.nan)
                if self._flags is None
                else flag_turnover(self._flags, now)
            )
            self._flags = now
        if self.on_record is not None:
            self.on_record(engine)

    def array(self, name: str) -> np.ndarray:
        """A recorded series as (R, nT) (``times``: (nT,))."""
        values = np.array(self.lists[name])
        return values if name == "times" else values.T


def _limits(scene: Scene, until: UntilSteady | None) -> tuple[int, int | None, int | None]:
    """Steps to ``t_end``, the cap of a run until steady (None: no cap) and the
    steps between steady-state checks."""
    n_steps = scene.n_steps
    if until is None:
        return n_steps, n_steps, None
    cap = (
        max(n_steps, steps_in(until.t_cap, scene.dt)) if np.isfinite(until.t_cap) else None
    )
    check = max(
        scene.record_steps, steps_in(until.check_every or until.window / 4, scene.dt)
    )
    return n_steps, cap, check


def provenance(engine) -> dict[str, Any]:
    """How and where a run was made (``summary.json``'s provenance keys)."""
    return {
        "version": _version(),
        "arch": engine.arch,
        "stepping": engine.stepping,
        **({"events": engine.event_counts} if hasattr(engine, "event_counts") else {}),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "taichi": ".".join(map(str, __import__("taichi").__version__)),
        "numpy": np.__version__,
        "machine": f"{platform.machine()} {os.cpu_count()} cpus",
    }


def simulate(
    scene: Scene,
    *,
    arch: str | None = None,
    stepping: str = "auto",
    state: State | None = None,
    progress: bool | str = False,
    on_record: Callable[[Any], None] | None = None,
    until_steady: UntilSteady | None = None,
    checkpoint: str | os.PathLike | None = None,
    checkpoint_every: float | None = None,
) -> Run:
    """Run ``scene`` to ``t_end`` and record stuck fraction and energy.

    Parameters
    ----------
    scene : Scene
    arch : {"cpu", "gpu", "cuda", "vulkan"}, optional
        Backend, used if Taichi is not initialised yet (default cpu).
    stepping : {"auto", "ensemble", "bands", "lattice"}
        Engine stepping strategy.
    state : State, optional
        Initial state instead of the scene's initial condition.
    progress : bool or str
        Show a progress bar (tqdm) on stderr, labelled with the scene (or with the
        string given).
    on_record : callable, optional
        Called with the engine after each recorded sample (for observers).
    until_steady : UntilSteady, optional
        Go on past ``t_end`` until the steady-state criterion holds or ``t_cap``;
        ``run.info["steady"]`` then says which, and the steady value.
    checkpoint : path, optional
        File (``.npz``) to checkpoint into every ``checkpoint_every`` time units (at
        the recorded sample at or after each multiple).  If it exists when the run
        starts, the run resumes from it, and ends bit for bit as an uninterrupted
        run would (time-stepping engines; the exact integrator restarts from the
        checkpointed state, equal to rounding).  A checkpoint that does not load or
        does not agree with the scene (clock, steps, record lengths) is set aside
        (renamed, one :class:`~taichi_slider.io.outputs.DamagedFileWarning`) and the
        run starts afresh.  Written atomically; the caller removes it once the run
        is saved.
    checkpoint_every : float, optional
        Time between checkpoints (default ``t_end / 10``).

    Returns
    -------
    Run

    Raises
    ------
    SimulationError
        If the state becomes NaN or Inf (the message names the step and realization).
    """
    start = time.perf_counter()
    engine = make_engine(scene, state=state, stepping=stepping, arch=arch)
    compile_start = time.perf_counter()
    engine.compile()
    compile_seconds = time.perf_counter() - compile_start
    schedule = Schedule.of(scene, until_steady, checkpoint_every)
    recorder = Recorder(scene, until_steady is not None, on_record)
    ckpt = Checkpointer(checkpoint, scene) if checkpoint is not None else None
    loop = _Loop(engine, recorder, schedule, until_steady, ckpt, start)
    saved = ckpt.load(engine, schedule.cap_steps) if ckpt is not None else None
    if saved is not None:
        recorder.resume(saved, engine)
        loop.resume(saved)
    bar = progress_bar(schedule.cap_steps or schedule.n_steps, progress, scene_label(scene))
    try:
        loop.run(bar, first_sample=saved is None)
    finally:
        if bar is not None:
            bar.close()
    info = dict(provenance(engine), compile_seconds=compile_seconds)
    if ckpt is not None:
        info["resumed_from_checkpoint"] = saved is not None
    if until_steady is not None:
        steady = loop.steady or _check_steady(recorder, until_steady)
        info["steady"] = _steady_info(steady, until_steady)
    run = _as_run(engine, recorder, loop, info)
    _warn_accuracy(run)
    return run


@dataclass(frozen=True)
class Schedule:
    """When a run samples, stops, checks for a steady state and checkpoints, in steps.

    Attributes
    ----------
    n_steps : int
        Steps to ``t_end``.
    cap_steps : int or None
        Most steps of a run until steady (None: no cap); ``n_steps`` otherwise.
    check_steps : int or None
        Steps between steady-state checks (None: no checks).
    record_steps : int
        Steps between samples.
    checkpoint_steps : int
        Steps between checkpoints (at the sample at or after each multiple).
    chunk : int
        Steps per launch between progress updates (~100 updates a run).
    """

    n_steps: int
    cap_steps: int | None
    check_steps: int | None
    record_steps: int
    checkpoint_steps: int
    chunk: int

    @classmethod
    def of(
        cls, scene: Scene, until: UntilSteady | None, checkpoint_every: float | None
    ) -> Schedule:
        n_steps, cap, check = _limits(scene, until)
        every = scene.record_steps
        ckpt = max(every, steps_in(checkpoint_every or scene.t_end / 10, scene.dt))
        return cls(n_steps, cap, check, every, ckpt, max(1, min(every, n_steps // 100)))

    def limit(self, steps_done: int, until_steady: bool) -> int | None:
        """The step the run may go to now: ``t_end``, then the cap once past it."""
        if not until_steady or steps_done < self.n_steps:
            return self.n_steps
        return self.cap_steps


class _Loop:
    """The stepping loop of :func:`simulate`: advance in chunks to each sample,
    record it, then apply the stop rule (steady state) and checkpoint."""

    def __init__(
        self,
        engine,
        recorder: Recorder,
        schedule: Schedule,
        until: UntilSteady | None,
        ckpt: Checkpointer | None,
        start: float,
    ):
        self.engine, self.recorder, self.schedule = engine, recorder, schedule
        self.until, self.ckpt, self.start = until, ckpt, start
        self.stepping_seconds = 0.0
        self.earlier_wall = 0.0
        self.next_check = schedule.n_steps
        self.next_ckpt = schedule.checkpoint_steps
        self.steady = None

    def resume(self, saved: dict[str, Any]) -> None:
        """Continue the bookkeeping of a checkpoint (the engine is restored)."""
        self.next_check = saved["next_check"]
        self.stepping_seconds = saved["stepping_seconds"]
        self.earlier_wall = saved["wall_seconds"]
        every = self.schedule.checkpoint_steps
        self.next_ckpt = (self.engine.steps_done // every + 1) * every

    @property
    def wall_seconds(self) -> float:
        return self.earlier_wall + time.perf_counter() - self.start

    def run(self, bar, first_sample: bool) -> None:
        engine, schedule = self.engine, self.schedule
        if bar is not None:
            bar.update(engine.steps_done)
        if first_sample:
            self.recorder.sample(engine)
        while True:
            limit = schedule.limit(engine.steps_done, self.until is not None)
            if limit is not None and engine.steps_done >= limit:
                return
            every = schedule.record_steps
            target = (engine.steps_done // every + 1) * every
            self._advance_to(target if limit is None else min(target, limit), bar)
            self.recorder.sample(engine)
            if self._steady_now():
                return
            self._checkpoint_if_due()

    def _advance_to(self, target: int, bar) -> None:
        engine = self.engine
        while engine.steps_done < target:
            n = min(self.schedule.chunk, target - engine.steps_done)
            t0 = time.perf_counter()
            engine.advance(n)
            self.stepping_seconds += time.perf_counter() - t0
            if bar is not None:
                bar.update(n)

    def _steady_now(self) -> bool:
        """The stop rule of a run until steady, checked every ``check_steps``."""
        if self.until is None or self.engine.steps_done < self.next_check:
            return False
        assert self.schedule.check_steps is not None  # set whenever until is
        self.next_check = self.engine.steps_done + self.schedule.check_steps
        self.steady = _check_steady(self.recorder, self.until)
        return self.steady is not None and self.steady.reached

    def _checkpoint_if_due(self) -> None:
        if self.ckpt is None or self.engine.steps_done < self.next_ckpt:
            return
        every = self.schedule.checkpoint_steps
        self.next_ckpt = (self.engine.steps_done // every + 1) * every
        self.ckpt.write(
            self.engine,
            dict(
                self.recorder.lists,
                next_check=self.next_check,
                stepping_seconds=self.stepping_seconds,
                wall_seconds=self.wall_seconds,
            ),
        )


def _as_run(engine, recorder: Recorder, loop: _Loop, info: dict[str, Any]) -> Run:
    """The :class:`Run` of a finished loop."""
    scene = engine.scene
    updates = scene.realizations * scene.n_blocks * engine.steps_done
    return Run(
        scene=scene,
        t=recorder.array("times"),
        stuck_fraction=recorder.array("stuck"),
        energy=recorder.array("energy"),
        state=engine.get_state(),
        wall_seconds=loop.wall_seconds,
        stepping_seconds=loop.stepping_seconds,
        block_updates_per_second=updates / max(loop.stepping_seconds, 1e-12),
        info=info,
        work=recorder.array("work") if scene.has_plate else None,
        dissipated=recorder.array("dissipated") if scene.has_friction else None,
    )


def _better_level(scene: Scene) -> str:
    """The advice of the accuracy warning: the cheapest level whose bound is far
    below the warning's, with its settings for this scene."""
    from ..model.methods import ACCURACY_LEVELS
    from ..model.scene import level_settings

    for name, level in ACCURACY_LEVELS.items():
        settings = level_settings(name, scene.dim, scene.k_plate)
        if level.energy_bound < ENERGY_WARNING and settings["dt"] < scene.dt:
            return (
                f"accuracy = '{name}' (--accuracy {name}: {settings['integrator']}, "
                f"dt = {settings['dt']:g}; energy error < {level.energy_bound:.0e}) "
                f"meets it; leave dt unset so that the level sets it"
            )
    return "use accuracy = 'exact' (--accuracy exact)"


def _steady_info(steady, until: UntilSteady) -> dict[str, Any]:
    """``run.info["steady"]``: whether the criterion held, when, and the value."""
    reached = bool(steady is not None and steady.reached)
    return {
        "reached": reached,
        "cap_hit": not reached,
        "t_steady": steady.t_steady if reached else None,
        "stuck_fraction_mean": steady.value_mean if reached else None,
        "stuck_fraction_std": steady.value_std if reached else None,
        # The ensemble's change of Cs over [t_steady, end] (or the record's last
        # half, if not reached), with its standard error.
        "drift": None if steady is None else steady.drift,
        "drift_se": (
            None if steady is None or np.isnan(steady.drift_se) else steady.drift_se
        ),
        "window": until.window,
        "tolerance": until.tolerance,
        "significance": until.significance,
        "t_cap": until.t_cap if np.isfinite(until.t_cap) else None,
    }


def _warn_accuracy(run: Run) -> None:
    """Flag (``AccuracyWarning``, and ``run.info["warnings"]``) a run whose energy
    moved (or, with plate work or friction, whose energy balance failed) by more than
    :data:`ENERGY_WARNING` of E(0)."""
    scene = run.scene
    excursion = run.energy_balance_error
    if not excursion > ENERGY_WARNING:
        return
    what = "energy moved" if scene.conservative else "energy balance E - E0 - W + D"
    message = (
        f"{what} by {excursion:.1%} of E(0) (dt = {scene.dt:g} with "
        f"{scene.integrator}, stability limit {scene.stability_limit:g}): "
        f"the time step is too large for these results to be trusted; "
        f"{_better_level(scene)}"
    )
    run.info["warnings"] = [message]
    warnings.warn(message, AccuracyWarning, stacklevel=3)


def _check_steady(recorder: Recorder, until: UntilSteady):
    from ..observe.steady import detect_steady_state

    t = recorder.array("times")
    if t[-1] - t[0] < until.window:
        return None
    return detect_steady_state(
        t,
        recorder.array("stuck"),
        until.window,
        until.tolerance,
        recorder.array("turnover"),
        until.turnover_tolerance,
        until.significance,
    )
