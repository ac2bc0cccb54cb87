"""Power spectra of block velocities (Fig. 5) and the normal-mode lines (eq. 12)."""

import math

import numpy as np


def velocity_spectrum(v: np.ndarray, sample_interval: float, segments: int = 1):
    """Power spectral density of one block's velocity.

    Parameters
    ----------
    v : ndarray, shape (T,)
        Velocity samples, equally spaced in time.
    sample_interval : float
        Time between samples (nondimensional).
    segments : int
        Welch segments (1: a Hann-windowed periodogram of the whole window).

    Returns
    -------
    omega : ndarray
        Angular frequencies ``2 pi f``.
    power : ndarray
        Spectral density per unit angular frequency.
    """
    v = np.asarray(v, dtype=np.float64)
    nperseg = max(8, v.size // segments)
    from scipy import signal  # imported here: a second at every start otherwise

    f, p = signal.welch(
        v,
        fs=1.0 / sample_interval,
        window="hann",
        nperseg=nperseg,
        detrend="constant",
        scaling="density",
    )
    return 2 * math.pi * f, p / (2 * math.pi)


def mode_frequencies(n: int) -> np.ndarray:
    """``omega_l = 2 sin(l pi / (2(n+1)))``, l = 1..n: the lines of a cluster of n
    blocks between stuck neighbours (eq. 12)."""
    l = np.arange(1, n + 1)
    return 2.0 * np.sin(l * math.pi / (2 * (n + 1)))


def resolution(n_samples: int, sample_interval: float) -> float:
    """Angular-frequency resolution of a window: ``2 pi / (n dt)``."""
    return 2 * math.pi / (n_samples * sample_interval)
