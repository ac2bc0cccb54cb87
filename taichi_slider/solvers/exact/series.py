"""The exact solver on a whole lattice's Taylor series: no modes, any dimension.

Between two events the slipping blocks obey ``d2X/dT2 = F`` (eq. 6 / eq. 24) with
the stuck blocks frozen: a linear system whose solution is an entire function of
time.  About the last event ``T0`` it is its Taylor series, whose coefficients
follow from the state by the recursion

    a_0 = X,   a_1 = V (slipping blocks; 0 for stuck ones),
    a_{k+2} = S (L a_k) / ((k + 1)(k + 2)),

where ``L a`` is the spring force of eq. 7 / eq. 25 applied to the coefficients (the
neighbours' minus the block's own, a wall's at 0) and ``S`` keeps the slipping
blocks.  The force on a block has the coefficients ``L a_k``.  Truncated at order
``m`` over a step ``h``, the remainder is bounded from the last two coefficients:
the force's max-norm is at most ``2 * degree <= 4 dim`` times that of the
displacements, so each further term is at most ``4 dim h^2 / ((k + 1)(k + 2))`` of
the one two orders before (:func:`step_for`).  The step is taken so that the
remainder is below rounding of the state (:data:`TAIL`): the trajectory is then the
exact one to rounding, as the modes' is (docs/MODEL.md, "The exact solver:
derivations").

Events are found as in every tier (:mod:`taichi_slider.solvers.exact.events`): the
step is cut into the search grid's intervals (:func:`~taichi_slider.solvers.exact.
events.search_spacing`); in each, every slipping block's velocity and acceleration
and every stuck block next to a slipping one's force and its rate at the
interval's ends go through the candidate filters, and candidates are refined by
:func:`taichi_slider.solvers.exact.refine.refine_taylor` on the row's Taylor
polynomial about the interval's middle (the series shifted there).

An event changes the motion near its block only: its correction ``y`` (the
trajectory after it minus the series before) has the same recursion with a source
at the event's block, so its coefficient ``k`` is zero beyond ``(k - 1) // 2``
springs from it.  The correction is computed on that ball (:func:`correction`),
moved to the base expansion's origin and added to those rows
(:func:`_apply_event`); the other rows keep their series, safe lengths and search
results, and a base step holds many events (:func:`_plan` takes the order of least
cost per unit time, or the plain plan of a fresh expansion at every event where
that is cheaper, on small lattices).  Derivation: docs/MODEL.md, "The series tier".

Why a series and not modes: a 2D transient has one cluster of thousands of blocks
that changes by one block at each of about 150 events per time unit (64 x 64, mu =
2.5), and a cluster's modes cost a dense ``eigh`` (``O(n^3)``) at each; an event
costs the series ``O(m^4)`` on its ball, ``m`` about 12, and a base step ``O(N m)``.
Cost per unit time and the agreement with the modal reference: docs/BENCHMARKS.md.
"""

from __future__ import annotations

import math

import numpy as np

from .correction import (
    ball_of,
    ball_radius,
    ball_size,
    correction,
    moving,
    row_force,
    shift_origin,
)
from .events import ROOT_TOL, SLIP_MARGIN
from .jit import AVAILABLE, jit, jit_bare
from .modes import WALL, over_threshold, spring_degree
from .refine import (
    TAYLOR_TERMS,
    refine_taylor,
    slip_crosses,
    slip_touches,
    stick_may_hold,
    stick_touches,
    velocity_crosses_zero,
)
from .state import EV_SLIP, EV_STICK, event_log  # the log's kinds, as the 1D loop's
from .taylor import bend_at, d_at, row_values, safe_over, shifted, tabulate, x_at

#: Highest order of a series (order 32, a whole unit of time a step in 2D, measured
#: no cheaper in the steady state: docs/BENCHMARKS_LOG.md).
MAX_ORDER = 24
#: Lowest order of a series (short steps between frequent events).
MIN_ORDER = 6
#: The remainder allowed, relative to the state's largest displacement (or
#: velocity) and at least this absolutely: well below the rounding of one addition.
TAIL = 1e-17
#: The longest step of one expansion (nondimensional time).
MAX_STEP = 1.0
#: The events' recent rate is counted over about this long (nondimensional time).
RATE_MEMORY = 1.0

# Event kinds as the filters number them (events.STICK, STICK_TOUCH, SLIP, SLIP_TOUCH).
_STICK, _STICK_TOUCH, _SLIP, _SLIP_TOUCH = 0, 1, 2, 3

# Slots of the float scalars ``sc``: the clock, the events' and the time's faded
# counts, the base step's origin and its end (from the origin; negative: no base
# step under way) ...
_T0, _EVENTS, _SPAN, _BASE, _END = 0, 1, 2, 3, 4
_SCALARS = 5
# ... and of the counters ``cnt``: the events by kind, expansions, the log's length,
# and the base step's order, plan (1: local), watched rows, slipping rows at its
# origin and events so far.
_C_STICK, _C_SLIP, _C_EXPAND, _C_LOG = 0, 1, 2, 3
_C_ORDER, _C_LOCAL, _C_WATCH, _C_NSLIP, _C_STEP_EVENTS = 4, 5, 6, 7, 8
_COUNTERS = 9


