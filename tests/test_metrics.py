"""A run's metrics are defined once (``run/metrics.py``): two definitions that both
mean something are two named metrics, and every output takes its numbers from there."""

import math

import numpy as np
import pytest

from taichi_slider import Run, Scene, State
from taichi_slider.run import metrics

#: Two realizations of a periodic chain of 8: the first has one cluster of 4
#: slipping blocks, the second three clusters of 1.
SLIPPING = np.array(
    [[1, 1, 1, 1, 0, 0, 0, 0], [1, 0, 1, 0, 1, 0, 0, 0]],
    dtype=bool,
)


def made_run(energy, stuck=None, info=None, work=None, dissipated=None) -> Run:
    """A run of two realizations with the given series (nothing is simulated)."""
    energy = np.asarray(energy, dtype=float)
    n_t = energy.shape[1]
    scene = Scene(size=8, bc="periodic", realizations=2, t_end=n_t - 1, dt=0.5)
    x = np.zeros((2, 8))
    return Run(
        scene=scene,
        t=np.arange(n_t, dtype=float),
        stuck_fraction=np.full((2, n_t), 0.5) if stuck is None else np.asarray(stuck),
        energy=energy,
        state=State(x, np.zeros_like(x), SLIPPING),
        wall_seconds=1.0,
        stepping_seconds=0.5,
        block_updates_per_second=1.0,
        info=info or {},
        work=work,
        dissipated=dissipated,
    )


def test_the_end_point_change_misses_an_excursion_the_largest_balance_sees():
    # The energy goes out by 50% and comes back: the end points agree.
    run = made_run([[1.0, 1.5, 1.0], [2.0, 2.0, 2.2]])
    np.testing.assert_allclose(metrics.energy_change_end_per_realization(run), [0, 0.1])
    np.testing.assert_allclose(metrics.energy_change_max_per_realization(run), [0.5, 0.1])
    assert metrics.energy_change_end(run) == pytest.approx(0.1)
    assert metrics.energy_change_max(run) == pytest.approx(0.5)


def test_the_largest_balance_takes_the_plates_work_and_the_friction_out():
    energy = [[1.0, 1.2, 1.4], [1.0, 0.9, 0.8]]
    work = np.array([[0.0, 0.2, 0.4], [0.0, 0.0, 0.0]])
    dissipated = np.array([[0.0, 0.0, 0.0], [0.0, 0.1, 0.2]])
    run = made_run(energy, work=work, dissipated=dissipated)
    # Every change is accounted for: the balance is zero ...
    assert metrics.energy_change_max(run) == pytest.approx(0.0, abs=1e-15)
    # ... but the energy itself moved by 40%.
    assert metrics.energy_excursion(run) == pytest.approx(0.4)
    assert metrics.energy_change_end(run) == pytest.approx(0.4)


def test_the_pooled_mean_cluster_size_weighs_clusters_the_per_realization_mean_runs():
    run = made_run([[1.0, 1.0], [1.0, 1.0]])
    # Pooled: 4 clusters holding 7 blocks; per realization: 4 and 1.
    assert metrics.mean_cluster_size_pooled(run) == pytest.approx(7 / 4)
    np.testing.assert_allclose(metrics.mean_cluster_size_per_realization(run), [4, 1])


def test_cs_f_and_the_transient_come_from_the_steady_time_where_it_was_reached():
    stuck = np.array([np.linspace(0, 1, 9), np.linspace(1, 0, 9)])
    late = made_run(np.ones((2, 9)), stuck=stuck)
    # The last quarter of the record: T >= 6, the samples at 6, 7, 8.
    np.testing.assert_allclose(metrics.cs_f(late), [0.875, 0.125])
    assert metrics.cs_f_from(late) == "last quarter of the record"
    steady = made_run(
        np.ones((2, 9)), stuck=stuck, info={"steady": {"reached": True, "t_steady": 4.0}}
    )
    np.testing.assert_allclose(metrics.cs_f(steady), [0.75, 0.25])
    assert metrics.cs_f_from(steady) == "steady state, T >= 4"
    assert metrics.transient_length(steady) == 4.0


def test_the_transient_without_a_steady_time_is_the_mean_over_realizations():
    # Cs rises to 0.5 by T = 5 in one realization, by T = 40 in the other (the
    # running mean is over 20 time units: 20 samples).
    t = np.arange(100.0)
    stuck = np.array([np.minimum(0.5, t / 10), np.minimum(0.5, t / 80)])
    run = made_run(np.ones((2, 100)), stuck=stuck)
    lengths = metrics.transient_lengths(run)
    assert lengths.shape == (2,) and 20 <= lengths[0] < lengths[1] < 100
    assert metrics.transient_length(run) == pytest.approx(lengths.mean())
    # Eight samples: one running mean (0.25), far from the late value (1).
    never = made_run(np.ones((2, 8)), stuck=np.array([[0.0] * 6 + [1.0] * 2] * 2))
    assert math.isnan(metrics.transient_length(never))


def test_summary_json_takes_its_numbers_from_the_metrics():
    run = made_run([[1.0, 1.5, 1.0], [2.0, 2.0, 2.2]])
    summary = run.summary()
    assert summary["energy_relative_change"] == metrics.energy_change_end(run)
    assert summary["energy_balance_error"] == metrics.energy_change_max(run)
    assert summary["energy_relative_excursion"] == metrics.energy_excursion(run)
    assert summary["cs_f_mean"] == float(metrics.cs_f(run).mean())
    assert summary["cs_f_from"] == metrics.cs_f_from(run)


def test_check_dt_pairs_the_per_realization_metrics():
    from taichi_slider.checkdt import per_realization

    run = made_run([[1.0, 1.5, 1.0], [2.0, 2.0, 2.2]])
    values = per_realization(run)
    np.testing.assert_array_equal(
        values["energy_change_max"], metrics.energy_change_max_per_realization(run)
    )
    np.testing.assert_array_equal(
        values["mean_cluster_size_per_realization"],
        metrics.mean_cluster_size_per_realization(run),
    )
    np.testing.assert_array_equal(values["cs_f"], metrics.cs_f(run))
