"""The solver contract: what every solver of a scene does.

Every solver passes the same contract test (``tests/test_contract.py``); the
registry (:mod:`.registry`) builds them.  Imports no solver: the solvers import it.
Taichi-free: importing it starts nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from ..model.clock import Clock

if TYPE_CHECKING:
    from ..model.initial import State
    from ..model.scene import Scene


class SimulationError(RuntimeError):
    """The state became non-finite (NaN or Inf)."""


def require_finite(energy: np.ndarray, when: str) -> None:
    """Raise :class:`SimulationError` naming the realizations whose ``energy`` is not
    finite; ``when`` says at which step or time, and with which solver."""
    bad = np.flatnonzero(~np.isfinite(energy))
    if bad.size:
        raise SimulationError(
            f"non-finite state (NaN or Inf) in realization(s) {bad.tolist()[:10]} {when}"
        )


@dataclass(frozen=True)
class Samples:
    """What a run records at each of ``S`` sample times
    (:meth:`Clocked.advance_sampled`): row ``k`` of every array is sample ``k``.

    Attributes
    ----------
    times : ndarray, shape (S,)
        The clock at each sample (``t0 + steps * dt``).
    energy, stuck : ndarray, shape (S, R)
        :meth:`Solver.measure` at each sample.
    work, dissipated : ndarray, shape (S, R), or None
        :meth:`Solver.energy_flows` at each sample (when asked for).
    slipping : ndarray, shape (S, *scene.shape), or None
        :meth:`Solver.get_slipping` at each sample (when asked for).
    """

    times: np.ndarray
    energy: np.ndarray
    stuck: np.ndarray
    work: np.ndarray | None = None
    dissipated: np.ndarray | None = None
    slipping: np.ndarray | None = None


def sample_steps(steps: Sequence[int], steps_done: int) -> np.ndarray:
    """``steps`` checked as the steps of samples to come: whole numbers, increasing,
    each after ``steps_done`` (``ValueError`` otherwise); int64, shape (S,)."""
    out = np.array([Clock.steps(k) for k in steps], dtype=np.int64)
    if out.size and (out[0] <= steps_done or np.any(np.diff(out) <= 0)):
        raise ValueError(
            f"sample steps {out.tolist()[:10]}: must increase from after "
            f"steps_done = {steps_done}"
        )
    return out


def sampled_by_steps(
    solver: Any, steps: Sequence[int], flows: bool = False, flags: bool = False
) -> Samples:
    """The definition of :meth:`Clocked.advance_sampled` for any solver: advance to
    each sample, then :meth:`~Solver.measure` (checked finite), and, if asked,
    :meth:`~Solver.energy_flows` and :meth:`~Solver.get_slipping`."""
    todo = sample_steps(steps, solver.steps_done)
    rows: dict[str, list] = {name: [] for name in ("times", "e", "c", "w", "d", "s")}
    for k in todo:
        solver.advance(int(k) - solver.steps_done)
        e, c = solver.measure()
        solver.check_finite(e)
        rows["times"].append(solver.time)
        rows["e"].append(e)
        rows["c"].append(c)
        if flows:
            w, d = solver.energy_flows()
            rows["w"].append(w)
            rows["d"].append(d)
        if flags:
            rows["s"].append(solver.get_slipping())
    realizations = solver.scene.realizations

    def stack(name, shape=(realizations,), dtype=np.float64):
        return np.array(rows[name], dtype=dtype).reshape((len(todo), *shape))

    return Samples(
        np.array(rows["times"], dtype=np.float64),
        stack("e"),
        stack("c"),
        stack("w") if flows else None,
        stack("d") if flows else None,
        stack("s", solver.scene.shape, bool) if flags else None,
    )


@runtime_checkable
class Solver(Protocol):
    """What every solver of a :class:`~taichi_slider.Scene` does.

    Attributes
    ----------
    scene : Scene
        The frozen scene it runs.
    arch : str
        Where it runs: ``"cpu"``, ``"cuda"``, ``"vulkan"`` (Taichi) or ``"numpy"``.
    stepping : str
        How it advances (``"ensemble"``, ``"lattice"``, ``"events"``, ``"reference"``).
    steps_done : int
        Units of ``dt`` advanced since the clock was last set.
    """

    scene: Scene
    arch: str
    stepping: str

    @property
    def steps_done(self) -> int:
        """Units of ``dt`` advanced since the clock was last set."""
        ...

    @property
    def time(self) -> float:
        """The clock (nondimensional time, eq. 5): ``t0 + steps_done * dt``."""
        ...

    @property
    def dt(self) -> float:
        """The unit of :meth:`advance`: the time step, or the recording unit of a
        solver without one."""
        ...

    def compile(self) -> None:
        """Compile whatever needs compiling, so that timing excludes it."""
        ...

    def advance(self, n_steps: int) -> None:
        """Advance by ``n_steps * dt``."""
        ...

    def get_state(self) -> State:
        """The present state (copies), arrays of shape ``scene.shape``."""
        ...

    def set_state(self, state: State, time: float = 0.0, dt: float | None = None) -> None:
        """Load a state; the clock starts again at ``time``, with step ``dt`` if
        given (validated as ``Scene.dt``; the solver's scene then has it)."""
        ...

    def get_slipping(self) -> np.ndarray:
        """Slipping flags, bool, shape ``scene.shape``."""
        ...

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Total energy (float64) and stuck fraction per realization, shape (R,) each."""
        ...

    def block_energy(self) -> np.ndarray:
        """Energy of every block (docs/MODEL.md), float64, shape ``scene.shape``."""
        ...

    def energy_flows(self) -> tuple[np.ndarray, np.ndarray]:
        """Plate work and friction dissipation since T = 0 per realization, float64,
        shape (R,) each (zeros for the paper's model)."""
        ...

    def check_finite(self, energy: np.ndarray) -> None:
        """Raise :class:`SimulationError` naming realizations with non-finite energy."""
        ...

    def advance_sampled(
        self, steps: Sequence[int], flows: bool = False, flags: bool = False
    ) -> Samples:
        """Advance to each of ``steps`` (values of ``steps_done``, increasing) in
        turn and sample there what a run records: :class:`Samples`, the same
        numbers as :meth:`advance` and :meth:`measure` (and, if asked,
        :meth:`energy_flows`, :meth:`get_slipping`) at each.  Raises
        :class:`SimulationError` at the first sample that is not finite."""
        ...

    def checkpoint(self) -> dict[str, np.ndarray]:
        """Everything the solver's future depends on, as numpy arrays."""
        ...

    def restore(self, data: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint` output of a solver of the same scene."""
        ...


class Clocked:
    """The clock bookkeeping every solver shares, written once (as scipy's
    ``OdeSolver.step`` does its status and clock before calling ``_step_impl``).

    A solver sets :attr:`scene` and calls :meth:`_start_clock` when it loads a
    state; :meth:`advance` checks its argument, calls the solver's
    ``_advance(n_steps)`` (which may read ``clock.step_time(k)``, the time of its
    ``k``-th step) and then counts the steps.  ``time``, ``dt`` and ``steps_done``
    are read-only: a new step size is a restart (``set_state(..., dt=...)``).
    """

    scene: Scene
    clock: Clock

    @property
    def time(self) -> float:
        """``t0 + steps_done * dt`` (nondimensional time, eq. 5)."""
        return self.clock.time

    @property
    def dt(self) -> float:
        """The unit of :meth:`advance`."""
        return self.clock.dt

    @property
    def steps_done(self) -> int:
        """Steps advanced since the state was set."""
        return self.clock.steps_done

    def _start_clock(self, time: float, dt: float | None = None) -> None:
        """Start counting from ``time``; a new ``dt`` becomes the scene's (validated
        by :class:`~taichi_slider.Scene`, with its message)."""
        if dt is not None and dt != self.scene.dt:
            self.scene = self.scene.replace(dt=dt)
        self.clock = Clock(self.scene.dt, time)

    def advance(self, n_steps: int) -> None:
        """Advance by ``n_steps * dt`` (``n_steps``: a whole number >= 0)."""
        n = Clock.steps(n_steps)
        if n:
            self._advance(n)
            self.clock.tick(n)

    def _advance(self, n_steps: int) -> None:
        raise NotImplementedError

    #: Whether :meth:`advance_sampled` costs less than advancing and measuring
    #: sample by sample: a run then records through it
    #: (:class:`taichi_slider.run.loop.Loop`); otherwise the run keeps its own
    #: calls (a time-stepping solver advances in chunks between samples, for the
    #: progress bar, and its plate clock rounds by those chunks).
    samples_at_once: bool = False

    def advance_sampled(
        self, steps: Sequence[int], flows: bool = False, flags: bool = False
    ) -> Samples:
        """:meth:`Solver.advance_sampled`: here sample by sample
        (:func:`sampled_by_steps`); a solver may do it at once."""
        return sampled_by_steps(self, steps, flows, flags)


def start_state(scene: Scene, state: State | None) -> State:
    """The state a solver starts from: ``state``, or else the scene's initial
    condition (:func:`~taichi_slider.initial_state`), built here and nowhere else."""
    if state is not None:
        return state
    from ..model.initial import initial_state

    return initial_state(scene)


__all__ = [
    "Clocked",
    "Samples",
    "SimulationError",
    "Solver",
    "require_finite",
    "sample_steps",
    "sampled_by_steps",
    "start_state",
]