@jit_bare
def _expand(nbr, degree, x, v, slip, order, a, f, rows, is_row, near):
    """The series about the state ``(x, v, slip)`` to ``order``: displacement
    coefficients into ``a[:, :order + 1]`` (the rows), force coefficients into
    ``f[:, :order + 1]`` for the stuck blocks whose force moves; the blocks that
    move or feel a moving one are listed in ``rows``, in the blocks' order.
    Returns ``(n_rows, n_slip, below, top)``: how many rows, slipping ones first
    (``rows[:n_slip]``), and the max-norms of the slipping blocks' last two
    displacement coefficients.  ``is_row`` flags the rows: those of the last
    expansion on entry (their coefficients are cleared), these on return.  Every
    other block's row in ``a`` is its constant place (``x``; its coefficients
    beyond the first are zero), as it was.  ``near``: flags, all false on entry
    and on return.

    The recursion runs order by order on the rows in ``a`` itself: a row's
    coefficients of an order from its neighbours' of two orders below (a stuck
    neighbour's are zero above its place), so that an expansion touches the rows,
    their neighbours and nothing else."""
    n = x.shape[0]
    sides = nbr.shape[1]
    width = a.shape[1]
    for i in range(n):
        if is_row[i]:  # the last expansion's row: cleared to the full width
            a[i, 0] = x[i]
            for k in range(1, width):
                a[i, k] = 0.0
            is_row[i] = False
    n_rows = 0
    for i in range(n):
        if slip[i]:
            rows[n_rows] = i
            n_rows += 1
    n_slip = n_rows
    for r in range(n_slip):  # the stuck blocks next to a slipping one move too
        i = rows[r]
        for d in range(sides):
            j = nbr[i, d]
            if j >= 0 and not slip[j]:
                near[j] = True
    for i in range(n):
        if near[i]:
            near[i] = False
            rows[n_rows] = i
            n_rows += 1
    for r in range(n_rows):
        i = rows[r]
        is_row[i] = True
        a[i, 0] = x[i]
        if r < n_slip:
            a[i, 1] = v[i]
    for k in range(order + 1):
        if k + 2 <= order:  # a slipping row's next coefficient but one
            c = 1.0 / ((k + 1) * (k + 2))
            for r in range(n_slip):
                i = rows[r]
                s = 0.0
                for d in range(sides):
                    j = nbr[i, d]
                    if j >= 0 and j != i:
                        s += a[j, k]
                s -= degree[i] * a[i, k]
                a[i, k + 2] = s * c
        for r in range(n_slip, n_rows):  # a stuck row's force
            i = rows[r]
            s = 0.0
            for d in range(sides):
                j = nbr[i, d]
                if j >= 0 and j != i:
                    s += a[j, k]
            f[i, k] = s - degree[i] * a[i, k]
    top = 0.0
    below = 0.0
    for r in range(n_slip):
        i = rows[r]
        top = max(top, abs(a[i, order]))
        below = max(below, abs(a[i, order - 1]))
    return n_rows, n_slip, below, top


@jit_bare
def order_for(h, dim):
    """The lowest order whose remainder over ``h`` is below :data:`TAIL` for a
    series of unit size: ``(w h)^(m+1) / (m+1)! < TAIL``, ``w^2 = 4 dim``."""
    wh = math.sqrt(4.0 * dim) * h
    term = 1.0
    for m in range(MAX_ORDER + 1):
        term *= wh / (m + 1)
        if m >= MIN_ORDER and term < TAIL:
            return m
    return MAX_ORDER


@jit_bare
def step_for(order, below, top, x_scale, v_scale, h, dim):
    """The longest step up to ``h`` over which the series of ``order`` (the
    max-norms of its last two displacement coefficients ``below`` and ``top``) is
    exact to :data:`TAIL` in displacement (of ``x_scale``) and velocity (of
    ``v_scale``).

    Terms beyond ``order`` are bounded by the recursion: ``|a_{k+2}| <= w^2
    |a_k| / ((k+1)(k+2))``, ``w^2 = 4 dim``; the tail of the displacement is at most
    ``(|a_{m+1}| h^{m+1} + |a_{m+2}| h^{m+2}) / (1 - rho)``, of the velocity
    ``((m+1)|a_{m+1}| h^m + (m+2)|a_{m+2}| h^{m+1}) / (1 - rho')``."""
    w2 = 4.0 * dim
    m = order
    for _ in range(200):
        rho = w2 * h * h / ((m + 1) * (m + 2)) * (m + 3) / (m + 1)
        if rho < 0.5:
            a1 = w2 * below / (m * (m + 1))
            a2 = w2 * top / ((m + 1) * (m + 2))
            tail_x = (a1 * h ** (m + 1) + a2 * h ** (m + 2)) / (1.0 - rho)
            tail_v = ((m + 1) * a1 * h**m + (m + 2) * a2 * h ** (m + 1)) / (1.0 - rho)
            if tail_x <= TAIL * x_scale and tail_v <= TAIL * v_scale:
                return h
        h *= 0.8
    return h


