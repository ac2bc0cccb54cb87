"""Observables: cluster labelling, cluster energies (eqs. 17, 19), spectra, steady state."""

import math

import numpy as np
import pytest

from taichi_slider import Scene
from taichi_slider.model.initial import mode_frequency, mode_state

scipy = pytest.importorskip("scipy")
from scipy import ndimage

from taichi_slider.observe import (
    cluster_centres,
    cluster_energies,
    cluster_sizes,
    detect_steady_state,
    e_cl_theory,
    e_kem_theory,
    energy_fraction_in_clusters,
    label_lattice,
    max_kinetic_energy,
    mean_cluster_size,
    mode_frequencies,
    resolution,
    size_distribution,
    velocity_spectrum,
)


# ---------------------------------------------------------------- labelling
def test_1d_runs_wrap_only_when_periodic():
    s = np.array([1, 1, 0, 1, 0, 0, 1, 1, 1], bool)
    labels, k = label_lattice(s, "periodic")
    assert k == 2  # the run 6..8 joins 0..1 through the seam
    assert len({labels[0], labels[1], labels[6], labels[7], labels[8]}) == 1
    assert sorted(cluster_sizes(s[None], "periodic")[0]) == [1, 5]
    assert sorted(cluster_sizes(s[None], "fixed")[0]) == [1, 2, 3]
    single = np.zeros(7, bool)
    single[3] = True
    assert cluster_sizes(single[None])[0].tolist() == [1]
    assert cluster_sizes(np.ones((1, 5), bool))[0].tolist() == [5]
    assert cluster_sizes(np.zeros((1, 5), bool))[0].tolist() == []


def test_2d_patch_touching_all_four_edges_is_one_cluster():
    s = np.zeros((6, 6), bool)
    s[0, 2] = s[5, 2] = True  # top and bottom edge, same column
    s[3, 0] = s[3, 5] = True  # left and right edge, same row
    s[1, 2] = s[3, 1] = True  # not touching each other
    labels, k = label_lattice(s, "periodic")
    assert k == 2
    assert labels[0, 2] == labels[5, 2] == labels[1, 2]
    assert labels[3, 0] == labels[3, 5] == labels[3, 1]
    assert label_lattice(s, "free")[1] == 4
    diagonal = np.eye(4, dtype=bool)  # 4-connectivity: corners do not join
    assert label_lattice(diagonal, "free")[1] == 4


