"""The integrator table: one row per method, read by Scene validation, the CLI's
help and the engines (the way scipy keeps ``solve_ivp``'s ``METHODS``).

Taichi-free: importing it starts nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Method:
    """One integrator.

    Attributes
    ----------
    name : str
        The ``Scene.integrator`` value.
    solver : {"taichi", "exact"}
        Which solver runs it (:data:`taichi_slider.solvers.registry.SOLVERS`).
    order : int or None
        Order of accuracy in ``dt`` (None: no time step).
    passes : tuple of str
        The Taichi engine's passes of one step (empty for solvers without steps).
    stability_dt_omega : float
        Largest stable ``dt * omega`` on the harmonic oscillator (``inf``: no limit).
    force_evaluations : int
        Force evaluations per step (0: no step).
    note : str
        One line of accuracy and cost, for ``--help`` and the docs.
    """

    name: str
    solver: str
    order: int | None
    passes: tuple[str, ...]
    stability_dt_omega: float
    force_evaluations: int
    note: str


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        # velocity Verlet: kick + drift, then (force, kick, rules), then shifts; stable for
        # dt*omega < 2.
        Method(
            "verlet",
            "taichi",
            2,
            ("verlet_drift", "rules", "shifts"),
            2.0,
            1,
            "velocity Verlet: symplectic, 2nd order, 1 force evaluation per step; "
            "the default (dt = 0.025: energy change 3e-4 over T = 2000 at mu = 2); "
            "fastest",
        ),
        # classical RK4: four stages (three force evaluations, the fourth is the stored
        # force of the step's start), then (force, rules), then shifts; stable for
        # dt*omega < 2*sqrt(2) (its stability region on the imaginary axis).
        Method(
            "rk4",
            "taichi",
            4,
            ("rk_stage1", "rk_stage2", "rk_stage3", "rk_stage4", "rules", "shifts"),
            2.0 * math.sqrt(2.0),
            4,
            "classical Runge-Kutta: 4th order, 4 force evaluations per step, about 4x "
            "verlet's cost per step; dt = 0.0125 keeps energy to 7e-7 over T = 2000",
        ),
        # The paper's semianalytical method: no time step, hence no limit.
        Method(
            "exact",
            "exact",
            None,
            (),
            math.inf,
            0,
            "semianalytical (the paper's): exact cluster normal modes between events "
            "found by root finding; energy to 1e-13; cost grows with the events: with "
            "numba (taichi-slider[exact]) a compiled event loop, ~13x verlet (dt = "
            "0.025) per realization through the transient and ~0.17x in the steady "
            "state (1D 4096, mu = 2, 8 realizations on all cores, bench/exact_cost.py),"
            " and in 2D (the series tier, 64 x 64, mu = 2.5) ~5x in the steady state "
            "and ~330x through the first 50 time units; numpy searches without numba;"
            " dt is only the recording unit",
        ),
    )
}

__all__ = ["METHODS", "Method"]


@dataclass(frozen=True)
class AccuracyLevel:
    """A named point on the speed-accuracy trade (docs/BENCHMARKS.md, Accuracy).

    Each level was chosen by a rule on measurements: the cheapest setting whose
    energy change ``|E(T)/E(0) - 1|`` over T = 2000 at mu = 2 stays below
    ``energy_bound`` (1D: ``bench/accuracy.py``; 2D and the scene options:
    ``bench/levels.py``).  ``dt`` is per dimension; a driver plate raises the
    fastest frequency to ``sqrt(omega_max^2 + k_plate)`` and the step shrinks by
    the same factor (the same ``dt * omega_max``).

    Attributes
    ----------
    name : str
    integrator, dtype : str
    dt : dict of int to float
        Time step per dimension, without a plate.
    energy_bound : float
        The level's rule (with plate work or friction: the energy balance).
    cost : float
        Cost of a run (per unit of simulated time) relative to the ``figure`` level
        (1D, measured by ``bench/accuracy.py``).
    ns_per_update : float or None
        Cost per block-update in nanoseconds (1D 4096 x 8, ``bench/levels.py``, this
        project's 2-vCPU machine; None for the event-driven exact solver).
    note : str
    """

    name: str
    integrator: str
    dtype: str
    dt: dict[int, float]
    energy_bound: float
    cost: float
    ns_per_update: float | None
    note: str


ACCURACY_LEVELS: dict[str, AccuracyLevel] = {
    lv.name: lv
    for lv in (
        AccuracyLevel(
            "quick",
            "verlet",
            "f64",
            {1: 0.1, 2: 0.07},
            1e-2,
            0.25,
            2.3,
            "a first look: energy change < 1e-2; transients ~10% short",
        ),
        AccuracyLevel(
            "figure",
            "verlet",
            "f64",
            {1: 0.025, 2: 0.025},
            1e-3,
            1.0,
            1.9,
            "the default: energy change < 1e-3 (check-dt tells whether it suffices)",
        ),
        AccuracyLevel(
            "publication",
            "rk4",
            "f64",
            {1: 0.0125, 2: 0.0088},
            1e-6,
            8.0,
            4.5,
            "energy change < 1e-6, phases to 1e-4 rad: spectra, long coherent oscillations",
        ),
        AccuracyLevel(
            "exact",
            "exact",
            "f64",
            {1: 0.025, 2: 0.025},
            1e-12,
            13.0,
            None,
            "the semianalytical solver: no time step (dt is the recording unit); "
            "per realization ~13x the figure level through the transient (random "
            "start to T = 1000) and ~0.17x in the steady state (T = 2000 from an MD "
            "state at T = 3000; 1D 4096, mu = 2, 8 realizations on all cores, "
            "bench/exact_cost.py)",
        ),
    )
}

#: The level a scene has when it names none.
DEFAULT_ACCURACY = "figure"

__all__ += ["ACCURACY_LEVELS", "DEFAULT_ACCURACY", "AccuracyLevel"]


#: The exact solver's cost per unit of simulated time in the steady state, relative
#: to the figure level, per dimension (docs/BENCHMARKS.md, bench/exact_cost.py, 8
#: realizations on all cores): 1D 0.17 (4096 blocks, mu = 2), 2D 1.3 (64 x 64, mu =
#: 2.5, from the MD state at T = 6000, recording every unit: the series tier, 1.24
#: to 1.5 in three runs).
EXACT_STEADY_COST = {1: 0.17, 2: 1.3}


def hybrid_cost(
    level: str, integrator: str, exact_from: float | str, t_end: float, dim: int
) -> dict[str, object]:
    """The cost of a hybrid run (``exact_from``) relative to the figure level: the
    level's cost for the share of the run before the switch, the exact solver's
    steady state (:data:`EXACT_STEADY_COST`) after it.

    docs/BENCHMARKS.md, "The hybrid's cost": verlet to T = 1000 of 4000 and exact
    after, 1D mu = 2, measured 0.37x figure at 1024 blocks and 0.58x at 4096, where
    this model gives 0.38.  None where it cannot say: a ``"steady"`` switch (its
    time is known only in the run: ``cost_range`` then bounds it, from a switch at
    the start to none), or a level that runs another integrator than the scene's
    (its cost is not this scene's part before the switch).  A switch still in the
    transient costs more after it than the steady state's ratio says (the exact
    solver from the random start: the ``exact`` level's 13x in 1D).
    """
    lv = ACCURACY_LEVELS[level]
    md = lv.cost if lv.integrator == integrator else None
    after = EXACT_STEADY_COST[dim]
    share = min(exact_from, t_end) / t_end if isinstance(exact_from, float) else None
    cost = None if md is None or share is None else md * share + after * (1 - share)
    return {
        "exact_from": exact_from,
        "share_before_switch": share,
        "cost_before_switch": md,
        "cost_after_switch": after,
        "cost_relative_to_figure": cost,
        "cost_range": None if md is None else sorted((md, after)),
        "source": "docs/BENCHMARKS.md, The hybrid's cost",
    }


__all__ += ["EXACT_STEADY_COST", "hybrid_cost"]
