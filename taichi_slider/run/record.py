"""What a run records and when: the samples (:class:`Recorder`), the schedule of
samples, stops and checkpoints in steps (:class:`Schedule`), and the stop rule of a
run until steady (:class:`UntilSteady`, :func:`check_steady`, :func:`steady_info`).

Times given in time units become steps through
:func:`taichi_slider.model.clock.steps_in`, the one conversion.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.checks import Checks
from ..model.clock import steps_in
from ..model.scene import Scene

__all__ = ["Recorder", "Schedule", "UntilSteady", "check_steady", "steady_info"]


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
            self._turnover(engine.get_slipping())
        if self.on_record is not None:
            self.on_record(engine)

    @property
    def at_once(self) -> bool:
        """Whether samples may be recorded in a batch (:meth:`record`): not when an
        observer looks at the engine at every sample (``on_record``)."""
        return self.on_record is None

    def advance_sampled(self, engine, steps: list[int]) -> None:
        """Advance ``engine`` to each of ``steps`` and record there what
        :meth:`sample` would, from one
        :meth:`~taichi_slider.solvers.protocol.Solver.advance_sampled`."""
        samples = engine.advance_sampled(steps, self.flows, self.track_turnover)
        lists = self.lists
        for k in range(len(samples.times)):
            lists["times"].append(float(samples.times[k]))
            lists["energy"].append(samples.energy[k])
            lists["stuck"].append(samples.stuck[k])
            if self.flows:
                lists["work"].append(samples.work[k])
                lists["dissipated"].append(samples.dissipated[k])
            if self.track_turnover:
                self._turnover(samples.slipping[k])

    def _turnover(self, now: np.ndarray) -> None:
        """Record the flag turnover since the last sample, and keep ``now``."""
        from ..observe.steady import flag_turnover

        self.lists["turnover"].append(
            np.full(self.scene.realizations, np.nan)
            if self._flags is None
            else flag_turnover(self._flags, now)
        )
        self._flags = now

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


def steady_info(steady, until: UntilSteady) -> dict[str, Any]:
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


def check_steady(recorder: Recorder, until: UntilSteady):
    """The steady-state test of the record so far (None while it is shorter than
    ``until.window``): :func:`taichi_slider.observe.detect_steady_state`."""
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