def periodic_components(s):
    """Connected components of the slipping blocks of a periodic lattice (scipy)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    index = np.arange(s.size).reshape(s.shape)
    rows, cols = [], []
    for axis in range(s.ndim):
        both = s & np.roll(s, -1, axis=axis)
        rows.append(index[both])
        cols.append(np.roll(index, -1, axis=axis)[both])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(rows.size), (rows, cols)), shape=(s.size, s.size))
    _, comp = connected_components(graph, directed=False)
    return len(np.unique(comp[s.ravel()]))


@pytest.mark.parametrize("dim", [1, 2])
def test_labelling_matches_scipy_on_random_masks(dim):
    rng = np.random.default_rng(3)
    shape = (200,) if dim == 1 else (30, 30)
    structure = ndimage.generate_binary_structure(dim, 1)
    for p in (0.3, 0.5, 0.7):
        s = rng.random(shape) < p
        ours, k = label_lattice(s, "free")
        ref, k_ref = ndimage.label(s, structure=structure)
        assert k == k_ref
        # Same partition: a one-to-one map between labels.
        pairs = set(zip(ours[s].tolist(), ref[s].tolist()))
        assert len(pairs) == k
        # Periodic: against scipy's connected components of the wrap-around graph.
        per, k_per = label_lattice(s, "periodic")
        assert k_per == periodic_components(s)
        for axis in range(dim):  # slipping neighbours through the seam share a label
            nb = np.roll(per, -1, axis=axis)
            both = s & np.roll(s, -1, axis=axis)
            np.testing.assert_array_equal(per[both], nb[both])


def test_size_distribution_and_mean():
    sizes = [np.array([1, 1, 3]), np.array([3, 2])]
    n, clusters, blocks = size_distribution(sizes)
    np.testing.assert_array_equal(n, [1, 2, 3])
    np.testing.assert_allclose(clusters, [1.0, 0.5, 1.0])
    np.testing.assert_allclose(blocks, [1.0, 1.0, 3.0])
    assert mean_cluster_size(sizes) == pytest.approx(2.0)


# ---------------------------------------------------------------- energies
@pytest.mark.parametrize("n", [2, 3, 5, 8, 11])
def test_exact_mode_cluster_energy_is_eq19(n):
    scene = Scene(size=n + 6, initial="mode", mode_size=n)
    state = mode_state(scene)
    energies = cluster_energies(state.x, state.v, state.slipping, "periodic", 1)[0]
    assert list(energies) == [1]
    assert energies[1] == pytest.approx(float(e_cl_theory(n)), rel=1e-12)
    frac = energy_fraction_in_clusters(state.x, state.v, state.slipping, "periodic", 1)
    assert 0.8 < frac[0] < 1.0  # the stuck neighbours hold half an edge spring each


@pytest.mark.parametrize("n", [3, 7, 11])
def test_exact_mode_central_kinetic_energy_is_eq17(ts, n):
    scene = Scene(
        size=n + 4,
        bc="periodic",
        initial="mode",
        mode_size=n,
        dt=0.01,
        t_end=10,
        integrator="rk4",
    )
    engine = ts.Engine(scene)
    centre = cluster_centres(label_lattice(engine.get_state().slipping[0])[0])
    ((k,),) = centre.values()
    period = 2 * math.pi / mode_frequency(scene)
    samples = []
    for _ in range(int(period / scene.dt) + 2):
        engine.advance(1)
        samples.append(engine.get_state().v[0, k])
    e_kem = max_kinetic_energy(np.array(samples)[:, None])[0]
    assert e_kem == pytest.approx(float(e_kem_theory(n)), rel=2e-3)


def test_cluster_centres_through_the_seam():
    labels, _ = label_lattice(np.array([1, 1, 0, 0, 0, 1, 1, 1], bool), "periodic")
    (centre,) = cluster_centres(labels).values()
    assert centre == (7,)  # the run 5, 6, 7, 0, 1 has its middle at 7


# ---------------------------------------------------------------- spectra
def test_mode_lines():
    np.testing.assert_allclose(mode_frequencies(1), [math.sqrt(2)])
    lines = mode_frequencies(22)
    assert lines[-1] == pytest.approx(2 * math.sin(22 * math.pi / 46))
    assert np.all(np.diff(lines) > 0)


def test_spectrum_of_exact_mode_peaks_at_omega_n(ts):
    n = 9
    scene = Scene(size=n + 4, initial="mode", mode_size=n, dt=0.05, t_end=400)
    engine = ts.Engine(scene)
    k = (scene.size - n) // 2 + 2  # an inner block of the cluster
    v = []
    for _ in range(4096):
        engine.advance(2)
        v.append(engine.get_state().v[0, k])
    omega, power = velocity_spectrum(np.array(v), sample_interval=0.1)
    peak = omega[np.argmax(power)]
    assert abs(peak - mode_frequency(scene)) <= resolution(len(v), 0.1)
    assert abs(peak - mode_frequencies(n)[-1]) <= resolution(len(v), 0.1)


# ---------------------------------------------------------------- steady state
def test_steady_state_fires_on_plateau_not_on_ramp():
    rng = np.random.default_rng(0)
    t = np.arange(0, 10000, 10.0)
    plateau = 0.5 - 0.4 * np.exp(-t / 800)  # rises, then flat
    cs = plateau + 0.005 * rng.standard_normal((5, t.size))
    result = detect_steady_state(t, cs, window=1000, tolerance=0.01)
    assert result.reached
    assert 2000 < result.t_steady < 5000
    assert result.value_mean == pytest.approx(0.5, abs=0.005)
    assert result.value_std < 0.005
    ramp = 0.1 + 0.4 * t / t[-1] + 0.005 * rng.standard_normal((5, t.size))
    assert not detect_steady_state(t, ramp, window=1000, tolerance=0.01).reached
    with pytest.raises(ValueError, match="window"):
        detect_steady_state(t, cs, window=20000)


def measured_like(drift_per_decade, seed=0, t_end=2e4, reps=25):
    """A synthetic Cs(T) like the measured one (1D 4096 periodic, mu = 2, 25
    realizations, docs/LONG_TIME.md): a rise to 0.516 by T = 2000, then a creep of
    ``drift_per_decade`` per decade of T, realization offsets of std 0.009 and a
    slow wander (std 0.002, correlation time 5000: slopes per realization scattered
    by 0.0025 per decade, as measured), recorded every 5."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, t_end + 1, 5.0)
    rise = 0.5156 - 0.45 * np.exp(-t / 250)
    creep = drift_per_decade * np.log10(np.maximum(t, 2000) / 2000)
    phi = np.exp(-5 / 5000)
    wander = np.empty((reps, t.size))
    wander[:, 0] = rng.standard_normal(reps)
    for i in range(1, t.size):
        wander[:, i] = phi * wander[:, i - 1] + np.sqrt(1 - phi**2) * rng.standard_normal(
            reps
        )
    offsets = 0.009 * rng.standard_normal((reps, 1))
    return t, rise + creep + offsets + 0.002 * wander


