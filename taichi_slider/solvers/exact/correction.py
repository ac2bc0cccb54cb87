"""An event's correction to the series tier's expansion, on the ball of blocks it
reaches (docs/MODEL.md, "The series tier": local corrections).

Between events the lattice's series is ``z`` with ``z'' = S L z``.  An event at
``s_e`` (block ``c`` sticks or slips) changes the slipping set to ``S'``, and the
trajectory after it is ``z + y`` with

    y'' = S' L y + sigma F_c(z) e_c,   y(s_e) = 0,   y'(s_e) = dv e_c

(``sigma = -1`` for a stick, +1 for a slip; ``dv = -V_c`` for a stick, 0 for a
slip).  About ``s_e`` its coefficients follow the tier's recursion with a source
at ``c``, so coefficient ``k`` is zero beyond ``(k - 1) // 2`` springs from ``c``:
to order ``m`` the correction is the ball of about ``m / 2`` springs around the
event, ``O(m^2)`` blocks in 2D, whatever the lattice's size.  The series tier
(:func:`taichi_slider.solvers.exact.series._apply_event`) adds it to those rows.
"""

from __future__ import annotations

from .jit import jit_bare


@jit_bare
def moving(nbr, slip, i):
    """Whether block ``i`` moves or feels a moving neighbour (its force changes)."""
    if slip[i]:
        return True
    for d in range(nbr.shape[1]):
        j = nbr[i, d]
        if j >= 0 and slip[j]:
            return True
    return False


@jit_bare
def ball_radius(order):
    """Springs from the event block within which the correction of ``order`` is
    computed: its coefficient ``k`` reaches ``(k - 1) // 2`` springs, its force one
    more; the rows there are made afresh
    (:func:`taichi_slider.solvers.exact.series._apply_event`)."""
    return order // 2 + 2


@jit_bare
def ball_size(radius, dim, n):
    """Blocks within ``radius`` springs of one (a diamond in 2D), at most ``n``."""
    if dim == 1:
        return min(n, 2 * radius + 1)
    return min(n, 2 * radius * radius + 2 * radius + 1)


@jit_bare
def row_force(nbr, degree, a, i, order, out):
    """The spring force's coefficients ``0..order`` on block ``i`` (eq. 7 / eq. 25
    on the rows ``a``) into ``out``: the neighbours' coefficients minus ``degree``
    times the block's own; a wall's are 0, beyond a free edge there is no spring, a
    block that is its own neighbour (a periodic lattice of one block) adds
    nothing."""
    for k in range(order + 1):
        out[k] = -degree[i] * a[i, k]
    for d in range(nbr.shape[1]):
        j = nbr[i, d]
        if j >= 0 and j != i:
            for k in range(order + 1):
                out[k] += a[j, k]


@jit_bare
def shift_origin(p, order, s):
    """A polynomial's coefficients ``p[:order + 1]`` about 0 into those about ``s``,
    in place (repeated synthetic division, as
    :func:`taichi_slider.solvers.exact.taylor.shifted`)."""
    for j in range(order):
        for k in range(order - 1, j - 1, -1):
            p[k] += s * p[k + 1]


@jit_bare
def ball_of(nbr, c, radius, ball, bdist, pos):
    """The blocks within ``radius`` springs of ``c``, nearest first (breadth
    first): into ``ball``, their distances into ``bdist``, each one's place in
    ``ball`` into ``pos`` (-1 for the others, as the caller keeps it); returns how
    many."""
    n = 1
    ball[0] = c
    bdist[0] = 0
    pos[c] = 0
    head = 0
    while head < n:
        i = ball[head]
        d = bdist[head]
        head += 1
        if d == radius:
            continue
        for side in range(nbr.shape[1]):
            j = nbr[i, side]
            if j >= 0 and pos[j] < 0:
                pos[j] = n
                ball[n] = j
                bdist[n] = d + 1
                n += 1
    return n


@jit_bare
def correction(nbr, degree, slip, c, sticks, dv, q, order, ball, bdist, pos, n_ball, y):
    """The series of an event's correction about the event (docs/MODEL.md, "The
    series tier": local corrections), rows ``y[:n_ball, :order + 1]`` for the
    ball's blocks:

        y_0 = 0,   y_1 = dv e_c,
        y_{k+2} = (S L y_k + sigma q_k e_c) / ((k + 1)(k + 2)),

    with ``S`` the slipping blocks after the event, ``q`` the force on ``c`` before
    it (coefficients about the event) and ``sigma`` -1 for a stick (the force no
    longer moves ``c``), +1 for a slip.  Coefficient ``k`` is zero beyond ``(k - 1)
    // 2`` springs from ``c``.  Returns the max-norms of the last two coefficients,
    with the source's share of the next two (``|q_k| / 4 dim``)."""
    for b in range(n_ball):
        for k in range(order + 1):
            y[b, k] = 0.0
    y[0, 1] = dv
    sigma = -1.0 if sticks else 1.0
    for k in range(order - 1):
        c2 = 1.0 / ((k + 1) * (k + 2))
        reach = k // 2 + 1
        for b in range(n_ball):
            if bdist[b] > reach:
                break
            i = ball[b]
            acc = 0.0
            if slip[i]:
                acc = -degree[i] * y[b, k]
                for side in range(nbr.shape[1]):
                    j = nbr[i, side]
                    if j >= 0 and j != i and pos[j] >= 0:
                        acc += y[pos[j], k]
            if i == c:
                acc += sigma * q[k]
            y[b, k + 2] = acc * c2
    below = 0.0
    top = 0.0
    for b in range(n_ball):
        below = max(below, abs(y[b, order - 1]))
        top = max(top, abs(y[b, order]))
    w2 = 2.0 * nbr.shape[1]
    return below + abs(q[order - 1]) / w2, top + abs(q[order]) / w2


__all__ = [
    "ball_of",
    "ball_radius",
    "ball_size",
    "correction",
    "moving",
    "row_force",
    "shift_origin",
]
