"""Time written once: the conversion of a time span into steps, and the clock that
every solver keeps (docs/MODEL.md, "Time integration").

A solver's time is always ``t0 + steps_done * dt``: ``t0`` is where its state was
set, ``steps_done`` the steps advanced since then.  Nothing accumulates, so a
resumed run reads the same clock as one that never stopped, and the step size
cannot change under a running solver (a new ``dt`` is a new solver, or an explicit
:meth:`Clock.set`).
"""

from __future__ import annotations

import math
import numbers

import numpy as np


def steps_in(span: float, dt: float, at_least: int = 1) -> int:
    """The whole number of steps of ``dt`` nearest to ``span``, at least ``at_least``.

    Parameters
    ----------
    span : float
        A time span (nondimensional time, eq. 5): ``t_end``, a record interval, a
        steady-state window.
    dt : float
        The step, > 0.
    at_least : int
        The fewest steps returned (1: every span takes a step; 0: a zero span is
        none).

    Returns
    -------
    int
        ``max(at_least, round(span / dt))``.
    """
    return max(at_least, int(round(span / dt)))


class Clock:
    """A solver's time: ``time = t0 + steps_done * dt``.

    Parameters
    ----------
    dt : float
        The unit of ``advance`` (the time step, or the recording unit of a solver
        without one), finite and > 0.  Fixed for the clock's life.
    t0 : float
        The time at which the state was set.
    """

    __slots__ = ("_dt", "steps_done", "t0")
    _dt: float
    t0: float
    steps_done: int

    def __init__(self, dt: float, t0: float = 0.0):
        if not (isinstance(dt, numbers.Real) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt = {dt!r}: must be a finite number > 0")
        self._dt = float(dt)
        self.t0 = float(t0)
        self.steps_done = 0

    @property
    def dt(self) -> float:
        """The unit of a step (read-only: a new step size is a new clock)."""
        return self._dt

    @property
    def time(self) -> float:
        """``t0 + steps_done * dt``."""
        return self.t0 + self.steps_done * self._dt

    def step_time(self, k: int) -> float:
        """The time at the start of the ``k``-th step from now (``k = 0``: now)."""
        return self.t0 + (self.steps_done + k) * self._dt

    def set(self, time: float) -> None:
        """Start counting again from ``time`` (a state was loaded)."""
        self.t0 = float(time)
        self.steps_done = 0

    @staticmethod
    def steps(n_steps: int) -> int:
        """``n_steps`` checked: a whole number >= 0 (``ValueError`` otherwise)."""
        if type(n_steps) is not int and (  # a plain int: no abstract-class check
            isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral)
        ):
            raise ValueError(f"n_steps = {n_steps!r}: must be a whole number")
        if n_steps < 0:
            raise ValueError(f"n_steps = {n_steps}: must be >= 0")
        return int(n_steps)

    def tick(self, n_steps: int) -> None:
        """Count ``n_steps`` more steps."""
        self.steps_done += n_steps

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The clock as a checkpoint stores it: ``time`` and ``t0`` (float64),
        ``steps_done`` (int64), 0-d arrays."""
        return {
            "time": np.array(self.time, dtype=np.float64),
            "steps_done": np.array(self.steps_done, dtype=np.int64),
            "t0": np.array(self.t0, dtype=np.float64),
        }

    def restore(self, data) -> None:
        """Continue from :meth:`to_arrays` output.  A checkpoint without ``t0`` (an
        earlier version's) gives it as ``time - steps_done * dt``."""
        self.steps_done = int(data["steps_done"])
        if "t0" in data:
            self.t0 = float(data["t0"])
        else:
            self.t0 = float(data["time"]) - self.steps_done * self._dt


__all__ = ["Clock", "steps_in"]