def test_criterion_sees_the_measured_drift_and_passes_the_flat_record():
    from taichi_slider.observe import late_drift, window_drifts

    # The measured drift from T = 2000 to 2 10^4: 0.013 +- 0.001 per decade.
    t, drifting = measured_like(0.013)
    assert not detect_steady_state(t, drifting, window=2000, tolerance=0.01).reached
    # ... where the rule it replaced (every 2000-window changes by < 0.01) fired:
    old = window_drifts(t, drifting.mean(axis=0), 2000)
    assert np.nanmax(old[t >= 3000]) < 0.01
    report = late_drift(t, drifting)
    assert report["drifting"]
    assert report["per_decade"] == pytest.approx(0.013, abs=0.004)
    # The same noise without the creep: steady, soon after the rise.
    t, flat = measured_like(0.0)
    result = detect_steady_state(t, flat, window=2000, tolerance=0.01)
    assert result.reached
    assert result.t_steady < 6000
    # Cs_f: the plateau's level, what little of the rise's tail it spans included.
    assert result.value_mean == pytest.approx(flat[:, t >= 3000].mean(), abs=0.002)
    assert abs(result.drift) < 0.01
    assert not late_drift(t, flat)["drifting"]
    # One realization: no spread, only the tolerance on the slope.
    assert detect_steady_state(t, flat[:1], window=2000, tolerance=0.01).reached
    assert np.isnan(detect_steady_state(t, flat[:1], 2000, 0.01).drift_se)


def test_steady_state_needs_settled_flags_when_turnover_is_given():
    from taichi_slider.observe import flag_turnover

    t = np.arange(0, 4000, 10.0)
    flat_low = np.full((3, t.size), 0.01)  # the early phase: low and flat
    churning = np.full((3, t.size), 2.0)  # ... but every stuck block renewed
    settled = np.full((3, t.size), 0.01)
    assert not detect_steady_state(t, flat_low, 1000, 0.01, churning).reached
    assert detect_steady_state(t, flat_low, 1000, 0.01, settled).reached
    prev = np.array([[True, False, False, True]])
    now = np.array([[True, True, False, False]])
    np.testing.assert_allclose(flag_turnover(prev, now), [2 / 2])


def test_cluster_lifetimes_follow_identical_block_sets():
    from taichi_slider.observe import ClusterLifetimes

    tracker = ClusterLifetimes("periodic")
    frames = [
        [1, 1, 0, 0, 0, 1, 0, 0],  # t=0: clusters present from the start: untimed
        [1, 1, 0, 1, 0, 1, 0, 0],  # t=1: {3} born
        [1, 1, 0, 1, 1, 0, 0, 0],  # t=2: {3} ends (1), {3,4} born, {5} ends (untimed)
        [0, 1, 0, 1, 1, 0, 0, 1],  # t=3: {0,1} ends (untimed), {1} and {7} born
        [0, 1, 0, 0, 0, 0, 1, 1],  # t=4: {3,4} ends (2), {6,7} born, {7} ends (1)
    ]
    for t, frame in enumerate(frames):
        tracker.update(float(t), np.array([frame], dtype=bool))
    assert sorted(tracker.lifetimes().tolist()) == [1.0, 1.0, 2.0]
    assert sorted(tracker.ages().tolist()) == [0.0, 1.0]  # {6,7} and {1}
    # Periodic wrap: blocks 7 and 0 form one cluster.
    wrap = ClusterLifetimes("periodic")
    wrap.update(0.0, np.array([[1, 0, 0, 1]], dtype=bool))
    wrap.update(1.0, np.array([[1, 0, 0, 0]], dtype=bool))
    wrap.update(2.0, np.array([[1, 0, 0, 1]], dtype=bool))
    wrap.update(5.0, np.array([[0, 0, 0, 0]], dtype=bool))
    assert wrap.lifetimes().tolist() == [1.0, 3.0]
