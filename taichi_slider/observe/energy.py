"""Energies of clusters (eqs. 17, 19) and the share of energy in slipping clusters."""

import math

import numpy as np

from ..model.lattice import block_energy, neighbours
from .clusters import label_lattice


def cluster_energies(x, v, slipping, bc: str, dim: int) -> list[dict[int, float]]:
    """Energy ``E_cl`` of every cluster, per realization: ``{label: energy}``.

    A cluster's energy is the energy of its blocks (docs/MODEL.md's block energy) plus the
    halves of its edge springs that docs/MODEL.md's bookkeeping gives to the stuck
    neighbours: every spring touching the cluster counts fully.  For the exact mode
    this is eq. 19.
    """
    x = np.asarray(x, dtype=np.float64)
    e = block_energy(x, v, bc, dim)
    out = []
    for r in range(x.shape[0]):
        labels, k = label_lattice(slipping[r], bc)
        sums = np.bincount(labels.ravel(), weights=e[r].ravel(), minlength=k + 1)
        # Half of each spring between a cluster block and a stuck neighbour.
        for axis in range(dim):
            for step in (-1, 1):
                nb_x = neighbours(x[r : r + 1], axis + 1, step, bc)[0]
                # Beyond an edge: -1 (walls are not stuck blocks).
                lab = labels[None].astype(float)
                nb_lab = neighbours(lab, axis + 1, step, bc, beyond=-1)[0]
                stuck_nb = (labels > 0) & (nb_lab == 0)
                half = 0.25 * (nb_x - x[r]) ** 2
                sums += np.bincount(
                    labels[stuck_nb], weights=half[stuck_nb], minlength=k + 1
                )
        out.append({lab: float(sums[lab]) for lab in range(1, k + 1)})
    return out


def energy_fraction_in_clusters(x, v, slipping, bc: str, dim: int) -> np.ndarray:
    """Fraction of the total energy held by slipping blocks, per realization."""
    e = block_energy(x, v, bc, dim).reshape(np.asarray(x).shape[0], -1)
    s = np.asarray(slipping, dtype=bool).reshape(e.shape)
    return (e * s).sum(axis=1) / e.sum(axis=1)


def max_kinetic_energy(v_series: np.ndarray) -> np.ndarray:
    """``E_kem``: the largest ``V^2/2`` over a time series (axis 0), per block."""
    v_series = np.asarray(v_series, dtype=np.float64)
    return 0.5 * np.max(v_series * v_series, axis=0)


def e_kem_theory(n) -> np.ndarray:
    """Eq. 17: ``E_kem = 1 / (8 sin^2(pi / (2(n+1))))``; tends to ``n^2 / (2 pi^2)``."""
    n = np.asarray(n, dtype=np.float64)
    return 1.0 / (8.0 * np.sin(math.pi / (2 * (n + 1))) ** 2)


def e_cl_theory(n) -> np.ndarray:
    """Eq. 19: ``E_cl = (n+1) / (16 sin^2(pi / (2(n+1))))``; tends to ``n^3/(4 pi^2)``."""
    n = np.asarray(n, dtype=np.float64)
    return (n + 1) / (16.0 * np.sin(math.pi / (2 * (n + 1))) ** 2)
