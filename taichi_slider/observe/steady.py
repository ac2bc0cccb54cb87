"""Steady-state detection on the stuck fraction ``Cs(T)``.

The criterion: the ensemble-mean stuck fraction has stopped drifting when, in every
window of length ``window`` (time) from some time ``t_s`` to the end of the record,
the least-squares line through it changes by less than ``tolerance`` over the window,
and (where the turnover of the stick flags was recorded) the stuck blocks have
settled: between consecutive records, the blocks whose flag changed number fewer than
``turnover_tolerance`` times the stuck ones, on average over the window.  The second
part tells the steady state from the early phase, where almost every block slips and
the stuck fraction is low and flat too, but the few stuck blocks are renewed at every
record (turnover about 2, against about 0.01 in the steady state: docs/STEADY.md).
``t_s`` is the first such time; the steady value ``Cs_f`` of each realization is its
mean over ``[t_s, end]``, and the ensemble's is their mean and standard deviation.
"""

from dataclasses import dataclass

import numpy as np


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
        Largest change over a window within the steady interval (or in the last
        window, if not reached).
    """

    reached: bool
    t_steady: float
    value_mean: float
    value_std: float
    per_realization: np.ndarray
    drift: float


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


def detect_steady_state(
    t,
    stuck_fraction,
    window: float,
    tolerance: float = 0.01,
    turnover=None,
    turnover_tolerance: float = 0.1,
) -> SteadyState:
    """Apply the criterion (module docstring) to a record.

    Parameters
    ----------
    t : ndarray, shape (nT,)
    stuck_fraction : ndarray, shape (R, nT) or (nT,)
    window : float
        Window length (time); should span many oscillations and cluster events.
    tolerance : float
        Allowed change of the mean stuck fraction over one window.
    turnover : ndarray, shape (R, nT) or (nT,), optional
        Flag changes since the previous record over stuck blocks (see
        :func:`flag_turnover`); NaN at the first record.
    turnover_tolerance : float
        Allowed mean turnover over a window.
    """
    cs = np.atleast_2d(np.asarray(stuck_fraction, dtype=np.float64))
    t = np.asarray(t, dtype=np.float64)
    if window <= 0 or window > t[-1] - t[0]:
        raise ValueError(
            f"window = {window}: must be in (0, {t[-1] - t[0]:g}], the length of the record"
        )
    drifts = window_drifts(t, cs.mean(axis=0), window)
    valid = np.flatnonzero(~np.isnan(drifts))
    good = drifts[valid] < tolerance
    if turnover is not None:
        churn = np.atleast_2d(np.asarray(turnover, dtype=np.float64))
        churn = np.where(np.isnan(churn), 0.0, churn).mean(axis=0)  # no change at t0
        churn[0] = churn[1] if churn.size > 1 else 0.0
        end = np.searchsorted(t, t + window, side="right")
        settled = np.array([churn[i : end[i]].mean() < turnover_tolerance for i in valid])
        good &= settled
    bad = valid[~good]
    last_valid = valid[-1]
    if bad.size and bad[-1] == last_valid:
        return SteadyState(
            False,
            float("nan"),
            float("nan"),
            float("nan"),
            np.full(cs.shape[0], np.nan),
            float(drifts[last_valid]),
        )
    start = valid[0] if not bad.size else bad[-1] + 1
    per = cs[:, start:].mean(axis=1)
    return SteadyState(
        True,
        float(t[start]),
        float(per.mean()),
        float(per.std()),
        per,
        float(np.nanmax(drifts[start:])),
    )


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
