"""Steady-state detection on the stuck fraction ``Cs(T)``.

The criterion: the ensemble-mean stuck fraction has stopped drifting when, in every
window of length ``window`` (time) from some time ``t_s`` to the end of the record,
the least-squares line through it changes by less than ``tolerance`` over the window.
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


def detect_steady_state(t, stuck_fraction, window: float, tolerance: float = 0.01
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
    """
    cs = np.atleast_2d(np.asarray(stuck_fraction, dtype=np.float64))
    t = np.asarray(t, dtype=np.float64)
    if window <= 0 or window > t[-1] - t[0]:
        raise ValueError(f"window = {window}: must be in (0, {t[-1] - t[0]:g}], the "
                         "length of the record")
    drifts = window_drifts(t, cs.mean(axis=0), window)
    valid = np.flatnonzero(~np.isnan(drifts))
    bad = valid[drifts[valid] >= tolerance]
    last_valid = valid[-1]
    if bad.size and bad[-1] == last_valid:
        return SteadyState(False, float("nan"), float("nan"), float("nan"),
                           np.full(cs.shape[0], np.nan), float(drifts[last_valid]))
    start = valid[0] if not bad.size else bad[-1] + 1
    per = cs[:, start:].mean(axis=1)
    return SteadyState(True, float(t[start]), float(per.mean()), float(per.std()), per,
                       float(np.nanmax(drifts[start:])))
