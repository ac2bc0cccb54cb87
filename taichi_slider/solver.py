"""The solver contract: what every solver of a scene does, and the one constructor.

Every front door (``simulate``, ``render``, the viewer, sweeps, scripts) reaches a
solver through :func:`make_engine`; every solver passes the same contract test
(``tests/test_contract.py``).  Taichi-free: importing it starts nothing.

A new solver implements :class:`Solver`, registers a factory in :data:`SOLVERS` and
names it in the integrator table (:data:`taichi_slider.methods.METHODS`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from .initial import State
    from .scene import Scene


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
    steps_done: int

    @property
    def time(self) -> float:
        """The clock (nondimensional time, eq. 5)."""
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

    def set_state(self, state: State, time: float = 0.0) -> None:
        """Load a state; the clock is set to ``time``."""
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


def _taichi(scene: Scene, state: State | None, stepping: str, arch: str | None) -> Solver:
    from .engine import Engine
    from .runtime import ensure_initialized

    ensure_initialized(arch)
    return Engine(scene, state=state, stepping=stepping)


def _exact(scene: Scene, state: State | None, stepping: str, arch: str | None) -> Solver:
    from .exact_fast import FastExactEngine

    return FastExactEngine(scene, state=state)


def _exact_reference(
    scene: Scene, state: State | None, stepping: str, arch: str | None
) -> Solver:
    from .exact import ExactEngine

    return ExactEngine(scene, state=state)


def _reference(
    scene: Scene, state: State | None, stepping: str, arch: str | None
) -> Solver:
    from .reference import ReferenceEngine

    return ReferenceEngine(scene, state=state)


#: Solver name -> factory ``(scene, state, stepping, arch) -> Solver``.  The
#: integrator table names the solver of each integrator; ``reference`` (the numpy
#: oracle of verlet and rk4) and ``exact-reference`` (the plain event-driven solver,
#: the oracle of ``exact``: the same events) are chosen explicitly.
SOLVERS: dict[str, Callable[..., Solver]] = {
    "taichi": _taichi,
    "exact": _exact,
    "exact-reference": _exact_reference,
    "reference": _reference,
}


def make_engine(
    scene: Scene,
    state: State | None = None,
    stepping: str = "auto",
    arch: str | None = None,
    solver: str | None = None,
) -> Solver:
    """The solver that runs ``scene``: the one constructor of every front door.

    Parameters
    ----------
    scene : Scene
    state : State, optional
        Initial state instead of the scene's initial condition.
    stepping : {"auto", "ensemble", "lattice"}
        Stepping strategy of the Taichi engine (ignored by the others).
    arch : str, optional
        Taichi backend, used if Taichi is not initialised yet (default cpu).
    solver : {"taichi", "exact", "exact-reference", "reference"}, optional
        Default: the integrator table's solver of ``scene.integrator`` (Taichi for
        verlet and rk4, the event-driven solver for exact: ``exact_fast``, with
        ``exact.py``'s plain one as ``exact-reference``).

    Returns
    -------
    Solver
    """
    from .methods import METHODS

    name = solver or METHODS[scene.integrator].solver
    if name not in SOLVERS:
        raise ValueError(f"solver = {name!r}: allowed: {', '.join(SOLVERS)}")
    if name in ("taichi", "reference") and scene.integrator == "exact":
        raise ValueError(f"solver {name!r} cannot run integrator 'exact'")
    if name in ("exact", "exact-reference") and scene.integrator != "exact":
        raise ValueError(
            f"the exact solver needs integrator = 'exact', not {scene.integrator!r}"
        )
    return SOLVERS[name](scene, state, stepping, arch)


__all__ = ["SOLVERS", "SimulationError", "Solver", "make_engine"]
