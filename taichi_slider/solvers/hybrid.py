"""The hybrid: a time-stepping integrator through the transient, the exact solver after.

A scene with ``exact_from`` set (:data:`taichi_slider.model.fields.FIELDS`) runs its
``integrator`` (verlet or rk4, the Taichi engine) from its start state and hands the
state over to the exact event-driven solver
(:class:`~taichi_slider.solvers.exact.engine.FastExactEngine`) at the switch:

- at ``exact_from`` (a time): at the step nearest to it (``steps_in`` of the span
  from the clock's start); a clock started at or after it starts exact;
- at ``"steady"``: once the integrator's stuck fraction passes docs/STEADY.md's
  criterion (:func:`taichi_slider.observe.steady.detect_steady_state` with
  :data:`STEADY_SWITCH`: the figure scripts' window 2000 and 0.01 per decade, two
  standard errors, turnover below 0.1), checked every quarter window.  The solver
  measures the stuck fraction and the flag turnover itself, every
  ``record_interval`` from its clock's start (as a recorder would), into a record of
  at most :data:`WATCH_CAPACITY` samples: a full record keeps every other sample and
  samples half as often, so a checkpoint's arrays keep one shape.

After the switch the exact solver runs from the state at the switch, at the same
``dt`` (its recording unit).  What the transient's time step did stays in the state
(docs/MODEL.md, the hybrid; docs/REPRODUCTION.md, Fig. 3 with the exact solver).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.clock import steps_in
from .protocol import Clocked, Solver, start_state

if TYPE_CHECKING:
    from ..model.initial import State
    from ..model.scene import Scene

#: Phases of the hybrid, as its checkpoint stores them.
MD, EXACT = 0, 1
#: Samples the ``"steady"`` switch keeps at most (then every other one is dropped).
WATCH_CAPACITY = 4096


@dataclass(frozen=True)
class SteadySwitch:
    """The criterion of ``exact_from = "steady"`` (``UntilSteady``'s fields, the
    figure scripts' values; docs/STEADY.md)."""

    window: float = 2000.0
    tolerance: float = 0.01
    turnover_tolerance: float = 0.1
    significance: float = 2.0


STEADY_SWITCH = SteadySwitch()


class SteadyWatch:
    """The stuck fraction and flag turnover of the MD phase, sampled every ``every``
    steps, and the steady-state test on them (fixed-size arrays: a checkpoint)."""

    def __init__(self, scene: Scene, criterion: SteadySwitch, capacity: int):
        self.criterion = criterion
        self.every = scene.record_steps
        # Checked every quarter window (``UntilSteady``'s default), in samples.
        quarter = steps_in(criterion.window / 4, scene.dt)
        self.check_samples = max(1, round(quarter / self.every))
        reps = scene.realizations
        self.times = np.zeros(capacity)
        self.stuck = np.zeros((reps, capacity))
        self.turnover = np.zeros((reps, capacity))
        self.flags = np.zeros(scene.shape, dtype=bool)
        # Samples stored, base samples per stored one, base samples taken.
        self.counts = np.zeros(3, dtype=np.int64)

    def start(self, engine: Solver) -> None:
        """Forget the record; sample ``engine`` now (its clock's start)."""
        self.counts[:] = (0, 1, 0)
        self.sample(engine)

    def due(self, steps_done: int) -> bool:
        return steps_done % self.every == 0

    def sample(self, engine: Solver) -> bool:
        """Record the engine's state; whether the record is steady now (checked
        every quarter window of base samples)."""
        from ..observe.steady import flag_turnover

        n, stride, taken = (int(c) for c in self.counts)
        now = engine.get_slipping()
        # No turnover before the first sample: 0, as the criterion reads its NaN.
        churn = flag_turnover(self.flags, now) if taken else np.zeros(len(now))
        self.flags = now
        if taken % stride == 0:
            if n == self.times.size:  # full: keep every other sample
                n = (n + 1) // 2
                for a in (self.times, self.stuck, self.turnover):
                    a[..., :n] = a[..., ::2][..., :n].copy()
                stride *= 2
            if taken % stride == 0:
                self.times[n] = engine.time
                self.stuck[:, n] = engine.measure()[1]
                self.turnover[:, n] = churn
                n += 1
        taken += 1
        self.counts[:] = (n, stride, taken)
        return (taken - 1) % self.check_samples == 0 and self.steady()

    def steady(self) -> bool:
        from ..observe.steady import detect_steady_state

        n = int(self.counts[0])
        c = self.criterion
        if n < 3 or self.times[n - 1] - self.times[0] < c.window:
            return False
        return detect_steady_state(
            self.times[:n],
            self.stuck[:, :n],
            c.window,
            c.tolerance,
            self.turnover[:, :n],
            c.turnover_tolerance,
            c.significance,
        ).reached

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "watch_times": self.times.copy(),
            "watch_stuck": self.stuck.copy(),
            "watch_turnover": self.turnover.copy(),
            "watch_flags": self.flags.copy(),
            "watch_counts": self.counts.copy(),
        }

    def restore(self, data: dict[str, np.ndarray]) -> None:
        for name in ("times", "stuck", "turnover", "flags", "counts"):
            value = np.asarray(data[f"watch_{name}"])
            old = getattr(self, name)
            if value.shape != old.shape:
                raise ValueError(
                    f"checkpoint entry 'watch_{name}' has shape {value.shape}, "
                    f"expected {old.shape}"
                )
            setattr(self, name, value.astype(old.dtype))


