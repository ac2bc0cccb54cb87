"""Clusters of slipping blocks: maximal runs in 1D, 4-connected patches in 2D.

Periodic boundaries wrap (a run through the seam is one cluster; so is a patch that
touches opposite edges).  Arrays are ensembles, ``(R, N)`` or ``(R, L, L)``; every
function returns numpy.
"""

import numpy as np

from ..model.lattice import Boundary, boundary_of


def _union_find_merge(labels: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Relabel so that the label pairs (a, b) in ``pairs`` become one label."""
    n = int(labels.max())
    parent = np.arange(n + 1)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in pairs:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([find(a) for a in range(n + 1)])
    # Consecutive labels 1..k in order of first appearance of the root.
    _, compact = np.unique(roots, return_inverse=True)
    return compact[labels]


def label_lattice(
    slipping: np.ndarray, bc: str | Boundary = "periodic"
) -> tuple[np.ndarray, int]:
    """Label the clusters of one realization.

    Parameters
    ----------
    slipping : ndarray of bool, shape (N,) or (L, L)
    bc : {"periodic", "fixed", "free"} or Boundary
        Only a lattice that wraps (``periodic``) joins clusters across the edges.

    Returns
    -------
    labels : ndarray of int, same shape; 0 for stuck blocks, 1..k for clusters
    k : int
    """
    wraps = boundary_of(bc).wraps
    slipping = np.asarray(slipping, dtype=bool)
    from scipy import ndimage  # imported here: half a second at every start otherwise

    structure = ndimage.generate_binary_structure(slipping.ndim, 1)  # 4-connected
    labels, k = ndimage.label(slipping, structure=structure)
    if wraps and k > 1:
        pairs: list = []
        for axis in range(slipping.ndim):
            first = np.take(labels, 0, axis=axis)
            last = np.take(labels, -1, axis=axis)
            both = (first > 0) & (last > 0)
            pairs.extend(zip(first[both].ravel(), last[both].ravel()))
        if pairs:
            labels = _union_find_merge(labels, np.array(pairs))
            k = int(labels.max())
    return labels, k


def label_clusters(
    slipping: np.ndarray, bc: str | Boundary = "periodic"
) -> list[np.ndarray]:
    """:func:`label_lattice` for every realization of ``(R, ...)``: a list of labels."""
    return [label_lattice(s, bc)[0] for s in np.asarray(slipping, dtype=bool)]


def cluster_sizes(
    slipping: np.ndarray, bc: str | Boundary = "periodic"
) -> list[np.ndarray]:
    """Sizes (blocks) of every cluster, per realization: a list of int arrays."""
    out = []
    for labels in label_clusters(slipping, bc):
        counts = np.bincount(labels.ravel())
        out.append(counts[1:])
    return out


def size_distribution(sizes: list[np.ndarray], n_max: int | None = None):
    """Distribution of cluster sizes over an ensemble (Fig. 8).

    Returns
    -------
    n : ndarray, 1 .. n_max
    clusters : ndarray
        Mean number of clusters of size n per realization.
    blocks : ndarray
        Mean number of blocks held in clusters of size n per realization
        (``n * clusters``): the block-weighted reading of f(n).
    """
    sizes = [np.asarray(s, dtype=int) for s in sizes]
    top = max((int(s.max()) for s in sizes if s.size), default=1)
    n_max = n_max or top
    n = np.arange(1, n_max + 1)
    counts = np.zeros(n_max)
    for s in sizes:
        counts += np.bincount(s[s <= n_max], minlength=n_max + 1)[1:]
    clusters = counts / max(1, len(sizes))
    return n, clusters, n * clusters


def mean_cluster_size(sizes: list[np.ndarray]) -> float:
    """Mean size over all clusters of all realizations (Fig. 9's n-bar)."""
    flat = np.concatenate([np.asarray(s) for s in sizes]) if sizes else np.zeros(0)
    return float(flat.mean()) if flat.size else 0.0


def cluster_centres(labels: np.ndarray) -> dict[int, tuple]:
    """1D: the central block of each cluster of odd size (k = m+1 of eq. 16), as an
    index tuple; clusters of even size have no central block and are left out."""
    if labels.ndim != 1:
        raise ValueError("cluster centres are defined for 1D clusters")
    n = labels.size
    centres = {}
    for lab in range(1, int(labels.max()) + 1):
        idx = np.flatnonzero(labels == lab)
        if idx.size % 2 == 0:
            continue
        # Order the blocks along the run, unwrapping a run through the seam.
        if idx.size < n and idx[0] == 0 and idx[-1] == n - 1:
            gap = np.flatnonzero(np.diff(idx) > 1)[0]
            idx = np.concatenate([idx[gap + 1 :], idx[: gap + 1]])
        centres[lab] = (int(idx[idx.size // 2]),)
    return centres
