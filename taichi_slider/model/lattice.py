"""Plain numpy definitions of the lattice quantities of docs/MODEL.md.

Arrays are ensembles: shape ``(R, N)`` in 1D or ``(R, L, L)`` in 2D, axis 0 the
realization.  These functions are the readable definitions; the Taichi engine
computes the same quantities in kernels, and the tests compare the two.
"""

from __future__ import annotations

import numpy as np


def edge(ndim: int, axis: int, step: int) -> tuple:
    """Index of the blocks at the edge that ``step`` (+-1) along ``axis`` points out of."""
    index: list[slice | int] = [slice(None)] * ndim
    index[axis] = -1 if step == 1 else 0
    return tuple(index)


def neighbours(x: np.ndarray, axis: int, step: int, bc: str, beyond=None) -> np.ndarray:
    """``nb[..., i, ...] = x[..., i + step, ...]`` along ``axis``, with the boundary:
    the one definition of the boundaries (docs/MODEL.md) that every module uses.

    Beyond a fixed edge the neighbour is the virtual block at ``X = 0``; beyond a
    free edge it is the block itself (a spring of zero length: no force, no energy).
    ``beyond``, if given, is put beyond a fixed or free edge instead (a marker, for
    tables of indices or labels).
    """
    nb = np.roll(x, -step, axis=axis)
    if bc == "periodic":
        return nb
    at = edge(x.ndim, axis, step)
    if beyond is not None:
        nb[at] = beyond
    else:
        nb[at] = 0.0 if bc == "fixed" else x[at]
    return nb


def neighbour_table(dim: int, size: int, bc: str, wall: int = -1, none: int = -2):
    """Neighbours of every block (flat, row-major index), shape ``(N, 2*dim)``.

    Entries are block indices, ``wall`` beyond a fixed edge and ``none`` beyond a
    free one; on a periodic lattice of size 1 or 2 a block can be its own or its
    neighbour's neighbour twice, as in the force of eq. 7.
    """
    index = np.arange(size**dim).reshape((size,) * dim)
    marker = wall if bc == "fixed" else none
    columns = [
        neighbours(index, axis, step, bc, beyond=marker).reshape(-1)
        for axis in range(dim)
        for step in (-1, 1)
    ]
    return np.stack(columns, axis=1)


def force(x: np.ndarray, bc: str, dim: int) -> np.ndarray:
    """Net spring force on every block (eq. 7 in 1D, eq. 25 in 2D).

    ``F_i = sum over neighbours j of (X_j - X_i)``, summed axis by axis, the lower
    neighbour before the upper one (the Taichi kernels use the same order).

    Parameters
    ----------
    x : ndarray, shape (R, N) or (R, L, L)
        Displacements.
    bc : {"periodic", "fixed", "free"}
    dim : {1, 2}

    Returns
    -------
    ndarray, same shape and dtype as ``x``
    """
    f = np.zeros_like(x)
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            f = f + (neighbours(x, axis, step, bc) - x)
    return f


def block_energy(x: np.ndarray, v: np.ndarray, bc: str, dim: int) -> np.ndarray:
    """Energy of every block, float64 (docs/MODEL.md).

    ``E_i = V_i^2/2 + sum over springs of i of (dX)^2/4``: kinetic energy plus half
    of each adjacent spring's energy ``(dX)^2/2``.  A spring to a fixed edge (the
    virtual neighbour at ``X = 0``) has one block only and belongs to it wholly, so
    that ``E_i`` summed over blocks is the total energy in every boundary.

    Returns
    -------
    ndarray of float64, shape of ``x``
    """
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    e = 0.5 * v * v
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            nb = neighbours(x, axis, step, bc)
            dx = nb - x
            share = np.full(x.shape, 0.25)
            if bc == "fixed":
                share[edge(x.ndim, axis, step)] = 0.5
            e = e + share * dx * dx
    return e


def spring_energy(x: np.ndarray, bc: str, dim: int) -> np.ndarray:
    """Total spring energy per realization, float64, shape ``(R,)``."""
    zeros = np.zeros_like(x, dtype=np.float64)
    return block_energy(x, zeros, bc, dim).reshape(x.shape[0], -1).sum(axis=1)


def total_energy(x: np.ndarray, v: np.ndarray, bc: str, dim: int) -> np.ndarray:
    """Total energy per realization, float64, shape ``(R,)``."""
    return block_energy(x, v, bc, dim).reshape(x.shape[0], -1).sum(axis=1)


def stuck_fraction(slipping: np.ndarray) -> np.ndarray:
    """Fraction of stuck blocks per realization, shape ``(R,)`` (``Cs`` of Fig. 2)."""
    slipping = np.asarray(slipping, dtype=bool)
    return 1.0 - slipping.reshape(slipping.shape[0], -1).mean(axis=1)


def plate_force(x: np.ndarray, k_plate: float, x_plate: float) -> np.ndarray:
    """Force of the driver-plate springs, ``-k_plate (X - X_p)`` (docs/EXTENSIONS.md)."""
    return -k_plate * (x - x_plate)


def plate_energy(x: np.ndarray, k_plate: float, x_plate: float) -> np.ndarray:
    """Energy of the plate springs per realization, float64, shape ``(R,)``."""
    d = np.asarray(x, dtype=np.float64) - x_plate
    return 0.5 * k_plate * (d * d).reshape(d.shape[0], -1).sum(axis=1)


def applied_force(x: np.ndarray, scene, t: float = 0.0) -> np.ndarray:
    """Lattice springs plus, if ``scene`` has a plate, the plate springs at time ``t``:
    the force that the static-friction threshold is compared with."""
    f = force(x, scene.bc, scene.dim)
    if scene.k_plate > 0:
        f = f + plate_force(x, scene.k_plate, scene.v_plate * t).astype(f.dtype)
    return f


def scene_energy(x: np.ndarray, v: np.ndarray, scene, t: float = 0.0) -> np.ndarray:
    """Total energy per realization (lattice springs, kinetic, plate springs), f64."""
    e = total_energy(x, v, scene.bc, scene.dim)
    if scene.k_plate > 0:
        e = e + plate_energy(x, scene.k_plate, scene.v_plate * t)
    return e


def exceeds_threshold(f: np.ndarray, threshold: str = "absolute") -> np.ndarray:
    """Where a stuck block starts to slip (eq. 9): ``|F| > 1``, or ``F > 1`` for the
    paper's signed reading (``Scene.threshold = "signed"``)."""
    return (f if threshold == "signed" else np.abs(f)) > 1.0
