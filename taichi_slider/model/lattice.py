"""Plain numpy definitions of the lattice quantities of docs/MODEL.md.

Arrays are ensembles: shape ``(R, N)`` in 1D or ``(R, L, L)`` in 2D, axis 0 the
realization.  These functions are the readable definitions; the Taichi engine
computes the same quantities in kernels, and the tests compare the two.

The boundaries are one object each, :class:`Boundary` (in :data:`BOUNDARY` by name,
found with :func:`boundary_of`): what lies beyond an edge, read by these functions,
the Taichi kernels (at compile time), the cluster labels and the scene.  Every
function that takes ``bc`` takes a name (``Scene.bc``) or a :class:`Boundary`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np


def edge(ndim: int, axis: int, step: int) -> tuple:
    """Index of the blocks at the edge that ``step`` (+-1) along ``axis`` points out of."""
    index: list[slice | int] = [slice(None)] * ndim
    index[axis] = -1 if step == 1 else 0
    return tuple(index)


@dataclass(frozen=True)
class Boundary:
    """One boundary condition of docs/MODEL.md: what lies beyond a lattice's edge.

    The one definition of the boundaries that every module uses: the numpy
    functions of this module call its methods, and the Taichi kernels read its plain
    attributes at compile time (``ti.static(eng.boundary.wraps)``), so that a
    boundary costs no test at run time.  One instance per name in :data:`BOUNDARY`;
    :func:`boundary_of` finds it.

    Attributes
    ----------
    name : str
        ``"periodic"``, ``"fixed"`` or ``"free"`` (``Scene.bc``).
    wraps : bool
        The lattice closes on itself: the neighbour beyond an edge is the block at
        the opposite edge (a ring in 1D, a torus in 2D), and there are no edges.
    wall : bool
        Beyond each edge is a wall: a virtual block at ``X = 0``, joined to the edge
        block by a spring that belongs wholly to that block (its energy share is
        1/2, not 1/4).  Neither ``wraps`` nor ``wall``: a free edge, where the
        neighbour is the block itself (a spring of zero length: no force, no energy).
    """

    name: str
    wraps: bool
    wall: bool

    def beyond(self, x_edge: np.ndarray) -> np.ndarray:
        """The value beyond an edge, for the edge blocks' values ``x_edge``: 0 at a
        wall, the block's own value at a free edge (a wrapping lattice has no edge:
        ``ValueError``)."""
        if self.wraps:
            raise ValueError(f"a {self.name} lattice has no edge to look beyond")
        return np.zeros_like(x_edge) if self.wall else x_edge

    def neighbours(
        self, x: np.ndarray, axis: int, step: int, beyond: Any = None
    ) -> np.ndarray:
        """``nb[..., i, ...] = x[..., i + step, ...]`` along ``axis``, across the
        edge as this boundary says (:meth:`beyond`).

        ``beyond``, if given, is put beyond a wall or a free edge instead (a marker,
        for tables of indices or labels).
        """
        nb = np.roll(x, -step, axis=axis)
        if self.wraps:
            return nb
        at = edge(x.ndim, axis, step)
        nb[at] = self.beyond(x[at]) if beyond is None else beyond
        return nb

    @property
    def edge_share(self) -> float:
        """The share of a spring across an edge in the energy of its inner block:
        1/2 for a wall spring (one block only), else 1/4 (half of half: a spring of
        a wrapping lattice like any other, a free edge's of zero length anyway)."""
        return 0.5 if self.wall else 0.25

    def springs_in_line(self, n: int) -> int:
        """Springs of nonzero rest length along one line of ``n`` blocks: ``n`` on a
        ring of at least 2 (a ring of 1 is one block joined to itself: none),
        ``n + 1`` between walls (two wall springs), ``n - 1`` with free ends."""
        if self.wraps:
            return n if n >= 2 else 0
        return n + 1 if self.wall else n - 1

    def n_springs(self, size: int, dim: int) -> int:
        """Springs of nonzero rest length of one lattice of ``size**dim`` blocks
        (wall springs included): ``dim`` directions of ``size**(dim-1)`` lines."""
        return self.springs_in_line(size) * size ** (dim - 1) * dim

    def cluster_room(self, n: int) -> int:
        """Blocks a line needs to hold a cluster of ``n`` with stuck blocks beside
        it: ``n`` between walls (the walls are its neighbours), else ``n + 2``."""
        return n if self.wall else n + 2


#: The boundaries by name, in the order ``Scene``'s ``bc`` lists them.
BOUNDARY: Mapping[str, Boundary] = MappingProxyType(
    {
        "periodic": Boundary("periodic", wraps=True, wall=False),
        "fixed": Boundary("fixed", wraps=False, wall=True),
        "free": Boundary("free", wraps=False, wall=False),
    }
)


def boundary_of(bc: str | Boundary) -> Boundary:
    """The :class:`Boundary` named ``bc`` (a :class:`Boundary` is returned as it is).

    Raises
    ------
    ValueError
        One line naming the boundaries, for an unknown name.
    """
    if isinstance(bc, Boundary):
        return bc
    try:
        return BOUNDARY[bc]
    except (KeyError, TypeError):
        raise ValueError(f"bc = {bc!r}: allowed: {', '.join(BOUNDARY)}") from None


def neighbours(
    x: np.ndarray, axis: int, step: int, bc: str | Boundary, beyond: Any = None
) -> np.ndarray:
    """``nb[..., i, ...] = x[..., i + step, ...]`` along ``axis``, with the boundary
    ``bc`` (a name or a :class:`Boundary`): :meth:`Boundary.neighbours`.

    Beyond a fixed edge the neighbour is the virtual block at ``X = 0``; beyond a
    free edge it is the block itself (a spring of zero length: no force, no energy).
    ``beyond``, if given, is put beyond a fixed or free edge instead (a marker, for
    tables of indices or labels).
    """
    return boundary_of(bc).neighbours(x, axis, step, beyond)


def neighbour_table(
    dim: int, size: int, bc: str | Boundary, wall: int = -1, none: int = -2
) -> np.ndarray:
    """Neighbours of every block (flat, row-major index), shape ``(N, 2*dim)``.

    Entries are block indices, ``wall`` beyond a fixed edge and ``none`` beyond a
    free one; on a periodic lattice of size 1 or 2 a block can be its own or its
    neighbour's neighbour twice, as in the force of eq. 7.
    """
    boundary = boundary_of(bc)
    index = np.arange(size**dim).reshape((size,) * dim)
    marker = wall if boundary.wall else none
    columns = [
        boundary.neighbours(index, axis, step, beyond=marker).reshape(-1)
        for axis in range(dim)
        for step in (-1, 1)
    ]
    return np.stack(columns, axis=1)


def force(x: np.ndarray, bc: str | Boundary, dim: int) -> np.ndarray:
    """Net spring force on every block (eq. 7 in 1D, eq. 25 in 2D).

    ``F_i = sum over neighbours j of (X_j - X_i)``, summed axis by axis, the lower
    neighbour before the upper one (the Taichi kernels use the same order).

    Parameters
    ----------
    x : ndarray, shape (R, N) or (R, L, L)
        Displacements.
    bc : {"periodic", "fixed", "free"} or Boundary
    dim : {1, 2}

    Returns
    -------
    ndarray, same shape and dtype as ``x``
    """
    boundary = boundary_of(bc)
    f = np.zeros_like(x)
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            f = f + (boundary.neighbours(x, axis, step) - x)
    return f


def block_energy(x: np.ndarray, v: np.ndarray, bc: str | Boundary, dim: int) -> np.ndarray:
    """Energy of every block, float64 (docs/MODEL.md).

    ``E_i = V_i^2/2 + sum over springs of i of (dX)^2/4``: kinetic energy plus half
    of each adjacent spring's energy ``(dX)^2/2``.  A spring to a fixed edge (the
    virtual neighbour at ``X = 0``) has one block only and belongs to it wholly
    (:attr:`Boundary.edge_share`), so that ``E_i`` summed over blocks is the total
    energy in every boundary.

    Parameters
    ----------
    x, v : ndarray, shape (R, N) or (R, L, L)
        Displacements and velocities.
    bc : {"periodic", "fixed", "free"} or Boundary
    dim : {1, 2}

    Returns
    -------
    ndarray of float64, shape of ``x``
    """
    boundary = boundary_of(bc)
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    e = 0.5 * v * v
    for axis in range(1, dim + 1):
        for step in (-1, 1):
            dx = boundary.neighbours(x, axis, step) - x
            share = np.full(x.shape, 0.25)
            if not boundary.wraps:
                share[edge(x.ndim, axis, step)] = boundary.edge_share
            e = e + share * dx * dx
    return e


def spring_energy(x: np.ndarray, bc: str | Boundary, dim: int) -> np.ndarray:
    """Total spring energy per realization, float64, shape ``(R,)``."""
    zeros = np.zeros_like(x, dtype=np.float64)
    return block_energy(x, zeros, bc, dim).reshape(x.shape[0], -1).sum(axis=1)


def total_energy(x: np.ndarray, v: np.ndarray, bc: str | Boundary, dim: int) -> np.ndarray:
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
