"""The whole 1D event loop of the fast exact solver, compiled (numba; optional).

The same solver as :class:`taichi_slider.solvers.exact.engine._FastLattice` (and so the
same events as the reference, :mod:`taichi_slider.solvers.exact.plain`), with no
Python in the loop: the heap of pending events (:mod:`~taichi_slider.solvers.exact.heap`),
the clusters, their closed-form modes (:mod:`~taichi_slider.solvers.exact.modes`),
the certificates, the searches (:func:`taichi_slider.solvers.exact.search.search`) and
the stick (eq. 8) and slip (eq. 9) events are all compiled code on the flat arrays
of a :class:`~taichi_slider.solvers.exact.state.LoopState`.  The Python side is
:class:`taichi_slider.solvers.exact.lattice.LoopLattice`.

Layout.  A 1D cluster is a run of blocks along the chain, ``start, start + 1, ...``
(modulo N on a periodic lattice).  Everything a cluster owns is stored *per block of
the run*: its equilibrium ``X_eq``, the no-stick certificate and the amplitude bound
of every block at the block, and its ``n`` modes (``omega``, ``q0``, ``b0 = p0 /
omega``) at the run's blocks in mode order, so that no storage is allocated per
cluster.  The mode matrix ``Q`` depends only on ``n`` and the kind of ends, and is
cached per ``(n, kind)`` up to :data:`~taichi_slider.solvers.exact.modes.Q_CACHE_MAX`
blocks.
"""

from __future__ import annotations

import math

import numpy as np

from .events import ROOT_TOL, SLIP_MARGIN, next_window
from .heap import heap_pop, heap_push
from .jit import jit, jit_bare, jit_inline
from .modes import (
    FREE_FREE,
    FREE_HELD,
    HELD_FREE,
    HELD_HELD,
    KINDS,
    NONE,
    Q_CACHE_MAX,
    RING,
    WALL,
    cached_modes,
)
from .search import DENSE_FIRST, search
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

#: The search-window rule of the numpy tiers, compiled from its one definition.
_next_window = jit_inline(next_window)


@jit_bare
def _chain_block(st, slot, k):
    n_blocks = st.nbr.shape[0]
    return (st.s_start[slot] + k) % n_blocks


@jit
def _cluster_at(st, qtab, wtab, slot, t):
    """``(x, v)`` of the cluster's blocks (chain order) at ``t``."""
    n = st.s_n[slot]
    q, _ = cached_modes(qtab, wtab, n, st.s_kind[slot])
    x = np.empty(n)
    v = np.empty(n)
    _cluster_into(st, q, slot, t, x, v, np.empty(n), np.empty(n), False)
    return x, v


@jit_bare
def _cluster_into(st, q, slot, t, x, v, d, dv, at_blocks):
    """:func:`_cluster_at` into the caller's arrays, with the cluster's modes ``q``:
    ``x[k]``, ``v[k]`` for the ``k``-th block of the run, or with ``at_blocks`` at
    the block's own index (a whole lattice's arrays); ``d``, ``dv``: work arrays of
    at least ``n``.  Bare (:func:`~taichi_slider.solvers.exact.jit.jit_bare`): a
    sample of a steady state calls it for some 200 clusters."""
    om, q0, b0, x_eq = st.om, st.q0, st.b0, st.x_eq
    n = st.s_n[slot]
    tau = t - st.s_t0[slot]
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
    for k in range(n):
        xs = 0.0
        vs = 0.0
        for m in range(n):
            xs += q[k, m] * d[m]
            vs += q[k, m] * dv[m]
        i = _chain_block(st, slot, k)
        out = i if at_blocks else k
        x[out] = x_eq[i] + xs
        v[out] = vs


@jit_bare
def _ends(st, start, n):
    """Outer neighbours of a run (``NONE``/wall markers as in the table), or -3 for a
    whole ring."""
    nbr = st.nbr
    n_blocks = nbr.shape[0]
    if n == n_blocks and st.ints[INT_PERIODIC] == 1:
        return -3, -3
    end = (start + n - 1) % n_blocks
    return nbr[start, 0], nbr[end, 1]


@jit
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
    q, omega = cached_modes(qtab, wtab, n, kind)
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


@jit_bare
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


@jit_bare
def _boundary(st, slot):
    """The cluster's stuck outer neighbours (up to 2; ``-1`` for none)."""
    lo, hi = _ends(st, st.s_start[slot], st.s_n[slot])
    b0 = lo if lo >= 0 else -1
    b1 = hi if hi >= 0 and hi != lo else -1
    return b0, b1


@jit_bare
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


@jit_bare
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


@jit_bare
def _cluster_group(st, slot, bl, nbl, group, offset):
    """The clusters whose modes a search of ``slot`` takes, into ``group``: its
    own, then those across its open boundaries ``bl[:nbl]``; their modes at
    ``offset[u] .. offset[u + 1] - 1``.  Returns their number."""
    nbr, slipping, owner = st.nbr, st.slipping, st.owner
    group[0] = slot
    n_group = 1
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
    offset[0] = 0
    for u in range(n_group):
        offset[u + 1] = offset[u] + st.s_n[group[u]]
    return n_group


