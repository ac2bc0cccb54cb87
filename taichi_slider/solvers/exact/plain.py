"""The paper's semianalytical method: exact evolution between events (integrator "exact").

Between two events the set of slipping blocks is fixed, and every cluster of slipping
blocks (a connected set, held by its stuck neighbours and fixed walls) is a linear
system ``d2X/dT2 = -K X + b`` (eq. 7 / eq. 25 with the stuck blocks frozen).  Its normal
modes (eqs. 11-12; ``K = Q diag(omega^2) Q^T``, found numerically so that any cluster
shape, 1D or 2D, and any boundary is covered) give the exact trajectory

    X(T) = X_eq + Q [q0 cos(omega tau) + p0 sin(omega tau) / omega],   tau = T - T0,

so a cluster is evolved without time steps.  Events are found by root finding on these
exact trajectories:

* **stick**: a slipping block's velocity passes through zero while ``|F| < 1`` (eq. 8);
* **slip**: a stuck block's ``|F|`` reaches 1 (eq. 9); ``F`` is exact too, from the
  trajectories of the clusters next to it.

Events are processed in time order from a heap; only the clusters an event touches
are rebuilt (and their neighbours' pending slip times recomputed), so the cost grows
with the number of events, not with the number of blocks times steps.  Energy is
conserved to rounding: a block sticks where its velocity is zero to the root finder's
tolerance, and a block slips from rest.

Root finding: each cluster's trajectory is sampled every ``delta = 0.25 / omega_max``
over a search window, sign changes of ``V`` (and of ``|F| - 1`` for its stuck
neighbours) are bracketed and refined with Brent's method (``scipy.optimize.brentq``,
absolute tolerance ``1e-13``).  A velocity that touches zero and turns back inside one
sample interval is caught through the sign change of the acceleration there; a pair
of crossings closer than that (both inside one interval with no acceleration sign
change) would be missed.  Computation is in float64.

The scene's ``dt`` is not a time step here: it is the unit of :meth:`advance` (and of
recording).  The solver runs in numpy on the CPU, whatever Taichi's backend.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from ...model.initial import State
from ...model.lattice import force, total_energy
from ...model.scene import Scene
from ..protocol import Clocked, require_finite, start_state
from .events import (
    FIRST_WINDOW,
    MAX_WINDOW,
    ROOT_TOL,
    SLIP_MARGIN,
    SLIP_MIN_RATE,
    SLIP_STEPS,
    SLIP_TOUCH,
    STICK,
    STICK_TOUCH,
    earliest_event,
    next_window,
    search_spacing,
    slip_candidates,
    stick_candidates,
)
from .modes import (
    eigen_modes,
    equilibrium,
    neighbour_table,
    over_threshold,
    spring_degree,
    stiffness,
)


def _brentq():
    try:
        from scipy.optimize import brentq
    except ImportError as error:  # pragma: no cover - scipy is a dependency
        raise ImportError("the exact integrator needs scipy (pip install scipy)") from error
    return brentq


class _Cluster:
    """One cluster of slipping blocks and its exact trajectory from time ``t0``."""

    __slots__ = (
        "boundary",
        "idx",
        "omega",
        "p0",
        "q",
        "q0",
        "t0",
        "version",
        "window",
        "x_eq",
    )

    def __init__(self, idx, t0, q, omega, q0, p0, x_eq, boundary):
        self.idx, self.t0, self.q, self.omega = idx, t0, q, omega
        self.q0, self.p0, self.x_eq, self.boundary = q0, p0, x_eq, boundary
        self.version = 0
        self.window = FIRST_WINDOW

    def modal(self, tau):
        """Modal displacement, velocity, acceleration at ``tau`` (scalar or (M,))."""
        tau = np.asarray(tau, dtype=np.float64)
        w = self.omega.reshape((-1,) + (1,) * tau.ndim)
        q0 = self.q0.reshape(w.shape)
        p0 = self.p0.reshape(w.shape)
        phase = w * tau
        c, s = np.cos(phase), np.sin(phase)
        # sin(w tau)/w -> tau for the zero modes (w = 0: free translation).
        zero = w == 0
        s_over_w = np.where(zero, tau, s / np.where(zero, 1.0, w))
        qd = q0 * c + p0 * s_over_w
        qv = -q0 * w * s + p0 * c
        return qd, qv, -w * w * qd

    def at(self, t, snap=False):
        """``(x, v, a)`` of the cluster's blocks at time ``t`` (scalar or (M,)); with
        ``snap``, also ``d2a/dT2`` (for the error of interpolating ``a``)."""
        qd, qv, qa = self.modal(np.asarray(t, dtype=np.float64) - self.t0)
        x = self.q @ qd
        x = x + (self.x_eq if x.ndim == 1 else self.x_eq[:, None])
        if snap:
            w2 = (self.omega * self.omega).reshape((-1,) + (1,) * (qa.ndim - 1))
            return x, self.q @ qv, self.q @ qa, self.q @ (-w2 * qa)
        return x, self.q @ qv, self.q @ qa


class _Series:
    """``const + sum_l A_l cos(w_l (t - t0_l)) + B_l sin(w_l (t - t0_l)) + C_l (t - t0_l)``:
    a sum of block displacements from exact cluster trajectories, cheap to evaluate at
    one time (for root finding)."""

    def __init__(self, const, parts):
        self.const = float(const)
        if parts:
            w = np.concatenate([c.omega for c, _ in parts])
            t0 = np.concatenate([np.full(c.omega.size, c.t0) for c, _ in parts])
            zero = w == 0
            a = np.concatenate([r * c.q0 for c, r in parts])
            p = np.concatenate([r * c.p0 for c, r in parts])
            self.w, self.w_t0, self.t0 = w, w * t0, t0
            self.a = a
            self.b = np.where(zero, 0.0, p / np.where(zero, 1.0, w))
            self.drift = float(np.where(zero, p, 0.0).sum())
            self.drift_t0 = float((np.where(zero, p, 0.0) * t0).sum())
            self.aw, self.bw = a * w, self.b * w
            self.aw2, self.bw2 = self.aw * w, self.bw * w
        else:
            self.w = None

    def value(self, t):
        if self.w is None:
            return self.const
        phase = self.w * t - self.w_t0
        return (
            self.const
            + self.a @ np.cos(phase)
            + self.b @ np.sin(phase)
            + self.drift * t
            - self.drift_t0
        )

    def derivatives(self, t):
        """First and second time derivatives at ``t``."""
        if self.w is None:
            return 0.0, 0.0
        phase = self.w * t - self.w_t0
        c, s = np.cos(phase), np.sin(phase)
        return self.bw @ c - self.aw @ s + self.drift, -(self.aw2 @ c + self.bw2 @ s)


class _ExactLattice:
    """The event-driven solver for one realization."""

    def __init__(self, x, v, slipping, nbr, dim, t0=0.0):
        self.brentq = _brentq()
        self.nbr = nbr
        self.n = nbr.shape[0]
        self.delta = search_spacing(dim)
        self.slipping = slipping.reshape(-1).astype(bool).copy()
        self.x_stuck = np.where(self.slipping, 0.0, x.reshape(-1)).astype(np.float64)
        self.owner = np.full(self.n, -1, dtype=np.int64)
        self.local = np.full(self.n, -1, dtype=np.int64)
        self.clusters: dict[int, _Cluster] = {}
        self.heap: list = []
        self.next_id = 0
        self.seq = 0
        self.t = 0.0
        self.counts = {"stick": 0, "slip": 0, "searches": 0, "refinements": 0}
        self.degree = spring_degree(nbr)
        x = x.reshape(-1).astype(np.float64)
        v = np.where(self.slipping, v.reshape(-1), 0.0).astype(np.float64)
        self.t = float(t0)
        self._start(x, v)

    # ------------------------------------------------------------------ structure
    def _start(self, x, v):
        # A stuck block already over the threshold slips at once (eq. 9).
        self.slipping |= over_threshold(self.nbr, self.degree, x, self.slipping)
        self.x_stuck = np.where(self.slipping, 0.0, x)
        for component in self._components(np.flatnonzero(self.slipping)):
            self._make_cluster(component, x[component], v[component], self.t)
        for cid in list(self.clusters):
            self._search(cid, self.t)

    def _components(self, blocks):
        """Connected components (lists of block indices) of a set of slipping blocks."""
        blocks = [int(b) for b in blocks]
        todo = set(blocks)
        out = []
        for start in blocks:
            if start not in todo:
                continue
            todo.discard(start)
            comp, stack = [start], [start]
            while stack:
                b = stack.pop()
                for nb in self.nbr[b]:
                    nb = int(nb)
                    if nb in todo:
                        todo.discard(nb)
                        comp.append(nb)
                        stack.append(nb)
            out.append(np.array(sorted(comp), dtype=np.int64))
        return out

    def _make_cluster(self, idx, x, v, t0):
        self.local[idx] = np.arange(idx.size)
        k, b = stiffness(
            self.nbr, self.degree, self.slipping, self.local, self.x_stuck, idx
        )
        q, omega, w2 = eigen_modes(k)
        x_eq = equilibrium(q, w2, omega == 0, b)
        boundary = self._boundary_of(idx)
        cluster = _Cluster(idx, t0, q, omega, q.T @ (x - x_eq), q.T @ v, x_eq, boundary)
        cid = self.next_id
        self.next_id += 1
        self.clusters[cid] = cluster
        self.owner[idx] = cid
        return cid

    def _boundary_of(self, idx):
        """The stuck neighbours of the blocks ``idx`` (sorted, walls left out)."""
        nb = self.nbr[idx]
        valid = (nb >= 0) & (nb != idx[:, None])
        safe = np.where(valid, nb, 0)
        return np.unique(safe[valid & ~self.slipping[safe]])

    def _drop(self, cid):
        cluster = self.clusters.pop(cid)
        self.owner[cluster.idx] = -1
        self.local[cluster.idx] = -1
        return cluster

    def _neighbour_clusters(self, blocks):
        """Ids of the clusters holding a slipping neighbour of any of ``blocks``."""
        nb = self.nbr[np.asarray(blocks, dtype=np.int64)].reshape(-1)
        nb = nb[nb >= 0]
        owners = self.owner[nb]
        return {int(c) for c in np.unique(owners[owners >= 0])}

    # ------------------------------------------------------------------ events
    def _push(self, t, cid, kind, block):
        cluster = self.clusters[cid]
        heapq.heappush(self.heap, (t, self.seq, cid, cluster.version, kind, block))
        self.seq += 1

    def _search(self, cid, t_from):
        """Find the cluster's next event after ``t_from`` and schedule it."""
        self.counts["searches"] += 1
        c = self.clusters[cid]
        c.version += 1
        delta = self.delta
        m = max(2, int(math.ceil(c.window / delta)))
        s = delta * np.arange(m + 1)
        times = t_from + s
        x, v, a, snap = c.at(times, snap=True)
        # (sample interval, kind, local block or boundary index)
        candidates = stick_candidates(v, a, lambda: snap, delta, np.arange(c.idx.size))
        # Slip: a stuck neighbour's |F| reaches 1.
        if c.boundary.size:
            f, df = self._boundary_forces(c, cid, x, v, times)
            candidates += slip_candidates(f, df, delta, np.arange(c.boundary.size))
        best = earliest_event(
            candidates, times, lambda kind, j, lo, hi: self._refine(c, kind, j, lo, hi)
        )
        if best is None:
            t_next = t_from + s[-1]
            c.window = min(2 * c.window, MAX_WINDOW)
            self._push(t_next, cid, "search", -1)
        else:
            t_event, kind, block = best
            c.window = next_window(t_event, t_from, MAX_WINDOW)
            self._push(t_event, cid, kind, block)

    def _boundary_forces(self, c, cid, x, v, times):
        """``F`` and ``dF/dT`` of the cluster's stuck neighbours on ``times``."""
        nb = self.nbr[c.boundary]  # (B, 2d)
        pos = np.zeros(nb.shape + (times.size,))
        vel = np.zeros_like(pos)
        valid = (nb >= 0) & (nb != c.boundary[:, None])
        safe = np.where(valid, nb, 0)
        held = valid & ~self.slipping[safe]
        pos[held] = self.x_stuck[safe[held]][:, None]
        moving = valid & self.slipping[safe]
        owners = self.owner[safe]
        for other in np.unique(owners[moving]):
            sel = moving & (owners == other)
            if other == cid:
                xo, vo = x, v
            else:
                xo, vo, _ = self.clusters[int(other)].at(times)
            pos[sel] = xo[self.local[safe[sel]]]
            vel[sel] = vo[self.local[safe[sel]]]
        f = pos.sum(axis=1) - (self.degree[c.boundary] * self.x_stuck[c.boundary])[:, None]
        return f, vel.sum(axis=1)

    def _series(self, blocks):
        """The exact ``sum of X`` over ``blocks`` (stuck or slipping) as a
        :class:`_Series`."""
        const, parts = 0.0, []
        for block in blocks:
            if not self.slipping[block]:
                const += self.x_stuck[block]
                continue
            c = self.clusters[int(self.owner[block])]
            li = int(self.local[block])
            const += c.x_eq[li]
            parts.append((c, c.q[li]))
        return _Series(const, parts)

    def _force_series(self, block):
        """``F`` of a stuck block (eq. 7 / eq. 25) as a :class:`_Series`."""
        nb = [int(b) for b in self.nbr[block] if b >= 0 and b != block]
        f = self._series(nb)
        f.const -= self.degree[block] * self.x_stuck[block]
        return f

    def _root(self, func, lo, hi):
        """Brent's root of ``func`` in ``[lo, hi]``, or None where the sampled sign
        change does not survive exact evaluation (a rounding-level bracket)."""
        f_lo, f_hi = func(lo), func(hi)
        if f_lo == 0:
            return lo
        if f_hi == 0:
            return hi
        if f_lo * f_hi > 0:
            return None
        return self.brentq(func, lo, hi, xtol=ROOT_TOL)

    def _refine(self, c, kind, j, t_lo, t_hi):
        """Locate a candidate event in ``[t_lo, t_hi]``; ``(t, kind, block)`` or None."""
        self.counts["refinements"] += 1
        if kind in (STICK, STICK_TOUCH):  # stick of local block j
            x = self._series([int(c.idx[j])])
            lo, hi = t_lo, t_hi
            if kind == STICK_TOUCH:  # velocity touches zero inside
                t_ext = self._root(lambda t: x.derivatives(t)[1], lo, hi)
                if t_ext is None or x.derivatives(t_ext)[0] * x.derivatives(lo)[0] > 0:
                    return None
                hi = t_ext
            t_root = self._root(lambda t: x.derivatives(t)[0], lo, hi)
            if t_root is not None and abs(x.derivatives(t_root)[1]) < 1.0:
                return t_root, "stick", int(c.idx[j])
            return None
        block = int(c.boundary[j])  # slip of a stuck neighbour
        f = self._force_series(block)
        lo, hi = t_lo, t_hi
        if kind == SLIP_TOUCH:  # |F| touches 1 inside
            t_ext = self._root(lambda t: f.derivatives(t)[0], lo, hi)
            if t_ext is None or abs(f.value(t_ext)) < 1.0:
                return None
            hi = t_ext
        level = math.copysign(1.0, f.value(hi))
        t_root = (
            self._root(lambda t: f.value(t) - level, lo, hi)
            if abs(f.value(lo)) < 1.0
            else lo
        )
        if t_root is None:
            return None
        # Slip just past the root, where |F| > 1 beyond rounding: the block then
        # leaves with |a| > 1, and no rounding-level velocity reversal right after
        # can pass for a stick (which needs |F| < 1).
        for _ in range(SLIP_STEPS):
            value, rate = f.value(t_root), f.derivatives(t_root)[0]
            if abs(value) >= 1.0 + SLIP_MARGIN:
                break
            t_root += ROOT_TOL + (1.0 + SLIP_MARGIN - abs(value)) / max(
                abs(rate), SLIP_MIN_RATE
            )
        return t_root, "slip", block

    def _stick(self, cid, block, t):
        c = self.clusters[cid]
        x, v, _ = c.at(t)
        li = int(self.local[block])
        touched = np.concatenate([c.boundary, [block]])
        self._drop(cid)
        self.slipping[block] = False
        self.x_stuck[block] = x[li]
        keep = np.ones(c.idx.size, dtype=bool)
        keep[li] = False
        position = dict(zip(c.idx.tolist(), range(c.idx.size)))
        for comp in self._components(c.idx[keep]):
            sel = np.array([position[b] for b in comp.tolist()])
            self._make_cluster(comp, x[sel], v[sel], t)
        for other in self._neighbour_clusters(touched):
            self._search(other, t)

    def _slip(self, block, t):
        merged_idx, merged_x, merged_v = (
            [np.array([block])],
            [np.array([self.x_stuck[block]])],
            [np.zeros(1)],
        )
        for other in self._neighbour_clusters([block]):
            c = self._drop(other)
            x, v, _ = c.at(t)
            merged_idx.append(c.idx)
            merged_x.append(x)
            merged_v.append(v)
        idx = np.concatenate(merged_idx)
        order = np.argsort(idx)
        self.slipping[block] = True
        self.x_stuck[block] = 0.0
        cid = self._make_cluster(
            idx[order], np.concatenate(merged_x)[order], np.concatenate(merged_v)[order], t
        )
        for other in self._neighbour_clusters(self.clusters[cid].boundary) | {cid}:
            self._search(other, t)

    def advance_to(self, t_target: float) -> None:
        """Process every event up to ``t_target``; the state is then exact at it."""
        heap = self.heap
        while heap and heap[0][0] <= t_target:
            t, _, cid, version, kind, block = heapq.heappop(heap)
            cluster = self.clusters.get(cid)
            if cluster is None or cluster.version != version:
                continue  # superseded
            if kind == "search":
                self._search_due(cid, t)
            elif kind == "stick":
                self.counts["stick"] += 1
                self._stick(cid, block, t)
            else:
                self.counts["slip"] += 1
                self._slip(block, t)
        self.t = t_target

    def _search_due(self, cid, t):
        """A search at the end of the cluster's window, with nothing found in it."""
        self._search(cid, t)

    def state(self, t: float | None = None):
        """``(x, v, slipping)`` as flat arrays at time ``t`` (default: now)."""
        t = self.t if t is None else t
        x = self.x_stuck.copy()
        v = np.zeros(self.n)
        for c in self.clusters.values():
            xc, vc, _ = c.at(t)
            x[c.idx] = xc
            v[c.idx] = vc
        return x, v, self.slipping.copy()


