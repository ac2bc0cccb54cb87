"""The compiled loop's event heap: pending events ordered by time, then by push order
(as ``heapq`` on ``(t, seq, ...)`` tuples in the numpy tiers), in the heap arrays of a
:class:`taichi_slider.solvers.exact.state.LoopState`.  An entry is superseded when its
cluster's version moved on; a full heap is compacted by dropping those.
"""

from __future__ import annotations

from .jit import jit_bare
from .state import INT_HEAP_SIZE, INT_SEQ


@jit_bare
def heap_push(st, t, slot, ver, kind, block):
    """Push the event ``(t, kind, block)`` of the cluster in ``slot`` at version
    ``ver``."""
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


@jit_bare
def _less(st, a, b):
    h_t, h_seq = st.h_t, st.h_seq
    return h_t[a] < h_t[b] or (h_t[a] == h_t[b] and h_seq[a] < h_seq[b])


@jit_bare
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


@jit_bare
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


@jit_bare
def heap_pop(st):
    """Pop the earliest entry; returns its index in the heap arrays (valid until
    the next push)."""
    ints = st.ints
    size = ints[INT_HEAP_SIZE] - 1
    ints[INT_HEAP_SIZE] = size
    if size > 0:
        _swap(st, 0, size)
        _sift_down(st, 0)
    return size  # index of the popped entry
