"""Events of the exact solver: the search grid, the candidate filters and the
tolerances, written once for every tier.

A cluster's next event is searched on a grid of spacing :func:`search_spacing` over a
window; every grid interval is screened by the filters below, and a candidate is
refined by root finding (:meth:`taichi_slider.solvers.exact.plain._ExactLattice._refine`
on exact series, :func:`taichi_slider.solvers.exact.refine.refine` compiled):

* **stick** (eq. 8): the velocity changes sign in the interval
  (:func:`velocity_crosses_zero`) and the acceleration may be below 1 there
  (:func:`stick_may_hold`), or it touches zero and turns back inside the interval
  (:func:`stick_touches`: the acceleration changes sign);
* **slip** (eq. 9): a stuck block's ``|F| - 1`` changes sign upwards
  (:func:`slip_crosses`) or touches 0 inside the interval (:func:`slip_touches`).

The filters are written for numpy arrays (one entry per row and interval) and for
scalars alike: the compiled searches compile these very functions
(:mod:`taichi_slider.solvers.exact.refine`).  Derivations: docs/MODEL.md, "The exact
solver: derivations".
"""

from __future__ import annotations

import numpy as np

from ...model.scene import OMEGA_MAX

#: Brent's method tolerance on the event time (absolute, nondimensional time).
ROOT_TOL = 1e-13

#: Kinds of candidate events: a velocity sign change, a velocity that touches zero
#: and turns back inside one sample interval, a stuck neighbour's |F| crossing 1,
#: and |F| touching 1 inside one interval.
STICK, STICK_TOUCH, SLIP, SLIP_TOUCH = range(4)

#: A block slips once its |F| exceeds 1 by this much (rounding of F is ~1e-15).
SLIP_MARGIN = 1e-12

#: Stepping a slip's time past its root until ``|F| >= 1 + SLIP_MARGIN``: at most
#: this many steps of ``(1 + SLIP_MARGIN - |F|) / max(|dF/dT|, SLIP_MIN_RATE)``
#: (the floor keeps a step finite where ``F`` turns at the threshold).
SLIP_STEPS = 8
SLIP_MIN_RATE = 1e-3

#: Absolute slack of the stick filter (:func:`stick_may_hold`) on top of its error
#: bound.  The bound's curvature term is read at the interval's two ends, not at its
#: largest inside, and the filter must never drop a true stick (a candidate let
#: through costs one refinement, a candidate dropped is a missed event): the slack
#: covers what the ends miss.  It is far above rounding and far below the threshold
#: 1 that it guards.
STICK_SLACK = 1e-3

#: Search windows start at this length and double (up to MAX_WINDOW) while a cluster
#: has no event in them.
FIRST_WINDOW = 8.0
MAX_WINDOW = 256.0

#: Samples per fastest period, over 2 pi: the grid spacing is this over the lattice's
#: largest frequency (:func:`search_spacing`).
SPACING_TIMES_OMEGA = 0.25


def search_spacing(dim: int) -> float:
    """Grid spacing of the event searches, ``0.25 / omega_max`` (nondimensional time;
    ``omega_max = 2`` in 1D, ``2 sqrt 2`` in 2D)."""
    return SPACING_TIMES_OMEGA / OMEGA_MAX[dim]


def next_window(t_event, t_from, max_window):
    """A cluster's next search window after an event at ``t_event`` found from
    ``t_from``: about as far ahead as this one was."""
    return min(max(4.0 * (t_event - t_from), 1.0), max_window)


def velocity_crosses_zero(v0, v1):
    """The velocity changes sign in the interval, or reaches zero at its end."""
    return (v0 * v1 < 0) | ((v1 == 0) & (v0 != 0))


def stick_may_hold(v0, v1, a0, a1, bend, delta):
    """Where the velocity crosses zero: ``|A|`` may be below 1 at the root.

    At the true root (anywhere in the interval) ``A`` differs from its linear
    interpolant at the estimated root by at most ``|a1 - a0| + delta^2 / 8
    max|A''|``; the filter takes twice the curvature term (``bend``: the larger
    ``|A''|`` of the interval's ends) and :data:`STICK_SLACK`, so that no stick is
    filtered out.  Meaningful only where :func:`velocity_crosses_zero`.
    """
    frac = v0 / (v0 - v1)
    a_est = np.abs(a0 + frac * (a1 - a0))
    return a_est < 1.0 + STICK_SLACK + np.abs(a1 - a0) + 0.25 * delta * delta * bend


