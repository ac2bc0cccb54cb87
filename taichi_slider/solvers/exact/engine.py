"""The event-driven exact solver, made cheaper per event (integrator "exact", fast):
the Solver-contract classes.

The physics, the event rules and the root finding are those of
:mod:`taichi_slider.solvers.exact.plain` (the reference, kept as the oracle of the
agreement tests).  Four things make it cheaper, none of them changes an event:
closed-form 1D modes (:mod:`~taichi_slider.solvers.exact.modes`) and cached 2D ones,
updated rather than recomputed where one block joins or leaves a large cluster
(:mod:`~taichi_slider.solvers.exact.secular`);
certificates (events that cannot happen are not searched for); sampling only what
is needed; and the compiled searches with safe stepping
(:mod:`~taichi_slider.solvers.exact.search`), in 1D the whole compiled event loop
(:mod:`~taichi_slider.solvers.exact.loop`).  Derivations: docs/MODEL.md, "The exact
solver: derivations".

Event logs (``(T, kind, block)`` in processing order) are kept on request
(``FastExactEngine(..., log_events=True)``; ``engine.event_log(r)``) for the
agreement tests against the reference.  Computation is float64, in numpy (and numba).
"""

from __future__ import annotations

import math
import os
import time
import weakref
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import cast

import numpy as np

from ...model.initial import State
from ...model.scene import Scene
from ..protocol import Samples, require_finite, sample_steps
from . import lattice as loop_lattice
from . import search as compiled_search
from . import secular
from .events import (
    MAX_WINDOW,
    ROOT_TOL,
    SLIP_MARGIN,
    earliest_event,
    next_window,
    search_spacing,
    slip_candidates,
    stick_candidates,
)
from .jit import AVAILABLE
from .lattice import LoopLattice
from .modes import NONE, ZERO_MODE, chain_modes, eigen_modes, equilibrium, stiffness
from .plain import ExactEngine, _Cluster, _ExactLattice
from .series import SeriesLattice
from .series import warm_up as warm_up_series

#: The compiled lattices: each runs its realization through every event (and every
#: sample) to a time in one compiled call, without the GIL.
COMPILED_LATTICES = (LoopLattice, SeriesLattice)

#: A certificate (no slip of a boundary, no stick of a block, for the cluster's
#: life) needs its bound to clear the threshold 1 by this much (relative); the
#: bounds' own rounding is ~1e-15.
CERTIFY_MARGIN = 1e-9

#: The compiled search streams (it stops at the first event), so a long window costs
#: only when the cluster is touched before its end: windows double up to this
#: (nondimensional time; the numpy search keeps the reference's MAX_WINDOW).
COMPILED_MAX_WINDOW = 1024.0

#: Candidate kinds the compiled search looks for, a bit mask over (STICK,
#: STICK_TOUCH, SLIP, SLIP_TOUCH): all of them.  (The tests drop the touch kinds to
#: show that the bracketing tests catch a solver without them.)
CANDIDATE_KINDS = 0b1111

#: The compiled searches' safe lengths are taken times this (1: as proven; 0: every
#: sample, the dense search; the tests take it above 1 to show that skipping past
#: an event is caught).
SKIP_SCALE = 1.0

#: 2D mode cache: at most this many cluster patterns are kept (oldest dropped first),
#: and at most this many bytes of keys and modes (a cluster of n blocks costs 16 n^2:
#: without the second bound a 2D 64 x 64 steady state filled 16 GB in minutes).
MODE_CACHE_SIZE = 4096
MODE_CACHE_BYTES = 256 << 20

#: A 2D cluster of at least this many blocks that one block joined or left takes its
#: modes by updating the old cluster's (:mod:`~taichi_slider.solvers.exact.secular`)
#: where the update's measured error is below ``secular.RESIDUAL_TOL``; smaller ones,
#: and those whose update fails its bound, a fresh ``eigh``.
UPDATE_FROM = 32

#: An advance runs its realizations in threads (compiled lattices, several
#: realizations: one group of them a core, each group in turn) when the last one took
#: at least this many core seconds, all realizations together: below, handing them to
#: threads costs more than it saves (docs/BENCHMARKS.md).
THREADS_FROM = 4e-4


