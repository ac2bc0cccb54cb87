"""A plain hand-written numba implementation of the same model (benchmark baseline).

What a performance-minded user would write instead of taichi-slider:
``@njit(parallel=True)``, ``prange`` over realizations, plain loops over blocks,
the same three passes per step as the engine (kick-drift; force, kick and the
turning-point stick/slip rule; shifts), periodic boundaries, velocity Verlet and RK4.
Numba is a benchmark-only dependency (``pip install numba``).
"""

import numpy as np
from numba import njit, prange

STUCK, SLIPPING, STICKING = 0, 1, 2


@njit(inline="always", fastmath=True)
def _rules(x0, v0, x1, v1, f0, f1, flag, threshold, dt):
    """Returns (v, shift, flag) after the stick/slip rule (see reference.stick_slip)."""
    if flag == SLIPPING:
        if v0 != 0 and v0 * v1 <= 0 and abs(v0 * f1 - v1 * f0) < threshold * abs(v0 - v1):
            s = v0 / (v0 - v1)
            om = 1 - s
            x_turn = (
                (1 + 2 * s) * om * om * x0
                + s * om * om * dt * v0
                + s * s * (3 - 2 * s) * x1
                + s * s * (s - 1) * dt * v1
            )
            return 0.0 * v1, x_turn - x1, STICKING
        return v1, 0.0 * v1, SLIPPING
    if abs(f1) > threshold:
        return 0.0 * v1, 0.0 * v1, SLIPPING
    return 0.0 * v1, 0.0 * v1, STUCK


@njit(parallel=True, fastmath=True)
def verlet_1d(x, v, f, flag, shift, n_steps, dt, threshold):
    R, N = x.shape
    half = dt * 0.5
    for r in prange(R):
        xr, vr, fr, gr, sr = x[r], v[r], f[r], flag[r], shift[r]
        for _ in range(n_steps):
            for i in range(N):
                if gr[i] == SLIPPING:
                    vr[i] = vr[i] + half * fr[i]
                    xr[i] = xr[i] + dt * vr[i]
            for i in range(N):
                f1 = xr[i - 1] + xr[(i + 1) % N] - 2 * xr[i]
                vh = vr[i]
                vr[i], sr[i], gr[i] = _rules(
                    xr[i] - dt * vh,
                    vh - half * fr[i],
                    xr[i],
                    vh + half * f1,
                    fr[i],
                    f1,
                    gr[i],
                    threshold,
                    dt,
                )
                fr[i] = f1
            for i in range(N):
                fr[i] = fr[i] + sr[i - 1] + sr[(i + 1) % N] - 2 * sr[i]
                if gr[i] == STICKING:
                    xr[i] = xr[i] + sr[i]
                    gr[i] = STUCK


@njit(parallel=True, fastmath=True)
def verlet_2d(x, v, f, flag, shift, n_steps, dt, threshold):
    R, L, _ = x.shape
    half = dt * 0.5
    for r in prange(R):
        xr, vr, fr, gr, sr = x[r], v[r], f[r], flag[r], shift[r]
        for _ in range(n_steps):
            for i in range(L):
                for j in range(L):
                    if gr[i, j] == SLIPPING:
                        vr[i, j] = vr[i, j] + half * fr[i, j]
                        xr[i, j] = xr[i, j] + dt * vr[i, j]
            for i in range(L):
                ip, im = (i + 1) % L, i - 1
                for j in range(L):
                    jp, jm = (j + 1) % L, j - 1
                    f1 = xr[im, j] + xr[ip, j] + xr[i, jm] + xr[i, jp] - 4 * xr[i, j]
                    vh = vr[i, j]
                    vr[i, j], sr[i, j], gr[i, j] = _rules(
                        xr[i, j] - dt * vh,
                        vh - half * fr[i, j],
                        xr[i, j],
                        vh + half * f1,
                        fr[i, j],
                        f1,
                        gr[i, j],
                        threshold,
                        dt,
                    )
                    fr[i, j] = f1
            for i in range(L):
                ip, im = (i + 1) % L, i - 1
                for j in range(L):
                    jp, jm = (j + 1) % L, j - 1
                    fr[i, j] = (
                        fr[i, j]
                        + sr[im, j]
                        + sr[ip, j]
                        + sr[i, jm]
                        + sr[i, jp]
                        - 4 * sr[i, j]
                    )
                    if gr[i, j] == STICKING:
                        xr[i, j] = xr[i, j] + sr[i, j]
                        gr[i, j] = STUCK


