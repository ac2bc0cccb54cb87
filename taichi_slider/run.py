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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .initial import State
from .scene import Scene

SUMMARY = "summary.json"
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

    # ------------------------------------------------------------------ summary
    @property
    def energy_relative_change(self) -> float:
        """Max over realizations of ``|E(t_end)/E(0) - 1|``."""
        return float(np.max(np.abs(self.energy[:, -1] / self.energy[:, 0] - 1)))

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
            "wall_seconds": self.wall_seconds,
            "stepping_seconds": self.stepping_seconds,
            "block_updates_per_second": self.block_updates_per_second,
            "steps": int(self.scene.n_steps),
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
            np.savez_compressed(tmp / SERIES, t=self.t, stuck_fraction=self.stuck_fraction,
                                energy=self.energy)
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
        with np.load(directory / STATE) as state:
            final = State(state["x"], state["v"], state["slipping"])
        known = {"scene", "version", "stuck_fraction_final_mean", "stuck_fraction_final_std",
                 "energy_relative_change", "energy_relative_excursion",
                 "energy_initial_mean", "wall_seconds", "stepping_seconds",
                 "block_updates_per_second", "steps", "t_final"}
        info = {k: v for k, v in summary.items() if k not in known}
        info["version"] = summary.get("version")
        return cls(scene=Scene.from_dict(summary["scene"]), t=t, stuck_fraction=stuck,
                   energy=energy, state=final, wall_seconds=summary["wall_seconds"],
                   stepping_seconds=summary["stepping_seconds"],
                   block_updates_per_second=summary["block_updates_per_second"],
                   info=info)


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


def simulate(scene: Scene, *, arch: str | None = None, stepping: str = "auto",
             state: State | None = None, progress: bool = False,
             on_record: Callable[[Any], None] | None = None) -> Run:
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

    Returns
    -------
    Run

    Raises
    ------
    SimulationError
        If the state becomes NaN or Inf (the message names the step and realization).
    """
    from .engine import Engine
    from .runtime import ensure_initialized

    start = time.perf_counter()
    ensure_initialized(arch)
    engine = Engine(scene, state=state, stepping=stepping)
    compile_start = time.perf_counter()
    engine.compile()
    compile_seconds = time.perf_counter() - compile_start

    n_steps, every = scene.n_steps, scene.record_steps
    record_steps = sorted(set(range(0, n_steps, every)) | {n_steps})
    times = np.array(record_steps, dtype=np.float64) * scene.dt
    energy = np.empty((scene.realizations, len(record_steps)))
    stuck = np.empty_like(energy)
    # Progress updates come at least ~100 times a run, never one launch per step.
    chunk = max(1, min(every, n_steps // 100))
    bar = _progress_bar(n_steps, progress)
    stepping_seconds = 0.0
    try:
        for k, target in enumerate(record_steps):
            while engine.steps_done < target:
                n = min(chunk, target - engine.steps_done)
                t0 = time.perf_counter()
                engine.advance(n)
                stepping_seconds += time.perf_counter() - t0
                if bar is not None:
                    bar.update(n)
            energy[:, k], stuck[:, k] = engine.measure()
            engine.check_finite(energy[:, k])
            if on_record is not None:
                on_record(engine)
    finally:
        if bar is not None:
            bar.close()
    updates = scene.realizations * scene.n_blocks * n_steps
    info = {
        "version": _version(),
        "arch": engine.arch,
        "stepping": engine.stepping,
        "compile_seconds": compile_seconds,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "taichi": ".".join(map(str, __import__("taichi").__version__)),
        "numpy": np.__version__,
        "machine": f"{platform.machine()} {os.cpu_count()} cpus",
    }
    return Run(scene=scene, t=times, stuck_fraction=stuck, energy=energy,
               state=engine.get_state(), wall_seconds=time.perf_counter() - start,
               stepping_seconds=stepping_seconds,
               block_updates_per_second=updates / max(stepping_seconds, 1e-12),
               info=info)
