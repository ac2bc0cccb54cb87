"""The one constructor: :func:`make_engine` and the registry :data:`SOLVERS`.

Every front door (``simulate``, ``render``, the viewer, sweeps, scripts) reaches a
solver through :func:`make_engine`.  A new solver implements
:class:`~taichi_slider.solvers.protocol.Solver`, registers a factory in
:data:`SOLVERS` and is named in the integrator table
(:data:`taichi_slider.model.methods.METHODS`).  The solvers are imported when first
built, so importing the registry starts nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from .protocol import Solver, start_state

if TYPE_CHECKING:
    from ..model.initial import State
    from ..model.scene import Scene


def _taichi(scene: Scene, state: State | None, stepping: str, arch: str | None) -> Solver:
    from .taichi.engine import Engine
    from .taichi.runtime import ensure_initialized

    ensure_initialized(arch)
    return Engine(scene, state=state, stepping=stepping)


def _hybrid(scene: Scene, state: State | None, stepping: str, arch: str | None) -> Solver:
    from .hybrid import HybridEngine

    state = start_state(scene, state)
    return HybridEngine(scene, _taichi(scene, state, stepping, arch), state=state)


def _exact(scene: Scene, state: State | None, stepping: str, arch: str | None) -> Solver:
    from .exact.engine import FastExactEngine

    return FastExactEngine(scene, state=state)


def _exact_reference(
    scene: Scene, state: State | None, stepping: str, arch: str | None
) -> Solver:
    from .exact.plain import ExactEngine

    return ExactEngine(scene, state=state)


def _reference(
    scene: Scene, state: State | None, stepping: str, arch: str | None
) -> Solver:
    from .reference import ReferenceEngine

    return ReferenceEngine(scene, state=state)


#: Solver name -> factory ``(scene, state, stepping, arch) -> Solver``.  The
#: integrator table names the solver of each integrator, and a scene with
#: ``exact_from`` gets ``hybrid`` (the Taichi engine, then the exact solver:
#: :mod:`.hybrid`); ``reference`` (the numpy oracle of verlet and rk4) and
#: ``exact-reference`` (the plain event-driven solver, the oracle of ``exact``: the
#: same events) are chosen explicitly.
SOLVERS: dict[str, Callable[..., Solver]] = {
    "taichi": _taichi,
    "hybrid": _hybrid,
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
        Initial state instead of the scene's initial condition (built here, once,
        and handed to the solver).
    stepping : {"auto", "ensemble", "bands", "tiles", "lattice"}
        Stepping strategy of the Taichi engine (ignored by the others).
    arch : str, optional
        Taichi backend, used if Taichi is not initialised yet (default cpu).
    solver : {"taichi", "hybrid", "exact", "exact-reference", "reference"}, optional
        Default: ``hybrid`` for a scene with ``exact_from`` (its integrator, then
        the exact solver), else the integrator table's solver of
        ``scene.integrator`` (Taichi for verlet and rk4, the event-driven solver for
        exact: ``exact_fast``, with ``exact.py``'s plain one as
        ``exact-reference``).

    Returns
    -------
    Solver

    Raises
    ------
    MemoryLimitError
        (a ``ValueError``) where the run would need more memory than the machine
        has (:mod:`taichi_slider.model.limits`), before anything is allocated.
    """
    from ..model.limits import check_scene
    from ..model.methods import METHODS

    name = solver or ("hybrid" if scene.hybrid else METHODS[scene.integrator].solver)
    if name not in SOLVERS:
        raise ValueError(f"solver = {name!r}: allowed: {', '.join(SOLVERS)}")
    if (name == "hybrid") != scene.hybrid:
        raise ValueError(
            f"solver {name!r} with exact_from = {scene.exact_from!r}: the hybrid "
            "solver runs the scenes with exact_from set, and only those"
        )
    if name in ("taichi", "reference") and scene.integrator == "exact":
        raise ValueError(f"solver {name!r} cannot run integrator 'exact'")
    if name in ("exact", "exact-reference") and scene.integrator != "exact":
        raise ValueError(
            f"the exact solver needs integrator = 'exact', not {scene.integrator!r}"
        )
    check_scene(scene)  # before anything of the scene's size is allocated
    return SOLVERS[name](scene, start_state(scene, state), stepping, arch)


__all__ = ["SOLVERS", "make_engine"]