def stick_touches(v0, v1, a0, a1, cross, delta):
    """The velocity may touch zero and turn back inside the interval: the
    acceleration changes sign, the velocity does not (``cross``:
    :func:`velocity_crosses_zero`), and it is within about one interval's change of
    zero."""
    return (
        (a0 * a1 < 0)
        & np.logical_not(cross)
        & (v0 != 0)
        & (
            np.minimum(np.abs(v0), np.abs(v1))
            < 2 * delta * np.maximum(np.abs(a0), np.abs(a1))
        )
    )


def slip_crosses(g0, g1):
    """``g = |F| - 1`` changes sign upwards in the interval."""
    return (g0 < 0) & (g1 >= 0)


def slip_touches(g0, g1, d0, d1, delta):
    """``g = |F| - 1`` stays below 0 at both ends, but the force's rate ``d`` turns
    while ``g`` is within about one interval's change of 0."""
    return (
        (d0 * d1 < 0)
        & (g0 < 0)
        & (g1 < 0)
        & (np.maximum(g0, g1) > -2 * delta * np.maximum(np.abs(d0), np.abs(d1)))
    )


def stick_candidates(v, a, snap, delta: float, ids) -> list[tuple[int, int, int]]:
    """Candidate sticks of slipping blocks from their sampled motion (eq. 8).

    ``v``, ``a``, shape ``(R, nS)``: each row's velocity and acceleration at the
    samples; ``snap``, a callable giving ``d2A/dT2`` at the samples (called only
    where some velocity crosses zero).  Returns ``(sample interval, kind, ids[row])``
    tuples, the crossings (``STICK``) first, then the touches (``STICK_TOUCH``)."""
    v0, v1, a0, a1 = v[:, :-1], v[:, 1:], a[:, :-1], a[:, 1:]
    cross = velocity_crosses_zero(v0, v1)
    found = []
    if cross.any():
        s = snap()
        bend = np.maximum(np.abs(s[:, :-1]), np.abs(s[:, 1:]))
        with np.errstate(invalid="ignore", divide="ignore"):
            near = cross & stick_may_hold(v0, v1, a0, a1, bend, delta)
        found = [(int(k), STICK, int(ids[r])) for r, k in zip(*np.nonzero(near))]
    touch = stick_touches(v0, v1, a0, a1, cross, delta)
    found += [(int(k), STICK_TOUCH, int(ids[r])) for r, k in zip(*np.nonzero(touch))]
    return found


def slip_candidates(f, df, delta: float, ids) -> list[tuple[int, int, int]]:
    """Candidate slips of stuck neighbours from their sampled forces (eq. 9).

    ``f`` and ``df``, shape ``(B, nS)``: each neighbour's force and its rate at the
    samples.  Returns ``(sample interval, kind, ids[row])`` tuples, the crossings
    (``SLIP``) first, then the touches (``SLIP_TOUCH``)."""
    g = np.abs(f) - 1.0
    g0, g1 = g[:, :-1], g[:, 1:]
    up = slip_crosses(g0, g1)
    found = [(int(k), SLIP, int(ids[r])) for r, k in zip(*np.nonzero(up))]
    bump = slip_touches(g0, g1, df[:, :-1], df[:, 1:], delta)
    found += [(int(k), SLIP_TOUCH, int(ids[r])) for r, k in zip(*np.nonzero(bump))]
    return found


def earliest_event(candidates, times, refine):
    """The earliest event among sampled candidates, or None.

    Candidates ``(sample interval k, kind, index)`` are refined interval by interval
    in time order, ``refine(kind, index, times[k], times[k + 1])`` returning
    ``(t, kind, block)`` or None; the first interval that yields an event ends the
    search, and the earliest event found in it is returned."""
    candidates = sorted(candidates)
    best = None
    i = 0
    while i < len(candidates):
        k = candidates[i][0]
        while i < len(candidates) and candidates[i][0] == k:
            _, kind, j = candidates[i]
            i += 1
            found = refine(kind, j, times[k], times[k + 1])
            if found is not None and (best is None or found[0] < best[0]):
                best = found
        if best is not None:
            break
    return best