#: :meth:`FastExactEngine.advance_sampled` keeps at most about this many bytes of
#: samples (each realization's energy and count, and the flags if asked for) at a
#: time: a longer list of samples goes in parts.
SAMPLE_BYTES = 64 << 20


class _FastCluster(_Cluster):
    """A :class:`~taichi_slider.solvers.exact.plain._Cluster` with its certificates.

    Extra attributes: ``calm`` (bool, (n,)): the block cannot stick while the cluster
    lives; ``amp`` (float, (n,)): ``sum_l |Q_jl| R_l``, a bound on ``|X_j - X_eq,j|``
    (``inf`` where the cluster has a zero mode: free translation, no bound).
    """

    __slots__ = ("amp", "args", "b0", "calm")


class _FastLattice(_ExactLattice):
    """The event-driven solver for one realization, with the cheaper searches."""

    def __init__(self, x, v, slipping, nbr, dim, t0=0.0, log_events=False, compiled=None):
        self.dim = dim
        self.compiled = AVAILABLE if compiled is None else bool(compiled)
        if self.compiled and not AVAILABLE:
            raise ImportError(
                "compiled=True needs numba (pip install taichi-slider[exact])"
            )
        self._out = np.zeros(5)
        self.mode_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.mode_cache_bytes = 0
        self.log: list[tuple[float, str, int]] | None = [] if log_events else None
        n = nbr.shape[0]
        # Per block, from its cluster: equilibrium and amplitude bound (certificates).
        self.x_eq_of = np.zeros(n)
        self.amp_of = np.zeros(n)
        # The change the next new cluster comes from (2D): ("join", old clusters,
        # block) or ("leave", (old cluster,), block); None at the start.
        self._change: tuple | None = None
        #: 2D modes taken by an update ("updated"), refused by its error bound
        #: ("refused"), or fresh from eigh ("eigh"), kept apart from the event counts.
        self.mode_counts = {"updated": 0, "refused": 0, "eigh": 0}
        super().__init__(x, v, slipping, nbr, dim, t0)
        self.counts.setdefault("idle", 0)  # searches that found nothing to sample

    # ------------------------------------------------------------------ modes
    def _modes_1d(self, idx):
        """``(q, omega, b)`` of a 1D cluster in closed form, or None (ring, tiny
        lattice): rows of ``q`` and ``b`` in the order of ``idx``."""
        if self.n <= 2:
            return None
        left, right = self.nbr[:, 0], self.nbr[:, 1]
        lnb = left[idx]
        open_left = (lnb < 0) | ~self.slipping[np.maximum(lnb, 0)]
        starts = idx[open_left]
        if starts.size == 0:
            return None  # the whole periodic ring slips
        start = int(starts[0])
        n = idx.size
        pos = (idx - start) % self.n  # chain position of each block of idx
        end = int(idx[np.argmax(pos)])
        lo, hi = int(left[start]), int(right[end])
        q, omega = chain_modes(n, lo != NONE, hi != NONE)
        b = np.zeros(n)
        if lo >= 0:
            b[int(np.argmin(pos))] += self.x_stuck[lo]
        if hi >= 0:
            b[int(np.argmax(pos))] += self.x_stuck[hi]
        return q[pos], omega, b

    def _modes_general(self, idx):
        """``(q, omega, b)`` from ``eigh`` of the cluster's ``K`` (eq. 7 / eq. 25), or
        updated from the old cluster's where one block joined or left it
        (:meth:`_updated_modes`), cached by its pattern (2D, rings)."""
        k, b = stiffness(
            self.nbr, self.degree, self.slipping, self.local, self.x_stuck, idx
        )
        key = k.tobytes()
        hit = self.mode_cache.get(key)
        if hit is None:
            # Updated (a block joined or left: secular.py) where it may, else eigh;
            # cached either way (a block that sticks and slips again brings a
            # cluster back to a pattern it had).
            hit = self._updated_modes(idx, k)
            if hit is None:
                self.mode_counts["eigh"] += 1
                q, omega, _ = eigen_modes(k)
                hit = (q, omega)
            q, omega = hit
            size = len(key) + q.nbytes + omega.nbytes
            if size <= MODE_CACHE_BYTES:  # larger ones are not kept at all
                while self.mode_cache and (
                    len(self.mode_cache) >= MODE_CACHE_SIZE
                    or self.mode_cache_bytes + size > MODE_CACHE_BYTES
                ):
                    old_key = next(iter(self.mode_cache))
                    old_q, old_w = self.mode_cache.pop(old_key)
                    self.mode_cache_bytes -= len(old_key) + old_q.nbytes + old_w.nbytes
                self.mode_cache[key] = hit
                self.mode_cache_bytes += size
        return hit[0], hit[1], b

    def _updated_modes(self, idx, k):
        """``(q, omega)`` of the new cluster ``idx`` (stiffness ``k``) updated from the
        old cluster's modes (:mod:`~taichi_slider.solvers.exact.secular`): one block
        joined (merging the clusters around it) or left (the cluster stays whole),
        ``idx`` of :data:`UPDATE_FROM` blocks or more, no zero mode, and the update's
        measured error below ``secular.RESIDUAL_TOL``; else None (a fresh ``eigh``)."""
        change = self._change
        if change is None or idx.size < UPDATE_FROM:
            return None
        kind, olds, block = change
        if any((c.omega == 0).any() for c in olds):
            return None
        try:
            # A NaN or an inf on the way fails the error bound below (eigh then).
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                if kind == "leave":
                    (old,) = olds
                    if idx.size != old.idx.size - 1:
                        return None  # it split: each part fresh
                    j = int(np.searchsorted(old.idx, block))
                    q, lam = secular.leave(old.q, old.omega * old.omega, j)
                    rows = np.delete(old.idx, j)
                else:
                    rows = np.concatenate([c.idx for c in olds] + [np.array([block])])
                    if rows.size != idx.size:
                        return None
                    m = rows.size - 1
                    q_old = np.zeros((m, m))
                    start = 0
                    for c in olds:
                        size = c.idx.size
                        q_old[start : start + size, start : start + size] = c.q
                        start += size
                    lam_old = np.concatenate([c.omega * c.omega for c in olds])
                    where = np.full(self.n, -1)
                    where[rows[:m]] = np.arange(m)
                    a = np.zeros(m)
                    for nb in self.nbr[block]:
                        if nb >= 0 and nb != block and where[nb] >= 0:
                            a[where[nb]] += 1.0
                    q, lam = secular.join(q_old, lam_old, a, float(self.degree[block]))
                    order = np.argsort(rows)
                    q, rows = q[order], rows[order]
        except ArithmeticError:
            self.mode_counts["refused"] += 1
            return None
        if not np.array_equal(rows, idx) or lam[0] < ZERO_MODE * max(1.0, lam[-1]):
            return None
        if not secular.update_error(k, q, lam) < secular.RESIDUAL_TOL:
            self.mode_counts["refused"] += 1
            return None
        self.mode_counts["updated"] += 1
        return q, np.sqrt(lam)

    def _make_cluster(self, idx, x, v, t0):
        n = idx.size
        self.local[idx] = np.arange(n)
        modes = self._modes_1d(idx) if self.dim == 1 else None
        q, omega, b = modes if modes is not None else self._modes_general(idx)
        zero = omega == 0
        x_eq = equilibrium(q, omega * omega, zero, b)
        boundary = self._boundary_of(idx)
        q0, p0 = q.T @ (x - x_eq), q.T @ v
        cluster = _FastCluster(idx, t0, q, omega, q0, p0, x_eq, boundary)
        # b0 = p0 / omega (p0 for a zero mode): d = q0 cos + b0 sin (eqs. 11-12).
        cluster.b0 = np.where(zero, p0, p0 / np.where(zero, 1.0, omega))
        cluster.args = None
        self._certify(cluster)
        cid = self.next_id
        self.next_id += 1
        self.clusters[cid] = cluster
        self.owner[idx] = cid
        self.x_eq_of[idx] = x_eq
        self.amp_of[idx] = cluster.amp
        return cid

    @staticmethod
    def _certify(c):
        """The cluster's no-stick certificates and amplitude bounds (docs/MODEL.md,
        "Certificates")."""
        n = c.idx.size
        if (c.omega == 0).any():
            c.amp = np.full(n, np.inf)
            c.calm = np.zeros(n, dtype=bool)
            return
        w = c.omega
        radius = np.hypot(c.q0, c.p0 / w)  # R_l, (n,)
        amp = np.abs(c.q) * radius  # c_jl, (n blocks, n modes)
        c.amp = amp.sum(axis=1)
        ca = amp * (w * w)
        cv = amp * w
        d = ca.argmax(axis=1)
        rows = np.arange(n)
        lead_v, lead_a = cv[rows, d], ca[rows, d]
        rho_v = cv.sum(axis=1) - lead_v
        rho_a = ca.sum(axis=1) - lead_a
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(lead_v > 0, rho_v / lead_v, np.inf)
            low = lead_a * np.sqrt(np.maximum(1.0 - s * s, 0.0)) - rho_a
        c.calm = (s < 1.0) & (low > 1.0 + CERTIFY_MARGIN)

    def _open_boundaries(self, c):
        """Indices into ``c.boundary`` of the stuck neighbours that may slip while the
        clusters around them live (no certificate)."""
        bnd = c.boundary
        if bnd.size == 0:
            return bnd
        nb = self.nbr[bnd]
        valid = (nb >= 0) & (nb != bnd[:, None])
        safe = np.where(valid, nb, 0)
        slipping = valid & self.slipping[safe]
        held = valid & ~slipping
        const = (
            np.where(slipping, self.x_eq_of[safe], 0.0).sum(axis=1)
            + np.where(held, self.x_stuck[safe], 0.0).sum(axis=1)
            - self.degree[bnd] * self.x_stuck[bnd]
        )
        amp = np.where(slipping, self.amp_of[safe], 0.0).sum(axis=1)
        bound = np.abs(const) + amp
        return np.flatnonzero(~(bound < 1.0 - CERTIFY_MARGIN))

    # ------------------------------------------------------------------ search
    def _search(self, cid, t_from, expiry=False):
        """Find the cluster's next event after ``t_from`` and schedule it (only the
        uncertified blocks and boundaries are sampled).  ``expiry``: the cluster's
        last window ran out with nothing touching it or its neighbours since, so
        the compiled search reuses its arrays."""
        self.counts["searches"] += 1
        c = self.clusters[cid]
        c.version += 1
        delta = self.delta
        if self.compiled:
            if not expiry or c.args is None:
                c.args = self._kernel_args(c, cid)
            if c.args[0] is None:
                self.counts["idle"] = self.counts.get("idle", 0) + 1
                return  # nothing can happen until an event touches the cluster
            m = max(2, int(math.ceil(c.window / delta)))
            self._search_compiled(c, cid, t_from, m, expiry)
            return
        rows = np.flatnonzero(~c.calm)
        bopen = self._open_boundaries(c)
        if rows.size == 0 and bopen.size == 0:
            self.counts["idle"] = self.counts.get("idle", 0) + 1
            return  # nothing can happen until an event touches the cluster
        m = max(2, int(math.ceil(c.window / delta)))
        s = delta * np.arange(m + 1)
        times = t_from + s
        qd, qv, qa = c.modal(times - c.t0)
        candidates = []
        if rows.size:
            qr = c.q[rows]
            candidates = stick_candidates(
                qr @ qv,
                qr @ qa,
                lambda: qr @ (-(c.omega * c.omega)[:, None] * qa),
                delta,
                rows,
            )
        if bopen.size:
            f, df = self._open_forces(c, cid, bopen, times, qd, qv)
            candidates += slip_candidates(f, df, delta, bopen)
        best = earliest_event(
            candidates, times, lambda kind, j, lo, hi: self._refine(c, kind, j, lo, hi)
        )
        if best is None:
            c.window = min(2 * c.window, MAX_WINDOW)
            self._push(t_from + s[-1], cid, "search", -1)
        else:
            t_event, kind, block = best
            c.window = next_window(t_event, t_from, MAX_WINDOW)
            self._push(t_event, cid, kind, block)

    def _kernel_args(self, c, cid):
        """The rows-over-modes form of what the cluster's search samples
        (:func:`taichi_slider.solvers.exact.search.search`): ``(blocks, n_stick, p, const,
        w, q0, b0, t0)``, ``blocks`` the block (stick rows) or boundary block (force
        rows) of every row; ``(None,)`` when everything is certified."""
        rows = np.flatnonzero(~c.calm)
        bnd = c.boundary[self._open_boundaries(c)]
        if rows.size == 0 and bnd.size == 0:
            return (None,)
        nb = self.nbr[bnd]
        valid = (nb >= 0) & (nb != bnd[:, None])
        safe = np.where(valid, nb, 0)
        moving = valid & self.slipping[safe]
        held = valid & ~moving
        owners = np.where(moving, self.owner[safe], -1)
        group = [c] + [
            self.clusters[int(o)] for o in np.unique(owners[moving]) if int(o) != cid
        ]
        offset = {}
        start = 0
        for g in group:
            offset[id(g)] = start
            start += g.omega.size
        if len(group) == 1:
            w, q0, b0, t0 = c.omega, c.q0, c.b0, np.full(c.omega.size, c.t0)
        else:
            w = np.concatenate([g.omega for g in group])
            q0 = np.concatenate([g.q0 for g in group])
            b0 = np.concatenate([g.b0 for g in group])
            t0 = np.concatenate([np.full(g.omega.size, g.t0) for g in group])
        n_stick, n = rows.size, c.omega.size
        p = np.zeros((n_stick + bnd.size, start))
        const = np.zeros(n_stick + bnd.size)
        p[:n_stick, :n] = c.q[rows]
        const[:n_stick] = c.x_eq[rows]
        const[n_stick:] = np.where(held, self.x_stuck[safe], 0.0).sum(axis=1) - (
            self.degree[bnd] * self.x_stuck[bnd]
        )
        for i, e in zip(*np.nonzero(moving)):
            g = self.clusters[int(owners[i, e])]
            li = int(self.local[safe[i, e]])
            o = offset[id(g)]
            p[n_stick + i, o : o + g.omega.size] += g.q[li]
            const[n_stick + i] += g.x_eq[li]
        blocks = np.concatenate([c.idx[rows], bnd])
        return blocks, n_stick, p, const, w, q0, b0, t0

    def _search_compiled(self, c, cid, t_from, m, expiry=False):
        """:meth:`_search`'s sampling and refinement in the compiled kernel, on the
        cluster's :meth:`_kernel_args` (``expiry``: no dense start,
        :func:`taichi_slider.solvers.exact.search.search`)."""
        blocks, n_stick, p, const, w, q0, b0, t0 = c.args
        out = self._out
        if compiled_search.search(
            t_from,
            m,
            self.delta,
            n_stick,
            c.omega.size,
            p,
            const,
            w,
            q0,
            b0,
            t0,
            ROOT_TOL,
            SLIP_MARGIN,
            CANDIDATE_KINDS,
            SKIP_SCALE,
            0 if expiry else compiled_search.DENSE_FIRST,
            out,
        ):
            t_event, block = float(out[0]), int(blocks[int(out[2])])
            kind = "stick" if out[1] == 1.0 else "slip"
            c.window = next_window(t_event, t_from, COMPILED_MAX_WINDOW)
            self._push(t_event, cid, kind, block)
        else:
            c.window = min(2 * c.window, COMPILED_MAX_WINDOW)
            self._push(t_from + m * self.delta, cid, "search", -1)

    def _open_forces(self, c, cid, bopen, times, qd, qv):
        """``F`` and ``dF/dT`` (shape (B, M)) of the boundaries ``c.boundary[bopen]``
        on ``times``: stuck and wall terms constant, slipping neighbours from their
        clusters' exact trajectories (own cluster: from ``qd``, ``qv``)."""
        bnd = c.boundary[bopen]
        nb = self.nbr[bnd]
        valid = (nb >= 0) & (nb != bnd[:, None])
        safe = np.where(valid, nb, 0)
        moving = valid & self.slipping[safe]
        held = valid & ~moving
        const = np.where(held, self.x_stuck[safe], 0.0).sum(axis=1) - (
            self.degree[bnd] * self.x_stuck[bnd]
        )
        f = np.repeat(const[:, None], times.size, axis=1)
        df = np.zeros_like(f)
        owners = np.where(moving, self.owner[safe], -1)
        for other in np.unique(owners[moving]):
            other = int(other)
            sel = owners == other
            bi, _ = np.nonzero(sel)
            li = self.local[safe[sel]]
            oc = self.clusters[other]
            if other == cid:
                od, ov = qd, qv
            else:
                od, ov, _ = oc.modal(times - oc.t0)
            x = oc.q[li] @ od + oc.x_eq[li][:, None]
            v = oc.q[li] @ ov
            np.add.at(f, bi, x)
            np.add.at(df, bi, v)
        return f, df

    # ------------------------------------------------------------------ events
    def _search_due(self, cid, t):
        """A search at the end of the cluster's window: the compiled search reuses
        its arrays (nothing touched the cluster or its neighbours since)."""
        self._search(cid, t, expiry=True)

    def _stick(self, cid, block, t):
        if self.log is not None:
            self.log.append((float(t), "stick", int(block)))
        if self.dim != 1:
            self._change = ("leave", (self.clusters[cid],), int(block))
        try:
            super()._stick(cid, block, t)
        finally:
            self._change = None

    def _slip(self, block, t):
        if self.log is not None:
            self.log.append((float(t), "slip", int(block)))
        if self.dim != 1:
            olds = tuple(self.clusters[o] for o in self._neighbour_clusters([block]))
            self._change = ("join", olds, int(block))
        try:
            super()._slip(block, t)
        finally:
            self._change = None


