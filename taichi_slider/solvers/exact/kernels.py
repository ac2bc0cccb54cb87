"""Compiled event search and 1D event loop of the fast exact solver (numba;
optional: ``pip install taichi-slider[exact]``).

The loop's functions (the second half of this file) are described in
:mod:`taichi_slider.solvers.exact.loop`, which drives them; the search is described here.

One call searches one cluster's window for its next event, with the events of
:meth:`taichi_slider.solvers.exact.engine._FastLattice._search` (numpy): the same grid, the
same
candidate filters on the intervals it looks at, the same refinements and Brent's
method (ported from scipy's ``brentq``).  It streams (it stops at the first interval
that holds an event, so a search costs as much as the time it looks ahead, not its
whole window), and it steps safely: a row is sampled only where a rigorous bound
cannot rule out its event (below), so most grid intervals of most rows are never
looked at (after its first :data:`DENSE_FIRST` intervals, sampled densely: most
searches of the transient end there, and cost less without the bounds' set-up).  The
samples' phases are rotated by ``omega delta 2**b`` (the binary digits of a jump),
afresh from ``cos`` and ``sin`` every 1024 intervals at most.

Why numba and not Taichi: a search is a small, variable-size job (one cluster's
modes, a few rows) launched ~1e4-1e5 times per realization, with a root finder inside;
an ``@njit`` function takes the numpy arrays as they are, with a call overhead of about
a microsecond, while a Taichi kernel needs fields or ndarrays of fixed type per launch
and costs tens of microseconds per launch from Python.

The cluster's state enters as *rows over modes*: every quantity sampled is

    y_r(T) = c_r + sum_l P_rl d_l(T),
    d_l(T) = q0_l cos(omega_l tau) + b0_l sin(omega_l tau)    (b0 = p0 / omega)
    d_l(T) = q0_l + b0_l tau                                   (omega_l = 0, b0 = p0)

with ``tau = T - t0_l`` (eqs. 11-12), the modes ``l`` those of the searched cluster and
of the clusters next to its open boundaries.  The first ``n_stick`` rows are
displacements of slipping blocks (stick candidates, from ``V`` and ``A``), the others
forces on stuck boundary blocks (slip candidates, from ``F`` and ``dF/dT``).

**Safe stepping.**  After every sample of a row the search proves, from the row's
values there, a length ``s`` over which the row cannot have its event, and skips the
grid intervals that lie inside ``[T, T + s]``: the row is sampled next at the start of
its first interval not covered (two consecutive samples then bracket that interval,
with the reference's candidate filters, as before).  An interval skipped is one where
the reference cannot find an event either: a stick needs ``V = 0`` with ``|A| < 1``
(eq. 8), a slip ``|F| >= 1`` (eq. 9), and the bounds exclude both with a margin
(:data:`SAFE_MARGIN`) far above rounding.  With ``A_l = |P_rl| R_l`` (``R_l`` the
mode's amplitude) the bounds are, for a block row,

* *Taylor*: ``|V(T + s)| >= |V| - |A| s - M s^2 / 2 > eta``, ``M = sum_l A_l
  omega_l^3`` (``eta``: ``|V| <= eta`` counts as a zero, ``SAFE_MARGIN`` times the
  row's scale);
* *envelope*: for a frequency ``Omega`` and the modes *near* it (``|omega_l - Omega|
  <= kappa``, :data:`NEAR`, nested tiers), the complex envelope ``W = V_N + i U_N``,
  ``U_N = sum_near omega_l P_rl d_l``, turns at about ``Omega``: ``A_N + Omega U_N =
  sum_near omega_l (Omega - omega_l) P_rl d_l``, bounded by ``e1 = sum_near A_l
  omega_l |omega_l - Omega|``, and ``|W|`` changes at most at that rate, with second
  derivative at most ``e2 = sum_near A_l omega_l (omega_l - Omega)^2`` in the frame
  turning at ``Omega``.  Where ``|V| <= eta``, ``|V_N| <= V_far + eta`` (the far
  modes' ``sum A_l omega_l``), so ``|A| >= Omega sqrt(|W|^2 - (V_far + eta)^2) - e1
  - A_far``; with ``|W(T + s)| >= |W| + s d|W|/dT - e2 s^2 / 2`` (or ``|W| - e1 s``)
  that stays ``>= 1 + SAFE_MARGIN`` for the ``s`` solved for;

and for a force row

* *Taylor*: ``|F(T + s)| <= |F| + |F'| s + M s^2 / 2 < 1 - SAFE_MARGIN``, ``M = sum_l
  A_l omega_l^2``;
* *envelope*: ``|F| <= |c| + X_far + |Z|``, ``Z = sum_near A e^{i omega tau}`` (the
  near modes' displacement and its quadrature), ``|Z(T + s)| <= |Z| + s d|Z|/dT +
  s^2 (|Z'|^2 / (2 |Z|) + e2 / 2)`` (``Z'`` in the frame turning at ``Omega``, ``e2 =
  sum_near A_l (omega_l - Omega)^2``), or ``|Z| + e1 s``, ``e1 = sum_near A_l
  |omega_l - Omega|``; zero modes (free translation) are in ``c``, which drifts at
  their rate.

``Omega`` is the cluster's leading frequency (the largest summed ``A_l omega_l^2`` of
the block rows, ``A_l`` of the force rows).  In the steady state the clusters ring
mostly in their top mode (``omega`` near 2), so ``e1`` and ``e2`` are small and a row
is sampled a few times per period instead of 8 times per time unit.  The ``skip``
argument scales the safe lengths (0: every sample, the dense search; the tests take
it above 1 to show that a skip past an event is caught by the comparison with the
reference).
"""

from __future__ import annotations

import math
from importlib import import_module
from typing import Any

import numpy as np

from .plain import NONE, ROOT_TOL, SLIP_MARGIN
from .state import (
    C_IDLE,
    C_SEARCH,
    C_SLIP,
    C_STICK,
    C_WORK,
    EV_SEARCH,
    EV_SLIP,
    EV_STICK,
    INT_FREE_TOP,
    INT_HEAP_SIZE,
    INT_LOG_COUNT,
    INT_LOG_ON,
    INT_PERIODIC,
    INT_SEQ,
    P_BOUNDARY,
    P_IDLE,
    P_STICK_ROW,
    P_WINDOW,
    PARAM_DELTA,
    PARAM_FIRST_WINDOW,
    PARAM_MARGIN,
    PARAM_MAX_WINDOW,
    PARAM_SKIP,
)

try:
    _numba: Any = import_module("numba")
    List: Any = import_module("numba.typed").List
except ImportError:  # pragma: no cover - numba is optional
    _numba = None
    List = None

#: The candidate kinds of taichi_slider.solvers.exact.plain (STICK, STICK_TOUCH, SLIP,
#: SLIP_TOUCH).
_STICK, _STICK_TOUCH, _SLIP, _SLIP_TOUCH = 0, 1, 2, 3

#: scipy.optimize.brentq's defaults.
_RTOL = 4 * np.finfo(float).eps
_MAXITER = 100

AVAILABLE = _numba is not None


def _jit(func):
    # nogil: realizations run in threads at once (FastExactEngine.advance).
    return _numba.njit(cache=True, nogil=True)(func) if _numba is not None else func


def _jit_bare(func):
    """``_jit`` without reference counting, for small helpers that take the state
    tuple and allocate nothing: with it, every call increfs and decrefs each of the
    tuple's arrays (atomic operations; a third of the transient's time,
    ``bench/exact_profile.py``).  ``_nrt`` is numba's own (underscored) option; a
    numba without it gets plain ``_jit``, slower and the same."""
    if _numba is None:
        return func
    if not hasattr(import_module("numba.core.cpu").CPUTargetOptions, "_nrt"):
        return _jit(func)  # pragma: no cover - numba 0.68 has it
    return _numba.njit(cache=True, nogil=True, _nrt=False)(func)


def _jit_fast(func):
    """``_jit`` with reassociation and contraction allowed (SIMD sums on the samples;
    rounding of a sample moves by ~1e-16, the refinements are not affected)."""
    if _numba is None:
        return func
    return _numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract"})(func)


#: Taylor coefficients kept per refined row (degree 15): over half a grid interval
#: (``omega h <= 0.125``) the remainder is ~1e-24 of the row's amplitude.
_TAYLOR = 16


@_jit
def _taylor(r, tm, p, c, w, q0, b0, t0):
    """Taylor coefficients ``y^(j)(tm) / j!``, ``j < _TAYLOR``, of row ``r`` about
    ``tm`` (its modes are sums of cos and sin: derivative ``j + 2`` is ``-omega^2``
    times derivative ``j``), so that a root search in the interval costs a
    polynomial per evaluation, not a cos and a sin per mode."""
    tc = np.zeros(_TAYLOR)
    tc[0] = c[r]
    for m in range(w.size):
        coef = p[r, m]
        if coef == 0.0:
            continue
        tau = tm - t0[m]
        wm = w[m]
        if wm == 0.0:
            tc[0] += coef * (q0[m] + b0[m] * tau)
            tc[1] += coef * b0[m]
            continue
        cs = math.cos(wm * tau)
        sn = math.sin(wm * tau)
        d0 = coef * (q0[m] * cs + b0[m] * sn)
        d1 = coef * wm * (b0[m] * cs - q0[m] * sn)
        w2 = -wm * wm
        fact = 1.0  # j!
        for j in range(0, _TAYLOR, 2):
            tc[j] += d0 / fact
            fact *= j + 1
            if j + 1 < _TAYLOR:
                tc[j + 1] += d1 / fact
            fact *= j + 2
            d0 *= w2
            d1 *= w2
    return tc


