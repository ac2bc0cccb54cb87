"""The exact solver's series tier (solvers/exact/series.py) against the reference: the
same events in the same order, times to 1e-9, the state to 1e-9, energy to 1e-12, on
every boundary, in 2D (its default there) and in 1D (on request)."""

import math

import numpy as np
import pytest
from test_exact_fast import exact_scene, first_disagreement, reference_engine

import taichi_slider.solvers.exact.search as exact_search
from taichi_slider.model.lattice import total_energy
from taichi_slider.solvers.exact import series
from taichi_slider.solvers.exact.engine import FastExactEngine
from taichi_slider.solvers.exact.lattice import LoopLattice

pytestmark = pytest.mark.skipif(not exact_search.AVAILABLE, reason="needs numba")


def series_engine(scene, plan=series.AUTO, **kw):
    """The exact engine on the series tier, every base step on ``plan``."""
    engine = FastExactEngine(scene, log_events=True, series=True, **kw)
    for lattice in engine.lattices:
        if isinstance(lattice, series.SeriesLattice):
            lattice.plan = plan
    return engine


def agree(scene, t, min_events, **kw):
    """The series tier on each of its plans (local corrections, a fresh expansion
    at every event, the cheaper) against one reference run."""
    ref = reference_engine(scene)
    ref.advance(int(t / scene.dt))
    b = ref.get_state()
    for plan in (series.LOCAL, series.PLAIN, series.AUTO):
        fast = series_engine(scene, plan, **kw)
        fast.advance(int(t / scene.dt))
        for r in range(scene.realizations):
            log_fast, log_ref = fast.event_log(r), ref.lattices[r].log
            assert len(log_ref) >= min_events
            assert first_disagreement(log_ref, log_fast) is None, (plan, r)
        a = fast.get_state()
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.v, b.v, rtol=0, atol=1e-9)
        assert np.array_equal(a.slipping, b.slipping)
        np.testing.assert_allclose(fast.measure()[0], ref.measure()[0], rtol=1e-12)
    return fast


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
def test_local_corrections_follow_fresh_expansions_on_a_larger_lattice(bc):
    """40 x 40 (the reference is slow there): each event's correction on its ball
    against a fresh expansion at every event, event for event; the plan of least
    cost is the local one, a base expansion for many events."""
    scene = exact_scene(dim=2, size=40, bc=bc, mu=2.5, seed=2)
    local = series_engine(scene, series.LOCAL)
    plain = series_engine(scene, series.PLAIN)
    auto = series_engine(scene)
    for engine in (local, plain, auto):
        engine.advance(6)
    log_plain = plain.event_log(0)
    assert len(log_plain) > 300
    assert first_disagreement(log_plain, local.event_log(0)) is None
    assert first_disagreement(log_plain, auto.event_log(0)) is None
    np.testing.assert_allclose(local.get_state().x, plain.get_state().x, atol=1e-9)
    np.testing.assert_allclose(local.get_state().v, plain.get_state().v, atol=1e-9)
    np.testing.assert_allclose(local.measure()[0], plain.measure()[0], rtol=1e-12)
    counts = auto.lattices[0].counts
    assert counts["expansions"] * 4 < counts["stick"] + counts["slip"]


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize(
    "size,mu,seed", [(6, 2.0, 1), (9, 2.5, 3), (8, 1.0, 5), (7, 4.0, 8)]
)
def test_2d_agrees_with_the_reference_event_for_event(size, mu, seed, bc):
    scene = exact_scene(dim=2, size=size, bc=bc, mu=mu, realizations=2, seed=seed)
    fast = agree(scene, 20.0, 10)
    assert all(isinstance(lat, series.SeriesLattice) for lat in fast.lattices)


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
def test_1d_on_request_agrees_with_the_reference(bc):
    scene = exact_scene(dim=1, size=48, bc=bc, realizations=2, seed=7)
    agree(scene, 30.0, 20)


def test_2d_defaults_to_the_series_and_1d_to_the_modal_loop():
    two = FastExactEngine(exact_scene(dim=2, size=4, bc="fixed"))
    assert isinstance(two.lattices[0], series.SeriesLattice)
    modes = FastExactEngine(exact_scene(dim=2, size=4, bc="fixed"), series=False)
    assert not isinstance(modes.lattices[0], series.SeriesLattice)
    one = FastExactEngine(exact_scene(dim=1, size=16, bc="fixed"))
    assert isinstance(one.lattices[0], LoopLattice)
    numpy_only = FastExactEngine(exact_scene(dim=2, size=4, bc="fixed"), compiled=False)
    assert not isinstance(numpy_only.lattices[0], series.SeriesLattice)


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
def test_energy_is_conserved_to_rounding_through_a_2d_transient(bc):
    scene = exact_scene(dim=2, size=16, bc=bc, mu=2.5, seed=4, t_end=40.0)
    engine = FastExactEngine(scene)
    e0 = total_energy(engine.get_state().x, engine.get_state().v, bc, 2)
    engine.advance(40)
    counts = engine.event_counts
    assert counts["stick"] + counts["slip"] > 200  # a transient's worth of events
    state = engine.get_state()
    e1 = total_energy(state.x, state.v, bc, 2)
    np.testing.assert_allclose(e1, e0, rtol=1e-12)
    # What the engine records is the state's energy, to rounding.
    np.testing.assert_allclose(engine.measure()[0], e1, rtol=1e-14)


