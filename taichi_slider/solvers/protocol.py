"""The solver contract: what every solver of a scene does.

Every solver passes the same contract test (``tests/test_contract.py``); the
registry (:mod:`.registry`) builds them.  Imports no solver: the solvers import it.
Taichi-free: importing it starts nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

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


def start_state(scene: Scene, state: State | None) -> State:
    """The state a solver starts from: ``state``, or else the scene's initial
    condition (:func:`~taichi_slider.initial_state`), built here and nowhere else."""
    if state is not None:
        return state
    from ..model.initial import initial_state

    return initial_state(scene)


__all__ = ["Clocked", "SimulationError", "Solver", "require_finite", "start_state"]