@jit_bare
def energy_of(nbr, x, v):
    """The total energy: every block's ``V^2/2`` plus a quarter of each of its
    springs' ``dX^2`` (half of a wall spring's), the terms of
    :func:`taichi_slider.model.lattice.block_energy` in its order (axis by axis, the
    lower neighbour first; beyond a free edge the block itself), summed block by
    block."""
    total = 0.0
    for i in range(x.size):
        e_i = 0.5 * v[i] * v[i]
        for side in range(nbr.shape[1]):
            j = nbr[i, side]
            share = 0.25
            if j >= 0:
                beyond = x[j]
            elif j == WALL:
                beyond = 0.0
                share = 0.5
            else:
                beyond = x[i]
            dx = beyond - x[i]
            e_i = e_i + share * dx * dx
        total += e_i
    return total


@jit_bare
def _sample(nbr, x, v, slip, flags, k):
    """The sample of the state now: the flags into ``flags[k]`` (where ``flags``
    has rows); returns the energy and the count of slipping blocks."""
    if flags.shape[0] > 0:
        for i in range(slip.size):
            flags[k, i] = slip[i]
    count = 0
    for i in range(slip.size):
        if slip[i]:
            count += 1
    return energy_of(nbr, x, v), count


# Costs of the plan (:func:`_plan`), in multiply-adds: a base expansion, its rows'
# bounds and search and the move at its end cost about ``_ROW_COST * order`` a row;
# an event's correction about ``order^2 / 2 + _BALL_COST * order`` a row of its ball.
_ROW_COST = 12.0
_BALL_COST = 12.0


@jit_bare
def _reach(order, dim):
    """The longest step over which a series of ``order`` of unit size is exact to
    :data:`TAIL` (:func:`order_for`'s inverse: ``(w h)^(m+1) / (m+1)! = TAIL``), at
    most :data:`MAX_STEP`."""
    w = math.sqrt(4.0 * dim)
    log_h = (math.log(TAIL) + math.lgamma(order + 2.0)) / (order + 1.0)
    return min(MAX_STEP, math.exp(log_h) / w)


#: The plans of a base step (:func:`_plan`): the cheaper of the two, or one of them.
AUTO, LOCAL, PLAIN = 0, 1, 2


@jit_bare
def _plan(dim, n, n_slip, gap, plan):
    """The next base step's order and whether it is local, for events ``gap``
    apart: the order of least cost per unit time, a base expansion of the moving
    rows every step plus each event's correction on its ball, against the plain
    plan (a fresh expansion at every event, order for twice the gap), which wins
    where a ball would cover much of a small lattice.  ``plan``: :data:`AUTO`, or
    :data:`LOCAL` or :data:`PLAIN` to have that one.  Returns ``(order, h,
    local)``."""
    rate = 1.0 / max(gap, 1e-12)
    rows = max(n_slip, 1)
    best = np.inf
    best_order = MIN_ORDER
    for order in range(MIN_ORDER, MAX_ORDER + 1):
        size = ball_size(ball_radius(order), dim, n)
        cost = rows * order * _ROW_COST / _reach(order, dim)
        cost += rate * size * (0.5 * order * order + _BALL_COST * order)
        if cost < best:
            best = cost
            best_order = order
    h_plain = min(MAX_STEP, max(2.0 * gap, 1e-3))
    plain_order = order_for(h_plain, dim)
    plain = rows * plain_order * _ROW_COST * max(rate, 1.0 / h_plain)
    if plan == PLAIN or (plan == AUTO and plain < best):
        return plain_order, h_plain, False
    return best_order, _reach(best_order, dim), True