def test_recording_in_one_call_equals_recording_step_by_step():
    scene = exact_scene(dim=2, size=10, bc="periodic", mu=2.5, seed=6, realizations=2)
    batched = FastExactEngine(scene)
    assert batched.samples_at_once
    samples = batched.advance_sampled(range(1, 21), flags=True)
    stepped = FastExactEngine(scene)
    for k in range(20):
        stepped.advance(1)
        energy, stuck = stepped.measure()
        assert np.array_equal(samples.energy[k], energy)  # the same bits
        assert np.array_equal(samples.stuck[k], stuck)
        assert np.array_equal(samples.slipping[k], stepped.get_slipping())
    assert np.array_equal(batched.get_state().x, stepped.get_state().x)


@pytest.mark.parametrize("plan", [series.LOCAL, series.PLAIN])
def test_a_run_recording_every_unit_takes_the_steps_of_one_long_advance(plan):
    # A sample's time inside a base step is read from the series and the step goes
    # on: the same expansions, events and state to the bit as one call to the end.
    scene = exact_scene(dim=2, size=12, bc="periodic", mu=2.5, seed=6)
    long = series_engine(scene, plan)
    long.advance(30)
    stepped = series_engine(scene, plan)
    for _ in range(30):
        stepped.advance(1)
    a, b = long.lattices[0], stepped.lattices[0]
    assert a.counts == b.counts and a.counts["stick"] + a.counts["slip"] > 50
    assert a.log == b.log
    for got, want in zip(b.state(), a.state(), strict=True):
        assert np.array_equal(got, want)


def test_a_lattice_with_nothing_slipping_waits_without_work():
    scene = exact_scene(dim=2, size=5, bc="fixed", mu=2.0)
    engine = FastExactEngine(scene)
    lattice = engine.lattices[0]
    x = np.full(25, 0.1)  # |F| <= 0.4 everywhere: nothing slips
    lattice.x[:] = x
    lattice.v[:] = 0.0
    lattice.slip[:] = False
    lattice.advance_to(100.0)
    assert lattice.t == 100.0 and lattice.counts["stick"] == lattice.counts["slip"] == 0
    assert np.array_equal(lattice.x, x)


@pytest.mark.parametrize("h", [1e-3, 0.01, 0.1, 0.5, 1.0])
@pytest.mark.parametrize("dim", [1, 2])
def test_the_order_makes_the_remainder_of_a_unit_series_rounding(h, dim):
    m = series.order_for(h, dim)
    assert series.MIN_ORDER <= m <= series.MAX_ORDER
    w = math.sqrt(4.0 * dim)
    if m < series.MAX_ORDER:
        assert (w * h) ** (m + 1) / math.factorial(m + 1) < series.TAIL
    # and the step keeps the bound it was given
    below, top = w ** (m - 1) / math.factorial(m - 1), w**m / math.factorial(m)
    step = series.step_for(m, below, top, 1.0, 1.0, h, dim)
    assert 0 < step <= h


def test_a_single_mode_is_followed_to_rounding_over_long_steps():
    # One block between two walls, slipping from X = 0.9 (|F| = 1.8 > 1) at rest:
    # X(T) = 0.9 cos(sqrt 2 T) until it sticks where V = 0 with |F| < 1 -- never,
    # since |F| = 2 |X| = 1.8 at every turning point; so it oscillates for ever.
    nbr = np.array([[-1, -1]])
    lattice = series.SeriesLattice(
        np.array([0.9]), np.zeros(1), np.array([True]), nbr, 1, 0.0, 0.1
    )
    for t in (0.37, 5.0, 50.0, 200.0):
        lattice.advance_to(t)
        x, v, _ = lattice.state()
        w = math.sqrt(2.0)
        assert abs(x[0] - 0.9 * math.cos(w * t)) < 1e-12
        assert abs(v[0] + 0.9 * w * math.sin(w * t)) < 1e-12
    assert lattice.counts["stick"] == 0


def test_warm_up_runs():
    series.warm_up()
