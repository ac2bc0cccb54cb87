"""One row of a lattice's Taylor series: its values, its shift to another origin,
and the bounds that prove it has no event over a span.

A row is a block's displacement coefficients ``a[i, :order + 1]`` (slipping, about
the base step's origin) or a stuck block's force coefficients ``f[i, :order + 1]``
(:mod:`taichi_slider.solvers.exact.series`).  The searches read a row's values at
the ends of the grid's intervals (:func:`row_ends`), refine a candidate on its
polynomial about an interval's middle (:func:`shifted`), and skip it where its
terms' bounds keep it from an event (:func:`safe_length`); the state at a time is
read by :func:`x_at` and :func:`d_at`.
"""

from __future__ import annotations

from .jit import jit_bare
from .refine import TAYLOR_TERMS

#: A row's bounds must clear an event by this much (relative to the velocity
#: scale for ``V``, absolute for ``|A|`` and ``|F|`` against 1): far above rounding
#: (as the compiled searches' safe stepping, ``search.SAFE_MARGIN``).
SAFE_MARGIN = 1e-9


@jit_bare
def x_at(a, i, s, order):
    acc = 0.0
    for k in range(order, -1, -1):
        acc = acc * s + a[i, k]
    return acc


@jit_bare
def d_at(a, i, s, order, deriv):
    """Derivative ``deriv`` (1 to 4) of row ``i``'s polynomial at ``s``."""
    acc = 0.0
    for k in range(order, deriv - 1, -1):
        c = a[i, k]
        for j in range(deriv):
            c *= k - j
        acc = acc * s + c
    return acc


@jit_bare
def shifted(a, i, s, order, work, tc):
    """Row ``i``'s coefficients about ``s`` (the first :data:`TAYLOR_TERMS`) into
    ``tc``, by repeated synthetic division (``work``: room for ``order + 1``)."""
    for k in range(order + 1):
        work[k] = a[i, k]
    for j in range(order):
        for k in range(order - 1, j - 1, -1):
            work[k] += s * work[k + 1]
    for j in range(TAYLOR_TERMS):
        tc[j] = work[j] if j <= order else 0.0


@jit_bare
def row_ends(a, f, i, is_block, s, order, ends, col):
    """A row's values at ``s`` into ``ends[i, col:col + 3]``, in one Horner pass: a
    slipping block's ``V, A, d2A/dT2``, or a stuck one's ``F, dF/dT`` (the third
    unused)."""
    if is_block:
        v = 0.0
        acc = 0.0
        jerk2 = 0.0
        for k in range(order, 0, -1):
            c = a[i, k]
            v = v * s + k * c
            if k >= 2:
                acc = acc * s + k * (k - 1) * c
            if k >= 4:
                jerk2 = jerk2 * s + k * (k - 1) * (k - 2) * (k - 3) * c
        ends[i, col] = v
        ends[i, col + 1] = acc
        ends[i, col + 2] = jerk2
    else:
        y = 0.0
        dy = 0.0
        for k in range(order, -1, -1):
            c = f[i, k]
            y = y * s + c
            if k >= 1:
                dy = dy * s + k * c
        ends[i, col] = y
        ends[i, col + 1] = dy
        ends[i, col + 2] = 0.0


@jit_bare
def safe_over(a, f, i, is_block, order, t, v_scale):
    """Whether row ``i`` provably has no event on ``[0, t]`` (:func:`safe_length`'s
    bounds at ``t``)."""
    if is_block:
        dv = 0.0
        da = 0.0
        p = 1.0  # t^(k-2)
        for k in range(2, order + 1):
            c = abs(a[i, k])
            da += k * (k - 1) * c * (p if k >= 3 else 0.0)
            dv += k * c * p * t
            p *= t
        held = abs(a[i, 1]) - dv > SAFE_MARGIN * v_scale
        return held or 2.0 * abs(a[i, 2]) - da >= 1.0 + SAFE_MARGIN
    bound = abs(f[i, 0])
    p = t
    for k in range(1, order + 1):
        bound += abs(f[i, k]) * p
        p *= t
    return bound <= 1.0 - SAFE_MARGIN


@jit_bare
def safe_length(a, f, i, is_block, order, span, delta, v_scale):
    """How far into the step (a multiple of ``delta``, or ``span``) row ``i``
    provably has no event, from bounds on its series' terms beyond the first:

    * a slipping block cannot stick on ``[0, s]`` where ``|V(0)| - sum_{k>=2} k |a_k|
      s^(k-1)`` stays above :data:`SAFE_MARGIN` of the velocity scale (``V`` keeps
      its sign), or ``|A(0)| - sum_{k>=3} k (k-1) |a_k| s^(k-2) >= 1 + SAFE_MARGIN``
      (any zero of ``V`` is a turn, eq. 8);
    * a stuck block cannot slip where ``|F(0)| + sum_{k>=1} |f_k| s^k <= 1 -
      SAFE_MARGIN`` (eq. 9).

    The reference finds no event there either (the candidate filters need a zero
    of ``V`` or ``|F|`` near 1), so skipping the row's samples there changes no
    event.  The whole step is tried first (most rows are safe over it)."""
    if safe_over(a, f, i, is_block, order, span, v_scale):
        return span
    s = 0.0
    while s < span:
        t = min(s + delta, span)
        if not safe_over(a, f, i, is_block, order, t, v_scale):
            return s
        s = t
    return span