@_jit
def _poly(tc, s, order):
    """Derivative ``order`` (0, 1, 2) of the Taylor polynomial at offset ``s``."""
    n = tc.size
    acc = 0.0
    for j in range(n - 1, order - 1, -1):
        k = tc[j]
        if order == 1:
            k *= j
        elif order == 2:
            k *= j * (j - 1)
        acc = acc * s + k
    return acc


@_jit
def _fun(sel, tc, tm, t, level):
    """The function whose root is sought: 0 velocity, 1 acceleration (of a block
    row), 2 ``F - level``, 3 ``dF/dT`` (of a force row)."""
    s = t - tm
    if sel == 0:
        return _poly(tc, s, 1)
    if sel == 1:
        return _poly(tc, s, 2)
    if sel == 2:
        return _poly(tc, s, 0) - level
    return _poly(tc, s, 1)


@_jit
def _brentq(sel, tc, tm, level, xa, xb, xtol):
    """scipy's ``brentq`` (scipy/optimize/Zeros/brentq.c), for :func:`_fun`."""
    xpre = xa
    xcur = xb
    xblk = 0.0
    fblk = 0.0
    spre = 0.0
    scur = 0.0
    fpre = _fun(sel, tc, tm, xpre, level)
    fcur = _fun(sel, tc, tm, xcur, level)
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    for _ in range(_MAXITER):
        if fpre != 0 and fcur != 0 and (np.signbit(fpre) != np.signbit(fcur)):
            xblk = xpre
            fblk = fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre = xcur
            xcur = xblk
            xblk = xpre
            fpre = fcur
            fcur = fblk
            fblk = fpre
        delta = (xtol + _RTOL * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre = scur
                scur = stry
            else:
                spre = sbis
                scur = sbis
        else:
            spre = sbis
            scur = sbis
        xpre = xcur
        fpre = fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _fun(sel, tc, tm, xcur, level)
    return xcur


@_jit
def _root(sel, tc, tm, level, lo, hi, tol):
    """taichi_slider.solvers.exact.plain._ExactLattice._root: NaN where the bracket does
    not hold."""
    f_lo = _fun(sel, tc, tm, lo, level)
    f_hi = _fun(sel, tc, tm, hi, level)
    if f_lo == 0:
        return lo
    if f_hi == 0:
        return hi
    if f_lo * f_hi > 0:
        return np.nan
    return _brentq(sel, tc, tm, level, lo, hi, tol)


@_jit
def _refine(kind, r, t_lo, t_hi, tol, margin, p, c, w, q0, b0, t0):
    """taichi_slider.solvers.exact.plain._ExactLattice._refine for row ``r``: the event
    time, or
    NaN (on the row's Taylor polynomial about the interval's middle)."""
    lo = t_lo
    hi = t_hi
    tm = 0.5 * (t_lo + t_hi)
    tc = _taylor(r, tm, p, c, w, q0, b0, t0)
    if kind == _STICK or kind == _STICK_TOUCH:
        if kind == _STICK_TOUCH:
            t_ext = _root(1, tc, tm, 0.0, lo, hi, tol)
            if np.isnan(t_ext):
                return np.nan
            v_ext = _fun(0, tc, tm, t_ext, 0.0)
            v_lo = _fun(0, tc, tm, lo, 0.0)
            if v_ext * v_lo > 0:
                return np.nan
            hi = t_ext
        t_root = _root(0, tc, tm, 0.0, lo, hi, tol)
        if not np.isnan(t_root) and abs(_fun(1, tc, tm, t_root, 0.0)) < 1.0:
            return t_root
        return np.nan
    if kind == _SLIP_TOUCH:
        t_ext = _root(3, tc, tm, 0.0, lo, hi, tol)
        if np.isnan(t_ext):
            return np.nan
        if abs(_fun(2, tc, tm, t_ext, 0.0)) < 1.0:
            return np.nan
        hi = t_ext
    level = math.copysign(1.0, _fun(2, tc, tm, hi, 0.0))
    if abs(_fun(2, tc, tm, lo, 0.0)) < 1.0:
        t_root = _root(2, tc, tm, level, lo, hi, tol)
    else:
        t_root = lo
    if np.isnan(t_root):
        return np.nan
    for _ in range(8):
        value = _fun(2, tc, tm, t_root, 0.0)
        rate = _fun(3, tc, tm, t_root, 0.0)
        if abs(value) >= 1.0 + margin:
            break
        t_root += tol + (1.0 + margin - abs(value)) / max(abs(rate), 1e-3)
    return t_root


#: The safe-stepping bounds rule an event out only with this much to spare:
#: ``|A| >= 1 + SAFE_MARGIN`` where ``V`` may vanish, ``|F| <= 1 - SAFE_MARGIN``
#: (the bounds' own rounding is ~1e-15, as the certificates').
SAFE_MARGIN = 1e-9

#: Safe stepping (module doc): a row's modes are *near* its leading frequency
#: ``Omega`` in nested tiers, ``|omega_l - Omega| <= NEAR[j]``; a fourth tier holds
#: all of them.  Zero modes (free translation) are in none (tier ``_TIERS``).
NEAR = (0.15, 0.4, 1.0)
_TIERS = 4

#: The phases are rotated by ``omega delta 2**b``, ``b < _POWERS`` (a jump of ``J``
#: intervals: the binary digits of ``J``), and taken afresh (``cos``, ``sin``) at
#: least every ``_ANCHOR_STEPS`` intervals or ``_ANCHOR_ROT`` rotations (error
#: ~1e-13 at most, far below the candidate filters' margins and the bounds').
_POWERS = 6
_ANCHOR_STEPS = 1024
_ANCHOR_ROT = 128

#: A sample taken for one row also samples the rows due within this many intervals
#: (their bounds may reach further from there).
_LOOKAHEAD = 3

#: A search's first intervals are sampled densely (:func:`_search_dense`): most
#: searches of the transient end there, and cost less without the bounds' set-up.
DENSE_FIRST = 32

#: The safe-stepping search gives up (for the dense one) after this many samples
#: or more where it advanced by fewer than 2 intervals a sample.
_GIVE_UP = 32

#: The dense search takes the phases afresh every this many samples and rotates
#: them by ``omega delta`` in between (error ~1e-15).
_DENSE_ANCHOR = 16


@_jit_fast
def _search_dense(
    t_from, k0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin, kinds, out
):
    """:func:`search` from sample ``k0`` on (intervals ``k0 .. m - 1``), sampling
    every row at every sample: no bounds to set up, the cheaper way through a
    search's first intervals (where most events of the transient are found) and
    where the bounds do not skip; ``out[4]`` receives the row samples, ``out[3]``
    times the rows."""
    rows = p.shape[0]
    modes = w.size
    # The work arrays, views of one allocation (most searches of the transient are
    # short: an allocation each cost more than their sampling).
    per_mode = np.empty((10, modes))
    d = per_mode[0]
    d_prev = per_mode[1]  # the last sample's modal displacements (for d2A/dT2)
    dv = per_mode[2]
    ad = per_mode[3]
    w2 = per_mode[4]
    w4 = per_mode[5]
    cs = per_mode[6]
    sn = per_mode[7]
    rot_c = per_mode[8]
    rot_s = per_mode[9]
    # Per row, at the last sample (0) and this one (1): y (X or F), V or dF/dT, A.
    per_row = np.empty((6, rows))
    y0 = per_row[0]
    y1 = per_row[1]
    v0 = per_row[2]
    v1 = per_row[3]
    a0 = per_row[4]
    a1 = per_row[5]
    hits = np.empty(rows, dtype=np.int64)
    samples = 0
    for l in range(modes):
        w2[l] = w[l] * w[l]
        w4[l] = w2[l] * w2[l]
        rot_c[l] = math.cos(w[l] * delta)
        rot_s[l] = math.sin(w[l] * delta)
    k = k0
    while k <= m:
        t = t_from + delta * k
        exact = k == k0 or k % _DENSE_ANCHOR == 0
        d, d_prev = d_prev, d
        for l in range(modes):
            wl = w[l]
            if wl == 0.0:
                d[l] = q0[l] + b0[l] * (t - t0[l])
                dv[l] = b0[l]
                continue
            if exact:  # cos and sin of the phase afresh
                ph = wl * (t - t0[l])
                cs[l] = math.cos(ph)
                sn[l] = math.sin(ph)
            else:  # rotated by omega delta from the last sample
                c_prev = cs[l]
                cs[l] = c_prev * rot_c[l] - sn[l] * rot_s[l]
                sn[l] = sn[l] * rot_c[l] + c_prev * rot_s[l]
            d[l] = q0[l] * cs[l] + b0[l] * sn[l]
            dv[l] = wl * (b0[l] * cs[l] - q0[l] * sn[l])
        for l in range(modes):
            ad[l] = -w2[l] * d[l]
        n_hits = 0  # rows with a candidate, maybe, in the interval just closed
        for r in range(n_stick):  # V and A of a block: its own modes only
            v = 0.0
            a = 0.0
            for l in range(n_own):
                coef = p[r, l]
                v += coef * dv[l]
                a += coef * ad[l]
            v1[r] = v
            a1[r] = a
            if k > k0 and (v0[r] * v <= 0 or a0[r] * a < 0):
                hits[n_hits] = r
                n_hits += 1
        for r in range(n_stick, rows):  # F and dF/dT of a boundary block
            y = c[r]
            v = 0.0
            for l in range(modes):
                coef = p[r, l]
                y += coef * d[l]
                v += coef * dv[l]
            y1[r] = y
            v1[r] = v
            if k > k0 and ((abs(y) >= 1.0 and abs(y0[r]) < 1.0) or v0[r] * v < 0):
                hits[n_hits] = r
                n_hits += 1
        if n_hits:
            best = np.inf
            best_kind = -1
            best_row = -1
            t_lo = t_from + delta * (k - 1)
            t_hi = t
            # The reference's order within an interval: kind, then row.
            for kind in range(4):
                if not (kinds >> kind) & 1:
                    continue
                for h in range(n_hits):
                    r = hits[h]
                    is_block = r < n_stick
                    cand = False
                    if kind == _STICK and is_block:
                        va, vb, aa, ab = v0[r], v1[r], a0[r], a1[r]
                        if (va * vb < 0) or (vb == 0 and va != 0):
                            frac = va / (va - vb)
                            a_est = abs(aa + frac * (ab - aa))
                            # d2A/dT2 at both ends, for the rows that need it.
                            snap0 = 0.0
                            snap1 = 0.0
                            for l in range(n_own):
                                snap0 += p[r, l] * w4[l] * d_prev[l]
                                snap1 += p[r, l] * w4[l] * d[l]
                            bend = max(abs(snap0), abs(snap1))
                            cand = (
                                a_est
                                < 1.0 + 1e-3 + abs(ab - aa) + 0.25 * delta * delta * bend
                            )
                    elif kind == _STICK_TOUCH and is_block:
                        va, vb, aa, ab = v0[r], v1[r], a0[r], a1[r]
                        cross = (va * vb < 0) or (vb == 0 and va != 0)
                        cand = (
                            aa * ab < 0
                            and not cross
                            and va != 0
                            and min(abs(va), abs(vb)) < 2 * delta * max(abs(aa), abs(ab))
                        )
                    elif kind == _SLIP and not is_block:
                        g0 = abs(y0[r]) - 1.0
                        g1 = abs(y1[r]) - 1.0
                        cand = g0 < 0 and g1 >= 0
                    elif kind == _SLIP_TOUCH and not is_block:
                        g0 = abs(y0[r]) - 1.0
                        g1 = abs(y1[r]) - 1.0
                        da, db = v0[r], v1[r]
                        cand = (
                            da * db < 0
                            and g0 < 0
                            and g1 < 0
                            and max(g0, g1) > -2 * delta * max(abs(da), abs(db))
                        )
                    if cand:
                        found = _refine(
                            kind, r, t_lo, t_hi, tol, margin, p, c, w, q0, b0, t0
                        )
                        if not np.isnan(found) and found < best:
                            best = found
                            best_kind = kind
                            best_row = r
            if best_kind >= 0:
                out[0] = best
                out[1] = 1.0 if best_kind <= _STICK_TOUCH else 2.0
                out[2] = best_row
                out[3] = samples + 1
                out[4] = (samples + 1) * rows
                return 1
        y0, y1 = y1, y0
        v0, v1 = v1, v0
        a0, a1 = a1, a0
        samples += 1
        k += 1
    out[3] = samples
    out[4] = samples * rows
    return 0


@_jit_fast
def _search_safe(
    t_from, k0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin, kinds, skip, out
):
    """:func:`search` with safe stepping from sample ``k0`` on (intervals ``k0 ..
    m - 1``; the grid is still ``t_from + k delta``).  Returns 2, with the sample
    reached in ``out[2]``, where it skips too little to pay for its bounds (at
    least :data:`_GIVE_UP` samples, fewer than 2 intervals a sample): the intervals
    before that sample are searched, the next ones are left to
    :func:`_search_dense`."""
    rows = p.shape[0]
    modes = w.size
    bmargin = SAFE_MARGIN
    inf = np.inf
    # ---- amplitudes |P_rl| R_l, and the leading frequency Omega of the rows
    amp = np.zeros((rows, modes))
    key = np.zeros(modes)
    for r in range(rows):
        lim = n_own if r < n_stick else modes
        for l in range(lim):
            if w[l] != 0.0 and p[r, l] != 0.0:
                a_l = abs(p[r, l]) * math.sqrt(q0[l] * q0[l] + b0[l] * b0[l])
                amp[r, l] = a_l
                key[l] += a_l * w[l] * w[l] if r < n_stick else a_l
    om = 0.0
    lead = 0.0
    for l in range(modes):
        if key[l] > lead:
            lead = key[l]
            om = w[l]
    # ---- the moving modes, own first, each part in tiers of |omega - Omega|
    order = np.empty(modes, dtype=np.int64)
    ends = np.zeros((2, _TIERS + 1), dtype=np.int64)
    n_mov = 0
    for part in range(2):
        lo = 0 if part == 0 else n_own
        hi = n_own if part == 0 else modes
        ends[part, 0] = n_mov
        for j in range(_TIERS):
            for l in range(lo, hi):
                if w[l] == 0.0:
                    continue
                dist = abs(w[l] - om)
                tj = 0
                while tj < _TIERS - 1 and dist > NEAR[tj]:
                    tj += 1
                if tj == j:
                    order[n_mov] = l
                    n_mov += 1
            ends[part, j + 1] = n_mov
    own_end = ends[0, _TIERS]
    # ---- their phases at t_from, and the rotations by 2**b intervals
    wm = np.empty(n_mov)
    t0m = np.empty(n_mov)
    cs = np.empty(n_mov)
    sn = np.empty(n_mov)
    rot_c = np.empty((_POWERS, n_mov))
    rot_s = np.empty((_POWERS, n_mov))
    for i in range(n_mov):
        l = order[i]
        wl = w[l]
        wm[i] = wl
        t0m[i] = t0[l]
        phase = wl * (t_from + delta * k0 - t0[l])
        cs[i] = math.cos(phase)
        sn[i] = math.sin(phase)
        rc = math.cos(wl * delta)
        rs = math.sin(wl * delta)
        for b in range(_POWERS):
            rot_c[b, i] = rc
            rot_s[b, i] = rs
            rc, rs = rc * rc - rs * rs, 2.0 * rc * rs
    # ---- rows over the moving modes: P d = xc cos + xs sin (xc = P q0, xs = P b0);
    # per row: zero modes' drift (P b0 summed) and its t0 moment, constant (with
    # the zero modes' P q0), Taylor bound, eta, |drift|, envelope on (1/0), 1 /
    # Taylor bound
    xc = np.zeros((rows, n_mov))
    xs = np.zeros((rows, n_mov))
    rb = np.zeros((rows, 8))
    # per row and tier: envelope rates e1, e2, what is needed (blocks) or the room
    # left (forces), 1 / e1, 1 / e2
    tb = np.zeros((5, rows, _TIERS))
    for r in range(rows):
        is_block = r < n_stick
        lim = n_own if is_block else modes
        zsum = 0.0
        drift = 0.0
        drift_t = 0.0
        const = c[r]
        for l in range(lim):
            coef = p[r, l]
            if w[l] == 0.0 and coef != 0.0:
                const += coef * q0[l]
                drift += coef * b0[l]
                drift_t += coef * b0[l] * t0[l]
                zsum += abs(coef * b0[l])
        top = own_end if is_block else n_mov
        s1 = 0.0
        mt = 0.0
        tot_v = 0.0
        tot_a = 0.0
        for i in range(top):
            l = order[i]
            xc[r, i] = p[r, l] * q0[l]
            xs[r, i] = p[r, l] * b0[l]
            a_l = amp[r, l]
            wl = w[l]
            s1 += a_l * wl
            if is_block:
                mt += a_l * wl * wl * wl
                tot_v += a_l * wl
                tot_a += a_l * wl * wl
            else:
                mt += a_l * wl * wl
                tot_v += a_l
        rb[r, 0] = drift
        rb[r, 1] = drift_t
        rb[r, 2] = const
        rb[r, 3] = mt
        rb[r, 7] = 1.0 / mt if mt > 0.0 else 0.0
        rb[r, 4] = bmargin * (s1 + zsum)
        rb[r, 5] = abs(drift)
        if om <= 0.0 or tot_v <= 0.0:
            continue
        rb[r, 6] = 1.0
        e1 = 0.0
        e2 = 0.0
        near_v = 0.0
        near_a = 0.0
        for j in range(_TIERS):
            for part in range(2 if not is_block else 1):
                for i in range(ends[part, j], ends[part, j + 1]):
                    l = order[i]
                    a_l = amp[r, l]
                    dist = abs(w[l] - om)
                    if is_block:
                        e1 += a_l * w[l] * dist
                        e2 += a_l * w[l] * dist * dist
                        near_v += a_l * w[l]
                        near_a += a_l * w[l] * w[l]
                    else:
                        e1 += a_l * dist
                        e2 += a_l * dist * dist
                        near_v += a_l
            far_v = max(tot_v - near_v, 0.0) if j < _TIERS - 1 else 0.0
            far_a = max(tot_a - near_a, 0.0) if j < _TIERS - 1 else 0.0
            tb[0, r, j] = e1
            tb[2, r, j] = e2
            tb[3, r, j] = 1.0 / e1 if e1 > 0.0 else 0.0
            tb[4, r, j] = 1.0 / e2 if e2 > 0.0 else 0.0
            if is_block:
                # |A| >= Omega sqrt(Z^2 - (far V + eta)^2) - e1 - far A where |V| <= eta
                lhs = (1.0 + bmargin + e1 + far_a) / om
                rhs = far_v + zsum + rb[r, 4]
                tb[1, r, j] = math.sqrt(lhs * lhs + rhs * rhs)
            else:
                tb[1, r, j] = 1.0 - bmargin - far_v
    # ---- per row: values at its last sample (0) and this one (1), next sample
    vals = np.zeros((7, rows))
    y0 = vals[0]
    y1 = vals[1]
    v0 = vals[2]
    v1 = vals[3]
    a0 = vals[4]
    a1 = vals[5]
    front = vals[6]  # no event of the row before this time
    front[:] = -inf
    ints = np.zeros((4, rows), dtype=np.int64)
    nxt = ints[0]  # the row's next sample
    nxt[:] = k0
    chk = ints[1]  # 1: the interval ending there is searched
    hits = ints[2]
    done = ints[3]
    tz = np.empty((4, _TIERS))
    samples = 0
    row_samples = 0
    cur = k0  # the sample the phases are at
    anchor = k0  # the last sample with phases afresh
    n_rot = 0
    t_end = t_from + delta * m  # covered beyond it: no sample left for the row
    inv_delta = 1.0 / delta
    while True:
        k = m + 1
        for r in range(rows):
            if nxt[r] < k:
                k = nxt[r]
        if k > m:
            break
        t = t_from + delta * k
        if k != cur:
            jump = k - cur
            bits = 0
            for b in range(_POWERS):
                bits += (jump >> b) & 1
            if (
                jump >= (1 << _POWERS)
                or k - anchor >= _ANCHOR_STEPS
                or (n_rot + bits > _ANCHOR_ROT)
            ):
                for i in range(n_mov):
                    phase = wm[i] * (t - t0m[i])
                    cs[i] = math.cos(phase)
                    sn[i] = math.sin(phase)
                anchor = k
                n_rot = 0
            else:
                for b in range(_POWERS):
                    if (jump >> b) & 1:
                        for i in range(n_mov):
                            c_prev = cs[i]
                            cs[i] = c_prev * rot_c[b, i] - sn[i] * rot_s[b, i]
                            sn[i] = sn[i] * rot_c[b, i] + c_prev * rot_s[b, i]
                        n_rot += 1
            cur = k
        samples += 1
        n_hits = 0
        n_done = 0
        for r in range(rows):
            if nxt[r] > k + _LOOKAHEAD:
                continue
            done[n_done] = r
            n_done += 1
            row_samples += 1
            s = 0.0
            if r < n_stick:  # V and A of a block: its own modes only
                vn = 0.0
                un = 0.0
                an = 0.0
                bn = 0.0
                for j in range(_TIERS):
                    for i in range(ends[0, j], ends[0, j + 1]):
                        wl = wm[i]
                        d = wl * (xc[r, i] * cs[i] + xs[r, i] * sn[i])
                        q = wl * (xs[r, i] * cs[i] - xc[r, i] * sn[i])
                        vn += q
                        un += d
                        an -= wl * d
                        bn += wl * q
                    tz[0, j] = vn
                    tz[1, j] = un
                    tz[2, j] = an
                    tz[3, j] = bn
                v = rb[r, 0] + vn
                a = an
                v1[r] = v
                a1[r] = a
                if chk[r] and (v0[r] * v <= 0 or a0[r] * a < 0):
                    hits[n_hits] = r
                    n_hits += 1
                # Taylor: |V| - |A| s - max|V''| s^2 / 2 > eta
                av = abs(v)
                eta = rb[r, 4]
                if av > eta:
                    aa = abs(a)
                    if rb[r, 3] > 0.0:
                        s = (math.sqrt(aa * aa + 2.0 * rb[r, 3] * (av - eta)) - aa) * rb[
                            r, 7
                        ]
                    elif aa > 0.0:
                        s = (av - eta) / aa
                    else:
                        s = inf
                if rb[r, 6] > 0.0:  # envelope: |A| > 1 wherever |V| <= eta
                    for j in range(_TIERS):
                        nd = tb[1, r, j]
                        z2 = tz[0, j] * tz[0, j] + tz[1, j] * tz[1, j]
                        if z2 <= nd * nd:
                            continue
                        if tb[0, r, j] <= 0.0:
                            s = inf
                            break
                        z = math.sqrt(z2)
                        gap = z - nd
                        s = max(s, gap * tb[3, r, j])
                        # |Z(t + s)| >= |Z| + s d|Z|/dT - e2 s^2 / 2
                        dz = (tz[0, j] * tz[2, j] + tz[1, j] * tz[3, j]) / z
                        e2 = tb[2, r, j]
                        s = max(s, (dz + math.sqrt(dz * dz + 2.0 * e2 * gap)) * tb[4, r, j])
            else:  # F and dF/dT of a boundary block
                const = rb[r, 2] + rb[r, 0] * t - rb[r, 1]
                xn = 0.0
                qn = 0.0
                fn = 0.0
                un = 0.0
                for j in range(_TIERS):
                    for part in range(2):
                        for i in range(ends[part, j], ends[part, j + 1]):
                            wl = wm[i]
                            d = xc[r, i] * cs[i] + xs[r, i] * sn[i]
                            q = xs[r, i] * cs[i] - xc[r, i] * sn[i]
                            xn += d
                            qn += q
                            fn += wl * q
                            un += wl * d
                    tz[0, j] = xn
                    tz[1, j] = qn
                    tz[2, j] = fn
                    tz[3, j] = un
                y = const + xn
                v = rb[r, 0] + fn
                y1[r] = y
                v1[r] = v
                if chk[r] and ((abs(y) >= 1.0 and abs(y0[r]) < 1.0) or v0[r] * v < 0):
                    hits[n_hits] = r
                    n_hits += 1
                # Taylor: |F| + |F'| s + max|F''| s^2 / 2 < 1 - margin
                g = 1.0 - bmargin - abs(y)
                if g > 0.0:
                    af = abs(v)
                    if rb[r, 3] > 0.0:
                        s = (math.sqrt(af * af + 2.0 * rb[r, 3] * g) - af) * rb[r, 7]
                    elif af > 0.0:
                        s = g / af
                    else:
                        s = inf
                if rb[r, 6] > 0.0:  # envelope: |F| <= |const| + far + |Z| + ...
                    ac = abs(const)
                    dzr = rb[r, 5]
                    for j in range(_TIERS):
                        room = tb[1, r, j] - ac
                        if room <= 0.0:
                            continue
                        z2 = tz[0, j] * tz[0, j] + tz[1, j] * tz[1, j]
                        if z2 >= room * room:
                            continue
                        rate = tb[0, r, j] + dzr
                        if rate <= 0.0:
                            s = inf
                            break
                        z = math.sqrt(z2)
                        gap = room - z
                        s = max(s, gap / rate)
                        if z > 0.0:
                            # |Z(t + s)| <= |Z| + s d|Z|/dT + s^2 (|Z'|^2 / 2|Z| + e2 / 2),
                            # Z' in the frame turning at Omega
                            dz = (tz[0, j] * tz[2, j] - tz[1, j] * tz[3, j]) / z
                            pr = tz[2, j] - om * tz[1, j]
                            pi = tz[3, j] - om * tz[0, j]
                            c2 = 0.5 * ((pr * pr + pi * pi) / z + tb[2, r, j])
                            b1 = dz + dzr
                            if c2 > 0.0:
                                s = max(
                                    s,
                                    (math.sqrt(b1 * b1 + 4.0 * c2 * gap) - b1) / (2.0 * c2),
                                )
            # The row's next sample: the start of its first interval not covered.
            if skip > 0.0 and s > 0.0:
                front[r] = max(front[r], t + s * skip)
            if t_from + delta * (k + 1) <= front[r]:
                chk[r] = 0
                if front[r] >= t_end:
                    nxt[r] = m + 1
                else:
                    i = max(k + 1, int((front[r] - t_from) * inv_delta) - 1)
                    while t_from + delta * (i + 1) <= front[r]:
                        i += 1
                    nxt[r] = i
            else:
                chk[r] = 1
                nxt[r] = k + 1
        if n_hits:
            best = np.inf
            best_kind = -1
            best_row = -1
            t_lo = t_from + delta * (k - 1)
            t_hi = t
            # The reference's order within an interval: kind, then row.
            for kind in range(4):
                if not (kinds >> kind) & 1:
                    continue
                for h in range(n_hits):
                    r = hits[h]
                    is_block = r < n_stick
                    cand = False
                    if kind == _STICK and is_block:
                        va, vb, aa, ab = v0[r], v1[r], a0[r], a1[r]
                        if (va * vb < 0) or (vb == 0 and va != 0):
                            frac = va / (va - vb)
                            a_est = abs(aa + frac * (ab - aa))
                            # d2A/dT2 at both ends, for the rows that need it.
                            snap0 = 0.0
                            snap1 = 0.0
                            for i in range(own_end):
                                w4 = wm[i] ** 4
                                # the phases one interval back (the last sample)
                                c_b = cs[i] * rot_c[0, i] + sn[i] * rot_s[0, i]
                                s_b = sn[i] * rot_c[0, i] - cs[i] * rot_s[0, i]
                                snap0 += w4 * (xc[r, i] * c_b + xs[r, i] * s_b)
                                snap1 += w4 * (xc[r, i] * cs[i] + xs[r, i] * sn[i])
                            bend = max(abs(snap0), abs(snap1))
                            cand = (
                                a_est
                                < 1.0 + 1e-3 + abs(ab - aa) + 0.25 * delta * delta * bend
                            )
                    elif kind == _STICK_TOUCH and is_block:
                        va, vb, aa, ab = v0[r], v1[r], a0[r], a1[r]
                        cross = (va * vb < 0) or (vb == 0 and va != 0)
                        cand = (
                            aa * ab < 0
                            and not cross
                            and va != 0
                            and min(abs(va), abs(vb)) < 2 * delta * max(abs(aa), abs(ab))
                        )
                    elif kind == _SLIP and not is_block:
                        g0 = abs(y0[r]) - 1.0
                        g1 = abs(y1[r]) - 1.0
                        cand = g0 < 0 and g1 >= 0
                    elif kind == _SLIP_TOUCH and not is_block:
                        g0 = abs(y0[r]) - 1.0
                        g1 = abs(y1[r]) - 1.0
                        da, db = v0[r], v1[r]
                        cand = (
                            da * db < 0
                            and g0 < 0
                            and g1 < 0
                            and max(g0, g1) > -2 * delta * max(abs(da), abs(db))
                        )
                    if cand:
                        found = _refine(
                            kind, r, t_lo, t_hi, tol, margin, p, c, w, q0, b0, t0
                        )
                        if not np.isnan(found) and found < best:
                            best = found
                            best_kind = kind
                            best_row = r
            if best_kind >= 0:
                out[0] = best
                out[1] = 1.0 if best_kind <= _STICK_TOUCH else 2.0
                out[2] = best_row
                out[3] = samples
                out[4] = row_samples
                return 1
        for h in range(n_done):
            r = done[h]
            y0[r] = y1[r]
            v0[r] = v1[r]
            a0[r] = a1[r]
        if samples >= _GIVE_UP and k - k0 < 2 * samples:
            out[2] = k
            out[3] = samples
            out[4] = row_samples
            return 2
    out[3] = samples
    out[4] = row_samples
    return 0


@_jit
def search(
    t_from,
    m,
    delta,
    n_stick,
    n_own,
    p,
    c,
    w,
    q0,
    b0,
    t0,
    tol,
    margin,
    kinds,
    skip,
    first,
    out,
):
    """Search ``m`` grid intervals of length ``delta`` from ``t_from`` for the first
    event (``out``), sampling each row only where the safe-stepping bounds (module
    doc) cannot rule an event out.

    The first ``first`` intervals are searched densely (every row at every sample,
    :func:`_search_dense`: no bounds to set up), the rest with safe stepping
    (:func:`_search_safe`), back to dense stretches (4 times longer each time, from
    :data:`DENSE_FIRST`) where the bounds skip too little; all of them densely when
    ``skip`` is 0.

    Parameters
    ----------
    t_from : float
        Start of the window (nondimensional time).
    m : int
        Intervals to search at most.
    delta : float
        Grid spacing (``0.25 / omega_max``, the reference's).
    n_stick : int
        Rows ``0 .. n_stick - 1`` are block displacements, the rest boundary forces.
    n_own : int
        The searched cluster's modes come first: ``0 .. n_own - 1`` (a block row has
        coefficients only there).
    p : ndarray, shape (rows, modes)
        Row coefficients over the modes.
    c : ndarray, shape (rows,)
        Row constants (equilibria; stuck and wall terms of a force).
    w, q0, b0, t0 : ndarray, shape (modes,)
        Frequencies, modal coefficients (``b0 = p0 / omega``, ``p0`` for omega 0)
        and the start time of each mode's cluster.
    tol, margin : float
        Brent's absolute tolerance; the slip margin (``|F| >= 1 + margin``).
    kinds : int
        Bit mask of the candidate kinds looked for (bit ``k``: kind ``k``; 15: all;
        the tests switch the touch kinds off to show that their absence is caught).
    skip : float
        Safe lengths are taken times this: 1 (the bounds as proven), 0 (every
        sample of every row: the dense search); the tests take it above 1 to show
        that a skip past an event is caught.
    first : int
        Intervals searched densely first: :data:`DENSE_FIRST` after an event (most
        searches of the transient end there), 0 where a window ran out with nothing
        changed (the steady state's searches: long ones).
    out : ndarray, shape (5,)
        Receives ``(time, 1 stick or 2 slip, row, samples taken, row samples)``.

    Returns
    -------
    int
        1 when an event was found (in ``out``), 0 when none in the window.
    """
    if skip <= 0.0:
        return _search_dense(
            t_from, 0, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin,
            kinds, out,
        )  # fmt: skip
    samples = 0.0
    row_samples = 0.0
    k = 0
    dense = first
    while True:
        end = min(m, k + dense)
        if end > k:
            found = _search_dense(
                t_from, k, end, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol,
                margin, kinds, out,
            )  # fmt: skip
            samples += out[3]
            row_samples += out[4]
            if found or end == m:
                break
        found = _search_safe(
            t_from, end, m, delta, n_stick, n_own, p, c, w, q0, b0, t0, tol, margin,
            kinds, skip, out,
        )  # fmt: skip
        samples += out[3]
        row_samples += out[4]
        if found != 2:
            break
        # The bounds do not skip here: densely for a while (longer each time),
        # from the sample they reached, then safely again.
        k = int(out[2])
        dense = 4 * max(dense, DENSE_FIRST)
    out[3] = samples
    out[4] = row_samples
    return found


# ---------------------------------------------------------------------------
# The 1D event loop (taichi_slider.solvers.exact.loop.LoopLattice drives it).  It lives
# in this file with the search it calls: numba's cache checks only the file of
# a function, so a loop cached apart from a changed search would run stale code.
#
#: Kinds of cluster ends (index of the mode table: ``n * KINDS + kind``).
HELD_HELD, HELD_FREE, FREE_HELD, FREE_FREE, RING = range(5)
KINDS = 5

#: Mode matrices of clusters up to this many blocks are cached (per size and kind).
Q_CACHE_MAX = 384


@_jit
def _chain_modes(n, kind):
    """Orthonormal modes (columns, chain order) and frequencies of a chain of ``n``
    (:func:`taichi_slider.solvers.exact.engine.chain_modes`; ``RING``: the real Fourier
    modes
    of a periodic ring of ``n``, ``omega_l = 2 sin(pi l / n)``)."""
    q = np.empty((n, n))
    omega = np.empty(n)
    if kind == HELD_HELD:
        norm = math.sqrt(2.0 / (n + 1))
        for m in range(n):
            theta = math.pi * (m + 1) / (n + 1)
            omega[m] = 2.0 * math.sin(0.5 * theta)
            for k in range(n):
                q[k, m] = norm * math.sin((k + 1) * theta)
        return q, omega
    if kind == HELD_FREE or kind == FREE_HELD:
        for m in range(n):
            theta = (2.0 * (m + 1) - 1.0) * math.pi / (2 * n + 1)
            omega[m] = 2.0 * math.sin(0.5 * theta)
            s = 0.0
            for k in range(n):
                kk = k if kind == HELD_FREE else n - 1 - k
                q[kk, m] = math.sin((k + 1) * theta)
                s += q[kk, m] * q[kk, m]
            s = math.sqrt(s)
            for k in range(n):
                q[k, m] /= s
        return q, omega
    if kind == FREE_FREE:
        for m in range(n):
            theta = math.pi * m / n
            omega[m] = 2.0 * math.sin(0.5 * theta) if m > 0 else 0.0
            s = 0.0
            for k in range(n):
                q[k, m] = math.cos((k + 0.5) * theta)
                s += q[k, m] * q[k, m]
            s = math.sqrt(s)
            for k in range(n):
                q[k, m] /= s
        return q, omega
    # RING: l = 0 (translation), cos and sin pairs, and (-1)^k for even n.
    m = 0
    for k in range(n):
        q[k, 0] = 1.0 / math.sqrt(n)
    omega[0] = 0.0
    m = 1
    lmode = 1
    while 2 * lmode < n:
        theta = 2.0 * math.pi * lmode / n
        w = 2.0 * math.sin(math.pi * lmode / n)
        for k in range(n):
            q[k, m] = math.sqrt(2.0 / n) * math.cos(theta * k)
            q[k, m + 1] = math.sqrt(2.0 / n) * math.sin(theta * k)
        omega[m] = w
        omega[m + 1] = w
        m += 2
        lmode += 1
    if m < n:
        for k in range(n):
            q[k, m] = (1.0 if k % 2 == 0 else -1.0) / math.sqrt(n)
        omega[m] = 2.0
    return q, omega


@_jit
def new_tables(n):
    """The mode tables of a lattice (:func:`_modes`): ``n`` empty entries each
    (built here: a typed list filled from Python costs ~4 us an entry)."""
    qtab = List()
    wtab = List()
    for _ in range(n):
        qtab.append(np.empty((0, 0)))
        wtab.append(np.empty(0))
    return qtab, wtab


@_jit
def _modes(qtab, wtab, n, kind):
    if n <= Q_CACHE_MAX:
        i = n * KINDS + kind
        if qtab[i].shape[0] == 0:
            q, w = _chain_modes(n, kind)
            qtab[i] = q
            wtab[i] = w
        return qtab[i], wtab[i]
    return _chain_modes(n, kind)


@_jit_bare
def _heap_push(st, t, slot, ver, kind, block):
    h_t, h_seq, h_slot, h_ver, h_kind, h_block = (
        st.h_t,
        st.h_seq,
        st.h_slot,
        st.h_ver,
        st.h_kind,
        st.h_block,
    )
    ints = st.ints
    i = ints[INT_HEAP_SIZE]
    if i >= h_t.size:
        # Compact: drop superseded entries (the slot's version moved on), re-heapify.
        s_ver, s_alive = st.s_ver, st.s_alive
        j = 0
        for k in range(i):
            sl = h_slot[k]
            if s_alive[sl] and s_ver[sl] == h_ver[k]:
                h_t[j], h_seq[j], h_slot[j] = h_t[k], h_seq[k], h_slot[k]
                h_ver[j], h_kind[j], h_block[j] = h_ver[k], h_kind[k], h_block[k]
                j += 1
        i = j
        ints[INT_HEAP_SIZE] = i
        for k in range(i // 2 - 1, -1, -1):
            _sift_down(st, k)
        if i >= h_t.size:
            raise RuntimeError("event heap full")
    seq = ints[INT_SEQ]
    ints[INT_SEQ] += 1
    ints[INT_HEAP_SIZE] = i + 1
    # sift up
    while i > 0:
        parent = (i - 1) // 2
        if h_t[parent] < t or (h_t[parent] == t and h_seq[parent] < seq):
            break
        h_t[i], h_seq[i], h_slot[i] = h_t[parent], h_seq[parent], h_slot[parent]
        h_ver[i], h_kind[i], h_block[i] = h_ver[parent], h_kind[parent], h_block[parent]
        i = parent
    h_t[i], h_seq[i], h_slot[i], h_ver[i], h_kind[i], h_block[i] = (
        t,
        seq,
        slot,
        ver,
        kind,
        block,
    )


@_jit_bare
def _less(st, a, b):
    h_t, h_seq = st.h_t, st.h_seq
    return h_t[a] < h_t[b] or (h_t[a] == h_t[b] and h_seq[a] < h_seq[b])


@_jit_bare
def _swap(st, a, b):
    h_t, h_seq, h_slot, h_ver, h_kind, h_block = (
        st.h_t,
        st.h_seq,
        st.h_slot,
        st.h_ver,
        st.h_kind,
        st.h_block,
    )
    h_t[a], h_t[b] = h_t[b], h_t[a]
    h_seq[a], h_seq[b] = h_seq[b], h_seq[a]
    h_slot[a], h_slot[b] = h_slot[b], h_slot[a]
    h_ver[a], h_ver[b] = h_ver[b], h_ver[a]
    h_kind[a], h_kind[b] = h_kind[b], h_kind[a]
    h_block[a], h_block[b] = h_block[b], h_block[a]


@_jit_bare
def _sift_down(st, i):
    size = st.ints[INT_HEAP_SIZE]
    while True:
        left = 2 * i + 1
        if left >= size:
            return
        best = left
        right = left + 1
        if right < size and _less(st, right, left):
            best = right
        if _less(st, best, i):
            _swap(st, best, i)
            i = best
        else:
            return


@_jit_bare
def _heap_pop(st):
    ints = st.ints
    size = ints[INT_HEAP_SIZE] - 1
    ints[INT_HEAP_SIZE] = size
    if size > 0:
        _swap(st, 0, size)
        _sift_down(st, 0)
    return size  # index of the popped entry


@_jit_bare
def _chain_block(st, slot, k):
    n_blocks = st.nbr.shape[0]
    return (st.s_start[slot] + k) % n_blocks


@_jit
def _cluster_at(st, qtab, wtab, slot, t):
    """``(x, v)`` of the cluster's blocks (chain order) at ``t``."""
    om, q0, b0, x_eq = st.om, st.q0, st.b0, st.x_eq
    n = st.s_n[slot]
    q, _ = _modes(qtab, wtab, n, st.s_kind[slot])
    tau = t - st.s_t0[slot]
    d = np.empty(n)
    dv = np.empty(n)
    for m in range(n):
        i = _chain_block(st, slot, m)
        w = om[i]
        if w == 0.0:
            d[m] = q0[i] + b0[i] * tau
            dv[m] = b0[i]
        else:
            c = math.cos(w * tau)
            s = math.sin(w * tau)
            d[m] = q0[i] * c + b0[i] * s
            dv[m] = w * (b0[i] * c - q0[i] * s)
    x = np.empty(n)
    v = np.empty(n)
    for k in range(n):
        xs = 0.0
        vs = 0.0
        for m in range(n):
            xs += q[k, m] * d[m]
            vs += q[k, m] * dv[m]
        x[k] = x_eq[_chain_block(st, slot, k)] + xs
        v[k] = vs
    return x, v


@_jit_bare
def _ends(st, start, n):
    """Outer neighbours of a run (``NONE``/wall markers as in the table), or -3 for a
    whole ring."""
    nbr = st.nbr
    n_blocks = nbr.shape[0]
    if n == n_blocks and st.ints[INT_PERIODIC] == 1:
        return -3, -3
    end = (start + n - 1) % n_blocks
    return nbr[start, 0], nbr[end, 1]


@_jit
def _make_cluster(st, qtab, wtab, start, n, x, v, t0):
    nbr, slipping, x_stuck = st.nbr, st.slipping, st.x_stuck
    owner, local, x_eq_b, calm, amp = st.owner, st.local, st.x_eq, st.calm, st.amp
    om, q0b, b0b = st.om, st.q0, st.b0
    ints, free = st.ints, st.free
    lo, hi = _ends(st, start, n)
    if lo == -3:
        kind = RING
    elif lo != NONE and hi != NONE:
        kind = HELD_HELD
    elif lo != NONE:
        kind = HELD_FREE
    elif hi != NONE:
        kind = FREE_HELD
    else:
        kind = FREE_FREE
    q, omega = _modes(qtab, wtab, n, kind)
    # The equilibrium, eq. 7 with K x_eq = b (b: the held ends' springs; zero modes
    # left out), in closed form: K is the chain's -Laplacian, so x_eq is linear
    # between two held ends (a wall holds at 0), the held value with one free end,
    # and 0 with none (free-free, ring: b = 0).
    left = x_stuck[lo] if lo >= 0 else 0.0
    right = x_stuck[hi] if hi >= 0 else 0.0
    x_eq = np.zeros(n)
    for k in range(n):
        if kind == HELD_HELD:
            x_eq[k] = left + (right - left) * (k + 1) / (n + 1)
        elif kind == HELD_FREE:
            x_eq[k] = left
        elif kind == FREE_HELD:
            x_eq[k] = right
    q0 = np.zeros(n)
    p0 = np.zeros(n)
    for k in range(n):
        dx = x[k] - x_eq[k]
        vk = v[k]
        for m in range(n):
            q0[m] += q[k, m] * dx
            p0[m] += q[k, m] * vk
    # slot
    top = ints[INT_FREE_TOP] - 1
    ints[INT_FREE_TOP] = top
    slot = free[top]
    st.s_start[slot] = start
    st.s_n[slot] = n
    st.s_kind[slot] = kind
    st.s_t0[slot] = t0
    st.s_ver[slot] += 1
    st.s_win[slot] = st.params[PARAM_FIRST_WINDOW]
    st.s_alive[slot] = True
    st.s_fresh[slot] = True  # fresh: its first search is a full one
    zero_mode = False
    for m in range(n):
        i = (start + m) % nbr.shape[0]
        om[i] = omega[m]
        q0b[i] = q0[m]
        if omega[m] == 0.0:
            b0b[i] = p0[m]
            zero_mode = True
        else:
            b0b[i] = p0[m] / omega[m]
    margin = st.params[PARAM_MARGIN]
    radius = np.empty(n)  # R_l, the modal amplitudes
    for m in range(n):
        im = (start + m) % nbr.shape[0]
        radius[m] = math.hypot(q0b[im], b0b[im])
    for k in range(n):
        i = (start + k) % nbr.shape[0]
        owner[i] = slot
        local[i] = k
        x_eq_b[i] = x_eq[k]
        slipping[i] = True
        if zero_mode:
            amp[i] = np.inf
            calm[i] = False
            continue
        # Certificates (taichi_slider.solvers.exact.engine._FastLattice._certify).
        total = 0.0
        lead_a = -1.0
        lead_v = 0.0
        sum_v = 0.0
        sum_a = 0.0
        for m in range(n):
            c = abs(q[k, m]) * radius[m]
            total += c
            cv = c * omega[m]
            ca = cv * omega[m]
            sum_v += cv
            sum_a += ca
            if ca > lead_a:
                lead_a = ca
                lead_v = cv
        amp[i] = total
        rho_v = sum_v - lead_v
        rho_a = sum_a - lead_a
        if lead_v > 0:
            s = rho_v / lead_v
            calm[i] = s < 1.0 and (
                lead_a * math.sqrt(max(1.0 - s * s, 0.0)) - rho_a > 1.0 + margin
            )
        else:
            calm[i] = False
    return slot


@_jit_bare
def _drop(st, slot):
    n_blocks = st.nbr.shape[0]
    for k in range(st.s_n[slot]):
        i = (st.s_start[slot] + k) % n_blocks
        st.owner[i] = -1
        st.local[i] = -1
    st.s_alive[slot] = False
    ints = st.ints
    st.free[ints[INT_FREE_TOP]] = slot
    ints[INT_FREE_TOP] += 1


@_jit_bare
def _boundary(st, slot):
    """The cluster's stuck outer neighbours (up to 2; ``-1`` for none)."""
    lo, hi = _ends(st, st.s_start[slot], st.s_n[slot])
    b0 = lo if lo >= 0 else -1
    b1 = hi if hi >= 0 and hi != lo else -1
    return b0, b1


@_jit_bare
def _force_bound_open(st, b):
    """No certificate for boundary block ``b`` (it may slip)."""
    nbr, degree, slipping, x_stuck, x_eq, amp = (
        st.nbr,
        st.degree,
        st.slipping,
        st.x_stuck,
        st.x_eq,
        st.amp,
    )
    const = -degree[b] * x_stuck[b]
    total = 0.0
    for e in range(2):
        j = nbr[b, e]
        if j < 0 or j == b:
            continue
        if slipping[j]:
            const += x_eq[j]
            total += amp[j]
        else:
            const += x_stuck[j]
    return not (abs(const) + total < 1.0 - st.params[PARAM_MARGIN])


@_jit_bare
def _sampled_here(st, b, slot):
    """Whether the search of cluster ``slot`` samples the force on its boundary
    block ``b``: of the clusters next to ``b``, the one in the lowest slot does (each
    boundary is sampled once; any change of those clusters searches all of them
    again, so the duty always has a taker)."""
    nbr, slipping, owner = st.nbr, st.slipping, st.owner
    lowest = slot
    for e in range(2):
        j = nbr[b, e]
        if j >= 0 and j != b and slipping[j] and owner[j] < lowest:
            lowest = owner[j]
    return lowest == slot


@_jit
def _search(st, qtab, wtab, slot, t_from, kinds, out, partial, expiry=False):
    """Search the cluster in ``slot`` for its next event from ``t_from`` and push it.

    ``partial``: the cluster itself is unchanged and only the forces on its
    boundary may have changed (a neighbour's event): its blocks' sticks are known
    up to its pending event (``s_pt``, eq. 8 depends on the cluster alone), so only
    the boundary rows are sampled, up to that horizon (module doc).  ``expiry``: the
    cluster's window ran out with nothing changed (no dense start, :func:`search`)."""
    nbr, degree, slipping, x_stuck = st.nbr, st.degree, st.slipping, st.x_stuck
    owner, local, x_eq, calm = st.owner, st.local, st.x_eq, st.calm
    om, q0b, b0b = st.om, st.q0, st.b0
    counts = st.counts
    s_pt, s_psrc = st.s_pt, st.s_psrc
    n_blocks = nbr.shape[0]
    counts[C_SEARCH] += 1
    st.s_ver[slot] += 1
    st.s_fresh[slot] = False  # no longer fresh
    ver = st.s_ver[slot]
    n = st.s_n[slot]
    start = st.s_start[slot]
    delta = st.params[PARAM_DELTA]
    n_rows = 0
    if not partial:
        for k in range(n):
            if not calm[(start + k) % n_blocks]:
                n_rows += 1
    b0, b1 = _boundary(st, slot)
    open0 = b0 >= 0 and _sampled_here(st, b0, slot) and _force_bound_open(st, b0)
    open1 = b1 >= 0 and _sampled_here(st, b1, slot) and _force_bound_open(st, b1)
    n_b = int(open0) + int(open1)
    src = s_psrc[slot]
    horizon = s_pt[slot]
    if partial:
        # What the boundary rows are sampled up to: the pending event (the blocks
        # are clean before it), or a window when the blocks are all calm (idle).
        if src == P_IDLE:
            m_int = max(2, int(math.ceil(st.s_win[slot] / delta)))
        else:
            m_int = int(math.ceil((horizon - t_from) / delta))
        if n_b == 0 or m_int <= 0:
            return _repush(st, slot, ver)
    elif n_rows == 0 and n_b == 0:
        counts[C_IDLE] += 1
        s_psrc[slot] = P_IDLE
        s_pt[slot] = np.inf
        return False
    else:
        m_int = max(2, int(math.ceil(st.s_win[slot] / delta)))
    # The group of clusters: own, then those across the open boundaries (small
    # arrays in one allocation, as the per-mode ones below: most searches of the
    # transient are short, and an allocation costs about what a sample does).
    small = np.full(13, -1)
    group = small[:5]
    group[0] = slot
    n_group = 1
    bl = small[5:7]
    nbl = 0
    if open0:
        bl[nbl] = b0
        nbl += 1
    if open1:
        bl[nbl] = b1
        nbl += 1
    for r in range(nbl):
        b = bl[r]
        for e in range(2):
            j = nbr[b, e]
            if j >= 0 and j != b and slipping[j]:
                g = owner[j]
                seen = False
                for u in range(n_group):
                    if group[u] == g:
                        seen = True
                if not seen:
                    group[n_group] = g
                    n_group += 1
    offset = small[7 : 8 + n_group]
    offset[0] = 0
    for u in range(n_group):
        offset[u + 1] = offset[u] + st.s_n[group[u]]
    modes = offset[n_group]
    per_mode = np.empty((4, modes))
    w = per_mode[0]
    q0 = per_mode[1]
    b0v = per_mode[2]
    t0 = per_mode[3]
    for u in range(n_group):
        g = group[u]
        for m in range(st.s_n[g]):
            i = (st.s_start[g] + m) % n_blocks
            w[offset[u] + m] = om[i]
            q0[offset[u] + m] = q0b[i]
            b0v[offset[u] + m] = b0b[i]
            t0[offset[u] + m] = st.s_t0[g]
    rows = n_rows + n_b
    p = np.zeros((rows, modes))
    c = np.zeros(rows)
    blocks = np.empty(rows, dtype=np.int64)
    q, _w = _modes(qtab, wtab, n, st.s_kind[slot])
    r = 0
    for k in range(n if not partial else 0):
        i = (start + k) % n_blocks
        if not calm[i]:
            for m in range(n):
                p[r, m] = q[k, m]
            c[r] = x_eq[i]
            blocks[r] = i
            r += 1
    for a in range(nbl):
        b = bl[a]
        const = -degree[b] * x_stuck[b]
        for e in range(2):
            j = nbr[b, e]
            if j < 0 or j == b:
                continue
            if slipping[j]:
                g = owner[j]
                u = 0
                while group[u] != g:
                    u += 1
                qg, _wg = _modes(qtab, wtab, st.s_n[g], st.s_kind[g])
                lj = local[j]
                for m in range(st.s_n[g]):
                    p[r, offset[u] + m] += qg[lj, m]
                const += x_eq[j]
            else:
                const += x_stuck[j]
        c[r] = const
        blocks[r] = b
        r += 1
    found = search(
        t_from,
        m_int,
        delta,
        n_rows,
        n,
        p,
        c,
        w,
        q0,
        b0v,
        t0,
        ROOT_TOL,
        SLIP_MARGIN,
        kinds,
        st.params[PARAM_SKIP],
        0 if expiry else DENSE_FIRST,
        out,
    )
    counts[C_WORK] += int(out[3] + out[4]) * modes
    max_window = st.params[PARAM_MAX_WINDOW]
    if partial:
        t_event = out[0]
        if found and (
            src == P_IDLE
            or t_event < horizon
            or (t_event == horizon and src != P_STICK_ROW)
        ):
            _pend(st, slot, ver, t_event, EV_SLIP, blocks[int(out[2])], P_BOUNDARY)
        elif src == P_IDLE:
            _pend(st, slot, ver, t_from + m_int * delta, EV_SEARCH, -1, P_WINDOW)
        else:
            return _repush(st, slot, ver)
        return False
    if found:
        t_event = out[0]
        st.s_win[slot] = min(max(4.0 * (t_event - t_from), 1.0), max_window)
        row = int(out[2])
        kind = EV_STICK if out[1] == 1.0 else EV_SLIP
        where = P_STICK_ROW if row < n_rows else P_BOUNDARY
        _pend(st, slot, ver, t_event, kind, blocks[row], where)
    else:
        st.s_win[slot] = min(2 * st.s_win[slot], max_window)
        _pend(st, slot, ver, t_from + m_int * delta, EV_SEARCH, -1, P_WINDOW)
    return False


@_jit_bare
def _pend(st, slot, ver, t, kind, block, where):
    """Push the cluster's next event and remember it (``where`` it came from)."""
    st.s_pt[slot] = t
    st.s_psrc[slot] = where
    st.s_pkind[slot] = kind
    st.s_pblock[slot] = block
    _heap_push(st, t, slot, ver, kind, block)


@_jit_bare
def _repush(st, slot, ver):
    """After a partial search found nothing earlier: the pending event stands if it
    came from a block (a stick: the cluster is unchanged) or a window's end (pushed
    again), and an idle cluster stays idle (False); one that came from a boundary
    row may no longer hold, or may have moved by rounding past its old time, so
    the cluster needs a full search (True)."""
    src = st.s_psrc[slot]
    if src == P_IDLE:
        return False
    if src == P_BOUNDARY:
        return True
    t = st.s_pt[slot]
    _heap_push(st, t, slot, ver, st.s_pkind[slot], st.s_pblock[slot])
    return False


@_jit
def _research_around(st, qtab, wtab, touched, n_touched, extra, t, kinds, out):
    """Search again every cluster holding a slipping neighbour of a touched block
    (and ``extra``, a new cluster, if >= 0), each once."""
    nbr, slipping, owner = st.nbr, st.slipping, st.owner
    todo = np.full(2 * n_touched + 1, -1)
    n_todo = 0
    for a in range(n_touched):
        b = touched[a]
        if b < 0:
            continue
        for e in range(2):
            j = nbr[b, e]
            if j >= 0 and slipping[j]:
                g = owner[j]
                seen = False
                for u in range(n_todo):
                    if todo[u] == g:
                        seen = True
                if not seen:
                    todo[n_todo] = g
                    n_todo += 1
    if extra >= 0:
        seen = False
        for u in range(n_todo):
            if todo[u] == extra:
                seen = True
        if not seen:
            todo[n_todo] = extra
            n_todo += 1
    for u in range(n_todo):
        g = todo[u]
        if _search(st, qtab, wtab, g, t, kinds, out, not st.s_fresh[g]):
            _search(st, qtab, wtab, g, t, kinds, out, False)


@_jit
def _stick(st, qtab, wtab, slot, block, t, kinds, out):
    n_blocks = st.nbr.shape[0]
    x, v = _cluster_at(st, qtab, wtab, slot, t)
    n = st.s_n[slot]
    start = st.s_start[slot]
    ring = st.s_kind[slot] == RING
    b0, b1 = _boundary(st, slot)
    pos = st.local[block]
    _drop(st, slot)
    st.slipping[block] = False
    st.x_stuck[block] = x[pos]
    st.x_eq[block] = 0.0
    if ring:
        m = n - 1
        if m > 0:
            xs = np.empty(m)
            vs = np.empty(m)
            for k in range(m):
                src = (pos + 1 + k) % n
                xs[k] = x[src]
                vs[k] = v[src]
            _make_cluster(st, qtab, wtab, (block + 1) % n_blocks, m, xs, vs, t)
    else:
        if pos > 0:
            _make_cluster(st, qtab, wtab, start, pos, x[:pos].copy(), v[:pos].copy(), t)
        if pos < n - 1:
            _make_cluster(
                st,
                qtab,
                wtab,
                (start + pos + 1) % n_blocks,
                n - pos - 1,
                x[pos + 1 :].copy(),
                v[pos + 1 :].copy(),
                t,
            )
    touched = np.array([b0, b1, block])
    _research_around(st, qtab, wtab, touched, 3, -1, t, kinds, out)


@_jit
def _slip(st, qtab, wtab, block, t, kinds, out):
    nbr, slipping, owner = st.nbr, st.slipping, st.owner
    left = nbr[block, 0]
    right = nbr[block, 1]
    g_left = owner[left] if left >= 0 and slipping[left] else -1
    g_right = owner[right] if right >= 0 and slipping[right] else -1
    x_b = st.x_stuck[block]
    if g_left >= 0 and g_left == g_right:  # closes the ring
        xl, vl = _cluster_at(st, qtab, wtab, g_left, t)
        start = st.s_start[g_left]
        nl = st.s_n[g_left]
        _drop(st, g_left)
        n = nl + 1
        xs = np.empty(n)
        vs = np.zeros(n)
        xs[:nl] = xl
        vs[:nl] = vl
        xs[nl] = x_b
    else:
        nl = 0
        nr = 0
        if g_left >= 0:
            xl, vl = _cluster_at(st, qtab, wtab, g_left, t)
            nl = st.s_n[g_left]
            start = st.s_start[g_left]
            _drop(st, g_left)
        else:
            xl = np.empty(0)
            vl = np.empty(0)
            start = block
        if g_right >= 0:
            xr, vr = _cluster_at(st, qtab, wtab, g_right, t)
            nr = st.s_n[g_right]
            _drop(st, g_right)
        else:
            xr = np.empty(0)
            vr = np.empty(0)
        n = nl + 1 + nr
        xs = np.empty(n)
        vs = np.zeros(n)
        xs[:nl] = xl
        vs[:nl] = vl
        xs[nl] = x_b
        xs[nl + 1 :] = xr
        vs[nl + 1 :] = vr
    st.x_stuck[block] = 0.0
    slot = _make_cluster(st, qtab, wtab, start, n, xs, vs, t)
    b0, b1 = _boundary(st, slot)
    touched = np.array([b0, b1])
    _research_around(st, qtab, wtab, touched, 2, slot, t, kinds, out)


@_jit
def start(st, qtab, wtab, x, v, t0, kinds):
    """Build the clusters of a state (``x``, ``v`` flat, slipping flags already in
    ``st``) and search each."""
    nbr, slipping = st.nbr, st.slipping
    n_blocks = nbr.shape[0]
    out = np.zeros(5)
    periodic = st.ints[INT_PERIODIC] == 1
    flags = slipping.copy()
    slipping[:] = False
    made = np.full(n_blocks, -1)
    n_made = 0
    all_slip = True
    for i in range(n_blocks):
        if not flags[i]:
            all_slip = False
    if all_slip and periodic:
        made[0] = _make_cluster(st, qtab, wtab, 0, n_blocks, x.copy(), v.copy(), t0)
        n_made = 1
    else:
        for i in range(n_blocks):
            if not flags[i]:
                continue
            left = nbr[i, 0]
            if left >= 0 and flags[left]:
                continue  # not the start of a run
            n = 0
            while n < n_blocks and flags[(i + n) % n_blocks]:
                n += 1
                if not periodic and i + n >= n_blocks:
                    break
            xs = np.empty(n)
            vs = np.empty(n)
            for k in range(n):
                xs[k] = x[(i + k) % n_blocks]
                vs[k] = v[(i + k) % n_blocks]
            made[n_made] = _make_cluster(st, qtab, wtab, i, n, xs, vs, t0)
            n_made += 1
    for u in range(n_made):
        _search(st, qtab, wtab, made[u], t0, kinds, out, False)


@_jit
def advance_to(st, qtab, wtab, t_target, kinds):
    """Process every event up to ``t_target``."""
    out = np.zeros(5)
    ints, counts = st.ints, st.counts
    h_t = st.h_t
    s_ver, s_alive = st.s_ver, st.s_alive
    while ints[INT_HEAP_SIZE] > 0 and h_t[0] <= t_target:
        i = _heap_pop(st)
        t, slot, ver = st.h_t[i], st.h_slot[i], st.h_ver[i]
        kind, block = st.h_kind[i], st.h_block[i]
        if not s_alive[slot] or s_ver[slot] != ver:
            continue
        if kind == EV_SEARCH:
            _search(st, qtab, wtab, slot, t, kinds, out, False, True)
            continue
        if ints[INT_LOG_ON] == 1 and ints[INT_LOG_COUNT] < st.log_t.size:
            st.log_t[ints[INT_LOG_COUNT]] = t
            st.log_kind[ints[INT_LOG_COUNT]] = kind
            st.log_block[ints[INT_LOG_COUNT]] = block
            ints[INT_LOG_COUNT] += 1
        if kind == EV_STICK:
            counts[C_STICK] += 1
            _stick(st, qtab, wtab, slot, block, t, kinds, out)
        else:
            counts[C_SLIP] += 1
            _slip(st, qtab, wtab, block, t, kinds, out)


@_jit
def state_at(st, qtab, wtab, t):
    """``(x, v)`` of every block at ``t``."""
    n_blocks = st.nbr.shape[0]
    x = st.x_stuck.copy()
    v = np.zeros(n_blocks)
    for slot in range(st.s_alive.size):
        if not st.s_alive[slot]:
            continue
        xs, vs = _cluster_at(st, qtab, wtab, slot, t)
        for k in range(st.s_n[slot]):
            i = (st.s_start[slot] + k) % n_blocks
            x[i] = xs[k]
            v[i] = vs[k]
    return x, v


def warm_up() -> None:
    """Compile the kernel (or load it from numba's cache) on a one-mode problem."""
    if not AVAILABLE:
        return
    out = np.zeros(5)
    one = np.ones(1)
    search(
        0.0,
        2,
        0.125,
        1,
        1,
        np.ones((1, 1)),
        np.zeros(1),
        one,
        one,
        one,
        np.zeros(1),
        1e-13,
        1e-12,
        15,
        1.0,
        DENSE_FIRST,
        out,
    )