@jit_bare
def _apply_event(nbr, degree, dim, scales, slip, is_row, a, f, order, s_e, c, sticks,
                 h_end, ball, bdist, pos, y, q, cand, watch, in_watch,
                 n_watch):  # fmt: skip
    """Block ``c`` sticks or slips at ``s_e`` (the base step's time): its
    correction is added into the rows near ``c`` (shifted to the base's origin), a
    stick's row is held at its place, and the rows there get their force and
    their search afresh (``cand`` NaN: to search from ``s_e``; infinite: provably
    none to the step's end, :func:`safe_over`); the rows beyond the ball are
    untouched.  Returns ``(h_end, n_watch, n_ball)``: the step's end, earlier where
    the correction's remainder bound asks (:func:`step_for`), the watched rows'
    count and the ball's (``ball[:n_ball]``)."""
    row_force(nbr, degree, a, c, order, q)
    shift_origin(q, order, s_e)
    xc = 0.0
    dv = 0.0
    if sticks:
        xc = x_at(a, c, s_e, order)
        dv = -d_at(a, c, s_e, order, 1)
    slip[c] = not sticks
    radius = ball_radius(order)
    n_ball = ball_of(nbr, c, radius, ball, bdist, pos)
    below, top = correction(nbr, degree, slip, c, sticks, dv, q, order, ball, bdist,
                             pos, n_ball, y)  # fmt: skip
    span = h_end - s_e
    if span > 0.0:
        h = step_for(order, below, top, scales[0], scales[1], span, dim)
        if h < span:
            h_end = s_e + h
    for b in range(n_ball):
        i = ball[b]
        if i == c and sticks:
            a[i, 0] = xc
            for k in range(1, order + 1):
                a[i, k] = 0.0
        elif slip[i]:
            for k in range(order + 1):
                q[k] = y[b, k]
            shift_origin(q, order, -s_e)
            for k in range(order + 1):
                a[i, k] += q[k]
    for b in range(n_ball):
        i = ball[b]
        pos[i] = -1
        if bdist[b] == radius:
            continue
        cand[i, 0] = np.inf
        is_row[i] = moving(nbr, slip, i)
        if not is_row[i]:
            continue
        if not slip[i]:
            row_force(nbr, degree, a, i, order, f[i])
        if safe_over(a, f, i, slip[i], order, h_end, scales[1]):
            continue
        cand[i, 0] = np.nan
        if not in_watch[i]:
            in_watch[i] = True
            watch[n_watch] = i
            n_watch += 1
    return h_end, n_watch, n_ball


@jit_bare
def _begin(nbr, degree, dim, x, v, slip, order, h_goal, a, f, rows, near, is_row, cand,
           watch, in_watch, scales):  # fmt: skip
    """A base expansion about the state (:func:`_expand`): its step's end (from
    :func:`step_for`) and the rows to watch, those not provably free of events to
    it (:func:`safe_over`; their ``cand`` NaN: to search).  The scales of
    displacement and velocity go into ``scales``.  Returns ``(h_end, n_watch,
    n_slip)``."""
    n_rows, n_slip, below, top = _expand(nbr, degree, x, v, slip, order, a, f, rows, is_row,
                                         near)  # fmt: skip
    x_scale = 1.0
    v_scale = 1.0
    for r in range(n_slip):
        i = rows[r]
        x_scale = max(x_scale, abs(x[i]))
        v_scale = max(v_scale, abs(v[i]))
    scales[0] = x_scale
    scales[1] = v_scale
    h_end = step_for(order, below, top, x_scale, v_scale, h_goal, dim)
    for i in range(x.shape[0]):
        in_watch[i] = False
    n_watch = 0
    for r in range(n_rows):
        i = rows[r]
        if not safe_over(a, f, i, r < n_slip, order, h_end, v_scale):
            in_watch[i] = True
            cand[i, 0] = np.nan
            watch[n_watch] = i
            n_watch += 1
    return h_end, n_watch, n_slip


@jit_bare
def _row_candidate(a, f, i, is_block, order, lo, hi, y0, d0, y1, d1, kinds, work, tc,
                   out):  # fmt: skip
    """Row ``i``'s earliest event in ``[lo, hi]``, from its values at ``lo`` (``y0,
    d0``) and at ``hi`` (``y1, d1``; :func:`row_values`'s): every tier's candidate
    filters, kind by kind, and :func:`refine_taylor` on the row's polynomial about
    the interval's middle.  Writes ``(s, kind)`` into ``out``, ``s`` infinite for
    none."""
    best = np.inf
    best_kind = -1
    for kind in range(4):
        if not (kinds >> kind) & 1:
            continue
        hit = False
        if is_block and kind <= _STICK_TOUCH:  # y: V, d: A
            cross = velocity_crosses_zero(y0, y1)
            if kind == _STICK:
                if cross:  # the bend only where it is read
                    bend = bend_at(a, i, lo, hi, order)
                    hit = stick_may_hold(y0, y1, d0, d1, bend, hi - lo)
            else:
                hit = stick_touches(y0, y1, d0, d1, cross, hi - lo)
        elif not is_block and kind >= _SLIP:  # y: F, d: dF/dT
            g0 = abs(y0) - 1.0
            g1 = abs(y1) - 1.0
            if kind == _SLIP:
                hit = slip_crosses(g0, g1)
            else:
                hit = slip_touches(g0, g1, d0, d1, hi - lo)
        if not hit:
            continue
        tm = 0.5 * (lo + hi)
        shifted(a if is_block else f, i, tm, order, work, tc)
        found = refine_taylor(kind, tc, tm, lo, hi, ROOT_TOL, SLIP_MARGIN)
        if not np.isnan(found) and found < best:
            best = found
            best_kind = kind
    out[0] = best
    out[1] = best_kind


