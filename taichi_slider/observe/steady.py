"""Steady-state detection on the stuck fraction ``Cs(T)``, and its late drift.

``Cs`` of the paper's lattices keeps creeping up long after its transient, by about
0.005 per decade of ``T`` in 1D at ``mu = 2`` (docs/LONG_TIME.md): a criterion that
asks only for a small change per window fires while the drift goes on, and its
``Cs_f`` depends on when the run stopped.  So the criterion (docs/STEADY.md) bounds
the drift per decade of ``T``, with the ensemble's standard error: the record is
steady from ``t_s`` when, over the span ``[t_s, end]``,

1. **bounded drift**: the slope ``b`` of ``Cs`` against ``log10 T`` (least squares,
   every decade weighing the same, per realization, averaged) satisfies
   ``|b| + significance * SE < tolerance``, the standard error ``SE`` from the
   spread of the realizations' slopes (with one realization, ``|b| < tolerance``);
2. **a long enough look**: the span is at least ``window`` long and at least as long
   as the time taken to get there (``end - t_s >= t_s - t_0``: a factor of two in
   ``T``, 0.3 decade);
3. **settled flags** (where the turnover of the stick flags was recorded): between
   consecutive records, the blocks whose flag changed number fewer than
   ``turnover_tolerance`` times the stuck ones, on average over the span.  This tells
   the steady state from the early phase, where almost every block slips and ``Cs``
   is low and flat too, but the few stuck blocks are renewed at every record.

``t_s`` is the earliest record time that passes; ``Cs_f`` of each realization is its
mean over ``[t_s, end]``, and the ensemble's is their mean and standard deviation.
:func:`late_drift` reports what a run still does at its end: the slope per decade
over the last half of its record, its standard error, and the value at the horizon.
"""

from dataclasses import dataclass

import numpy as np

#: A drift of more than this many standard errors is a drift (criterion and report).
SIGNIFICANCE = 2.0


@dataclass(frozen=True)
class SteadyState:
    """Result of :func:`detect_steady_state`.

    Attributes
    ----------
    reached : bool
        Whether the record ends in a steady state.
    t_steady : float
        Start of the steady interval (NaN if not reached).
    value_mean, value_std : float
        ``Cs_f`` over realizations (of each realization's mean over the interval).
    per_realization : ndarray, shape (R,)
    drift : float
        Ensemble-mean slope of ``Cs`` per decade of ``T`` over ``[t_steady, end]``;
        if not reached, over the shortest span the look condition allows (the last
        half of the record, or its last ``window``).
    drift_se : float
        Its standard error over realizations (NaN with one realization).
    """

    reached: bool
    t_steady: float
    value_mean: float
    value_std: float
    per_realization: np.ndarray
    drift: float
    drift_se: float = float("nan")


