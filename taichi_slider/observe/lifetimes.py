"""Cluster lifetimes: how long one cluster (the same set of slipping blocks) lasts.

The paper defines a cluster's lifetime as the time between its creation and the
moment a moving block in it sticks or a boundary block slips, i.e. while its set of
blocks is unchanged.  :class:`ClusterLifetimes` follows that from flags sampled
every ``dT``: a cluster is alive while the identical set of blocks is a cluster at
each sample.  Clusters that live less than one sample interval are not seen, and
lifetimes are known to within one interval.
"""

import numpy as np

from .clusters import label_lattice


class ClusterLifetimes:
    """Follow clusters through samples of the flags of an ensemble.

    Parameters
    ----------
    bc : {"periodic", "fixed", "free"}
        Boundary (periodic clusters wrap).

    Call :meth:`update` with each sample, in time order; :meth:`lifetimes` then gives
    the lifetimes of clusters born and ended within the samples, and :meth:`ages`
    those still alive at the last sample (censored: seen from birth, not to the end).
    """

    def __init__(self, bc: str = "periodic"):
        self.bc = bc
        self._alive: list[dict] | None = None
        self._first_t: float | None = None
        self._ended: list[float] = []
        self._last_t: float | None = None

    @staticmethod
    def _clusters(slipping, bc):
        labels, k = label_lattice(slipping, bc)
        flat = labels.reshape(-1)
        order = np.argsort(flat, kind="stable")
        bounds = np.searchsorted(flat[order], np.arange(1, k + 2))
        return {order[bounds[i] : bounds[i + 1]].tobytes() for i in range(k)}

    def update(self, t: float, slipping: np.ndarray) -> None:
        """Add the sample at time ``t``: flags of shape ``(R, ...)``."""
        slipping = np.asarray(slipping, dtype=bool)
        current = [self._clusters(s, self.bc) for s in slipping]
        if self._alive is None:
            self._first_t = t
            # Clusters present at the first sample were born before it: not timed.
            self._alive = [dict.fromkeys(c) for c in current]
        else:
            for alive, now in zip(self._alive, current):
                for key in [k for k in alive if k not in now]:
                    born = alive.pop(key)
                    if born is not None:
                        self._ended.append(t - born)
                for key in now:
                    if key not in alive:
                        alive[key] = t
        self._last_t = t

    def lifetimes(self) -> np.ndarray:
        """Lifetimes of the clusters born and ended between the samples (time units)."""
        return np.array(self._ended)

    def ages(self) -> np.ndarray:
        """Ages at the last sample of the clusters born after the first one and alive."""
        if self._alive is None:
            return np.array([])
        return np.array(
            [
                self._last_t - born
                for alive in self._alive
                for born in alive.values()
                if born is not None
            ]
        )


def cluster_persistence(
    before: np.ndarray, after: np.ndarray, bc: str = "periodic"
) -> np.ndarray:
    """The share of the clusters of ``before`` found unchanged (same blocks) in ``after``.

    A coarsening measure that needs only two samples: in a lattice whose clusters
    live longer the share grows.  Clusters that changed in between and came back
    count as unchanged.

    Parameters
    ----------
    before, after : ndarray of bool, shape (R, N) or (R, L, L)
        Slipping flags of the same ensemble at two times.
    bc : {"periodic", "fixed", "free"}

    Returns
    -------
    ndarray, shape (R,)
        Per realization; NaN where ``before`` has no cluster.
    """
    before = np.asarray(before, dtype=bool)
    after = np.asarray(after, dtype=bool)
    share = np.full(before.shape[0], np.nan)
    for r in range(before.shape[0]):
        first = ClusterLifetimes._clusters(before[r], bc)
        if first:
            share[r] = len(first & ClusterLifetimes._clusters(after[r], bc)) / len(first)
    return share
