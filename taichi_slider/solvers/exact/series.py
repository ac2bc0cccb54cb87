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
polynomial about the interval's middle (the series shifted there).  The first
interval with an event ends the step; the event is applied (a stick: ``V = 0``, a
slip: the block joins the slipping ones, from rest) and the series is expanded
afresh about it.

Why a series and not modes: a 2D transient has one cluster of thousands of blocks
that changes by one block at each of about 150 events per time unit (64 x 64, mu =
2.5), and a cluster's modes cost a dense ``eigh`` (``O(n^3)``) at each; the series
costs ``O(N m)`` per event, ``m`` about 10, and no more per time unit between events
than a high-order time step.  Cost per unit time and the agreement with the modal
reference: docs/BENCHMARKS.md.
"""

from __future__ import annotations

import math

import numpy as np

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
from .state import EV_SLIP, EV_STICK  # the log's kinds, as the 1D loop's

#: Highest order of a series (order 32, a whole unit of time a step in 2D, measured
#: no cheaper in the steady state: docs/BENCHMARKS_LOG.md).
MAX_ORDER = 24
#: Lowest order of a series (short steps between frequent events).
MIN_ORDER = 6
#: The remainder allowed, relative to the state's largest displacement (or
#: velocity) and at least this absolutely: well below the rounding of one addition.
TAIL = 1e-17
#: A row's bounds must clear an event by this much (relative to the velocity
#: scale for ``V``, absolute for ``|A|`` and ``|F|`` against 1): far above rounding
#: (as the compiled searches' safe stepping, ``search.SAFE_MARGIN``).
SAFE_MARGIN = 1e-9
#: The longest step of one expansion (nondimensional time).
MAX_STEP = 1.0

# Event kinds as the filters number them (events.STICK, STICK_TOUCH, SLIP, SLIP_TOUCH).
_STICK, _STICK_TOUCH, _SLIP, _SLIP_TOUCH = 0, 1, 2, 3

# Slots of the float scalars ``sc`` and the counters ``cnt``.
_T0, _GAP = 0, 1
_C_STICK, _C_SLIP, _C_EXPAND, _C_LOG = 0, 1, 2, 3


@jit_bare
def _force_of(nbr, degree, a, k, i):
    """Coefficient ``k`` of the spring force on block ``i`` (eq. 7 / eq. 25): the
    neighbours' coefficients minus ``degree`` times the block's own; a wall's is 0,
    beyond a free edge there is no spring, a block that is its own neighbour (a
    periodic lattice of one block) adds nothing."""
    s = 0.0
    for d in range(nbr.shape[1]):
        j = nbr[i, d]
        if j >= 0 and j != i:
            s += a[j, k]
    return s - degree[i] * a[i, k]


@jit_bare
def _moving(nbr, slip, i):
    """Whether block ``i`` moves or feels a moving neighbour (its force changes)."""
    if slip[i]:
        return True
    for d in range(nbr.shape[1]):
        j = nbr[i, d]
        if j >= 0 and slip[j]:
            return True
    return False


@jit_bare
def _expand(nbr, degree, x, v, slip, order, a, f, rows):
    """The series about the state ``(x, v, slip)`` to ``order``: displacement
    coefficients into ``a[:, :order + 1]`` (all blocks), force coefficients into
    ``f[:, :order + 1]`` for the blocks whose force moves, listed in ``rows``;
    returns ``(n_rows, n_slip, below, top)``: how many rows, slipping ones first
    (``rows[:n_slip]``), and the max-norms of the slipping blocks' last two
    displacement coefficients."""
    n = x.shape[0]
    n_rows = 0
    for i in range(n):
        if slip[i]:
            rows[n_rows] = i
            n_rows += 1
    n_slip = n_rows
    for i in range(n):
        if not slip[i] and _moving(nbr, slip, i):
            rows[n_rows] = i
            n_rows += 1
    for i in range(n):
        a[i, 0] = x[i]
        a[i, 1] = v[i] if slip[i] else 0.0
        for k in range(2, order + 1):
            a[i, k] = 0.0
    for k in range(order + 1):
        for r in range(n_rows):
            i = rows[r]
            f[i, k] = _force_of(nbr, degree, a, k, i)
        if k + 2 <= order:
            c = 1.0 / ((k + 1) * (k + 2))
            for r in range(n_slip):
                i = rows[r]
                a[i, k + 2] = f[i, k] * c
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
def _x_at(a, i, s, order):
    acc = 0.0
    for k in range(order, -1, -1):
        acc = acc * s + a[i, k]
    return acc


@jit_bare
def _d_at(a, i, s, order, deriv):
    """Derivative ``deriv`` (1 to 4) of row ``i``'s polynomial at ``s``."""
    acc = 0.0
    for k in range(order, deriv - 1, -1):
        c = a[i, k]
        for j in range(deriv):
            c *= k - j
        acc = acc * s + c
    return acc


