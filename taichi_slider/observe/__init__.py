"""Observables: reductions over a run's state or history, returning numpy (they need
scipy: the ``analysis`` extra)."""

from .clusters import (cluster_centres, cluster_sizes, label_clusters, label_lattice,
                       mean_cluster_size, size_distribution)
from .energy import (cluster_energies, e_cl_theory, e_kem_theory,
                     energy_fraction_in_clusters, max_kinetic_energy)
from .lifetimes import ClusterLifetimes
from .spectra import mode_frequencies, resolution, velocity_spectrum
from .steady import (SteadyState, detect_steady_state, flag_turnover,
                     late_stuck_fraction, transient_length,
                     window_drifts)

__all__ = ["label_lattice", "label_clusters", "cluster_sizes", "size_distribution",
           "mean_cluster_size", "cluster_centres", "cluster_energies",
           "energy_fraction_in_clusters", "max_kinetic_energy", "e_kem_theory",
           "e_cl_theory", "velocity_spectrum", "mode_frequencies", "resolution",
           "SteadyState", "ClusterLifetimes", "detect_steady_state", "flag_turnover", "window_drifts", "transient_length", "late_stuck_fraction"]