def flag_turnover(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Blocks whose stick flag changed between two records, over the stuck blocks
    now (at least one), per realization: shape (R,)."""
    prev = np.asarray(previous, dtype=bool).reshape(len(previous), -1)
    cur = np.asarray(current, dtype=bool).reshape(len(current), -1)
    changed = (prev != cur).sum(axis=1)
    stuck = np.maximum(1, (~cur).sum(axis=1))
    return changed / stuck


def window_drifts(t: np.ndarray, y: np.ndarray, window: float) -> np.ndarray:
    """Change over ``window`` of the least-squares line through ``y`` on every window
    ``[t_i, t_i + window]`` that fits in the record (NaN where it does not)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    out = np.full(t.size, np.nan)
    end = np.searchsorted(t, t + window, side="right")
    for i in range(t.size):
        j = end[i]
        if t[i] + window > t[-1] + 1e-12 or j - i < 3:
            continue
        slope = np.polyfit(t[i:j], y[i:j], 1)[0]
        out[i] = abs(slope) * window
    return out


def trailing_slopes(x: np.ndarray, y: np.ndarray, weights=None) -> np.ndarray:
    """Weighted least-squares slope of ``y`` against ``x`` over every trailing span.

    Parameters
    ----------
    x : ndarray, shape (nT,)
    y : ndarray, shape (R, nT)
    weights : ndarray, shape (nT,), optional
        Weight of each sample (default 1).

    Returns
    -------
    ndarray, shape (R, nT)
        Column ``i``: the slope of the line through ``(x[i:], y[:, i:])``; NaN for
        spans of fewer than 3 samples.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.atleast_2d(np.asarray(y, dtype=np.float64))
    w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=np.float64)
    xc = x - x.mean()  # centred: the sums below keep their digits

    def suffix(a):
        return np.cumsum(a[..., ::-1], axis=-1)[..., ::-1]

    n = suffix(w)
    sx, sxx = suffix(w * xc), suffix(w * xc * xc)
    sy, sxy = suffix(w * y), suffix(w * y * xc)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (n * sxy - sx * sy) / (n * sxx - sx * sx)
    slope[:, suffix(np.ones_like(xc)) < 3] = np.nan
    return slope


def log_weights(t: np.ndarray) -> np.ndarray:
    """Weights that spread a fit against ``log10 T`` evenly over its decades: each
    sample weighs the stretch of ``log T`` it stands for (``t > 0``)."""
    return np.gradient(np.log(np.asarray(t, dtype=np.float64)))


def _suffix_means(a: np.ndarray) -> np.ndarray:
    """Mean of ``a[i:]`` for every ``i``."""
    return np.cumsum(a[::-1])[::-1] / np.arange(a.size, 0, -1)


def detect_steady_state(
    t,
    stuck_fraction,
    window: float,
    tolerance: float = 0.01,
    turnover=None,
    turnover_tolerance: float = 0.1,
    significance: float = SIGNIFICANCE,
) -> SteadyState:
    """Apply the criterion (module docstring) to a record.

    Parameters
    ----------
    t : ndarray, shape (nT,)
    stuck_fraction : ndarray, shape (R, nT) or (nT,)
    window : float
        Shortest span (time); should hold many oscillations and cluster events.
    tolerance : float
        Largest drift of ``Cs`` per decade of ``T`` accepted as steady (its bound at
        ``significance`` standard errors).
    turnover : ndarray, shape (R, nT) or (nT,), optional
        Flag changes since the previous record over stuck blocks (see
        :func:`flag_turnover`); NaN at the first record.
    turnover_tolerance : float
        Allowed mean turnover over the span.
    significance : float
        Standard errors added to the drift before it is compared with ``tolerance``.
    """
    cs = np.atleast_2d(np.asarray(stuck_fraction, dtype=np.float64))
    t = np.asarray(t, dtype=np.float64)
    if window <= 0 or window > t[-1] - t[0]:
        raise ValueError(
            f"window = {window}: must be in (0, {t[-1] - t[0]:g}], the length of the record"
        )
    positive = t > 0  # log10 T: the sample at T = 0 (if any) is left out of the fits
    slopes = np.full(cs.shape, np.nan)
    tp = t[positive]
    slopes[:, positive] = trailing_slopes(np.log10(tp), cs[:, positive], log_weights(tp))
    drift = slopes.mean(axis=0)  # per decade of T
    reps = cs.shape[0]
    if reps > 1:
        se = slopes.std(axis=0, ddof=1) / np.sqrt(reps)
        bound = np.abs(drift) + significance * se
    else:
        se = np.full(t.size, np.nan)
        bound = np.abs(drift)
    span = t[-1] - t
    # (2) the look: at least a window, and at least the time taken to get there.
    looks = (span >= window - 1e-9) & (span >= t - t[0] - 1e-9)
    with np.errstate(invalid="ignore"):
        good = bound < tolerance
    if turnover is not None:
        churn = np.atleast_2d(np.asarray(turnover, dtype=np.float64))
        churn = np.where(np.isnan(churn), 0.0, churn).mean(axis=0)  # no change at t0
        churn[0] = churn[1] if churn.size > 1 else 0.0
        good &= _suffix_means(churn) < turnover_tolerance
    passed = np.flatnonzero(looks & good)
    if not passed.size:
        # The shortest span the look allows: the last half of the record.
        last = int(np.flatnonzero(looks & positive)[-1]) if (looks & positive).any() else 0
        return SteadyState(
            False,
            float("nan"),
            float("nan"),
            float("nan"),
            np.full(reps, np.nan),
            float(drift[last]),
            float(se[last]),
        )
    start = int(passed[0])
    per = cs[:, start:].mean(axis=1)
    return SteadyState(
        True,
        float(t[start]),
        float(per.mean()),
        float(per.std()),
        per,
        float(drift[start]),
        float(se[start]),
    )


def log_slope(
    t: np.ndarray, stuck_fraction: np.ndarray, t_from: float, t_to: float
) -> tuple[float, float]:
    """Slope of ``Cs`` per decade of ``T`` over ``[t_from, t_to]``, and its error.

    The least-squares slope of each realization's ``Cs`` against ``log10 T``, each
    decade weighing the same (:func:`log_weights`), averaged over realizations.

    Parameters
    ----------
    t : ndarray, shape (nT,)
    stuck_fraction : ndarray, shape (R, nT)
    t_from, t_to : float
        The times fitted (``t_from > 0``).

    Returns
    -------
    slope, se : float
        Mean slope (change of ``Cs`` per decade) and its standard error over
        realizations (NaN with one realization or fewer than 3 samples).
    """
    t = np.asarray(t, dtype=np.float64)
    cs = np.atleast_2d(np.asarray(stuck_fraction, dtype=np.float64))
    use = (t >= t_from) & (t <= t_to) & (t > 0)
    if use.sum() < 3:
        return float("nan"), float("nan")
    slopes = trailing_slopes(np.log10(t[use]), cs[:, use], log_weights(t[use]))[:, 0]
    reps = slopes.size
    se = float(slopes.std(ddof=1) / np.sqrt(reps)) if reps > 1 else float("nan")
    return float(slopes.mean()), se


def late_drift(
    t: np.ndarray, stuck_fraction: np.ndarray, decades: float = float(np.log10(2.0))
) -> dict[str, float | bool | None]:
    """What a run still does at its end: the slope of ``Cs`` per decade of ``T``
    (:func:`log_slope`) over the last ``decades`` of the record (``[T_end
    10**-decades, T_end]``, by default its last half; from the first record after
    ``T = 0`` if the record is shorter).

    Parameters
    ----------
    t : ndarray, shape (nT,)
    stuck_fraction : ndarray, shape (R, nT)
    decades : float

    Returns
    -------
    dict
        ``per_decade`` (change of ``Cs`` per decade of ``T``), ``per_decade_se``
        (standard error over realizations; None with one), ``drifting`` (the slope
        is more than :data:`SIGNIFICANCE` standard errors from zero; None with one
        realization), ``from`` and ``to`` (the times fitted), ``cs``, ``cs_se``
        (mean of ``Cs`` over the last tenth of that span: the value at the horizon).
        Only None values for a record of fewer than 3 samples after ``T = 0``.
    """
    t = np.asarray(t, dtype=np.float64)
    cs = np.atleast_2d(np.asarray(stuck_fraction, dtype=np.float64))
    after = t[t > 0]
    empty: dict[str, float | bool | None] = {
        "per_decade": None,
        "per_decade_se": None,
        "drifting": None,
    }
    if after.size < 3:
        return empty
    first = max(t[-1] * 10.0**-decades, after[0])
    slope, se = log_slope(t, cs, first, t[-1])
    if np.isnan(slope):
        return empty
    horizon = cs[:, t >= t[-1] - 0.1 * (t[-1] - first)].mean(axis=1)
    reps = cs.shape[0]
    known = not np.isnan(se)
    return {
        "per_decade": slope,
        "per_decade_se": se if known else None,
        "drifting": bool(abs(slope) > SIGNIFICANCE * se) if known else None,
        "from": float(first),
        "to": float(t[-1]),
        "cs": float(horizon.mean()),
        "cs_se": float(horizon.std(ddof=1) / np.sqrt(reps)) if reps > 1 else None,
    }


def transient_length(
    t: np.ndarray,
    stuck_fraction: np.ndarray,
    level: float,
    window: float = 20.0,
    tolerance: float = 0.02,
) -> float:
    """First time the running mean of one realization's ``Cs(T)`` (over ``window``,
    the time of the window's last sample) is within ``tolerance`` of ``level`` (its
    late value); ``nan`` if it never is.  Assumes evenly spaced ``t``."""
    t = np.asarray(t, dtype=float)
    stuck_fraction = np.asarray(stuck_fraction, dtype=float)
    width = max(1, int(round(window / (t[1] - t[0])))) if t.size > 1 else 1
    width = min(width, stuck_fraction.size)
    smooth = np.convolve(stuck_fraction, np.ones(width) / width, mode="valid")
    close = np.flatnonzero(np.abs(smooth - level) <= tolerance)
    return float(t[close[0] + width - 1]) if close.size else float("nan")


def late_stuck_fraction(
    t: np.ndarray, stuck_fraction: np.ndarray, tail: float = 0.25
) -> np.ndarray:
    """Mean of each realization's ``Cs(T)`` over the last ``tail`` of the record
    (``T >= (1 - tail) T_end``): the late value of a run not tested for steadiness.
    Shape ``(R,)`` from ``stuck_fraction`` of shape ``(R, nT)``."""
    t = np.asarray(t, dtype=float)
    late = t >= (1.0 - tail) * t[-1]
    return np.asarray(stuck_fraction, dtype=float)[:, late].mean(axis=1)


def steady_stuck_fraction(
    t: np.ndarray,
    stuck_fraction: np.ndarray,
    t_steady: float | None = None,
    tail: float = 0.25,
) -> np.ndarray:
    """``Cs_f``, the steady stuck fraction, per realization: the one definition used
    by ``summary.json``, the sweeps, the figure scripts and the benchmarks.

    The mean of each realization's ``Cs(T)`` from ``t_steady`` on, where the run's
    steady-state criterion held (``run.info["steady"]["t_steady"]``); otherwise the
    mean over the last ``tail`` of the record (:func:`late_stuck_fraction`).

    Parameters
    ----------
    t : ndarray, shape (nT,)
        Recorded times.
    stuck_fraction : ndarray, shape (R, nT)
    t_steady : float, optional
        When the criterion held; None for a run not tested, or not steady.
    tail : float
        Fraction of the record averaged without ``t_steady``.

    Returns
    -------
    ndarray, shape (R,)
    """
    if t_steady is None:
        return late_stuck_fraction(t, stuck_fraction, tail)
    t = np.asarray(t, dtype=float)
    return np.asarray(stuck_fraction, dtype=float)[:, t >= t_steady].mean(axis=1)
