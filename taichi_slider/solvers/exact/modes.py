"""Normal modes of a cluster of slipping blocks (eqs. 11-12).

A cluster is a linear system ``d2X/dT2 = -K X + b`` (eq. 7 / eq. 25 with the stuck
blocks frozen).  Its modes come from ``eigh`` of ``K`` (:func:`stiffness`,
:func:`eigen_modes`: any shape, 1D or 2D), or in closed form for a 1D chain
(:func:`chain_modes`, and :func:`compiled_chain_modes` for the compiled loop, which
also covers a whole ring and caches the mode matrices per size and kind of ends).
Derivations: docs/MODEL.md, "The exact solver: derivations".
"""

from __future__ import annotations

import math

import numpy as np

from ...model.lattice import neighbour_table as lattice_neighbour_table
from .jit import List, jit

WALL = -1  # neighbour beyond a fixed edge: the virtual block at X = 0
NONE = -2  # no neighbour beyond a free edge: no spring

#: Modes with ``omega^2`` below this, relative to the largest (at least 1), are zero
#: modes (a free translation): ``eigh`` gives them as rounding.
ZERO_MODE = 1e-12


def neighbour_table(dim: int, size: int, bc: str) -> np.ndarray:
    """Neighbours of every block, :data:`WALL` beyond a fixed edge and :data:`NONE`
    beyond a free one (:func:`taichi_slider.model.lattice.neighbour_table`)."""
    return lattice_neighbour_table(dim, size, bc, wall=WALL, none=NONE)


def spring_degree(nbr: np.ndarray) -> np.ndarray:
    """Springs of every block that have length, shape (N,) int64: walls, and
    neighbours other than the block itself (``nbr`` from ``neighbour_table``)."""
    own = np.arange(nbr.shape[0])[:, None]
    return ((nbr == WALL) | ((nbr >= 0) & (nbr != own))).sum(axis=1).astype(np.int64)


def spring_force(nbr, degree, x):
    """The springs' force on every block (eq. 7 / eq. 25), shape (N,), at the
    positions ``x``, shape (N,)."""
    valid = (nbr >= 0) & (nbr != np.arange(nbr.shape[0])[:, None])
    gathered = np.where(valid, x[np.where(valid, nbr, 0)], 0.0)
    return gathered.sum(axis=1) - degree * x


def over_threshold(nbr, degree, x, slipping):
    """The stuck blocks already over the threshold, which slip at once (eq. 9),
    shape (N,) bool."""
    return ~slipping & (np.abs(spring_force(nbr, degree, x)) > 1.0)


def stiffness(nbr, degree, slipping, local, x_stuck, idx):
    """``K`` and ``b`` of the cluster of blocks ``idx`` (eq. 7 / eq. 25 with the
    stuck blocks frozen): ``d2X/dT2 = -K X + b``.

    Parameters
    ----------
    nbr : ndarray, shape (N, 2 dim)
        Neighbour table.
    degree : ndarray, shape (N,)
        :func:`spring_degree`.
    slipping : ndarray of bool, shape (N,)
    local : ndarray, shape (N,)
        Position of every block of ``idx`` in ``idx`` (other entries unused).
    x_stuck : ndarray, shape (N,)
        Positions of the stuck blocks.
    idx : ndarray, shape (n,)
        The cluster's blocks.

    Returns
    -------
    k : ndarray, shape (n, n)
    b : ndarray, shape (n,)
        The stuck neighbours' springs (a wall holds at 0).
    """
    n = idx.size
    nb = nbr[idx]
    valid = (nb >= 0) & (nb != idx[:, None])
    safe = np.where(valid, nb, 0)
    moving = valid & slipping[safe]
    held = valid & ~slipping[safe]
    k = np.diag(degree[idx].astype(np.float64))
    rows = np.repeat(np.arange(n), nb.shape[1]).reshape(nb.shape)
    np.add.at(k, (rows[moving], local[safe[moving]]), -1.0)
    b = np.where(held, x_stuck[safe], 0.0).sum(axis=1)
    return k, b


def eigen_modes(k):
    """``(q, omega, w2)`` of a stiffness matrix: orthonormal modes as columns,
    shape (n, n), angular frequencies, shape (n,), 0 for a zero mode, and the
    eigenvalues ``omega^2`` as ``eigh`` gives them."""
    w2, q = np.linalg.eigh(k)
    zero = w2 < ZERO_MODE * max(1.0, float(w2.max()))
    return q, np.where(zero, 0.0, np.sqrt(np.maximum(w2, 0.0))), w2


def equilibrium(q, w2, zero, b):
    """``X_eq`` of a cluster, shape (n,): ``K X_eq = b`` solved through its modes
    ``q`` (eigenvalues ``w2``), the zero modes (mask ``zero``) left out."""
    qb = q.T @ b
    return q @ np.where(zero, 0.0, qb / np.where(zero, 1.0, w2))


