"""A tuned hand-written numba kernel with exactly the engine's rules (benchmark baseline).

What a performance-minded user would write for the same model, velocity Verlet on a
periodic lattice, with the engine's passes and order of floating-point operations,
so that its results equal the numpy oracle (``taichi_slider.solvers.reference``) bit for
bit, f64 and f32 (``tests/test_bench_tuned.py``).  Unlike ``numba_baseline.py``
(plain loops, ``fastmath``), it is laid out and ordered for speed:

- **layout** ``(groups, blocks, lanes)``: realizations in the innermost lanes, in
  groups of ``lanes`` (default 7, so that one group's state stays in a core's L2;
  the last group padded with realizations stuck at rest, which never move), the
  groups in parallel (``prange``, independent for the whole call);
- **flat loops** over tiles of ``tile`` blocks x the group's lanes (1D) or over rows
  of ``L`` blocks x lanes (2D): one contiguous stretch of memory, neighbours at fixed
  offsets (``+-lanes``, ``+-row``), ghost blocks holding the periodic copies, so that
  LLVM emits SIMD over realizations and blocks alike (through array views indexed
  from 0: numba's wraparound of negative indices keeps a ``range(lo, hi)`` loop
  scalar);
- **one sweep per step**: the kick-drift of tile ``t + 1`` runs just before the rules
  of tile ``t`` (which read its displacements), so each tile is loaded once;
- **branch-free rules**: the drift multiplies by the flag (0.0 or 1.0: exact, and
  equal to the engine's select for finite states), the rules' choices are selects
  that compile to blends; the flags are int8 (less memory traffic than the engine's
  float flags);
- **rare work after the sweep**: a tile where some lane stuck is flagged by the sweep
  (an or-reduction in the vector loop); only those tiles' flags are read again,
  eight at a time as 64-bit words, to list the lanes that stuck: their turning points
  (Hermite, :mod:`taichi_slider.model.formulas`), the force corrections by the shifts'
  springs on them and their neighbours (each block once), and the shifts.  A lane
  that sticks leaves ``v_half`` in ``v`` and ``f0`` in ``f`` for this pass, which
  recomputes ``f1`` from the unshifted displacements.

Bit for bit: no ``fastmath`` (no reassociation, no contraction into fused
multiply-adds; the tests would see either), every constant in the state's dtype
(numba types ``float32 * 0.5`` or ``float32 * 2`` as float64), and the same order of
operations as the engine: the spring sum from zero, axis by axis, lower neighbour
first; ``x0 = x1 - dt v_half``, ``v0 = v_half - dt/2 f0``; the correction
``f1 + force(shift)`` applied once.  (The drift's ``x + 0.0`` on a stuck block would
turn a displacement of -0.0 into +0.0, which the oracle keeps; equal as numbers, and
a signed zero cannot change any other number here: the only division, ``v0 / (v0 -
v1)``, has a nonzero denominator.)

Only velocity Verlet on a periodic lattice, without plate or friction, with the
turning-point rule and the absolute threshold (anything else: ``ValueError``).
Numba is a benchmark-only dependency (``pip install numba``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

#: Flag values (int8; as a float 0.0 or 1.0 a slipping flag multiplies the drift).
STUCK, SLIPPING, STICKING = 0, 1, 2

# ---------------------------------------------------------------------- shared pieces


@njit(inline="always")
def _drift(x, v, f, s, lo, hi, off, dt, half, zero, one):
    """Kick-drift of the flat stretch ``[lo, hi)`` of v, f, s (``x`` at ``+ off``):
    ``v_half = v + (dt/2 f0) s``, ``x1 = x + (dt v_half) s`` with ``s`` 0.0 or 1.0.
    (Views indexed from 0: numba's negative-index wraparound on ``range(lo, hi)``
    indices would keep LLVM from vectorizing.)"""
    vv, ff, ss, xx = v[lo:hi], f[lo:hi], s[lo:hi], x[lo + off : hi + off]
    for m in range(hi - lo):
        sl = one if ss[m] == SLIPPING else zero
        vh = vv[m] + (half * ff[m]) * sl
        vv[m] = vh
        xx[m] = xx[m] + (dt * vh) * sl


@njit(inline="always")
def _rule(f1, vh, f0, sl, half, zero, one):
    """The rules on one block-lane: returns ``(v, f, flag, sticks)``.  A sticking
    lane keeps ``v_half`` in ``v`` and ``f0`` in ``f`` for the rare pass."""
    slipping = sl == SLIPPING
    v0 = vh - half * f0
    v1 = vh + half * f1
    turning = slipping & (v0 != zero) & (v0 * v1 <= zero)
    sticks = turning & (abs(v0 * f1 - v1 * f0) < abs(v0 - v1))
    keeps = slipping & (not sticks)
    starts = (not slipping) & (abs(f1) > one)
    v_new = v1 if keeps else (vh if sticks else zero)
    f_new = f0 if sticks else f1
    flag = np.int8(SLIPPING) if (keeps | starts) else np.int8(STICKING if sticks else STUCK)
    return v_new, f_new, flag, sticks


@njit(inline="always")
def _shift(x1, vh, f0, f1, dt, half, one, two, three):
    """Displacement ``x_turn - x1`` of a lane that sticks at its turning point:
    ``formulas.hermite`` at ``s = v0 / (v0 - v1)``, in the oracle's order."""
    x0 = x1 - dt * vh
    v0 = vh - half * f0
    v1 = vh + half * f1
    s = v0 / (v0 - v1)
    om = one - s
    h00 = (one + two * s) * om * om
    h10 = s * om * om
    h01 = s * s * (three - two * s)
    h11 = s * s * (s - one)
    return h00 * x0 + h10 * dt * v0 + h01 * x1 + h11 * dt * v1 - x1