class HybridEngine(Clocked):
    """The scene's integrator (verlet or rk4) to ``scene.exact_from``, the exact
    solver after (module docstring); the solver contract throughout.

    Parameters
    ----------
    scene : Scene
        ``exact_from`` set; ``dt`` is the integrator's step and, after the switch,
        the exact solver's unit of :meth:`advance`.
    md : Solver
        The time-stepping solver of ``scene`` (the registry builds the Taichi engine).
    state : State, optional
        Start state; default the scene's initial condition.
    log_events : bool
        Keep the exact solver's events (:meth:`event_log`).
    steady : SteadySwitch
        The criterion of ``exact_from = "steady"``.
    """

    def __init__(
        self,
        scene: Scene,
        md: Solver,
        state: State | None = None,
        log_events: bool = False,
        steady: SteadySwitch = STEADY_SWITCH,
    ):
        if scene.exact_from is None:
            raise ValueError("HybridEngine needs a scene with exact_from set")
        self.scene = scene
        self.md = md
        self.arch = md.arch
        self.stepping = f"{md.stepping}, then events"
        self.checkpoint_values = {
            **getattr(md, "checkpoint_values", {}),
            "phase": (MD, EXACT),
        }
        self._log_events = log_events
        self._steady = steady
        self._exact: Any = None
        self.watch: SteadyWatch | None = None
        self.set_state(start_state(scene, state))

    # ------------------------------------------------------------------ phases
    @property
    def phase(self) -> str:
        """``"md"`` before the switch, ``"exact"`` after it."""
        return "exact" if self._phase == EXACT else "md"

    @property
    def active(self) -> Solver:
        """The solver that holds the present state."""
        return self._exact if self._phase == EXACT else self.md

    @property
    def switch_time(self) -> float | None:
        """When the exact solver took over (None: not yet)."""
        if self._switch_steps < 0:
            return None
        return self.clock.t0 + self._switch_steps * self.dt

    def _switch_step(self) -> int | None:
        """The step (from the clock's start) of a switch at a time; None for
        ``"steady"``."""
        when = self.scene.exact_from
        if not isinstance(when, float):  # "steady"
            return None
        span = when - self.clock.t0
        return steps_in(span, self.dt, at_least=0) if span > 0 else 0

    def exact_engine(self) -> Solver:
        """The exact solver (made once, loaded at each switch)."""
        if self._exact is None:
            from .exact.engine import FastExactEngine

            scene = self.scene.replace(integrator="exact", dt=self.dt, exact_from=None)
            self._exact = FastExactEngine(
                scene, state=self.md.get_state(), log_events=self._log_events
            )
        return self._exact

    def _switch(self, steps: int) -> None:
        """Hand the MD state over, ``steps`` steps after the clock's start."""
        exact = self.exact_engine()
        exact.set_state(self.md.get_state(), self.clock.t0 + steps * self.dt, self.dt)
        self._phase, self._switch_steps = EXACT, steps

    # ------------------------------------------------------------------ contract
    def compile(self) -> None:
        self.md.compile()
        self.exact_engine().compile()

    def _advance(self, n_steps: int) -> None:
        done = self.steps_done
        end = done + n_steps
        at = self._switch_step()
        while done < end and self._phase == MD:
            stop = end if at is None else min(end, at)
            if self.watch is not None:
                stop = min(stop, (done // self.watch.every + 1) * self.watch.every)
            self.md.advance(stop - done)
            done = stop
            steady = (
                self.watch is not None
                and self.watch.due(done)
                and self.watch.sample(self.md)
            )
            if steady or done == at:
                self._switch(done)
        if done < end:
            self._exact.advance(end - done)

    def set_state(self, state: State, time: float = 0.0, dt: float | None = None) -> None:
        self._start_clock(time, dt)
        self.md.set_state(state, time, self.dt)
        self._phase, self._switch_steps = MD, -1
        if self.scene.exact_from == "steady":  # sampled on this clock's steps
            self.watch = SteadyWatch(self.scene, self._steady, WATCH_CAPACITY)
            self.watch.start(self.md)
        elif self._switch_step() == 0:
            self._switch(0)

    def get_state(self) -> State:
        return self.active.get_state()

    def get_slipping(self) -> np.ndarray:
        return self.active.get_slipping()

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        return self.active.measure()

    def block_energy(self) -> np.ndarray:
        return self.active.block_energy()

    def energy_flows(self) -> tuple[np.ndarray, np.ndarray]:
        return self.active.energy_flows()

    def check_finite(self, energy: np.ndarray) -> None:
        self.active.check_finite(energy)

    @property
    def event_counts(self) -> dict[str, int]:
        """The exact solver's events since the switch (none before it)."""
        return self._exact.event_counts if self._phase == EXACT else {}

    def event_log(self, realization: int = 0) -> list[tuple[float, str, int]]:
        """The exact solver's events since the switch (``log_events=True``)."""
        if self._phase != EXACT:
            return []
        return self._exact.event_log(realization)

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The MD engine's entries (after the switch: loaded with the exact state,
        its forces recomputed), the hybrid's clock, its phase and switch step, and
        the ``"steady"`` record: the same keys and shapes in either phase."""
        if self._phase == EXACT:
            self.md.set_state(self._exact.get_state(), self.time, self.dt)
        data = self.md.checkpoint()
        data.update(self.clock.to_arrays())
        data["phase"] = np.array(self._phase, dtype=np.int8)
        data["switch_steps"] = np.array(self._switch_steps, dtype=np.int64)
        if self.watch is not None:
            data.update(self.watch.arrays())
        return data

    def restore(self, data: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint` output: in the MD phase bit for bit, in
        the exact one from the state (equal to rounding, as the exact solver)."""
        self.md.restore(data)
        self.clock.restore(data)
        if self.watch is not None:
            self.watch.restore(data)
        self._phase, self._switch_steps = MD, int(data["switch_steps"])
        if int(data["phase"]) == EXACT:
            exact = self.exact_engine()
            exact.set_state(self.md.get_state(), self.time, self.dt)
            self._phase = EXACT


__all__ = ["STEADY_SWITCH", "WATCH_CAPACITY", "HybridEngine", "SteadySwitch", "SteadyWatch"]
