"""Observables: reductions over a run's state or history, returning numpy (they need
scipy: the ``analysis`` extra)."""

from .clusters import (
    cluster_centres,
    cluster_sizes,
    label_clusters,
    label_lattice,
    mean_cluster_size,
    size_distribution,
)
from .energy import (
    cluster_energies,
    e_cl_theory,
    e_kem_theory,
    energy_fraction_in_clusters,
    max_kinetic_energy,
)
from .lifetimes import ClusterLifetimes
from .spectra import mode_frequencies, resolution, velocity_spectrum
from .steady import (
    SteadyState,
    detect_steady_state,
    flag_turnover,
    late_stuck_fraction,
    steady_stuck_fraction,
    transient_length,
    window_drifts,
)

__all__ = [
    "ClusterLifetimes",
    "SteadyState",
    "cluster_centres",
    "cluster_energies",
    "cluster_sizes",
    "detect_steady_state",
    "e_cl_theory",
    "e_kem_theory",
    "energy_fraction_in_clusters",
    "flag_turnover",
    "label_clusters",
    "label_lattice",
    "late_stuck_fraction",
    "max_kinetic_energy",
    "mean_cluster_size",
    "mode_frequencies",
    "resolution",
    "size_distribution",
    "steady_stuck_fraction",
    "transient_length",
    "velocity_spectrum",
    "window_drifts",
]
