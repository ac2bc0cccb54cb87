"""A run's metrics, each defined once: ``summary.json``, the sweeps' tables, check-dt
and the figures all take them from here.

Every metric is a function of a finished run (anything with a :class:`Run`'s ``t``,
``stuck_fraction``, ``energy``, ``work``, ``dissipated``, ``state``, ``scene`` and
``info``).  Per-realization metrics return shape ``(R,)``; a run's single number is
their reduction, named in the function's docstring.

Where two definitions both mean something, they are two named metrics:

energy change
    :func:`energy_change_end`: ``|E(T_end)/E(0) - 1|``, the change between the end
    points (``summary.json``'s ``energy_relative_change``);
    :func:`energy_change_max`: the largest ``|E(t) - E(0) - W(t) + D(t)| / E(0)`` over
    the record, the energy balance (``|E(t)/E(0) - 1|`` without plate or friction):
    what an accuracy bound is about, since an end point can hide an excursion.
mean cluster size
    :func:`mean_cluster_size_pooled`: over all clusters of all realizations at once
    (Fig. 9's ``n_bar``, the sweeps' ``mean_cluster_size``);
    :func:`mean_cluster_size_per_realization`: each realization's own mean, shape
    ``(R,)``, for paired comparisons of ensembles (check-dt); their mean weighs every
    realization alike, however many clusters it has.

Times are in the model's nondimensional units (docs/MODEL.md), sizes in blocks.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..observe.clusters import cluster_sizes, mean_cluster_size
from ..observe.steady import steady_stuck_fraction
from ..observe.steady import transient_length as _transient_length

if TYPE_CHECKING:
    from ..model.initial import State
    from ..model.scene import Scene


class Run(Protocol):
    """What the metrics read of a finished run: a
    :class:`~taichi_slider.run.result.Run` or anything with its arrays.  Structural,
    so that this module, which the run's class calls, does not import it."""

    scene: Scene
    t: np.ndarray
    stuck_fraction: np.ndarray
    energy: np.ndarray
    state: State
    info: dict[str, Any]
    work: np.ndarray | None
    dissipated: np.ndarray | None


__all__ = [
    "cs_f",
    "cs_f_from",
    "energy_balance",
    "energy_change_end",
    "energy_change_end_per_realization",
    "energy_change_max",
    "energy_change_max_per_realization",
    "energy_excursion",
    "mean_cluster_size_per_realization",
    "mean_cluster_size_pooled",
    "steady_time",
    "transient_length",
    "transient_lengths",
]


# ---------------------------------------------------------------------- Cs_f
def steady_time(run: Run) -> float | None:
    """When the run's steady-state criterion held (``info["steady"]["t_steady"]``),
    or None for a run not tested for steadiness or not steady."""
    steady = run.info.get("steady") or {}
    return steady.get("t_steady") if steady.get("reached") else None


def cs_f(run: Run) -> np.ndarray:
    """``Cs_f``, the steady stuck fraction, per realization, shape (R,): the mean of
    ``Cs(T)`` from :func:`steady_time` on where the criterion held, else over the last
    quarter of the record (:func:`taichi_slider.observe.steady_stuck_fraction`).
    ``summary.json``, the sweeps and the figures give its mean and standard deviation
    (``ddof = 0``) over realizations."""
    return steady_stuck_fraction(run.t, run.stuck_fraction, steady_time(run))


def cs_f_from(run: Run) -> str:
    """What :func:`cs_f` averaged, in words (``summary.json``'s ``cs_f_from``)."""
    t_steady = steady_time(run)
    if t_steady is None:
        return "last quarter of the record"
    return f"steady state, T >= {t_steady:g}"