def chain_modes(n: int, left_held: bool, right_held: bool):
    """Closed-form normal modes of a 1D chain of ``n`` slipping blocks (eqs. 11-12).

    Parameters
    ----------
    n : int
        Blocks in the chain, ``n >= 1``.
    left_held, right_held : bool
        Whether the end is held (a stuck neighbour or a wall: a spring of length)
        or free (a free edge: no spring).

    Returns
    -------
    q : ndarray, shape (n, n)
        Orthonormal modes as columns, rows in chain order.
    omega : ndarray, shape (n,)
        Angular frequencies (nondimensional), 0 for the free-free translation.
    """
    k = np.arange(1, n + 1, dtype=np.float64)[:, None]
    if left_held and right_held:
        lmode = np.arange(1, n + 1, dtype=np.float64)
        theta = math.pi * lmode / (n + 1)
        q = np.sin(k * theta) * math.sqrt(2.0 / (n + 1))
        return q, 2.0 * np.sin(0.5 * theta)
    if left_held or right_held:
        theta = (2.0 * np.arange(1, n + 1) - 1.0) * math.pi / (2 * n + 1)
        q = np.sin(k * theta)
        q /= np.linalg.norm(q, axis=0)
        if not left_held:  # free-held: the held-free chain read backwards
            q = q[::-1]
        return q, 2.0 * np.sin(0.5 * theta)
    theta = math.pi * np.arange(n, dtype=np.float64) / n
    q = np.cos((k - 0.5) * theta)
    q /= np.linalg.norm(q, axis=0)
    omega = 2.0 * np.sin(0.5 * theta)
    omega[0] = 0.0
    return q, omega


#: Kinds of cluster ends (index of the mode table: ``n * KINDS + kind``).
HELD_HELD, HELD_FREE, FREE_HELD, FREE_FREE, RING = range(5)
KINDS = 5

#: Mode matrices of clusters up to this many blocks are cached (per size and kind).
Q_CACHE_MAX = 384


@jit
def compiled_chain_modes(n, kind):
    """Orthonormal modes (columns, chain order) and frequencies of a chain of ``n``
    (:func:`chain_modes`; ``RING``: the real Fourier modes of a periodic ring of
    ``n``, ``omega_l = 2 sin(pi l / n)``); ``kind`` one of :data:`HELD_HELD` ...
    :data:`RING`."""
    q = np.empty((n, n))
    omega = np.empty(n)
    if kind == HELD_HELD:
        norm = math.sqrt(2.0 / (n + 1))
        for m in range(n):
            theta = math.pi * (m + 1) / (n + 1)
            omega[m] = 2.0 * math.sin(0.5 * theta)
            for k in range(n):
                q[k, m] = norm * math.sin((k + 1) * theta)
        return q, omega
    if kind == HELD_FREE or kind == FREE_HELD:
        for m in range(n):
            theta = (2.0 * (m + 1) - 1.0) * math.pi / (2 * n + 1)
            omega[m] = 2.0 * math.sin(0.5 * theta)
            s = 0.0
            for k in range(n):
                kk = k if kind == HELD_FREE else n - 1 - k
                q[kk, m] = math.sin((k + 1) * theta)
                s += q[kk, m] * q[kk, m]
            s = math.sqrt(s)
            for k in range(n):
                q[k, m] /= s
        return q, omega
    if kind == FREE_FREE:
        for m in range(n):
            theta = math.pi * m / n
            omega[m] = 2.0 * math.sin(0.5 * theta) if m > 0 else 0.0
            s = 0.0
            for k in range(n):
                q[k, m] = math.cos((k + 0.5) * theta)
                s += q[k, m] * q[k, m]
            s = math.sqrt(s)
            for k in range(n):
                q[k, m] /= s
        return q, omega
    # RING: l = 0 (translation), cos and sin pairs, and (-1)^k for even n.
    m = 0
    for k in range(n):
        q[k, 0] = 1.0 / math.sqrt(n)
    omega[0] = 0.0
    m = 1
    lmode = 1
    while 2 * lmode < n:
        theta = 2.0 * math.pi * lmode / n
        w = 2.0 * math.sin(math.pi * lmode / n)
        for k in range(n):
            q[k, m] = math.sqrt(2.0 / n) * math.cos(theta * k)
            q[k, m + 1] = math.sqrt(2.0 / n) * math.sin(theta * k)
        omega[m] = w
        omega[m + 1] = w
        m += 2
        lmode += 1
    if m < n:
        for k in range(n):
            q[k, m] = (1.0 if k % 2 == 0 else -1.0) / math.sqrt(n)
        omega[m] = 2.0
    return q, omega


@jit
def new_tables(n):
    """The mode tables of a lattice (:func:`cached_modes`): ``n`` empty entries each
    (built here: a typed list filled from Python costs ~4 us an entry)."""
    qtab = List()
    wtab = List()
    for _ in range(n):
        qtab.append(np.empty((0, 0)))
        wtab.append(np.empty(0))
    return qtab, wtab


@jit
def cached_modes(qtab, wtab, n, kind):
    if n <= Q_CACHE_MAX:
        i = n * KINDS + kind
        if qtab[i].shape[0] == 0:
            q, w = compiled_chain_modes(n, kind)
            qtab[i] = q
            wtab[i] = w
        return qtab[i], wtab[i]
    return compiled_chain_modes(n, kind)
