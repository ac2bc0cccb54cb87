"""Observables: reductions over a run's state or history, returning numpy (scipy,
a core dependency, labels the clusters)."""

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
from .lifetimes import ClusterLifetimes, cluster_persistence
from .spectra import mode_frequencies, resolution, velocity_spectrum
from .steady import (
    SteadyState,
    detect_steady_state,
    flag_turnover,
    late_drift,
    late_stuck_fraction,
    log_slope,
    log_weights,
    steady_stuck_fraction,
    trailing_slopes,
    transient_length,
    window_drifts,
)

__all__ = [
    "ClusterLifetimes",
    "SteadyState",
    "cluster_centres",
    "cluster_energies",
    "cluster_persistence",
    "cluster_sizes",
    "detect_steady_state",
    "e_cl_theory",
    "e_kem_theory",
    "energy_fraction_in_clusters",
    "flag_turnover",
    "label_clusters",
    "label_lattice",
    "late_drift",
    "late_stuck_fraction",
    "log_slope",
    "log_weights",
    "max_kinetic_energy",
    "mean_cluster_size",
    "mode_frequencies",
    "resolution",
    "size_distribution",
    "steady_stuck_fraction",
    "trailing_slopes",
    "transient_length",
    "velocity_spectrum",
    "window_drifts",
]