@jit_bare
def _group_modes(st, group, n_group, offset, w, q0, b0, t0):
    """The group's modes in one list: ``w, q0, b0, t0``, shape (modes,) each."""
    n_blocks = st.nbr.shape[0]
    for u in range(n_group):
        g = group[u]
        for m in range(st.s_n[g]):
            i = (st.s_start[g] + m) % n_blocks
            w[offset[u] + m] = st.om[i]
            q0[offset[u] + m] = st.q0[i]
            b0[offset[u] + m] = st.b0[i]
            t0[offset[u] + m] = st.s_t0[g]


@jit_bare
def _schedule(
    st, slot, ver, found, out, t_from, m_int, n_rows, blocks, partial, src, horizon
):
    """Push what the search of ``slot`` found (``out``, :func:`search`), or the end
    of its window; returns whether a partial search must be made a full one
    (:func:`_repush`)."""
    delta = st.params[PARAM_DELTA]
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
        st.s_win[slot] = _next_window(t_event, t_from, max_window)
        row = int(out[2])
        kind = EV_STICK if out[1] == 1.0 else EV_SLIP
        where = P_STICK_ROW if row < n_rows else P_BOUNDARY
        _pend(st, slot, ver, t_event, kind, blocks[row], where)
    else:
        st.s_win[slot] = min(2 * st.s_win[slot], max_window)
        _pend(st, slot, ver, t_from + m_int * delta, EV_SEARCH, -1, P_WINDOW)
    return False


@jit
def _search(st, qtab, wtab, slot, t_from, kinds, out, partial, expiry=False):
    """Search the cluster in ``slot`` for its next event from ``t_from`` and push it.

    ``partial``: the cluster itself is unchanged and only the forces on its
    boundary may have changed (a neighbour's event): its blocks' sticks are known
    up to its pending event (``s_pt``, eq. 8 depends on the cluster alone), so only
    the boundary rows are sampled, up to that horizon.  ``expiry``: the cluster's
    window ran out with nothing changed (no dense start, :func:`search`).  Returns
    whether a partial search must be made a full one.  (Its helpers take the state
    uninlined and without reference counting: inlined, each would count every
    array of the state in and out.)"""
    nbr, degree, slipping, x_stuck = st.nbr, st.degree, st.slipping, st.x_stuck
    owner, local, x_eq, calm = st.owner, st.local, st.x_eq, st.calm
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
    # arrays in one allocation, as the per-mode ones: most searches of the
    # transient are short, and an allocation costs about what a sample does).
    small = np.full(13, -1)
    group = small[:5]
    bl = small[5:7]
    nbl = 0
    if open0:
        bl[nbl] = b0
        nbl += 1
    if open1:
        bl[nbl] = b1
        nbl += 1
    n_group = _cluster_group(st, slot, bl, nbl, group, small[7:13])
    offset = small[7 : 8 + n_group]
    modes = offset[n_group]
    per_mode = np.empty((4, modes))
    w, q0, b0v, t0 = per_mode[0], per_mode[1], per_mode[2], per_mode[3]
    _group_modes(st, group, n_group, offset, w, q0, b0v, t0)
    # The rows over the group's modes: the uncertified blocks of the cluster, then
    # the forces on the open boundaries.
    rows = n_rows + n_b
    p = np.zeros((rows, modes))
    c = np.zeros(rows)
    blocks = np.empty(rows, dtype=np.int64)
    q, _w = cached_modes(qtab, wtab, n, st.s_kind[slot])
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
                qg, _wg = cached_modes(qtab, wtab, st.s_n[g], st.s_kind[g])
                for m in range(st.s_n[g]):
                    p[r, offset[u] + m] += qg[local[j], m]
                const += x_eq[j]
            else:
                const += x_stuck[j]
        c[r] = const
        blocks[r] = b
        r += 1
    found = search(
        t_from, m_int, delta, n_rows, n, p, c, w, q0, b0v, t0, ROOT_TOL, SLIP_MARGIN,
        kinds, st.params[PARAM_SKIP], 0 if expiry else DENSE_FIRST, out,
    )  # fmt: skip
    counts[C_WORK] += int(out[3] + out[4]) * modes
    return _schedule(
        st, slot, ver, found, out, t_from, m_int, n_rows, blocks, partial, src, horizon
    )


@jit_bare
def _pend(st, slot, ver, t, kind, block, where):
    """Push the cluster's next event and remember it (``where`` it came from)."""
    st.s_pt[slot] = t
    st.s_psrc[slot] = where
    st.s_pkind[slot] = kind
    st.s_pblock[slot] = block
    heap_push(st, t, slot, ver, kind, block)


