"""The compiled 1D event loop's state: every array it keeps, by name.

The loop's functions (:mod:`taichi_slider.solvers.exact.loop`) take one
:class:`LoopState`; numba types a named tuple as a tuple of its fields, so ``st.h_t``
costs what ``st[20]`` did and names the slot.  Two of the arrays are small records
of scalars, indexed by the constants below (:data:`INT_HEAP_SIZE` ...,
:data:`PARAM_DELTA` ...).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Slots of :attr:`LoopState.ints`: heap entries in use, the next heap sequence
#: number, the top of the free-slot stack, events logged, periodic lattice (1/0),
#: events logged at all (1/0).
INT_HEAP_SIZE, INT_SEQ, INT_FREE_TOP, INT_LOG_COUNT, INT_PERIODIC, INT_LOG_ON = range(6)

#: Slots of :attr:`LoopState.params`: search grid spacing, largest search window,
#: certificate margin, scale of the safe lengths (the search's ``skip``), search
#: window of a new cluster.
PARAM_DELTA, PARAM_MAX_WINDOW, PARAM_MARGIN, PARAM_SKIP, PARAM_FIRST_WINDOW = range(5)

#: Pending-event kinds of the heap (:attr:`LoopState.h_kind`).
EV_SEARCH, EV_STICK, EV_SLIP = 0, 1, 2

#: Where a cluster's pending event came from: the end of a search window, a stick of
#: one of its blocks, a slip of a boundary block; or nothing pending (all certified).
P_WINDOW, P_STICK_ROW, P_BOUNDARY, P_IDLE = range(4)

#: Counter slots of :attr:`LoopState.counts`: stick, slip, searches, idle, work
#: ((samples taken + row samples) x modes: the searches' cost in multiply-adds, up
#: to a constant).
C_STICK, C_SLIP, C_SEARCH, C_IDLE, C_WORK = range(5)


class LoopState(NamedTuple):
    """The arrays of one realization on the compiled loop.

    Per block (shape (N,)) unless said: a cluster is a run of blocks
    ``start, start + 1, ...`` (modulo N on a ring), and what it owns is stored at
    the blocks of its run, its modes in mode order.  Per cluster slot: shape
    (N + 1,).  Heap entries: shape (H,).  Event log: shape (L,), L = 0 when off.
    """

    #: (N, 2) int64: left and right neighbour (``WALL``/``NONE`` markers beyond an edge).
    nbr: np.ndarray
    #: int64: springs of the block that have length (walls and other blocks).
    degree: np.ndarray
    #: bool: the block slips.
    slipping: np.ndarray
    #: The stuck block's position (0 while it slips).
    x_stuck: np.ndarray
    #: int64: slot of the block's cluster (-1: stuck).
    owner: np.ndarray
    #: int64: the block's position in its cluster's run (-1: stuck).
    local: np.ndarray
    #: The block's equilibrium in its cluster.
    x_eq: np.ndarray
    #: bool: the block cannot stick while its cluster lives (certificate).
    calm: np.ndarray
    #: Bound on ``|X - X_eq|`` of the block (inf with a zero mode).
    amp: np.ndarray
    #: Frequency of the cluster's mode stored at this block.
    om: np.ndarray
    #: Modal displacement ``q0`` of that mode.
    q0: np.ndarray
    #: ``b0 = p0 / omega`` of that mode (``p0`` for a zero mode).
    b0: np.ndarray
    #: Per slot, int64: first block of the cluster's run.
    s_start: np.ndarray
    #: Per slot, int64: blocks in the run.
    s_n: np.ndarray
    #: Per slot, int64: kind of ends (the mode table's ``HELD_HELD`` ... ``RING``).
    s_kind: np.ndarray
    #: Per slot: the time the cluster's trajectory starts from.
    s_t0: np.ndarray
    #: Per slot, int64: version (heap entries of older versions are superseded).
    s_ver: np.ndarray
    #: Per slot: the cluster's search window.
    s_win: np.ndarray
    #: Per slot, bool: the slot holds a cluster.
    s_alive: np.ndarray
    #: Per slot, int64: stack of free slots (top at ``ints[INT_FREE_TOP] - 1``).
    free: np.ndarray
    #: Heap: event time.
    h_t: np.ndarray
    #: Heap, int64: sequence number (ties in time: first pushed first).
    h_seq: np.ndarray
    #: Heap, int64: the cluster's slot.
    h_slot: np.ndarray
    #: Heap, int64: the cluster's version when pushed.
    h_ver: np.ndarray
    #: Heap, int64: ``EV_SEARCH``, ``EV_STICK`` or ``EV_SLIP``.
    h_kind: np.ndarray
    #: Heap, int64: the block of a stick or slip (-1 for a search).
    h_block: np.ndarray
    #: (6,) int64: the ``INT_*`` slots.
    ints: np.ndarray
    #: (5,) int64: the ``C_*`` counters.
    counts: np.ndarray
    #: Log: event time.
    log_t: np.ndarray
    #: Log, int64: ``EV_STICK`` or ``EV_SLIP``.
    log_kind: np.ndarray
    #: Log, int64: the event's block.
    log_block: np.ndarray
    #: (5,): the ``PARAM_*`` slots.
    params: np.ndarray
    #: Per slot: time of the cluster's pending event (inf: none).
    s_pt: np.ndarray
    #: Per slot, int64: where the pending event came from (``P_*``).
    s_psrc: np.ndarray
    #: Per slot, int64: the pending event's heap kind.
    s_pkind: np.ndarray
    #: Per slot, int64: the pending event's block.
    s_pblock: np.ndarray
    #: Per slot, bool: the cluster has had no search yet (its first is a full one).
    s_fresh: np.ndarray


def event_log(times, kinds, blocks, count, lost):
    """An event log as ``(T, kind, block)`` tuples, ``kind`` "stick" or "slip": the
    first ``count`` entries of the log's arrays.  ``lost``: the log ran out of room
    and dropped events (a RuntimeError; each lattice knows when its own did)."""
    if lost:
        raise RuntimeError("event log full")
    names = {EV_STICK: "stick", EV_SLIP: "slip"}
    return [
        (float(t), names[int(kind)], int(b))
        for t, kind, b in zip(times[:count], kinds[:count], blocks[:count])
    ]


def new_state(nbr, degree, slipping, x, periodic, log_events, log_capacity, params):
    """A :class:`LoopState` with no cluster yet.

    Parameters
    ----------
    nbr : ndarray, shape (N, 2)
        Neighbour table of a 1D lattice.
    degree : ndarray, shape (N,)
        Springs with length of every block.
    slipping : ndarray of bool, shape (N,)
        Slipping flags (copied).
    x : ndarray, shape (N,)
        Positions (the stuck blocks' are kept).
    periodic, log_events : bool
    log_capacity : int
        Events the log holds (when on).
    params : sequence of 5 floats
        The ``PARAM_*`` slots in order.
    """
    n = nbr.shape[0]
    cap = n + 1
    heap = 8 * n + 1024
    logs = log_capacity if log_events else 0

    def per_block(dtype=np.float64):
        return np.zeros(n, dtype=dtype)

    def per_slot(dtype=np.float64):
        return np.zeros(cap, dtype=dtype)

    def per_entry(size, dtype=np.float64):
        return np.zeros(size, dtype=dtype)

    return LoopState(
        nbr=np.ascontiguousarray(nbr, dtype=np.int64),
        degree=degree,
        slipping=slipping,
        x_stuck=np.where(slipping, 0.0, x),
        owner=np.full(n, -1, dtype=np.int64),
        local=np.full(n, -1, dtype=np.int64),
        x_eq=per_block(),
        calm=per_block(bool),
        amp=per_block(),
        om=per_block(),
        q0=per_block(),
        b0=per_block(),
        s_start=per_slot(np.int64),
        s_n=per_slot(np.int64),
        s_kind=per_slot(np.int64),
        s_t0=per_slot(),
        s_ver=per_slot(np.int64),
        s_win=per_slot(),
        s_alive=per_slot(bool),
        free=np.arange(cap, dtype=np.int64)[::-1].copy(),
        h_t=per_entry(heap),
        h_seq=per_entry(heap, np.int64),
        h_slot=per_entry(heap, np.int64),
        h_ver=per_entry(heap, np.int64),
        h_kind=per_entry(heap, np.int64),
        h_block=per_entry(heap, np.int64),
        ints=np.array([0, 0, cap, 0, int(periodic), int(log_events)], dtype=np.int64),
        counts=np.zeros(5, dtype=np.int64),
        log_t=per_entry(logs),
        log_kind=per_entry(logs, np.int64),
        log_block=per_entry(logs, np.int64),
        params=np.array([float(p) for p in params]),
        s_pt=np.full(cap, np.inf),
        s_psrc=np.full(cap, P_IDLE, dtype=np.int64),
        s_pkind=per_slot(np.int64),
        s_pblock=per_slot(np.int64),
        s_fresh=per_slot(bool),
    )
