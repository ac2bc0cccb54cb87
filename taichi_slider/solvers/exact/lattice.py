"""The Python side of the compiled 1D event loop (:mod:`taichi_slider.solvers.exact.loop`):
:class:`LoopLattice`, one realization with the lattice interface of the numpy tiers.

Only 1D lattices of 3 or more blocks come here; 2D and tiny lattices keep
:class:`taichi_slider.solvers.exact.engine._FastLattice`.
"""

from __future__ import annotations

import numpy as np

from .events import FIRST_WINDOW, search_spacing
from .jit import AVAILABLE
from .loop import advance_sampled, advance_to, energy_now, start, state_at
from .modes import (
    KINDS,
    Q_CACHE_MAX,
    neighbour_table,
    new_tables,
    over_threshold,
    spring_degree,
)
from .state import (
    C_IDLE,
    C_SEARCH,
    C_SLIP,
    C_STICK,
    C_WORK,
    INT_LOG_COUNT,
    event_log,
    new_state,
)


class LoopLattice:
    """One realization on the compiled loop, with the lattice interface that
    :class:`taichi_slider.solvers.exact.plain.ExactEngine` uses (``advance_to``, ``state``,
    ``slipping``, ``counts``, ``log``).

    Parameters
    ----------
    x, v, slipping : ndarray, shape (N,)
        State (slipping blocks' velocities; stuck blocks at rest).
    nbr : ndarray, shape (N, 2)
        :func:`taichi_slider.solvers.exact.modes.neighbour_table` of a 1D lattice, N >= 3.
    periodic : bool
    t0 : float
        The clock.
    delta, max_window, margin : float
        Search grid spacing, largest search window, certificate margin.
    skip : float
        Scale of the searches' safe lengths
        (:func:`taichi_slider.solvers.exact.search.search`:
        1 as proven, 0 dense).
    first_window : float
        Search window of a new cluster (doubling up to ``max_window`` while nothing
        happens).
    log_events : bool
        Keep ``(T, kind, block)`` of every event (:attr:`log`).
    """

    def __init__(
        self,
        x,
        v,
        slipping,
        nbr,
        periodic,
        t0,
        delta,
        max_window,
        margin,
        skip=1.0,
        first_window=FIRST_WINDOW,
        log_events=False,
        kinds=15,
        log_capacity=1 << 20,
    ):
        self.t = float(t0)
        self._kinds = int(kinds)
        degree = spring_degree(nbr)
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        slip = np.asarray(slipping, dtype=bool).reshape(-1).copy()
        slip |= over_threshold(nbr, degree, x, slip)  # eq. 9 at the start
        v = np.where(slip, np.asarray(v, dtype=np.float64).reshape(-1), 0.0)
        self.st = new_state(
            nbr,
            degree,
            slip,
            x,
            periodic,
            log_events,
            log_capacity,
            (delta, max_window, margin, skip, first_window),
        )
        tab = KINDS * (Q_CACHE_MAX + 1)
        self.qtab, self.wtab = new_tables(tab)
        self._log_events = log_events
        self._advance = None  # advance_to's compiled entry, after the first call
        self._sampled = None  # advance_sampled's
        self._energy = None  # energy_now's
        start(self.st, self.qtab, self.wtab, x, v, self.t, self._kinds)

    @property
    def slipping(self) -> np.ndarray:
        """Slipping flags, shape (N,) (a view: do not modify)."""
        return self.st.slipping

    @property
    def counts(self) -> dict[str, int]:
        c = self.st.counts
        return {
            "stick": int(c[C_STICK]),
            "slip": int(c[C_SLIP]),
            "searches": int(c[C_SEARCH]),
            "idle": int(c[C_IDLE]),
            "work": int(c[C_WORK]),
        }

    @property
    def log(self):
        if not self._log_events:
            return None
        st = self.st
        k = int(st.ints[INT_LOG_COUNT])  # stops at the log's room: full may have lost
        return event_log(st.log_t, st.log_kind, st.log_block, k, k >= st.log_t.size)

    def advance_to(self, t_target: float) -> None:
        """Process every event up to ``t_target``; the state is then exact at it."""
        args = (self.st, self.qtab, self.wtab, float(t_target), self._kinds)
        if self._advance is None:
            advance_to(*args)  # compiled, or loaded from numba's cache
            self._advance = compiled_entry(advance_to, args)
        else:
            self._advance(*args)
        self.t = float(t_target)

    def advance_sampled(self, times, energy, slipping, flags) -> None:
        """:meth:`advance_to` each of ``times`` (float64, increasing) in turn, and
        at each, sample ``k``, write the energy (:meth:`energy`) into ``energy[k]``
        (float64, shape (S,)), the slipping blocks' count into ``slipping[k]``
        (int64, (S,)) and, if ``flags`` (bool, (S, N) or (0, N)) has rows, the
        slipping flags into ``flags[k]``: in one compiled call, without the GIL."""
        args = (self.st, self.qtab, self.wtab, times, self._kinds, energy, slipping, flags)
        if self._sampled is None:
            advance_sampled(*args)
            self._sampled = compiled_entry(advance_sampled, args)
        else:
            self._sampled(*args)
        if len(times):
            self.t = float(times[-1])

    def energy(self) -> float:
        """The total energy now, from the clusters' modal invariants
        (:func:`taichi_slider.solvers.exact.loop._energy_now`): constant between
        events, equal to the energy of :meth:`state` to rounding, and what
        :meth:`advance_sampled` records, to the bit."""
        if self._energy is None:
            value = energy_now(self.st)  # compiled, or loaded from numba's cache
            self._energy = compiled_entry(energy_now, (self.st,))
        else:
            value = self._energy(self.st)
        return float(value[0])

    def state(self, t: float | None = None):
        """``(x, v, slipping)`` as flat arrays at ``t`` (default: now)."""
        t = self.t if t is None else float(t)
        x, v = state_at(self.st, self.qtab, self.wtab, t)
        return x, v, self.st.slipping.copy()


def compiled_entry(dispatcher, args):
    """The compiled function that ``dispatcher`` runs for ``args``, to be called
    with arguments of the same types: a call through numba's dispatcher types every
    argument first, and the state's named tuple of 37 arrays costs about 5 us to
    type against under 2 us for the call itself (docs/BENCHMARKS.md), on every call
    a run makes per recorded time unit.  The dispatcher itself where numba keeps
    no such entry."""
    try:
        key = tuple(dispatcher.typeof_pyval(a) for a in args)
        return dispatcher.overloads[key].entry_point
    except (AttributeError, KeyError):  # pragma: no cover - another numba
        return dispatcher


def warm_up() -> None:
    """Compile the loop (or load it from numba's cache) on a 3-block lattice."""
    if not AVAILABLE:
        return
    nbr = neighbour_table(1, 3, "fixed")
    lattice = LoopLattice(
        np.array([0.9, 0.0, 0.0]),
        np.array([0.0, 0.0, 0.0]),
        np.array([True, False, False]),
        nbr,
        False,
        0.0,
        search_spacing(1),
        16.0,
        1e-9,
    )
    lattice.advance_to(4.0)
    lattice.state()
    lattice.energy()
    lattice.advance_sampled(
        np.array([5.0]),
        np.empty(1),
        np.empty(1, dtype=np.int64),
        np.empty((1, 3), dtype=bool),
    )