@njit(parallel=True, fastmath=True)
def rk4_1d(x, v, f, flag, shift, n_steps, dt, threshold):
    R, N = x.shape
    half, sixth = dt * 0.5, dt / 6.0
    pa, pb, w = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    ax, av = np.empty_like(x), np.empty_like(x)
    for r in prange(R):
        xr, vr, fr, gr, sr = x[r], v[r], f[r], flag[r], shift[r]
        a, b, wr, axr, avr = pa[r], pb[r], w[r], ax[r], av[r]
        for _ in range(n_steps):
            for i in range(N):
                axr[i], avr[i] = vr[i], fr[i]
                a[i] = xr[i] + half * vr[i] if gr[i] == SLIPPING else xr[i]
                wr[i] = vr[i] + half * fr[i]
            for i in range(N):
                k = a[i - 1] + a[(i + 1) % N] - 2 * a[i]
                axr[i] += 2 * wr[i]
                avr[i] += 2 * k
                b[i] = xr[i] + half * wr[i] if gr[i] == SLIPPING else xr[i]
                wr[i] = vr[i] + half * k
            for i in range(N):
                k = b[i - 1] + b[(i + 1) % N] - 2 * b[i]
                axr[i] += 2 * wr[i]
                avr[i] += 2 * k
                a[i] = xr[i] + dt * wr[i] if gr[i] == SLIPPING else xr[i]
                wr[i] = vr[i] + dt * k
            for i in range(N):
                k = a[i - 1] + a[(i + 1) % N] - 2 * a[i]
                b[i], x0, v0 = xr[i], xr[i], vr[i]
                if gr[i] == SLIPPING:
                    xr[i] = x0 + sixth * (axr[i] + wr[i])
                    vr[i] = v0 + sixth * (avr[i] + k)
                wr[i] = v0
            for i in range(N):
                f1 = xr[i - 1] + xr[(i + 1) % N] - 2 * xr[i]
                vr[i], sr[i], gr[i] = _rules(
                    b[i], wr[i], xr[i], vr[i], fr[i], f1, gr[i], threshold, dt
                )
                fr[i] = f1
            for i in range(N):
                fr[i] = fr[i] + sr[i - 1] + sr[(i + 1) % N] - 2 * sr[i]
                if gr[i] == STICKING:
                    xr[i] = xr[i] + sr[i]
                    gr[i] = STUCK


