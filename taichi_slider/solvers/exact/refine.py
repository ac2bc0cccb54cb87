"""Compiled event refinement: a candidate interval of a search's row to its event
time, with the candidate filters of :mod:`taichi_slider.solvers.exact.events`.

The refinement is the reference's (:meth:`taichi_slider.solvers.exact.plain.
_ExactLattice._refine`): the same roots, Brent's method ported from scipy's
``brentq``, evaluated on the row's Taylor polynomial about the interval's middle.
"""

from __future__ import annotations

import math

import numpy as np

from . import events
from .events import SLIP as _SLIP
from .events import SLIP_MIN_RATE, SLIP_STEPS
from .events import SLIP_TOUCH as _SLIP_TOUCH
from .events import STICK as _STICK
from .events import STICK_TOUCH as _STICK_TOUCH
from .jit import jit, jit_fast_inline

#: scipy.optimize.brentq's defaults.
_RTOL = 4 * np.finfo(float).eps
_MAXITER = 100

#: The candidate filters, compiled from the one definition the numpy searches use.
velocity_crosses_zero = jit_fast_inline(events.velocity_crosses_zero)
stick_may_hold = jit_fast_inline(events.stick_may_hold)
stick_touches = jit_fast_inline(events.stick_touches)
slip_crosses = jit_fast_inline(events.slip_crosses)
slip_touches = jit_fast_inline(events.slip_touches)


#: Taylor coefficients kept per refined row (degree 15): over half a grid interval
#: (``omega h <= 0.125``) the remainder is ~1e-24 of the row's amplitude.
TAYLOR_TERMS = 16
_TAYLOR = TAYLOR_TERMS


@jit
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


@jit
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


@jit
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


@jit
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


@jit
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


@jit
def refine(kind, r, t_lo, t_hi, tol, margin, p, c, w, q0, b0, t0):
    """:meth:`taichi_slider.solvers.exact.plain._ExactLattice._refine` for row ``r``
    of a search's rows over modes (:func:`taichi_slider.solvers.exact.search.search`):
    the event time, or NaN (on the row's Taylor polynomial about the interval's
    middle)."""
    tm = 0.5 * (t_lo + t_hi)
    tc = _taylor(r, tm, p, c, w, q0, b0, t0)
    return refine_taylor(kind, tc, tm, t_lo, t_hi, tol, margin)


@jit
def refine_taylor(kind, tc, tm, t_lo, t_hi, tol, margin):
    """:func:`refine` on a row given by its Taylor coefficients ``tc`` about ``tm``
    (``_TAYLOR`` of them: a block's displacement for a stick, a stuck block's
    force for a slip): the event time in ``[t_lo, t_hi]``, or NaN."""
    lo = t_lo
    hi = t_hi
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
    for _ in range(SLIP_STEPS):
        value = _fun(2, tc, tm, t_root, 0.0)
        rate = _fun(3, tc, tm, t_root, 0.0)
        if abs(value) >= 1.0 + margin:
            break
        t_root += tol + (1.0 + margin - abs(value)) / max(abs(rate), SLIP_MIN_RATE)
    return t_root


@jit_fast_inline
def is_candidate(kind, is_block, va, vb, aa, ab, ya, yb, bend, delta):
    """Whether an interval of a row holds a candidate of ``kind``: ``va, vb`` the
    velocity (block row) or ``dF/dT`` (force row) at its ends, ``aa, ab`` the
    acceleration, ``ya, yb`` the force, ``bend`` the larger ``|d2A/dT2|`` at the
    ends (block rows where the velocity crosses zero)."""
    if kind == _STICK and is_block:
        return velocity_crosses_zero(va, vb) and stick_may_hold(va, vb, aa, ab, bend, delta)
    if kind == _STICK_TOUCH and is_block:
        return stick_touches(va, vb, aa, ab, velocity_crosses_zero(va, vb), delta)
    if kind == _SLIP and not is_block:
        return slip_crosses(abs(ya) - 1.0, abs(yb) - 1.0)
    if kind == _SLIP_TOUCH and not is_block:
        return slip_touches(abs(ya) - 1.0, abs(yb) - 1.0, va, vb, delta)
    return False


@jit_fast_inline
def first_event(
    hits,
    n_hits,
    n_stick,
    y0,
    y1,
    v0,
    v1,
    a0,
    a1,
    bend,
    t_lo,
    t_hi,
    delta,
    tol,
    margin,
    kinds,
    p,
    c,
    w,
    q0,
    b0,
    t0,
    out,
):
    """The earliest event of the rows ``hits[:n_hits]`` in the interval
    ``[t_lo, t_hi]``, in the reference's order within an interval (kind, then row),
    written to ``out[:3]`` as ``(time, 1 stick or 2 slip, row)``; returns whether
    there is one.

    ``y0, v0, a0`` and ``y1, v1, a1``, shape (rows,): every row's force, velocity
    (or ``dF/dT``) and acceleration at the interval's start and end; ``bend``,
    shape (rows,): see :func:`is_candidate`.
    """
    best = np.inf
    best_kind = -1
    best_row = -1
    for kind in range(4):
        if not (kinds >> kind) & 1:
            continue
        for h in range(n_hits):
            r = hits[h]
            if is_candidate(
                kind, r < n_stick, v0[r], v1[r], a0[r], a1[r], y0[r], y1[r], bend[r], delta
            ):
                found = refine(kind, r, t_lo, t_hi, tol, margin, p, c, w, q0, b0, t0)
                if not np.isnan(found) and found < best:
                    best = found
                    best_kind = kind
                    best_row = r
    if best_kind < 0:
        return False
    out[0] = best
    out[1] = 1.0 if best_kind <= _STICK_TOUCH else 2.0
    out[2] = best_row
    return True
