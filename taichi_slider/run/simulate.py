"""``simulate(scene) -> Run``: a recorded simulation.

:func:`simulate` puts the parts together: a solver
(:func:`~taichi_slider.solvers.registry.make_engine`), a recorder and its schedule
(:mod:`.record`), the stop rule of a run until steady (:class:`UntilSteady`), a
checkpointer (:mod:`.checkpoint`), the stepping loop (:mod:`.loop`), provenance
(:func:`provenance`) and the accuracy warning; the :class:`~.result.Run` it returns
holds the arrays, the metrics (:mod:`.metrics`) and the files.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from ..model.initial import State
from ..model.scene import Scene
from ..solvers.registry import make_engine
from .checkpoint import Checkpointer
from .loop import Loop, finished_run
from .record import Recorder, Schedule, UntilSteady, check_steady, steady_info
from .result import SERIES, STATE, SUMMARY, Run, RunFileError

__all__ = [
    "ENERGY_WARNING",
    "SERIES",
    "STATE",
    "SUMMARY",
    "AccuracyWarning",
    "Recorder",
    "Run",
    "RunFileError",
    "Schedule",
    "UntilSteady",
    "progress_bar",
    "provenance",
    "scene_label",
    "simulate",
]

#: A run whose energy moved by more than this fraction of E(0) is flagged: the time
#: step is too large for the scheme's accuracy (a stable run can still be garbage).
ENERGY_WARNING = 0.05


class AccuracyWarning(UserWarning):
    """The run conserved energy poorly: its numbers are not to be trusted."""


def _version() -> str:
    from .._version import __version__

    return __version__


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


@contextlib.contextmanager
def _bar(schedule: Schedule, progress: bool | str, scene: Scene) -> Iterator[Any]:
    """The run's step bar (None without one), closed however the loop ends."""
    bar = progress_bar(schedule.cap_steps or schedule.n_steps, progress, scene_label(scene))
    try:
        yield bar
    finally:
        if bar is not None:
            bar.close()


def provenance(engine) -> dict[str, Any]:
    """How and where a run was made (``summary.json``'s provenance keys)."""
    return {
        "version": _version(),
        "arch": engine.arch,
        "stepping": engine.stepping,
        **({"events": engine.event_counts} if hasattr(engine, "event_counts") else {}),
        # A hybrid's switch to the exact solver (None: it had not switched).
        **({"switch_time": engine.switch_time} if hasattr(engine, "switch_time") else {}),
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
    stepping : {"auto", "ensemble", "bands", "tiles", "lattice"}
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
    if until_steady is not None:  # it records on past t_end, up to t_cap
        from ..model.limits import check_scene

        check_scene(scene, until=until_steady)
    engine = make_engine(scene, state=state, stepping=stepping, arch=arch)
    compile_start = time.perf_counter()
    engine.compile()
    compile_seconds = time.perf_counter() - compile_start
    schedule = Schedule.of(scene, until_steady, checkpoint_every)
    recorder = Recorder(scene, until_steady is not None, on_record)
    ckpt = Checkpointer(checkpoint, scene) if checkpoint is not None else None
    loop = Loop(engine, recorder, schedule, until_steady, ckpt, start)
    resumed = loop.resume_from_checkpoint()
    with _bar(schedule, progress, scene) as bar:
        loop.run(bar, first_sample=not resumed)
    info = dict(provenance(engine), compile_seconds=compile_seconds)
    if ckpt is not None:
        info["resumed_from_checkpoint"] = resumed
    if until_steady is not None:
        steady = loop.steady or check_steady(recorder, until_steady)
        info["steady"] = steady_info(steady, until_steady)
    run = finished_run(engine, recorder, loop, info)
    _warn_accuracy(run)
    return run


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
