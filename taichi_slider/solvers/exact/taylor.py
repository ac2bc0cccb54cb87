"""One row of a lattice's Taylor series: its values, its shift to another origin,
and the bounds that prove it has no event over a span.

A row is a block's displacement coefficients ``a[i, :order + 1]`` (slipping, about
the base step's origin) or a stuck block's force coefficients ``f[i, :order + 1]``
(:mod:`taichi_slider.solvers.exact.series`).  The searches read a row's values at
the points of the grid (:func:`tabulate`, :func:`row_values`), refine a candidate on its
polynomial about an interval's middle (:func:`shifted`), and skip it where its
terms' bounds keep it from an event (:func:`safe_over`); the state at a time is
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
def row_values(a, f, i, is_block, s, order, out):
    """A row's values at ``s`` into ``out[:2]``, in one Horner pass: a slipping
    block's ``V, A``, or a stuck one's ``F, dF/dT``."""
    if is_block:
        v = 0.0
        acc = 0.0
        for k in range(order, 0, -1):
            c = a[i, k]
            v = v * s + k * c
            if k >= 2:
                acc = acc * s + k * (k - 1) * c
        out[0] = v
        out[1] = acc
    else:
        y = 0.0
        dy = 0.0
        for k in range(order, -1, -1):
            c = f[i, k]
            y = y * s + c
            if k >= 1:
                dy = dy * s + k * c
        out[0] = y
        out[1] = dy


@jit_bare
def bend_at(a, i, s0, s1, order):
    """A slipping block's larger ``|d2A/dT2|`` at ``s0`` and ``s1`` (Horner, both
    in one pass)."""
    b0 = 0.0
    b1 = 0.0
    for k in range(order, 3, -1):
        c = k * (k - 1) * (k - 2) * (k - 3) * a[i, k]
        b0 = b0 * s0 + c
        b1 = b1 * s1 + c
    return max(abs(b0), abs(b1))


@jit_bare
def tabulate(a, f, i, is_block, order, j0, h_end, delta, points, tab):
    """A row's values (:func:`row_values`'s) at the points ``j0, j0 + 1, ...`` of
    a step's grid, ``j delta`` and the last ``h_end``, into ``tab[:, j]``: each
    point's Horner pass as :func:`row_values`'s, eight points at a time (sixteen
    chains in registers; ``points``: room for the points).  Returns the last
    point's index."""
    last = j0
    while last * delta < h_end:
        last += 1
    for j in range(j0, last + 1):
        points[j] = min(j * delta, h_end)
    for b in range(j0, last + 1, 8):
        s0 = points[b]
        s1 = points[min(b + 1, last)]
        s2 = points[min(b + 2, last)]
        s3 = points[min(b + 3, last)]
        s4 = points[min(b + 4, last)]
        s5 = points[min(b + 5, last)]
        s6 = points[min(b + 6, last)]
        s7 = points[min(b + 7, last)]
        y0 = y1 = y2 = y3 = y4 = y5 = y6 = y7 = 0.0
        z0 = z1 = z2 = z3 = z4 = z5 = z6 = z7 = 0.0
        if is_block:  # y: V, from order 1; z: A, from order 2
            for k in range(order, 1, -1):
                p = k * a[i, k]
                q = k * (k - 1) * a[i, k]
                y0, y1, y2, y3 = y0 * s0 + p, y1 * s1 + p, y2 * s2 + p, y3 * s3 + p
                y4, y5, y6, y7 = y4 * s4 + p, y5 * s5 + p, y6 * s6 + p, y7 * s7 + p
                z0, z1, z2, z3 = z0 * s0 + q, z1 * s1 + q, z2 * s2 + q, z3 * s3 + q
                z4, z5, z6, z7 = z4 * s4 + q, z5 * s5 + q, z6 * s6 + q, z7 * s7 + q
            p = 1 * a[i, 1]
        else:  # y: F, from order 0; z: dF/dT, from order 1
            for k in range(order, 0, -1):
                p = f[i, k]
                q = k * p
                y0, y1, y2, y3 = y0 * s0 + p, y1 * s1 + p, y2 * s2 + p, y3 * s3 + p
                y4, y5, y6, y7 = y4 * s4 + p, y5 * s5 + p, y6 * s6 + p, y7 * s7 + p
                z0, z1, z2, z3 = z0 * s0 + q, z1 * s1 + q, z2 * s2 + q, z3 * s3 + q
                z4, z5, z6, z7 = z4 * s4 + q, z5 * s5 + q, z6 * s6 + q, z7 * s7 + q
            p = f[i, 0]
        y0, y1, y2, y3 = y0 * s0 + p, y1 * s1 + p, y2 * s2 + p, y3 * s3 + p
        y4, y5, y6, y7 = y4 * s4 + p, y5 * s5 + p, y6 * s6 + p, y7 * s7 + p
        n = last + 1 - b
        tab[0, b], tab[1, b] = y0, z0
        if n > 1:
            tab[0, b + 1], tab[1, b + 1] = y1, z1
        if n > 2:
            tab[0, b + 2], tab[1, b + 2] = y2, z2
        if n > 3:
            tab[0, b + 3], tab[1, b + 3] = y3, z3
        if n > 4:
            tab[0, b + 4], tab[1, b + 4] = y4, z4
        if n > 5:
            tab[0, b + 5], tab[1, b + 5] = y5, z5
        if n > 6:
            tab[0, b + 6], tab[1, b + 6] = y6, z6
        if n > 7:
            tab[0, b + 7], tab[1, b + 7] = y7, z7
    return last


@jit_bare
def safe_over(a, f, i, is_block, order, t, v_scale):
    """Whether row ``i`` provably has no event on ``[0, t]``, from bounds on its
    series' terms beyond the first:

    * a slipping block cannot stick where ``|V(0)| - sum_{k>=2} k |a_k| t^(k-1)``
      stays above :data:`SAFE_MARGIN` of the velocity scale ``v_scale`` (``V`` keeps
      its sign), or ``|A(0)| - sum_{k>=3} k (k-1) |a_k| t^(k-2) >= 1 + SAFE_MARGIN``
      (any zero of ``V`` is a turn, eq. 8);
    * a stuck block cannot slip where ``|F(0)| + sum_{k>=1} |f_k| t^k <= 1 -
      SAFE_MARGIN`` (eq. 9).

    The reference finds no event there either (the candidate filters need a zero
    of ``V`` or ``|F|`` near 1), so skipping the row's search there changes no
    event."""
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