# ---------------------------------------------------------------------- transient
def transient_lengths(run: Run) -> np.ndarray:
    """Each realization's transient, shape (R,): the first time the running mean of
    its ``Cs(T)`` over 20 time units is within 0.02 of its own :func:`cs_f`
    (:func:`taichi_slider.observe.transient_length`); ``nan`` where it never is."""
    level = cs_f(run)
    return np.array(
        [_transient_length(run.t, s, c) for s, c in zip(run.stuck_fraction, level)],
        dtype=float,
    )


def transient_length(run: Run) -> float:
    """The run's transient length: :func:`steady_time` where the steady-state
    criterion held, else the mean of :func:`transient_lengths` over the realizations
    where it is defined (``nan`` if it is nowhere)."""
    t_steady = steady_time(run)
    if t_steady is not None:
        return t_steady
    lengths = transient_lengths(run)
    return float(np.nanmean(lengths)) if np.isfinite(lengths).any() else math.nan


# ---------------------------------------------------------------------- energy
def _relative(change: np.ndarray, initial: np.ndarray) -> np.ndarray:
    """``|change| / initial``; ``inf`` or ``nan`` where ``E(0) = 0`` (no warning)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(change / initial)


def energy_balance(run: Run) -> np.ndarray:
    """``E(t) - E(0) - W(t) + D(t)`` per realization and sample, shape (R, nT): zero
    for exact dynamics (``E(t) - E(0)`` without plate or friction)."""
    balance = run.energy - run.energy[:, :1]
    if run.work is not None:
        balance = balance - run.work
    if run.dissipated is not None:
        balance = balance + run.dissipated
    return balance


def energy_change_end_per_realization(run: Run) -> np.ndarray:
    """The end-point energy change per realization, shape (R,):
    ``|E(T_end)/E(0) - 1|``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(run.energy[:, -1] / run.energy[:, 0] - 1)


def energy_change_end(run: Run) -> float:
    """The end-point energy change: the largest over realizations of
    ``|E(T_end)/E(0) - 1|`` (``summary.json``'s ``energy_relative_change``)."""
    return float(np.max(energy_change_end_per_realization(run)))


def energy_change_max_per_realization(run: Run) -> np.ndarray:
    """The largest energy balance over the record per realization, shape (R,):
    ``max_t |E(t) - E(0) - W(t) + D(t)| / E(0)`` (:func:`energy_balance`)."""
    return np.max(_relative(energy_balance(run), run.energy[:, :1]), axis=1)


def energy_change_max(run: Run) -> float:
    """The largest energy balance over realizations and recorded times,
    ``|E(t) - E(0) - W(t) + D(t)| / E(0)`` (``summary.json``'s
    ``energy_balance_error``; ``max |E(t)/E(0) - 1|`` without plate or friction)."""
    return float(np.max(energy_change_max_per_realization(run)))


def energy_excursion(run: Run) -> float:
    """The largest ``|E(t)/E(0) - 1|`` over realizations and recorded times, with
    the plate's work and the friction's losses left in (``summary.json``'s
    ``energy_relative_excursion``; equal to :func:`energy_change_max` without plate
    or friction)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.max(np.abs(run.energy / run.energy[:, :1] - 1)))


# ---------------------------------------------------------------------- clusters
def _final_sizes(run: Run) -> list[np.ndarray]:
    """Sizes (blocks) of the final state's clusters of slipping blocks, per
    realization (:func:`taichi_slider.observe.cluster_sizes`)."""
    return cluster_sizes(run.state.slipping, run.scene.bc)


def mean_cluster_size_pooled(run: Run) -> float:
    """The final state's mean cluster size over all clusters of all realizations at
    once (number-weighted; Fig. 9's ``n_bar``; 0 without clusters)."""
    return mean_cluster_size(_final_sizes(run))


def mean_cluster_size_per_realization(run: Run) -> np.ndarray:
    """Each realization's mean size of its final clusters, shape (R,) (0 for one
    without clusters): the values that check-dt pairs between ensembles."""
    return np.array([mean_cluster_size([s]) for s in _final_sizes(run)], dtype=float)