@jit_bare
def _row_first(a, f, i, is_block, order, lo, h_end, delta, kinds, tab, points, work, tc,
               out):  # fmt: skip
    """Row ``i``'s earliest event in ``[lo, h_end]``: interval by interval of the
    base step's grid (spacing ``delta``; the first from ``lo``, the last to
    ``h_end``), its values at the points tabulated at once (:func:`tabulate`,
    into ``tab``), the candidates as :func:`_row_candidate` finds them.  Writes
    ``(s, kind)`` into ``out``, ``s`` infinite for none."""
    out[0] = np.inf
    out[1] = -1
    if lo >= h_end:
        return
    g = int(lo / delta)  # the interval of lo: [g delta, (g + 1) delta)
    if g * delta > lo:
        g -= 1
    elif (g + 1) * delta <= lo:
        g += 1
    on_grid = lo == g * delta
    last = tabulate(a, f, i, is_block, order, g if on_grid else g + 1, h_end, delta,
                    points, tab)  # fmt: skip
    if on_grid:
        y0 = tab[0, g]
        d0 = tab[1, g]
    else:
        row_values(a, f, i, is_block, lo, order, work)
        y0 = work[0]
        d0 = work[1]
    for j in range(g + 1, last + 1):
        hi = points[j]
        y1 = tab[0, j]
        d1 = tab[1, j]
        # Every filter needs a sign change: of V or A (a stick's two kinds, V
        # crossing zero or touching it as A turns), or of |F| - 1 or dF/dT (a slip's).
        if is_block:
            near = y0 * y1 <= 0.0 or d0 * d1 < 0.0
        else:
            near = abs(y1) >= 1.0 or d0 * d1 < 0.0
        if near:
            _row_candidate(a, f, i, is_block, order, lo, hi, y0, d0, y1, d1, kinds, work,
                           tc, out)  # fmt: skip
            if out[0] < np.inf:
                return
        lo = hi
        y0 = y1
        d0 = d1


@jit_bare
def _search_rows(a, f, slip, list_, count, lo, h_end, delta, order, kinds, cand, tab,
                 points, work, tc, out):  # fmt: skip
    """Each row of ``list_[:count]`` whose candidate is to find (``cand`` NaN): its
    earliest event in ``[lo, h_end]`` (:func:`_row_first`) into ``cand[i]``."""
    for w in range(count):
        i = list_[w]
        if np.isnan(cand[i, 0]):
            _row_first(a, f, i, slip[i], order, lo, h_end, delta, kinds, tab, points, work,
                       tc, out)  # fmt: skip
            cand[i, 0] = out[0]
            cand[i, 1] = out[1]


@jit_bare
def _earliest(watch, n_watch, is_row, cand, h_end, out):
    """The earliest of the watched rows' candidates to ``h_end``: writes ``(s,
    kind, block)`` into ``out`` and returns whether there is one."""
    best = np.inf
    best_kind = -1
    best_block = -1
    for w in range(n_watch):
        i = watch[w]
        if is_row[i] and cand[i, 0] < best:
            best = cand[i, 0]
            best_kind = int(cand[i, 1])
            best_block = i
    if best_kind < 0 or best > h_end:
        return False
    out[0] = best
    out[1] = EV_STICK if best_kind <= _STICK_TOUCH else EV_SLIP
    out[2] = best_block
    return True


@jit_bare
def _moved(a, s, order, i0, i1, i2, i3, x, v):
    """Four slipping blocks' state at ``s`` from their rows into ``x, v``: x_at's
    and d_at's Horner passes, the eight side by side (a block given twice is
    computed twice)."""
    x0 = x1 = x2 = x3 = 0.0
    v0 = v1 = v2 = v3 = 0.0
    for k in range(order, 0, -1):
        c0, c1, c2, c3 = a[i0, k], a[i1, k], a[i2, k], a[i3, k]
        x0, x1, x2, x3 = x0 * s + c0, x1 * s + c1, x2 * s + c2, x3 * s + c3
        v0, v1, v2, v3 = v0 * s + c0 * k, v1 * s + c1 * k, v2 * s + c2 * k, v3 * s + c3 * k
    x[i0], x[i1], x[i2], x[i3] = (
        x0 * s + a[i0, 0], x1 * s + a[i1, 0], x2 * s + a[i2, 0], x3 * s + a[i3, 0],
    )  # fmt: skip
    v[i0], v[i1], v[i2], v[i3] = v0, v1, v2, v3