class ExactEngine(Clocked):
    """The semianalytical solver with the :class:`~taichi_slider.Engine` interface.

    Selected by ``integrator = "exact"``; :func:`~taichi_slider.simulate` and the CLI
    use it like the time-stepping engines.  Realizations are solved one after the other.

    Parameters
    ----------
    scene : Scene
        ``scene.dt`` is the unit of :meth:`advance` (the recording grid), not a
        time step; ``dtype`` must be ``"f64"``.
    state : State, optional
        Initial state; default ``initial_state(scene)``.
    """

    arch = "numpy"
    stepping = "events"

    def __init__(self, scene: Scene, state: State | None = None):
        if scene.integrator != "exact":
            raise ValueError(
                f"ExactEngine needs integrator = 'exact', not {scene.integrator!r}"
            )
        self.scene = scene
        self._nbr = neighbour_table(scene.dim, scene.size, scene.bc)
        self.set_state(start_state(scene, state))

    def _check_shape(self, state: State) -> None:
        """A ValueError unless ``state`` has the scene's shape."""
        if state.x.shape != self.scene.shape:
            raise ValueError(
                f"state of shape {state.x.shape} for a scene of shape {self.scene.shape}"
            )

    def _load(self, state: State) -> None:
        self._check_shape(state)
        self.lattices = [
            _ExactLattice(
                state.x[r],
                state.v[r],
                state.slipping[r],
                self._nbr,
                self.scene.dim,
                self.time,
            )
            for r in range(self.scene.realizations)
        ]

    @property
    def event_counts(self) -> dict[str, int]:
        """Events processed so far, summed over realizations: stick, slip, searches."""
        total: dict[str, int] = {}
        for lat in self.lattices:
            for k, n in lat.counts.items():
                total[k] = total.get(k, 0) + n
        return total

    def compile(self) -> None:
        """Nothing to compile (interface of :class:`~taichi_slider.Engine`)."""

    def _advance(self, n_steps: int) -> None:
        """Advance by ``n_steps * dt`` exactly (``dt``: the recording unit)."""
        target = self.clock.step_time(n_steps)
        for lat in self.lattices:
            lat.advance_to(target)

    def _arrays(self):
        shape = self.scene.shape
        xs, vs, ss = zip(*(lat.state() for lat in self.lattices))
        return (
            np.stack(xs).reshape(shape),
            np.stack(vs).reshape(shape),
            np.stack(ss).reshape(shape),
        )

    def get_state(self) -> State:
        x, v, s = self._arrays()
        return State(x, v, s)

    def set_state(self, state: State, time: float = 0.0, dt: float | None = None) -> None:
        """Restart from ``state`` at time ``time`` (with unit ``dt`` if given)."""
        self._start_clock(time, dt)
        self._load(state)

    def get_slipping(self) -> np.ndarray:
        return np.stack([lat.slipping for lat in self.lattices]).reshape(self.scene.shape)

    def get_force(self) -> np.ndarray:
        x, _, _ = self._arrays()
        return force(x, self.scene.bc, self.scene.dim)

    def measure(self) -> tuple[np.ndarray, np.ndarray]:
        """Total energy (float64) and stuck fraction per realization, shape (R,) each."""
        x, v, s = self._arrays()
        energy = total_energy(x, v, self.scene.bc, self.scene.dim)
        stuck = 1.0 - s.reshape(s.shape[0], -1).mean(axis=1)
        return energy, stuck

    def block_energy(self) -> np.ndarray:
        from ...model.lattice import block_energy

        x, v, _ = self._arrays()
        return block_energy(x, v, self.scene.bc, self.scene.dim)

    def energy_flows(self) -> tuple[np.ndarray, np.ndarray]:
        """No plate, no friction (the exact solver covers the paper's model): zeros."""
        zeros = np.zeros(self.scene.realizations)
        return zeros, zeros.copy()

    def checkpoint(self) -> dict[str, np.ndarray]:
        """State and clock: the exact trajectory restarts from them (equal to
        rounding: the clusters' modes are recomputed)."""
        state = self.get_state()
        return {
            "x": state.x,
            "v": state.v,
            "slipping": state.slipping,
            **self.clock.to_arrays(),
        }

    def restore(self, data: dict[str, np.ndarray]) -> None:
        """Continue from :meth:`checkpoint` output."""
        state = State(
            np.asarray(data["x"], dtype=np.float64),
            np.asarray(data["v"], dtype=np.float64),
            np.asarray(data["slipping"], dtype=bool),
        )
        self.clock.restore(data)
        self._load(state)

    def check_finite(self, energy: np.ndarray) -> None:
        require_finite(energy, f"at T = {self.time:g} (exact integrator)")


__all__ = ["ExactEngine", "neighbour_table"]