@njit(parallel=True, fastmath=True)
def rk4_2d(x, v, f, flag, shift, n_steps, dt, threshold):
    R, L, _ = x.shape
    half, sixth = dt * 0.5, dt / 6.0
    pa, pb, w = np.empty_like(x), np.empty_like(x), np.empty_like(x)
    ax, av = np.empty_like(x), np.empty_like(x)
    for r in prange(R):
        xr, vr, fr, gr, sr = x[r], v[r], f[r], flag[r], shift[r]
        a, b, wr, axr, avr = pa[r], pb[r], w[r], ax[r], av[r]
        for _ in range(n_steps):
            for i in range(L):
                for j in range(L):
                    axr[i, j], avr[i, j] = vr[i, j], fr[i, j]
                    a[i, j] = (
                        xr[i, j] + half * vr[i, j] if gr[i, j] == SLIPPING else xr[i, j]
                    )
                    wr[i, j] = vr[i, j] + half * fr[i, j]
            for stage in range(2):
                src, dst = (a, b) if stage == 0 else (b, a)
                step = half if stage == 0 else dt
                for i in range(L):
                    ip, im = (i + 1) % L, i - 1
                    for j in range(L):
                        jp, jm = (j + 1) % L, j - 1
                        k = (
                            src[im, j]
                            + src[ip, j]
                            + src[i, jm]
                            + src[i, jp]
                            - 4 * src[i, j]
                        )
                        axr[i, j] += 2 * wr[i, j]
                        avr[i, j] += 2 * k
                        dst[i, j] = (
                            xr[i, j] + step * wr[i, j] if gr[i, j] == SLIPPING else xr[i, j]
                        )
                        wr[i, j] = vr[i, j] + step * k
            for i in range(L):
                ip, im = (i + 1) % L, i - 1
                for j in range(L):
                    jp, jm = (j + 1) % L, j - 1
                    k = a[im, j] + a[ip, j] + a[i, jm] + a[i, jp] - 4 * a[i, j]
                    b[i, j], x0, v0 = xr[i, j], xr[i, j], vr[i, j]
                    if gr[i, j] == SLIPPING:
                        xr[i, j] = x0 + sixth * (axr[i, j] + wr[i, j])
                        vr[i, j] = v0 + sixth * (avr[i, j] + k)
                    wr[i, j] = v0
            for i in range(L):
                ip, im = (i + 1) % L, i - 1
                for j in range(L):
                    jp, jm = (j + 1) % L, j - 1
                    f1 = xr[im, j] + xr[ip, j] + xr[i, jm] + xr[i, jp] - 4 * xr[i, j]
                    vr[i, j], sr[i, j], gr[i, j] = _rules(
                        b[i, j],
                        wr[i, j],
                        xr[i, j],
                        vr[i, j],
                        fr[i, j],
                        f1,
                        gr[i, j],
                        threshold,
                        dt,
                    )
                    fr[i, j] = f1
            for i in range(L):
                ip, im = (i + 1) % L, i - 1
                for j in range(L):
                    jp, jm = (j + 1) % L, j - 1
                    fr[i, j] = (
                        fr[i, j]
                        + sr[im, j]
                        + sr[ip, j]
                        + sr[i, jm]
                        + sr[i, jp]
                        - 4 * sr[i, j]
                    )
                    if gr[i, j] == STICKING:
                        xr[i, j] = xr[i, j] + sr[i, j]
                        gr[i, j] = STUCK


KERNELS = {
    ("verlet", 1): verlet_1d,
    ("verlet", 2): verlet_2d,
    ("rk4", 1): rk4_1d,
    ("rk4", 2): rk4_2d,
}


class NumbaEngine:
    """The arrays and the kernel of one scene (periodic boundaries only)."""

    def __init__(self, scene, state):
        if scene.bc != "periodic":
            raise ValueError("the numba baseline implements periodic boundaries only")
        from taichi_slider.model.lattice import force

        dtype = np.float32 if scene.dtype == "f32" else np.float64
        self.scene = scene
        # Copies: the kernels write x and v in place, and the caller keeps its State.
        self.x = np.array(state.x, dtype=dtype, order="C", copy=True)
        self.v = np.array(state.v, dtype=dtype, order="C", copy=True)
        self.f = force(self.x, "periodic", scene.dim).astype(dtype)
        self.flag = np.where(state.slipping, SLIPPING, STUCK).astype(np.int8)
        self.shift = np.zeros_like(self.x)
        self.kernel = KERNELS[(scene.integrator, scene.dim)]
        self.dt = dtype(scene.dt)
        self.threshold = dtype(1.0)

    def step(self, n):
        self.kernel(
            self.x, self.v, self.f, self.flag, self.shift, n, self.dt, self.threshold
        )