@jit_bare
def _shifted(a, i, s, order, work, tc):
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
def _row_ends(a, f, i, is_block, s, order, ends, col):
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
def _safe_over(a, f, i, is_block, order, t, v_scale):
    """Whether row ``i`` provably has no event on ``[0, t]`` (:func:`_safe_length`'s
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
def _safe_length(a, f, i, is_block, order, span, delta, v_scale):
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
    if _safe_over(a, f, i, is_block, order, span, v_scale):
        return span
    s = 0.0
    while s < span:
        t = min(s + delta, span)
        if not _safe_over(a, f, i, is_block, order, t, v_scale):
            return s
        s = t
    return span


@jit_bare
def _search(a, f, rows, n_rows, n_slip, order, span, delta, kinds, ends, safe, v_scale,
            work, tc, out):  # fmt: skip
    """The earliest event within ``[0, span]`` of the series: interval by
    interval of the grid (spacing ``delta``), the candidates of every row, in the
    reference's order within an interval (kind, then row).  Writes ``(s, kind,
    block)`` into ``out`` and returns whether there is one.

    A row is sampled only past its safe length (:func:`_safe_length`), from the
    start of the first interval not covered by it.  ``ends``, shape (N, 6): each
    row's values at the interval's start (columns 0-2) and end (3-5); ``safe``,
    shape (N,): each row's safe length, or -1 once its start values are in
    ``ends``."""
    for r in range(n_rows):
        i = rows[r]
        safe[i] = _safe_length(a, f, i, r < n_slip, order, span, delta, v_scale)
    lo = 0.0
    while lo < span:
        hi = min(lo + delta, span)
        best = np.inf
        best_kind = -1
        best_block = -1
        for r in range(n_rows):
            i = rows[r]
            if safe[i] >= hi:
                continue
            if safe[i] >= 0.0:  # first sampled here: its start values
                _row_ends(a, f, i, r < n_slip, lo, order, ends, 0)
                safe[i] = -1.0
            _row_ends(a, f, i, r < n_slip, hi, order, ends, 3)
        for kind in range(4):
            if not (kinds >> kind) & 1:
                continue
            for r in range(n_rows):
                i = rows[r]
                if safe[i] >= 0.0:
                    continue
                is_block = r < n_slip
                y0, d0, b0 = ends[i, 0], ends[i, 1], ends[i, 2]
                y1, d1, b1 = ends[i, 3], ends[i, 4], ends[i, 5]
                hit = False
                if is_block and kind <= _STICK_TOUCH:  # y: V, d: A, b: d2A/dT2
                    cross = velocity_crosses_zero(y0, y1)
                    if kind == _STICK:
                        bend = max(abs(b0), abs(b1))
                        hit = cross and stick_may_hold(y0, y1, d0, d1, bend, hi - lo)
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
                _shifted(a if is_block else f, i, tm, order, work, tc)
                found = refine_taylor(kind, tc, tm, lo, hi, ROOT_TOL, SLIP_MARGIN)
                if not np.isnan(found) and found < best:
                    best = found
                    best_kind = kind
                    best_block = i
        if best_kind >= 0:
            out[0] = best
            out[1] = EV_STICK if best_kind <= _STICK_TOUCH else EV_SLIP
            out[2] = best_block
            return True
        for r in range(n_rows):
            i = rows[r]
            if safe[i] < 0.0:
                for c in range(3):
                    ends[i, c] = ends[i, 3 + c]
        lo = hi
    return False


@jit_bare
def _move_to(a, rows, n_slip, s, order, x, v):
    """The slipping blocks' state at ``s`` into ``x, v`` (the stuck ones keep
    theirs)."""
    for r in range(n_slip):
        i = rows[r]
        x[i] = _x_at(a, i, s, order)
        v[i] = _d_at(a, i, s, order, 1)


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


@jit
def advance(nbr, degree, dim, x, v, slip, sc, cnt, a, f, rows, ends, tc, times, kinds,
            delta, energy, slipping, flags, log_t, log_kind, log_block):  # fmt: skip
    """Process every event up to each of ``times`` (increasing) in turn, and at
    each, where ``energy`` has room, sample ``k``: the total energy into
    ``energy[k]`` (:func:`energy_of`), the slipping count into ``slipping[k]``, the
    flags into ``flags[k]`` (where it has rows).  ``x, v, slip`` hold the state at the clock
    ``sc[0]``: at ``times[-1]`` on return.

    A step ends at the first event, at the next sample's time, or where the series
    of its order stops being exact to rounding (:func:`step_for`), whichever comes
    first; the series is then expanded afresh about the state there."""
    hit = np.empty(3)
    work = np.empty(MAX_ORDER + 1)
    safe = np.empty(x.shape[0])
    sampled = energy.shape[0] > 0
    k = 0
    while k < times.size:
        t0 = sc[_T0]
        target = times[k]
        if target <= t0:  # the clock is there: the state is the sample
            if sampled:
                energy[k], slipping[k] = _sample(nbr, x, v, slip, flags, k)
            k += 1
            continue
        h_goal = min(MAX_STEP, max(2.0 * sc[_GAP], 1e-3))
        order = order_for(h_goal, dim)
        n_rows, n_slip, below, top = _expand(nbr, degree, x, v, slip, order, a, f, rows)
        cnt[_C_EXPAND] += 1
        if n_slip == 0:  # nothing moves: nothing happens until any time
            sc[_T0] = target
            continue
        x_scale = 1.0
        v_scale = 1.0
        for r in range(n_slip):
            i = rows[r]
            x_scale = max(x_scale, abs(x[i]))
            v_scale = max(v_scale, abs(v[i]))
        h = step_for(order, below, top, x_scale, v_scale, h_goal, dim)
        span = min(h, target - t0)
        found = _search(
            a, f, rows, n_rows, n_slip, order, span, delta, kinds, ends, safe, v_scale,
            work, tc, hit,
        )  # fmt: skip
        s_end = hit[0] if found else span
        _move_to(a, rows, n_slip, s_end, order, x, v)
        sc[_T0] = t0 + s_end
        if found:
            block = int(hit[2])
            v[block] = 0.0
            if hit[1] == EV_STICK:
                slip[block] = False
                cnt[_C_STICK] += 1
            else:
                slip[block] = True
                cnt[_C_SLIP] += 1
            c = cnt[_C_LOG]
            if c < log_t.size:
                log_t[c] = sc[_T0]
                log_kind[c] = int(hit[1])
                log_block[c] = block
            cnt[_C_LOG] = c + 1
            sc[_GAP] = 0.7 * sc[_GAP] + 0.3 * s_end
        else:
            sc[_GAP] = max(sc[_GAP], 1.5 * s_end)
            if span >= target - t0:
                sc[_T0] = target  # exactly the target, not the sum's rounding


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
        self.degree = spring_degree(self.nbr)
        self.dim = int(dim)
        self.x = np.asarray(x, dtype=np.float64).reshape(-1).copy()
        slip = np.asarray(slipping, dtype=bool).reshape(-1).copy()
        slip |= over_threshold(self.nbr, self.degree, self.x, slip)  # eq. 9 at the start
        self.slip = slip
        self.v = np.where(slip, np.asarray(v, dtype=np.float64).reshape(-1), 0.0)
        self.sc = np.array([float(t0), MAX_STEP])
        self.cnt = np.zeros(4, dtype=np.int64)
        self.a = np.zeros((n, MAX_ORDER + 1))
        self.f = np.zeros((n, MAX_ORDER + 1))
        self.rows = np.zeros(n, dtype=np.int64)
        self.ends = np.zeros((n, 6))
        self.tc = np.zeros(TAYLOR_TERMS)
        self.delta = float(delta)
        self.kinds = int(kinds)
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
        k = int(self.cnt[_C_LOG])
        if k > self.log_t.size:
            raise RuntimeError("event log full")
        names = {EV_STICK: "stick", EV_SLIP: "slip"}
        return [
            (float(t), names[int(kind)], int(b))
            for t, kind, b in zip(self.log_t[:k], self.log_kind[:k], self.log_block[:k])
        ]

    def _run(self, times, energy, slipping, flags) -> None:
        advance(self.nbr, self.degree, self.dim, self.x, self.v, self.slip, self.sc,
                self.cnt, self.a, self.f, self.rows, self.ends, self.tc, times,
                self.kinds, self.delta, energy, slipping, flags, self.log_t,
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
    "MAX_ORDER",
    "SeriesLattice",
    "advance",
    "energy_of",
    "order_for",
    "step_for",
]