def _advance_all(lattices: Sequence, t: float) -> None:
    """Advance each of ``lattices`` to time ``t``, in turn."""
    for lat in lattices:
        lat.advance_to(t)


class FastExactEngine(ExactEngine):
    """The exact solver with closed-form 1D modes, cached 2D modes and certificates
    (:mod:`taichi_slider.solvers.exact.engine`), in 2D by default on the series
    tier (:mod:`taichi_slider.solvers.exact.series`); the
    :class:`~taichi_slider.solvers.exact.plain.ExactEngine`
    interface (the solver contract), the same events.

    Parameters
    ----------
    scene : Scene
        ``integrator = "exact"``; ``scene.dt`` is the unit of :meth:`advance`.
    state : State, optional
        Initial state; default ``initial_state(scene)``.
    log_events : bool
        Keep every realization's events, ``(T, kind, block)`` in processing order
        (:meth:`event_log`).
    compiled : bool, optional
        Search with the compiled kernel (:mod:`taichi_slider.solvers.exact.search`, needs
        numba) or in numpy; default: compiled where numba is installed.
    series : bool, optional
        Run each realization on the series tier
        (:class:`~taichi_slider.solvers.exact.series.SeriesLattice`: the lattice's
        Taylor series between events, no modes; compiled only); default: in 2D.
        ``False`` in 2D gives the cluster-mode tier (``eigh`` per cluster), the
        reference's method with compiled searches.
    """

    def __init__(
        self,
        scene: Scene,
        state: State | None = None,
        log_events: bool = False,
        compiled: bool | None = None,
        series: bool | None = None,
    ):
        self._log_events = log_events
        self._compiled = compiled
        self._series = series
        self._pool: ThreadPoolExecutor | None = None
        # Read once: os.cpu_count() costs about 10 us, a tenth of a steady-state
        # advance of one time unit (a run advances once per recorded unit).
        self._cores = os.cpu_count() or 1
        # Core seconds of the last advance, all realizations (inf: the first is
        # threaded).
        self._core_seconds = math.inf
        super().__init__(scene, state=state)

    def _load(self, state: State) -> None:
        self._check_shape(state)
        compiled = AVAILABLE if self._compiled is None else self._compiled
        dim = self.scene.dim
        series = compiled and (dim == 2 if self._series is None else self._series)
        loop = compiled and not series and dim == 1 and self.scene.n_blocks >= 3
        self.lattices = []
        for r in range(self.scene.realizations):
            if loop:
                lattice = self._loop_lattice(state, r)
            elif series:
                lattice = self._series_lattice(state, r)
            else:
                lattice = _FastLattice(
                    state.x[r],
                    state.v[r],
                    state.slipping[r],
                    self._nbr,
                    self.scene.dim,
                    self.time,
                    log_events=self._log_events,
                    compiled=self._compiled,
                )
            self.lattices.append(lattice)

    def _advance(self, n_steps: int) -> None:
        """Advance by ``n_steps * dt`` exactly.

        Realizations on a compiled lattice (its loop releases the GIL) run in
        threads, a group of them per core (realizations ``i``, ``i + cores``, ...
        on one, in turn: one handover a core per advance), when the last advance
        took at least :data:`THREADS_FROM` core seconds in all: a short advance (the
        steady state's events are rare, and a driver may advance one time unit at a
        time) costs less in turn than handed to threads (docs/BENCHMARKS.md)."""
        t = self.clock.step_time(n_steps)
        workers = min(len(self.lattices), self._cores)
        threaded = (
            workers > 1
            and self._core_seconds >= THREADS_FROM
            and all(isinstance(lat, COMPILED_LATTICES) for lat in self.lattices)
        )
        start = time.perf_counter()
        if threaded:
            groups = [self.lattices[i::workers] for i in range(workers)]
            list(self._thread_pool(workers).map(lambda g: _advance_all(g, t), groups))
        else:
            _advance_all(self.lattices, t)
        self._core_seconds = (time.perf_counter() - start) * (workers if threaded else 1)

    @property
    def samples_at_once(self) -> bool:  # type: ignore[override]
        """Every realization on a compiled lattice (:data:`COMPILED_LATTICES`):
        :meth:`advance_sampled` runs each through all its samples in one compiled
        call."""
        return all(isinstance(lat, COMPILED_LATTICES) for lat in self.lattices)

    def advance_sampled(
        self, steps: Sequence[int], flows: bool = False, flags: bool = False
    ) -> Samples:
        """:meth:`Solver.advance_sampled <taichi_slider.solvers.protocol.Solver>`.

        On the compiled loop each realization goes through all the samples in one
        call (:meth:`LoopLattice.advance_sampled`), the realizations in threads,
        one per core, with no handover per sample.  The energy at a sample is the
        lattice's from its clusters' modal invariants, as :meth:`measure` gives it
        (:meth:`LoopLattice.energy`), so the numbers are the same to the bit, and no
        state is made.  Elsewhere (2D, numpy searches) sample by sample."""
        if not self.samples_at_once:
            return super().advance_sampled(steps, flows, flags)
        todo = sample_steps(steps, self.steps_done)
        if todo.size == 0:
            return super().advance_sampled((), flows, flags)  # no samples
        per_sample = self.scene.realizations * (16 + (self.scene.n_blocks if flags else 0))
        most = max(1, SAMPLE_BYTES // per_sample)
        starts = range(0, todo.size, most)
        parts = [self._sampled(todo[i : i + most], flags) for i in starts]
        times, energy, stuck, slipping = (np.concatenate(a) for a in zip(*parts))
        return Samples(
            times,
            energy,
            stuck,
            np.zeros_like(energy) if flows else None,  # the paper's model: no flows
            np.zeros_like(energy) if flows else None,
            slipping if flags else None,
        )

    def _sampled(self, todo: np.ndarray, flags: bool):
        """``(times, energy, stuck, slipping)`` of the samples at steps ``todo``
        (realizations in threads), the clock then at the last."""
        lattices = cast("list[LoopLattice | SeriesLattice]", self.lattices)
        n_r, n_s, n_blocks = len(lattices), todo.size, self.scene.n_blocks
        times = np.array([self.clock.step_time(int(k) - self.steps_done) for k in todo])
        sums = np.empty((n_r, n_s))
        counts = np.empty((n_r, n_s), dtype=np.int64)
        fl = np.zeros((n_r, n_s if flags else 0, n_blocks), dtype=bool)

        def run(r: int) -> None:
            lattices[r].advance_sampled(times, sums[r], counts[r], fl[r])

        workers = min(n_r, self._cores)
        start = time.perf_counter()
        if workers > 1:
            list(self._thread_pool(workers).map(run, range(n_r)))
        else:
            for r in range(n_r):
                run(r)
        self._core_seconds = (time.perf_counter() - start) * (workers if workers > 1 else 1)
        self.clock.tick(int(todo[-1]) - self.steps_done)
        energy = np.ascontiguousarray(sums.T)
        stuck = np.ascontiguousarray(1.0 - counts.T / n_blocks)
        bad = ~np.isfinite(energy).all(axis=1)
        if bad.any():  # one check for all: per sample it cost a tenth of the run
            k = int(np.argmax(bad))
            require_finite(energy[k], f"at T = {times[k]:g} (exact integrator)")
        slipping = fl.transpose(1, 0, 2).reshape((fl.shape[1], *self.scene.shape))
        return times, energy, stuck, slipping

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Total energy (float64) and stuck fraction per realization, shape (R,)
        each.  On a compiled lattice the energy is the lattice's own, what
        :meth:`advance_sampled` records: in 1D from its clusters' modal invariants
        (:meth:`LoopLattice.energy`: no state is made; equal to the energy of
        :meth:`get_state` to rounding, what :meth:`block_energy` sums), in 2D from
        its state (:meth:`SeriesLattice.energy`); elsewhere from the state."""
        if not self.samples_at_once:
            return super().measure()
        lattices = cast("list[LoopLattice | SeriesLattice]", self.lattices)
        energy = np.array([lat.energy() for lat in lattices])
        s = self.get_slipping()
        return energy, 1.0 - s.reshape(s.shape[0], -1).mean(axis=1)

    def _thread_pool(self, workers: int) -> ThreadPoolExecutor:
        """The engine's threads, made once (shut down with the engine)."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="exact")
            weakref.finalize(self, self._pool.shutdown, wait=False)
        return self._pool

    def _series_lattice(self, state: State, r: int) -> SeriesLattice:
        return SeriesLattice(
            state.x[r],
            state.v[r],
            state.slipping[r],
            self._nbr,
            self.scene.dim,
            self.time,
            search_spacing(self.scene.dim),
            log_events=self._log_events,
            kinds=CANDIDATE_KINDS,
        )

    def _loop_lattice(self, state: State, r: int):
        return LoopLattice(
            state.x[r],
            state.v[r],
            state.slipping[r],
            self._nbr,
            self.scene.boundary.wraps,
            self.time,
            search_spacing(1),
            COMPILED_MAX_WINDOW,
            CERTIFY_MARGIN,
            skip=SKIP_SCALE,
            log_events=self._log_events,
            kinds=CANDIDATE_KINDS,
        )

    @property
    def compiled(self) -> bool:
        """Whether the searches (and, in 1D, the whole event loop) are compiled."""
        return AVAILABLE if self._compiled is None else bool(self._compiled)

    def compile(self) -> None:
        """Compile the kernels (or load them from numba's cache), so that timing
        excludes it; nothing without numba."""
        if self.compiled:
            compiled_search.warm_up()
            loop_lattice.warm_up()
            warm_up_series()

    def event_log(self, realization: int = 0) -> list[tuple[float, str, int]]:
        """Events of one realization since the last load, ``(T, kind, block)`` with
        ``kind`` ``"stick"`` or ``"slip"``, in processing order (needs
        ``log_events=True``)."""
        log = getattr(self.lattices[realization], "log", None)
        if log is None:
            raise ValueError("events are logged with FastExactEngine(log_events=True)")
        return list(log)


__all__ = ["CERTIFY_MARGIN", "FastExactEngine", "chain_modes"]
