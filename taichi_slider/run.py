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
import shutil
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .initial import State
from .scene import Scene

SUMMARY = "summary.json"

#: A run whose energy moved by more than this fraction of E(0) is flagged: the time
#: step is too large for the scheme's accuracy (a stable run can still be garbage).
ENERGY_WARNING = 0.05


class AccuracyWarning(UserWarning):
    """The run conserved energy poorly: its numbers are not to be trusted."""
SERIES = "series.npz"
STATE = "state.npz"


def _version() -> str:
    from . import __version__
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
        Total energy per realization (MODEL.md's definition).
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

    # ------------------------------------------------------------------ summary
    @property
    def energy_relative_change(self) -> float:
        """Max over realizations of ``|E(t_end)/E(0) - 1|``."""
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
        return float(np.max(np.abs(self.energy_balance / self.energy[:, :1])))

    @property
    def energy_relative_excursion(self) -> float:
        """Max over realizations and recorded times of ``|E(t)/E(0) - 1|``."""
        return float(np.max(np.abs(self.energy / self.energy[:, :1] - 1)))

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` content."""
        final = self.stuck_fraction[:, -1]
        return {
            "scene": self.scene.to_dict(),
            "version": self.info.get("version", _version()),
            "stuck_fraction_final_mean": float(final.mean()),
            "stuck_fraction_final_std": float(final.std()),
            "energy_relative_change": self.energy_relative_change,
            "energy_relative_excursion": self.energy_relative_excursion,
            "energy_initial_mean": float(self.energy[:, 0].mean()),
            "energy_balance_error": self.energy_balance_error,
            "wall_seconds": self.wall_seconds,
            "stepping_seconds": self.stepping_seconds,
            "block_updates_per_second": self.block_updates_per_second,
            "steps": int(round(self.t[-1] / self.scene.dt)),
            "t_final": float(self.t[-1]),
            **{k: v for k, v in self.info.items() if k != "version"},
        }

    # ------------------------------------------------------------------ files
    def save(self, directory: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write the run into ``directory`` (created); atomic: a temporary sibling
        directory is filled, then renamed, so no half-written run is ever left.

        Raises ``FileExistsError`` if ``directory`` exists and is not empty, unless
        ``overwrite``.
        """
        directory = Path(directory)
        if directory.exists() and not overwrite and (
                not directory.is_dir() or any(directory.iterdir())):
            raise FileExistsError(f"{directory} exists and is not empty "
                                  f"(use overwrite / --overwrite)")
        directory.parent.mkdir(parents=True, exist_ok=True)
        tmp = directory.parent / f".{directory.name}.tmp-{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir()
        try:
            (tmp / SUMMARY).write_text(json.dumps(self.summary(), indent=2) + "\n")
            flows = {k: a for k, a in (("work", self.work), ("dissipated", self.dissipated))
                     if a is not None}
            np.savez_compressed(tmp / SERIES, t=self.t, stuck_fraction=self.stuck_fraction,
                                energy=self.energy, **flows)
            np.savez_compressed(tmp / STATE, x=self.state.x, v=self.state.v,
                                slipping=self.state.slipping)
            if directory.exists():
                shutil.rmtree(directory) if directory.is_dir() else directory.unlink()
            tmp.rename(directory)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return directory

    @classmethod
    def load(cls, directory: str | os.PathLike) -> "Run":
        """Read a run written by :meth:`save`."""
        directory = Path(directory)
        summary = json.loads((directory / SUMMARY).read_text())
        with np.load(directory / SERIES) as series:
            t, stuck, energy = series["t"], series["stuck_fraction"], series["energy"]
            work = series["work"] if "work" in series.files else None
            dissipated = series["dissipated"] if "dissipated" in series.files else None
        with np.load(directory / STATE) as state:
            final = State(state["x"], state["v"], state["slipping"])
        known = {"scene", "version", "stuck_fraction_final_mean", "stuck_fraction_final_std",
                 "energy_relative_change", "energy_relative_excursion",
                 "energy_initial_mean", "energy_balance_error", "wall_seconds",
                 "stepping_seconds",
                 "block_updates_per_second", "steps", "t_final"}
        info = {k: v for k, v in summary.items() if k not in known}
        info["version"] = summary.get("version")
        return cls(scene=Scene.from_dict(summary["scene"]), t=t, stuck_fraction=stuck,
                   energy=energy, state=final, wall_seconds=summary["wall_seconds"],
                   stepping_seconds=summary["stepping_seconds"],
                   block_updates_per_second=summary["block_updates_per_second"],
                   info=info, work=work, dissipated=dissipated)


def _progress_bar(total: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is in the cli extra
        print("(install tqdm, or taichi-slider[cli], for a progress bar)", file=sys.stderr)
        return None
    return tqdm(total=total, unit="step", unit_scale=True, dynamic_ncols=True,
                file=sys.stderr)


@dataclass(frozen=True)
class UntilSteady:
    """Run on past ``t_end`` until the stuck fraction is steady (or ``t_cap``).

    The criterion is :func:`taichi_slider.observe.detect_steady_state` on the
    recorded ensemble-mean stuck fraction and flag turnover: every window of length
    ``window`` from some time to the end changes by less than ``tolerance``, with a
    mean turnover below ``turnover_tolerance``.  It is checked every
    ``check_every`` time units (default ``window / 4``) once ``t_end`` is reached.
    """

    window: float
    tolerance: float = 0.01
    t_cap: float = float("inf")
    check_every: float | None = None
    turnover_tolerance: float = 0.1

    def __post_init__(self):
        if not self.window > 0:
            raise ValueError(f"UntilSteady.window = {self.window!r}: must be > 0")
        if not self.tolerance > 0:
            raise ValueError(f"UntilSteady.tolerance = {self.tolerance!r}: must be > 0")


def make_engine(scene: Scene, state: State | None = None, stepping: str = "auto",
                arch: str | None = None):
    """The engine that runs ``scene``: :class:`~taichi_slider.Engine` (Taichi) for the
    time-stepping integrators, :class:`~taichi_slider.exact.ExactEngine` (numpy, event
    driven) for ``integrator = "exact"``.  Both have the same interface."""
    if scene.integrator == "exact":
        from .exact import ExactEngine
        return ExactEngine(scene, state=state)
    from .engine import Engine
    from .runtime import ensure_initialized

    ensure_initialized(arch)
    return Engine(scene, state=state, stepping=stepping)


def simulate(scene: Scene, *, arch: str | None = None, stepping: str = "auto",
             state: State | None = None, progress: bool = False,
             on_record: Callable[[Any], None] | None = None,
             until_steady: UntilSteady | None = None,
             checkpoint: str | os.PathLike | None = None,
             checkpoint_every: float | None = None) -> Run:
    """Run ``scene`` to ``t_end`` and record stuck fraction and energy.

    Parameters
    ----------
    scene : Scene
    arch : {"cpu", "gpu", "cuda", "vulkan"}, optional
        Backend, used if Taichi is not initialised yet (default cpu).
    stepping : {"auto", "ensemble", "lattice"}
        Engine stepping strategy.
    state : State, optional
        Initial state instead of the scene's initial condition.
    progress : bool
        Show a progress bar (tqdm) on stderr.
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
        checkpointed state, equal to rounding).  Written atomically; the caller
        removes it once the run is saved.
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
    checkpoint = Path(checkpoint) if checkpoint is not None else None
    ckpt_steps = max(scene.record_steps, int(round(
        (checkpoint_every or scene.t_end / 10) / scene.dt)))

    every = scene.record_steps
    n_steps = scene.n_steps
    cap_steps = n_steps
    if until_steady is not None and np.isfinite(until_steady.t_cap):
        cap_steps = max(n_steps, int(round(until_steady.t_cap / scene.dt)))
    elif until_steady is not None:
        cap_steps = None
    check_steps = max(every, int(round((until_steady.check_every or until_steady.window / 4)
                                       / scene.dt))) if until_steady else None
    times, energy, stuck, turnover, work, dissipated = [], [], [], [], [], []
    flows = scene.has_plate or scene.has_friction
    flags = [None]
    # Progress updates come at least ~100 times a run, never one launch per step.
    chunk = max(1, min(every, n_steps // 100))
    bar = _progress_bar(cap_steps or n_steps, progress)
    stepping_seconds = 0.0
    steady = None
    next_check = n_steps
    earlier_wall = 0.0
    resumed = checkpoint is not None and checkpoint.exists()
    if resumed:
        saved = _read_checkpoint(checkpoint, scene, engine)
        times, energy, stuck = saved["times"], saved["energy"], saved["stuck"]
        turnover, work, dissipated = saved["turnover"], saved["work"], saved["dissipated"]
        next_check = saved["next_check"]
        stepping_seconds = saved["stepping_seconds"]
        earlier_wall = saved["wall_seconds"]
        if until_steady is not None:
            flags[0] = engine.get_slipping()
        if bar is not None:
            bar.update(engine.steps_done)
    next_ckpt = (engine.steps_done // ckpt_steps + 1) * ckpt_steps

    def record():
        e, c = engine.measure()
        engine.check_finite(e)
        times.append(engine.steps_done * scene.dt)
        energy.append(e)
        stuck.append(c)
        if flows:
            w, d = engine.energy_flows()
            work.append(w)
            dissipated.append(d)
        if until_steady is not None:
            from .observe.steady import flag_turnover

            now = engine.get_slipping()
            turnover.append(np.full(scene.realizations, np.nan) if flags[0] is None
                            else flag_turnover(flags[0], now))
            flags[0] = now
        if on_record is not None:
            on_record(engine)

    try:
        if not resumed:
            record()
        while True:
            limit = n_steps if until_steady is None or engine.steps_done < n_steps \
                else cap_steps
            if limit is not None and engine.steps_done >= limit:
                break
            target = (engine.steps_done // every + 1) * every
            if limit is not None:
                target = min(target, limit)
            while engine.steps_done < target:
                n = min(chunk, target - engine.steps_done)
                t0 = time.perf_counter()
                engine.advance(n)
                stepping_seconds += time.perf_counter() - t0
                if bar is not None:
                    bar.update(n)
            record()
            if until_steady is not None and engine.steps_done >= next_check:
                next_check = engine.steps_done + check_steps
                steady = _check_steady(times, stuck, turnover, until_steady)
                if steady is not None and steady.reached:
                    break
            if checkpoint is not None and engine.steps_done >= next_ckpt:
                next_ckpt = (engine.steps_done // ckpt_steps + 1) * ckpt_steps
                _write_checkpoint(checkpoint, scene, engine, dict(
                    times=times, energy=energy, stuck=stuck, turnover=turnover,
                    work=work, dissipated=dissipated, next_check=next_check,
                    stepping_seconds=stepping_seconds,
                    wall_seconds=earlier_wall + time.perf_counter() - start))
    finally:
        if bar is not None:
            bar.close()
    updates = scene.realizations * scene.n_blocks * engine.steps_done
    info = {
        "version": _version(),
        "arch": engine.arch,
        "stepping": engine.stepping,
        "compile_seconds": compile_seconds,
        **({"events": engine.event_counts} if hasattr(engine, "event_counts") else {}),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "taichi": ".".join(map(str, __import__("taichi").__version__)),
        "numpy": np.__version__,
        "machine": f"{platform.machine()} {os.cpu_count()} cpus",
    }
    if until_steady is not None:
        if steady is None:
            steady = _check_steady(times, stuck, turnover, until_steady)
        reached = bool(steady is not None and steady.reached)
        info["steady"] = {
            "reached": reached, "cap_hit": not reached,
            "t_steady": steady.t_steady if reached else None,
            "stuck_fraction_mean": steady.value_mean if reached else None,
            "stuck_fraction_std": steady.value_std if reached else None,
            "window": until_steady.window, "tolerance": until_steady.tolerance,
            "t_cap": until_steady.t_cap if np.isfinite(until_steady.t_cap) else None,
        }
    run = Run(scene=scene, t=np.array(times), stuck_fraction=np.array(stuck).T,
              energy=np.array(energy).T, state=engine.get_state(),
              wall_seconds=earlier_wall + time.perf_counter() - start,
              stepping_seconds=stepping_seconds,
              block_updates_per_second=updates / max(stepping_seconds, 1e-12),
              info=info,
              work=np.array(work).T if flows and scene.has_plate else None,
              dissipated=np.array(dissipated).T if flows and scene.has_friction else None)
    # Without plate work or friction the energy is conserved; with them it balances.
    excursion = run.energy_balance_error
    if excursion > ENERGY_WARNING:
        what = "energy moved" if scene.conservative else "energy balance E - E0 - W + D"
        message = (f"{what} by {excursion:.1%} of E(0) (dt = {scene.dt:g} with "
                   f"{scene.integrator}, stability limit {scene.stability_limit:g}): "
                   f"the time step is too large for these results to be trusted")
        info["warnings"] = [message]
        warnings.warn(message, AccuracyWarning, stacklevel=2)
    return run


def _write_checkpoint(path: Path, scene: Scene, engine, record: dict) -> None:
    """Engine state and the record so far, in one ``.npz``, atomically."""
    if not hasattr(engine, "checkpoint"):       # the exact solver: its state will do
        state = engine.get_state()
        arrays = {"x": state.x, "v": state.v, "slipping": state.slipping,
                  "time": np.array(engine.time), "steps_done": np.array(engine.steps_done)}
    else:
        arrays = engine.checkpoint()
    arrays = {f"engine_{k}": v for k, v in arrays.items()}
    for name in ("times", "energy", "stuck", "turnover", "work", "dissipated"):
        arrays[f"record_{name}"] = np.array(record[name])
    meta = {"scene": scene.to_dict(), "next_check": record["next_check"],
            "stepping_seconds": record["stepping_seconds"],
            "wall_seconds": record["wall_seconds"], "version": _version()}
    arrays["meta"] = np.array(json.dumps(meta))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _read_checkpoint(path: Path, scene: Scene, engine) -> dict:
    """Restore ``engine`` from a checkpoint and return the record so far."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        if meta["scene"] != scene.to_dict():
            raise ValueError(f"checkpoint {path} belongs to another scene; remove it "
                             f"to start afresh")
        engine_data = {k[len("engine_"):]: data[k] for k in data.files
                       if k.startswith("engine_")}
        record = {k[len("record_"):]: list(data[k]) for k in data.files
                  if k.startswith("record_")}
    if hasattr(engine, "restore"):
        engine.restore(engine_data)
    else:
        engine.set_state(State(engine_data["x"], engine_data["v"],
                               engine_data["slipping"]), float(engine_data["time"]))
    record.update(next_check=meta["next_check"],
                  stepping_seconds=meta["stepping_seconds"],
                  wall_seconds=meta["wall_seconds"])
    return record


def _check_steady(times, stuck, turnover, until: UntilSteady):
    from .observe.steady import detect_steady_state

    t = np.array(times)
    if t[-1] - t[0] < until.window:
        return None
    return detect_steady_state(t, np.array(stuck).T, until.window, until.tolerance,
                               np.array(turnover).T, until.turnover_tolerance)