@jit_bare
def _move_all(a, slip, s, order, x, v, rows, n_slip, watch, n_watch, in_watch, group):
    """The state at ``s`` of the base step into ``x, v``: a slipping block's from
    its row (:func:`_moved`, four at a time: ``group``, room for four), a stuck
    one's held place (its row's constant) and rest.  Only the blocks that slipped
    at the step's start (``rows[:n_slip]``) or were watched (``watch[:n_watch]``,
    flagged by ``in_watch``: every block with an event among them) can have moved;
    every other block is where it was, at rest."""
    held = 0
    for w in range(n_slip + n_watch):
        if w < n_slip:
            i = rows[w]
            if in_watch[i]:  # moved below, as a watched row
                continue
        else:
            i = watch[w - n_slip]
        if slip[i]:
            group[held] = i
            held += 1
            if held == 4:
                _moved(a, s, order, group[0], group[1], group[2], group[3], x, v)
                held = 0
        else:
            x[i] = a[i, 0]
            v[i] = 0.0
    for g in range(held):  # the last few, each alone (given four times)
        i = group[g]
        _moved(a, s, order, i, i, i, i, x, v)


def scratch_for(n, dim, delta):
    """:func:`advance`'s work arrays for ``n`` blocks in ``dim`` on a search grid of
    spacing ``delta``: a correction's rows, (B, MAX_ORDER + 1) for the largest ball
    B; each row's candidate (time and kind), (n, 2); the watched rows, a ball's
    blocks, distances and places (-1: none), (4, n) int64; whether a row is
    watched and :func:`_expand`'s ``near``, (2, n) bool; a row's values at the P
    points of a step's grid and the points, (2, P) and (P,) (:func:`_row_first`)."""
    index = np.zeros((4, n), dtype=np.int64)
    index[3] = -1
    largest = int(ball_size(ball_radius(MAX_ORDER), dim, n))
    points = int(math.ceil(MAX_STEP / delta)) + 2
    return (
        np.zeros((largest, MAX_ORDER + 1)),
        np.zeros((n, 2)),
        index,
        np.zeros((2, n), dtype=bool),
        np.zeros((2, points)),
        np.zeros(points),
    )


@jit
def advance(nbr, degree, dim, x, v, slip, sc, cnt, a, f, rows, is_row, scratch, tc, times,
            kinds, delta, plan, energy, slipping, flags, log_t, log_kind,
            log_block):  # fmt: skip
    """Process every event up to each of ``times`` (increasing) in turn, and at
    each, where ``energy`` has room, sample ``k``: the total energy into
    ``energy[k]`` (:func:`energy_of`), the slipping count into ``slipping[k]``, the
    flags into ``flags[k]`` (where it has rows).  ``x, v, slip`` hold the state at the clock
    ``sc[0]``: at ``times[-1]`` on return.

    Each base step expands the lattice's series (:func:`_begin`) to an order and
    length planned from the events' spacing (:func:`_plan`) and searches it
    interval by interval of the grid; each event found is added to the series as a
    local correction (:func:`_apply_event`), or, where the plan is plain, ends the
    step.  A step ends where a series stops being exact to rounding
    (:func:`step_for`); the state there is expanded afresh.  A sample's time
    inside a step is read from the series, and the step goes on, from call to
    call (its origin and end in ``sc``, its order, plan and rows in ``cnt``): a
    run that records every time unit takes the steps of one long advance, to the
    bit.

    ``scratch`` (:func:`scratch_for`) holds the work arrays, kept by the lattice
    from call to call (a call a time unit would otherwise map and fault in a few
    megabytes each time)."""
    n = x.shape[0]
    hit = np.empty(3)
    work = np.empty(MAX_ORDER + 1)
    scales = np.empty(2)
    q = np.empty(MAX_ORDER + 1)
    group = np.empty(4, dtype=np.int64)
    y, cand, index, marks, tab, points = scratch
    watch = index[0]
    ball = index[1]
    bdist = index[2]
    pos = index[3]
    in_watch = marks[0]
    near = marks[1]
    sampled = energy.shape[0] > 0
    k = 0
    while k < times.size:
        target = times[k]
        if target <= sc[_T0]:  # the clock is there: the state is the sample
            if sampled:
                energy[k], slipping[k] = _sample(nbr, x, v, slip, flags, k)
            k += 1
            continue
        if sc[_END] < 0.0:  # no base step under way: one from the clock
            n_slip = 0
            for i in range(n):
                n_slip += slip[i]
            gap = sc[_SPAN] / (sc[_EVENTS] + 0.5)  # the recent spacing of events
            order, h_goal, local = _plan(dim, n, n_slip, gap, plan)
            h_end, n_watch, n_slip = _begin(
                nbr, degree, dim, x, v, slip, order, h_goal, a, f, rows, near, is_row,
                cand, watch, in_watch, scales,
            )  # fmt: skip
            cnt[_C_EXPAND] += 1
            if n_slip == 0:  # nothing moves: nothing happens until any time
                sc[_T0] = target
                continue
            _search_rows(a, f, slip, watch, n_watch, 0.0, h_end, delta, order, kinds,
                         cand, tab, points, work, tc, hit)  # fmt: skip
            sc[_BASE] = sc[_T0]
            sc[_END] = h_end
            cnt[_C_ORDER] = order
            cnt[_C_LOCAL] = local
            cnt[_C_WATCH] = n_watch
            cnt[_C_NSLIP] = n_slip
            cnt[_C_STEP_EVENTS] = 0
        t0 = sc[_BASE]
        h_end = sc[_END]
        order = cnt[_C_ORDER]
        local = cnt[_C_LOCAL] != 0
        n_watch = cnt[_C_WATCH]
        n_slip = cnt[_C_NSLIP]
        # The events of the base step up to the target (or its end), in turn.
        ended = False
        while _earliest(watch, n_watch, is_row, cand, min(h_end, target - t0), hit):
            s_e = hit[0]
            block = int(hit[2])
            sticks = hit[1] == EV_STICK
            cnt[_C_STEP_EVENTS] += 1
            cnt[_C_STICK if sticks else _C_SLIP] += 1
            c = cnt[_C_LOG]
            if c < log_t.size:
                log_t[c] = t0 + s_e
                log_kind[c] = int(hit[1])
                log_block[c] = block
            cnt[_C_LOG] = c + 1
            if not local:  # the plain plan: the step ends at its first event
                _move_all(a, slip, s_e, order, x, v, rows, n_slip, watch, n_watch,
                          in_watch, group)  # fmt: skip
                v[block] = 0.0
                slip[block] = not sticks
                h_end = s_e
                ended = True
                break
            h_end, n_watch, n_ball = _apply_event(
                nbr, degree, dim, scales, slip, is_row, a, f, order, s_e, block, sticks,
                h_end, ball, bdist, pos, y, q, cand, watch, in_watch, n_watch,
            )  # fmt: skip
            _search_rows(a, f, slip, ball, n_ball, s_e, h_end, delta, order, kinds, cand,
                         tab, points, work, tc, hit)  # fmt: skip
        sc[_END] = h_end
        cnt[_C_WATCH] = n_watch
        if ended or h_end <= target - t0:  # the step ends first: the state there
            if not ended:
                _move_all(a, slip, h_end, order, x, v, rows, n_slip, watch, n_watch,
                          in_watch, group)  # fmt: skip
            # The events and the time counted, the older fading (over RATE_MEMORY).
            fade = math.exp(-h_end / RATE_MEMORY)
            sc[_EVENTS] = fade * sc[_EVENTS] + cnt[_C_STEP_EVENTS]
            sc[_SPAN] = fade * sc[_SPAN] + h_end
            sc[_END] = -1.0
            if h_end == target - t0:
                sc[_T0] = target  # exactly the target, not the sum's rounding
            else:
                sc[_T0] = t0 + h_end
            continue
        # The target falls inside the step: the state there, and the step goes on.
        _move_all(a, slip, target - t0, order, x, v, rows, n_slip, watch, n_watch,
                  in_watch, group)  # fmt: skip
        sc[_T0] = target
        if sampled:
            energy[k], slipping[k] = _sample(nbr, x, v, slip, flags, k)
        k += 1