@jit_bare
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
    heap_push(st, t, slot, ver, st.s_pkind[slot], st.s_pblock[slot])
    return False


@jit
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


@jit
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


@jit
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


@jit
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


@jit
def advance_to(st, qtab, wtab, t_target, kinds):
    """Process every event up to ``t_target``."""
    out = np.zeros(5)
    ints, counts = st.ints, st.counts
    h_t = st.h_t
    s_ver, s_alive = st.s_ver, st.s_alive
    while ints[INT_HEAP_SIZE] > 0 and h_t[0] <= t_target:
        i = heap_pop(st)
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


@jit
def state_at(st, qtab, wtab, t):
    """``(x, v)`` of every block at ``t``."""
    n_blocks = st.nbr.shape[0]
    x = np.empty(n_blocks)
    v = np.empty(n_blocks)
    state_into(st, qtab, wtab, t, x, v)
    return x, v


@jit
def state_into(st, qtab, wtab, t, x, v):
    """:func:`state_at` into the caller's arrays ``x``, ``v`` (shape (N,))."""
    x[:] = st.x_stuck
    v[:] = 0.0
    d = np.empty(x.size)
    dv = np.empty(x.size)
    for slot in range(st.s_alive.size):
        if not st.s_alive[slot]:
            continue
        n, kind = st.s_n[slot], st.s_kind[slot]
        if n <= Q_CACHE_MAX:  # cached when the cluster was made: one look-up
            q = qtab[n * KINDS + kind]
        else:
            q, _ = cached_modes(qtab, wtab, n, kind)
        _cluster_into(st, q, slot, t, x, v, d, dv, True)


@jit_bare
def _energy_now(st):
    """``(energy, slipping)``: the lattice's total energy and its count of slipping
    blocks, from the clusters' modal invariants, with no state.

    The energy is ``V^2/2`` of every block plus ``dX^2/2`` of every spring (a wall
    spring's ``X^2/2``; none beyond a free edge), as
    :func:`taichi_slider.model.lattice.block_energy` sums it.  A spring touches at
    most one cluster (clusters are maximal runs), and a cluster's share -- its
    blocks' ``V^2/2``, its springs and the springs to its held ends -- is, with
    ``X = X_eq + Q d`` and ``K X_eq = b`` (eq. 7), the springs at ``X_eq`` plus
    ``sum_l (p_l^2 + omega_l^2 q_l^2) / 2`` over its modes (``Q`` orthogonal): for a
    mode ``q = q0 cos + b0 sin``, ``omega^2 (q0^2 + b0^2) / 2``, and ``b0^2 / 2`` for
    a zero mode (``b0 = p0``).  Constant between events, so the sum below is the
    springs with every slipping block at its ``X_eq`` and every stuck one at
    ``x_stuck``, plus each slipping block's mode (the ``l``-th block of a run holds
    the ``l``-th mode): one pass over the blocks.  It equals the energy of the
    state at any time between the events to rounding (``tests/test_recording.py``
    checks 1e-12 relative)."""
    nbr, slipping, x_stuck, x_eq = st.nbr, st.slipping, st.x_stuck, st.x_eq
    om, q0, b0 = st.om, st.q0, st.b0
    total = 0.0
    count = 0
    for i in range(nbr.shape[0]):
        if slipping[i]:
            count += 1
            w = om[i]
            if w == 0.0:
                total += 0.5 * b0[i] * b0[i]
            else:
                total += 0.5 * (w * w) * (q0[i] * q0[i] + b0[i] * b0[i])
            here = x_eq[i]
        else:
            here = x_stuck[i]
        # Each spring once: to the right neighbour; a wall on either side.
        j = nbr[i, 1]
        if j >= 0:
            d = (x_eq[j] if slipping[j] else x_stuck[j]) - here
            total += 0.5 * d * d
        elif j == WALL:
            total += 0.5 * here * here
        if nbr[i, 0] == WALL:
            total += 0.5 * here * here
    return total, count


@jit
def energy_now(st):
    """:func:`_energy_now`, for the Python side (the same code: the same bits)."""
    return _energy_now(st)


@jit
def advance_sampled(st, qtab, wtab, times, kinds, energy, slipping, flags):
    """:func:`advance_to` each of ``times`` in turn (increasing), and at each,
    sample ``k``: the lattice's energy into ``energy[k]`` (shape (S,),
    :func:`_energy_now`), the count of slipping blocks into ``slipping[k]`` and,
    where ``flags`` has rows, the slipping flags into ``flags[k]``.  A sample with
    no event since the last repeats its numbers (they change only at events)."""
    counts = st.counts
    seen = -1
    e = 0.0
    count = 0
    for k in range(times.size):
        advance_to(st, qtab, wtab, times[k], kinds)
        events = counts[C_STICK] + counts[C_SLIP]
        if events != seen:
            e, count = _energy_now(st)
            seen = events
        energy[k] = e
        slipping[k] = count
        if flags.shape[0] > 0:
            flags[k, :] = st.slipping