#: A byte of a flag word has this bit set where its lane is STICKING (= 2).
STICKING_BITS = 0x0202020202020202


@njit(inline="always")
def _scan(s, s64, lo, hi, lst, n):
    """Append to ``lst[n:]`` the flat indices in ``[lo, hi)`` whose flag is STICKING,
    reading the flags eight at a time (``s64``: the same memory as 64-bit words);
    returns the new length."""
    for w in range(lo // 8, (hi + 7) // 8):
        if s64[w] & STICKING_BITS:
            for q in range(max(8 * w, lo), min(8 * w + 8, hi)):
                if s[q] == STICKING:
                    lst[n] = q
                    n += 1
    return n


# ---------------------------------------------------------------------- 1D


@njit(inline="always")
def _rules_1d(x, v, f, s, lo, hi, W, half, zero, one):
    """The rules on ``[lo, hi)`` (flat; block ``i`` lane ``k`` at ``i W + k``, its
    displacement at ``x[(i + 1) W + k]``); returns whether some lane stuck."""
    n = hi - lo
    xm, xc_, xp = x[lo:hi], x[lo + W : hi + W], x[lo + 2 * W : hi + 2 * W]
    vv, ff, ss = v[lo:hi], f[lo:hi], s[lo:hi]
    any_stick = False
    for m in range(n):
        xc = xc_[m]
        f1 = (zero + (xm[m] - xc)) + (xp[m] - xc)
        v_new, f_new, flag, sticks = _rule(f1, vv[m], ff[m], ss[m], half, zero, one)
        vv[m] = v_new
        ff[m] = f_new
        ss[m] = flag
        any_stick |= sticks
    return any_stick


@njit(inline="always")
def _step_1d(
    x, v, f, s, s64, sh, hit, mark, stk, lst, N, W, tile, dt, half, zero, one, two, three
):
    """One step of one group (1D): the sweep, then the rare pass."""
    T = (N + tile - 1) // tile
    # Kick-drift of the first and the last tile, then the ghosts: x[0:W] holds block
    # N - 1, x[(N + 1) W:] block 0 (periodic).
    _drift(x, v, f, s, 0, min(tile, N) * W, W, dt, half, zero, one)
    if T > 1:
        _drift(x, v, f, s, (T - 1) * tile * W, N * W, W, dt, half, zero, one)
    for k in range(W):
        x[k] = x[N * W + k]
        x[(N + 1) * W + k] = x[W + k]
    for t in range(T):
        if 1 <= t + 1 <= T - 2:
            _drift(
                x, v, f, s, (t + 1) * tile * W, (t + 2) * tile * W, W, dt, half, zero, one
            )
        hit[t] = _rules_1d(
            x, v, f, s, t * tile * W, min((t + 1) * tile, N) * W, W, half, zero, one
        )
    # Rare pass.  1: turning points of the lanes that stuck (x still x1).
    n_lst = 0
    for t in range(T):
        if hit[t]:
            n_lst = _scan(s, s64, t * tile * W, min((t + 1) * tile, N) * W, lst, n_lst)
    n_stk, last = 0, -1
    for n in range(n_lst):
        q = lst[n]
        xc = x[q + W]
        f1 = (zero + (x[q] - xc)) + (x[q + 2 * W] - xc)
        sh[q] = _shift(xc, v[q], f[q], f1, dt, half, one, two, three)
        f[q] = f1
        v[q] = zero
        if q // W != last:  # the blocks with a stuck lane, in order
            last = q // W
            stk[n_stk] = last
            n_stk += 1
    # 2: the forces of the stuck blocks and their neighbours, corrected once by the
    # springs of the shifts (zero elsewhere): f1 + force(shift).
    for n in range(n_stk):
        i = stk[n]
        mark[(i + N - 1) % N] = 1
        mark[i] = 1
        mark[(i + 1) % N] = 1
    for n in range(n_stk):
        i = stk[n]
        for j in ((i + N - 1) % N, i, (i + 1) % N):
            if mark[j]:
                mark[j] = 0
                jm, jp = (j + N - 1) % N, (j + 1) % N
                for k in range(W):
                    c = sh[j * W + k]
                    corr = (zero + (sh[jm * W + k] - c)) + (sh[jp * W + k] - c)
                    f[j * W + k] = f[j * W + k] + corr
    # 3: the shifts themselves; STICKING -> STUCK.
    for n in range(n_lst):
        q = lst[n]
        x[q + W] = x[q + W] + sh[q]
        sh[q] = zero
        s[q] = STUCK


@njit(parallel=True, cache=True)
def verlet_1d(
    X, V, F, S, S64, SH, HIT, MARK, STK, LST, n_steps, N, W, tile, dt, half, consts
):
    """``n_steps`` steps of every group (in parallel); arrays ``(groups, flat)``."""
    zero, one, two, three = consts[0], consts[1], consts[2], consts[3]
    for g in prange(X.shape[0]):
        x, v, f, s, s64, sh = X[g], V[g], F[g], S[g], S64[g], SH[g]
        hit, mark, stk, lst = HIT[g], MARK[g], STK[g], LST[g]
        for _ in range(n_steps):
            _step_1d(
                x,
                v,
                f,
                s,
                s64,
                sh,
                hit,
                mark,
                stk,
                lst,
                N,
                W,
                tile,
                dt,
                half,
                zero,
                one,
                two,
                three,
            )


# ---------------------------------------------------------------------- 2D


@njit(inline="always")
def _drift_row(x, v, f, s, i, L, W, dt, half, zero, one):
    """Kick-drift of row ``i``, then its ghost columns: block -1 = block L - 1,
    block L = block 0 (``x`` rows have a stride of ``(L + 2) W``)."""
    row, base = L * W, i * (L + 2) * W
    _drift(x, v, f, s, i * row, (i + 1) * row, base + W - i * row, dt, half, zero, one)
    for k in range(W):
        x[base + k] = x[base + L * W + k]
        x[base + (L + 1) * W + k] = x[base + W + k]


@njit(inline="always")
def _rules_2d(x, v, f, s, i, L, W, half, zero, one):
    """The rules on row ``i`` (flat over its L blocks x W lanes); returns whether
    some lane stuck.  ``x`` rows have ghost columns: row stride ``(L + 2) W``."""
    xs = (L + 2) * W
    xc0 = i * xs + W
    xu0 = ((i + L - 1) % L) * xs + W
    xd0 = ((i + 1) % L) * xs + W
    b = i * L * W
    n = L * W
    xc_, xu, xd = x[xc0 : xc0 + n], x[xu0 : xu0 + n], x[xd0 : xd0 + n]
    xl, xr = x[xc0 - W : xc0 - W + n], x[xc0 + W : xc0 + W + n]
    vv, ff, ss = v[b : b + n], f[b : b + n], s[b : b + n]
    any_stick = False
    for m in range(n):
        xc = xc_[m]
        f1 = (((zero + (xu[m] - xc)) + (xd[m] - xc)) + (xl[m] - xc)) + (xr[m] - xc)
        v_new, f_new, flag, sticks = _rule(f1, vv[m], ff[m], ss[m], half, zero, one)
        vv[m] = v_new
        ff[m] = f_new
        ss[m] = flag
        any_stick |= sticks
    return any_stick


@njit(inline="always")
def _force_2d(a, i, j, k, L, W, row, zero):
    """Spring sum of the field ``a`` (no ghosts) at block (i, j) lane k: rows first,
    lower neighbour first."""
    im, ip = (i + L - 1) % L, (i + 1) % L
    jm, jp = (j + L - 1) % L, (j + 1) % L
    c = a[i * row + j * W + k]
    return (
        ((zero + (a[im * row + j * W + k] - c)) + (a[ip * row + j * W + k] - c))
        + (a[i * row + jm * W + k] - c)
    ) + (a[i * row + jp * W + k] - c)


@njit(inline="always")
def _step_2d(
    x, v, f, s, s64, sh, hit, mark, stk, lst, L, W, dt, half, zero, one, two, three
):
    """One step of one group (2D): the sweep (rows as tiles), then the rare pass."""
    xs = (L + 2) * W
    row = L * W
    _drift_row(x, v, f, s, 0, L, W, dt, half, zero, one)
    if L > 1:
        _drift_row(x, v, f, s, L - 1, L, W, dt, half, zero, one)
    for i in range(L):
        if 1 <= i + 1 <= L - 2:
            _drift_row(x, v, f, s, i + 1, L, W, dt, half, zero, one)
        hit[i] = _rules_2d(x, v, f, s, i, L, W, half, zero, one)
    # Rare pass.  1: turning points (x still x1).
    n_lst = 0
    for i in range(L):
        if hit[i]:
            n_lst = _scan(s, s64, i * row, (i + 1) * row, lst, n_lst)
    n_stk, last = 0, -1
    for n in range(n_lst):
        q = lst[n]
        i, j, k = q // row, (q % row) // W, q % W
        xq = i * xs + (j + 1) * W + k
        xc = x[xq]
        xu = x[((i + L - 1) % L) * xs + (j + 1) * W + k]
        xd = x[((i + 1) % L) * xs + (j + 1) * W + k]
        f1 = (((zero + (xu - xc)) + (xd - xc)) + (x[xq - W] - xc)) + (x[xq + W] - xc)
        sh[q] = _shift(xc, v[q], f[q], f1, dt, half, one, two, three)
        f[q] = f1
        v[q] = zero
        if q // W != last:  # the blocks (i L + j) with a stuck lane, in order
            last = q // W
            stk[n_stk] = last
            n_stk += 1
    # 2: forces corrected once by the shifts' springs, on the stuck blocks and their
    # four neighbours.
    for n in range(n_stk):
        i, j = stk[n] // L, stk[n] % L
        mark[i * L + j] = 1
        mark[((i + L - 1) % L) * L + j] = 1
        mark[((i + 1) % L) * L + j] = 1
        mark[i * L + (j + L - 1) % L] = 1
        mark[i * L + (j + 1) % L] = 1
    for n in range(n_stk):
        i, j = stk[n] // L, stk[n] % L
        for b in (
            ((i + L - 1) % L) * L + j,
            ((i + 1) % L) * L + j,
            i * L + (j + L - 1) % L,
            i * L + j,
            i * L + (j + 1) % L,
        ):
            if mark[b]:
                mark[b] = 0
                bi, bj = b // L, b % L
                for k in range(W):
                    q = bi * row + bj * W + k
                    f[q] = f[q] + _force_2d(sh, bi, bj, k, L, W, row, zero)
    # 3: the shifts; STICKING -> STUCK.
    for n in range(n_lst):
        q = lst[n]
        i, j, k = q // row, (q % row) // W, q % W
        xq = i * xs + (j + 1) * W + k
        x[xq] = x[xq] + sh[q]
        sh[q] = zero
        s[q] = STUCK


@njit(parallel=True, cache=True)
def verlet_2d(X, V, F, S, S64, SH, HIT, MARK, STK, LST, n_steps, L, W, dt, half, consts):
    """``n_steps`` steps of every group (in parallel); arrays ``(groups, flat)``."""
    zero, one, two, three = consts[0], consts[1], consts[2], consts[3]
    for g in prange(X.shape[0]):
        x, v, f, s, s64, sh = X[g], V[g], F[g], S[g], S64[g], SH[g]
        hit, mark, stk, lst = HIT[g], MARK[g], STK[g], LST[g]
        for _ in range(n_steps):
            _step_2d(
                x,
                v,
                f,
                s,
                s64,
                sh,
                hit,
                mark,
                stk,
                lst,
                L,
                W,
                dt,
                half,
                zero,
                one,
                two,
                three,
            )


# ---------------------------------------------------------------------- the engine


def check_scene(scene) -> None:
    """Raise ``ValueError`` unless the tuned kernel implements ``scene``'s rules."""
    problems = []
    if scene.bc != "periodic":
        problems.append(f"bc = {scene.bc!r} (periodic only)")
    if scene.integrator != "verlet":
        problems.append(f"integrator = {scene.integrator!r} (verlet only)")
    if scene.dim not in (1, 2):
        problems.append(f"dim = {scene.dim!r}")
    if scene.has_plate:
        problems.append("a driver plate (k_plate > 0)")
    if scene.has_friction:
        problems.append("dynamic friction (f_dynamic > 0)")
    if scene.stick_rule != "turning-point":
        problems.append(f"stick_rule = {scene.stick_rule!r} (turning-point only)")
    if scene.threshold != "absolute":
        problems.append(f"threshold = {scene.threshold!r} (absolute only)")
    if problems:
        raise ValueError("the tuned numba kernel does not implement " + "; ".join(problems))


class TunedNumbaEngine:
    """The arrays and the kernel of one scene (periodic velocity Verlet only).

    Parameters
    ----------
    scene : Scene
    state : State
        Initial state; copied (the caller's arrays are never written).  The stored
        force is recomputed from ``state.x``, as the oracle and the engine do.
    lanes : int
        Realizations per group (the innermost, SIMD dimension).
    tile : int
        Blocks per tile in 1D (the unit of the sweep and of the rare pass's search).
    """

    def __init__(self, scene, state, lanes: int = 7, tile: int = 32):
        check_scene(scene)
        from taichi_slider.model.lattice import force

        if lanes < 1 or tile < 1:
            raise ValueError(f"lanes = {lanes}, tile = {tile}: must be >= 1")
        dtype = np.float32 if scene.dtype == "f32" else np.float64
        self.scene, self.dtype, self.lanes, self.tile = scene, dtype, lanes, tile
        self.dim, self.size, self.R = scene.dim, scene.size, scene.realizations
        self.groups = -(-self.R // lanes)
        x = np.asarray(state.x, dtype=dtype)
        v = np.asarray(state.v, dtype=dtype)
        slipping = np.asarray(state.slipping, dtype=bool)
        if x.shape != scene.shape:
            raise ValueError(f"state shape {x.shape}, expected {scene.shape}")
        f = force(x, "periodic", scene.dim).astype(dtype)
        flag = np.where(slipping, SLIPPING, STUCK).astype(np.int8)
        # (R, *lattice) -> (groups, *lattice, lanes), padded: new arrays throughout.
        self.X = self._ghosted(self._to_groups(x))
        self.V = self._to_groups(v).reshape(self.groups, -1)
        self.F = self._to_groups(f).reshape(self.groups, -1)
        # Flags padded to whole 64-bit words per group (read as words by the scan).
        flags = self._to_groups(flag).reshape(self.groups, -1)
        self.M = flags.shape[1]
        self.S = np.zeros((self.groups, -(-self.M // 8) * 8), dtype=np.int8)
        self.S[:, : self.M] = flags
        self.S64 = self.S.view(np.int64)
        self.SH = np.zeros_like(self.V)
        n = scene.n_blocks
        tiles = -(-self.size // tile) if self.dim == 1 else self.size
        self.HIT = np.zeros((self.groups, tiles), dtype=np.bool_)
        self.MARK = np.zeros((self.groups, n), dtype=np.uint8)
        self.STK = np.zeros((self.groups, n), dtype=np.int64)
        self.LST = np.zeros((self.groups, self.M), dtype=np.int64)
        self.dt = dtype(scene.dt)
        self.half = dtype(scene.dt * 0.5)
        self.consts = np.array([0.0, 1.0, 2.0, 3.0], dtype=dtype)
        self.steps_done = 0

    # ------------------------------------------------------------------ layout
    def _to_groups(self, a: np.ndarray) -> np.ndarray:
        padded = np.zeros((self.groups * self.lanes,) + a.shape[1:], dtype=a.dtype)
        padded[: a.shape[0]] = a
        grouped = padded.reshape((self.groups, self.lanes) + a.shape[1:])
        return np.ascontiguousarray(np.moveaxis(grouped, 1, -1))

    def _from_groups(self, a: np.ndarray) -> np.ndarray:
        shape = (self.groups,) + self.scene.lattice_shape + (self.lanes,)
        grouped = np.moveaxis(a.reshape(shape), -1, 1)
        flat = grouped.reshape((self.groups * self.lanes,) + self.scene.lattice_shape)
        return np.ascontiguousarray(flat[: self.R])

    def _ghosted(self, g: np.ndarray) -> np.ndarray:
        """Displacements with ghost blocks: 1D (G, N + 2, W), 2D rows (G, L, L + 2, W)
        (filled by the kernel after each drift), flattened per group."""
        pad = [(0, 0)] * g.ndim
        pad[-2] = (1, 1)
        return np.pad(g, pad).reshape(self.groups, -1)

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps."""
        n = int(n)
        if n < 0:
            raise ValueError(f"n = {n}: must be >= 0")
        if n == 0:
            return
        args = (
            *(self.X, self.V, self.F, self.S, self.S64, self.SH),
            *(self.HIT, self.MARK, self.STK, self.LST, n),
        )
        if self.dim == 1:
            verlet_1d(
                *args, self.size, self.lanes, self.tile, self.dt, self.half, self.consts
            )
        else:
            verlet_2d(*args, self.size, self.lanes, self.dt, self.half, self.consts)
        self.steps_done += n

    advance = step

    def compile(self) -> None:
        """Compile (or load from numba's cache) the kernel of this scene's dimension
        and dtype, on a small copy: the state is left alone."""
        from taichi_slider.model.initial import State

        small = self.scene.replace(size=4, realizations=2)
        zeros = np.zeros(small.shape)
        TunedNumbaEngine(
            small, State(zeros, zeros.copy(), zeros.astype(bool)), self.lanes, self.tile
        ).step(1)

    # ------------------------------------------------------------------ accessors
    @property
    def x(self) -> np.ndarray:
        """Displacements, shape ``(R, N)`` or ``(R, L, L)`` (a copy)."""
        shape = (self.groups,) + self.scene.lattice_shape[:-1] + (self.size + 2, self.lanes)
        inner = self.X.reshape(shape)[..., 1:-1, :]
        return self._from_groups(np.ascontiguousarray(inner))

    @property
    def v(self) -> np.ndarray:
        """Velocities, shape ``(R, ...)`` (a copy)."""
        return self._from_groups(self.V)

    @property
    def f(self) -> np.ndarray:
        """The stored net force, shape ``(R, ...)`` (a copy)."""
        return self._from_groups(self.F)

    force = f

    @property
    def slipping(self) -> np.ndarray:
        """The stick flags (True: slipping), shape ``(R, ...)``."""
        return self._from_groups(self.S[:, : self.M]) == SLIPPING

    @property
    def flag(self) -> np.ndarray:
        """The flags as ``numba_baseline`` keeps them (int8: 0 stuck, 1 slipping)."""
        return self._from_groups(self.S[:, : self.M])

    def get_state(self):
        from taichi_slider.model.initial import State

        return State(self.x, self.v, self.slipping)