def _symmetric(nbr) -> bool:
    """Whether every block is its neighbours' neighbour (a lattice's table is)."""
    sides = nbr.shape[1]
    block = np.repeat(np.arange(nbr.shape[0]), sides)
    other = nbr.reshape(-1)
    linked = other >= 0
    return bool((nbr[other[linked]] == block[linked, None]).any(axis=1).all())


class SeriesLattice:
    """One realization on the series tier, with the lattice interface of
    :class:`taichi_slider.solvers.exact.lattice.LoopLattice` (``advance_to``,
    ``advance_sampled``, ``state``, ``slipping``, ``counts``, ``log``).

    Parameters
    ----------
    x, v, slipping : ndarray, shape (N,)
        State (stuck blocks at rest); stuck blocks over the threshold slip at once
        (eq. 9).
    nbr : ndarray, shape (N, 2 dim)
        :func:`taichi_slider.solvers.exact.modes.neighbour_table`.
    dim : {1, 2}
    t0 : float
        The clock.
    delta : float
        Search grid spacing (:func:`~taichi_slider.solvers.exact.events.search_spacing`).
    log_events : bool
        Keep ``(T, kind, block)`` of every event (:attr:`log`).
    kinds : int
        Candidate kinds searched (bits of STICK, STICK_TOUCH, SLIP, SLIP_TOUCH).
    """

    def __init__(self, x, v, slipping, nbr, dim, t0, delta, log_events=False,
                 kinds=15, log_capacity=1 << 20):  # fmt: skip
        n = nbr.shape[0]
        self.nbr = np.ascontiguousarray(nbr, dtype=np.int64)
        if not _symmetric(self.nbr):  # _expand finds the moving stuck blocks so
            raise ValueError("the neighbour table is not symmetric")
        self.degree = spring_degree(self.nbr)
        self.dim = int(dim)
        self.x = np.asarray(x, dtype=np.float64).reshape(-1).copy()
        slip = np.asarray(slipping, dtype=bool).reshape(-1).copy()
        slip |= over_threshold(self.nbr, self.degree, self.x, slip)  # eq. 9 at the start
        self.slip = slip
        self.v = np.where(slip, np.asarray(v, dtype=np.float64).reshape(-1), 0.0)
        self.sc = np.zeros(_SCALARS)
        self.sc[_T0] = float(t0)
        self.sc[_SPAN] = RATE_MEMORY
        self.sc[_END] = -1.0  # no base step under way
        self.cnt = np.zeros(_COUNTERS, dtype=np.int64)
        self.a = np.zeros((n, MAX_ORDER + 1))
        self.a[:, 0] = self.x  # every block's constant place, until it is a row
        self.f = np.zeros((n, MAX_ORDER + 1))
        self.rows = np.zeros(n, dtype=np.int64)
        self.is_row = np.zeros(n, dtype=bool)  # the rows of the last expansion
        self.delta = float(delta)
        self.scratch = scratch_for(n, self.dim, self.delta)
        self.tc = np.zeros(TAYLOR_TERMS)
        self.kinds = int(kinds)
        #: :data:`AUTO` (the plan of least cost), or :data:`LOCAL` or :data:`PLAIN`
        #: for every base step (the tests take each).
        self.plan = AUTO
        self._log_events = log_events
        size = log_capacity if log_events else 0
        self.log_t = np.zeros(size)
        self.log_kind = np.zeros(size, dtype=np.int64)
        self.log_block = np.zeros(size, dtype=np.int64)
        self._none = (
            np.zeros((0, n)),
            np.zeros(0, dtype=np.int64),
            np.zeros((0, n), dtype=bool),
        )

    @property
    def t(self) -> float:
        return float(self.sc[_T0])

    @property
    def slipping(self) -> np.ndarray:
        """Slipping flags, shape (N,) (a view: do not modify)."""
        return self.slip

    @property
    def counts(self) -> dict[str, int]:
        c = self.cnt
        return {
            "stick": int(c[_C_STICK]),
            "slip": int(c[_C_SLIP]),
            "expansions": int(c[_C_EXPAND]),
        }

    @property
    def log(self):
        if not self._log_events:
            return None
        k = int(self.cnt[_C_LOG])  # counts on past the log's room
        return event_log(self.log_t, self.log_kind, self.log_block, k, k > self.log_t.size)

    def _run(self, times, energy, slipping, flags) -> None:
        advance(self.nbr, self.degree, self.dim, self.x, self.v, self.slip, self.sc,
                self.cnt, self.a, self.f, self.rows, self.is_row, self.scratch, self.tc,
                times,
                self.kinds, self.delta, self.plan, energy, slipping, flags, self.log_t,
                self.log_kind, self.log_block)  # fmt: skip

    def advance_to(self, t_target: float) -> None:
        """Process every event up to ``t_target``; the state is then exact at it."""
        if t_target > self.t:
            self._run(np.array([float(t_target)]), *self._none)

    def advance_sampled(self, times, energy, slipping, flags) -> None:
        """:meth:`advance_to` each of ``times`` (float64, increasing) in turn, and at
        each, sample ``k``: the total energy into ``energy[k]`` (float64, shape
        (S,); :meth:`energy`'s), the slipping blocks' count into ``slipping[k]``
        (int64, (S,)) and, if ``flags`` (bool, (S, N) or (0, N)) has rows, the flags
        into ``flags[k]``; one compiled call, without the GIL."""
        times = np.asarray(times, dtype=np.float64)
        if times.size:
            self._run(times, energy, slipping, flags)

    def energy(self) -> float:
        """The total energy now (:func:`energy_of`): what :meth:`advance_sampled`
        records, to the bit."""
        return float(energy_of(self.nbr, self.x, self.v))

    def state(self, t: float | None = None):
        """``(x, v, slipping)`` as flat arrays at ``t`` (default and only: now)."""
        if t is not None and float(t) != self.t:
            raise ValueError(f"the series tier's state is at T = {self.t:g}, not {t:g}")
        return self.x.copy(), self.v.copy(), self.slip.copy()


def warm_up() -> None:
    """Compile the series tier (or load it from numba's cache) on a 3 x 3 array."""
    if not AVAILABLE:
        return
    from .modes import neighbour_table

    nbr = neighbour_table(2, 3, "fixed")
    x = np.zeros(9)
    x[4] = 0.9
    lattice = SeriesLattice(x, np.zeros(9), x > 0, nbr, 2, 0.0, 0.1)
    lattice.advance_to(2.0)
    lattice.advance_sampled(
        np.array([3.0]), np.empty(1), np.empty(1, dtype=np.int64),
        np.empty((1, 9), dtype=bool),
    )  # fmt: skip
    lattice.energy()


__all__ = [
    "AUTO",
    "LOCAL",
    "MAX_ORDER",
    "PLAIN",
    "SeriesLattice",
    "advance",
    "energy_of",
    "order_for",
    "step_for",
]
