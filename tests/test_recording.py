"""Recording at once: a run of the exact solver records its samples through
``advance_sampled`` (each realization through all the samples in one compiled call),
and records exactly what it recorded sample by sample.  The energy it records is
each lattice's from its clusters' modal invariants (``loop._energy_now``), equal to
the energy of the state to 1e-12 relative."""

import numpy as np
import pytest

from taichi_slider import Scene, UntilSteady, simulate
from taichi_slider.model.lattice import total_energy
from taichi_slider.run.loop import Loop
from taichi_slider.solvers.exact import engine as exact_engine
from taichi_slider.solvers.exact.lattice import LoopLattice
from taichi_slider.solvers.exact.modes import neighbour_table
from taichi_slider.solvers.registry import make_engine

pytest.importorskip("numba")

SERIES = ("t", "energy", "stuck_fraction")


def exact(**changes) -> Scene:
    base = dict(
        dim=1,
        size=64,
        bc="periodic",
        mu=2.0,
        dt=1.0,
        t_end=40.0,
        realizations=2,
        seed=3,
        integrator="exact",
    )
    return Scene(**{**base, **changes})


def sample_by_sample(engine) -> None:
    """An observer: the run then samples one by one, as before (the old path)."""


def assert_same_runs(a, b) -> None:
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and x.dtype == y.dtype
        assert np.array_equal(x, y), name  # bit for bit, not approx
    for name in ("x", "v", "slipping"):
        assert np.array_equal(getattr(a.state, name), getattr(b.state, name))


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"bc": "fixed", "realizations": 3},
        {"bc": "free", "realizations": 1},
        {"record_interval": 3.0, "t_end": 41.0},  # a last sample off the grid
        {"mu": 1.5, "realizations": 5, "size": 33},
    ],
    ids=["periodic", "fixed-3", "free-1", "interval-3", "mu-1.5-r5"],
)
def test_a_run_records_the_same_series_at_once_as_sample_by_sample(ts, changes):
    scene = exact(**changes)
    at_once = simulate(scene)
    one_by_one = simulate(scene, on_record=sample_by_sample)
    assert at_once.t.size == one_by_one.t.size > 10
    assert_same_runs(at_once, one_by_one)


def test_the_run_goes_through_advance_sampled(ts, monkeypatch):
    calls = []
    advance_to = LoopLattice.advance_to

    def counted(self, t):
        if self.slipping.size == 64:  # not compile()'s warm-up lattice
            calls.append(t)
        advance_to(self, t)

    monkeypatch.setattr(LoopLattice, "advance_to", counted)
    scene = exact(t_end=30.0)
    simulate(scene)
    assert calls == []  # every sample came from advance_sampled
    simulate(scene, on_record=sample_by_sample)
    assert len(calls) == 30 * scene.realizations  # the old path: one per sample


def test_until_steady_records_the_same_turnover_and_stops_alike(ts):
    scene = exact(t_end=20.0, realizations=3, size=48)
    until = UntilSteady(window=10.0, t_cap=60.0, check_every=5.0, tolerance=0.5)
    a = simulate(scene, until_steady=until)
    b = simulate(scene, until_steady=until, on_record=sample_by_sample)
    assert_same_runs(a, b)
    assert a.info["steady"] == b.info["steady"]
    assert a.t[-1] > scene.t_end  # went on past t_end, checking as it went


def test_a_checkpointed_and_resumed_run_records_alike(ts, tmp_path):
    scene = exact(t_end=30.0)
    path = tmp_path / "ckpt.npz"
    a = simulate(scene, checkpoint=path, checkpoint_every=7.0)
    assert path.exists()
    b = simulate(scene, on_record=sample_by_sample)
    assert_same_runs(a, b)
    # From the last checkpoint (T = 28): the rest of the record is the same; the
    # restart recomputes the modes, so the state agrees to rounding only.
    resumed = simulate(scene, checkpoint=path, checkpoint_every=7.0)
    assert resumed.info["resumed_from_checkpoint"]
    assert np.array_equal(resumed.t, a.t)
    assert np.array_equal(resumed.stuck_fraction, a.stuck_fraction)
    np.testing.assert_allclose(resumed.energy, a.energy, rtol=1e-12)


def test_a_run_with_a_progress_bar_records_alike(ts):
    scene = exact(t_end=250.0, realizations=1)
    assert_same_runs(simulate(scene, progress=True), simulate(scene))


def test_samples_stop_at_checks_checkpoints_and_one_percent_with_a_bar(ts):
    scene = exact(t_end=1000.0, record_interval=2.0)
    engine = make_engine(scene)
    from taichi_slider.run.record import Recorder, Schedule

    schedule = Schedule.of(scene, None, None)
    loop = Loop(engine, Recorder(scene, False), schedule, None, None, 0.0)
    assert loop._sample_steps(schedule.limit(0, False), False) == list(range(2, 1001, 2))
    assert loop._sample_steps(schedule.limit(0, False), True) == list(range(2, 11, 2))
    loop.next_ckpt, loop.ckpt = 7, object()
    assert loop._sample_steps(1000, False) == [2, 4, 6, 8]  # the first at or after 7
    assert loop._sample_steps(5, False) == [2, 4, 5]  # and the limit itself


def test_advance_sampled_equals_advance_and_measure_with_flags(ts):
    scene = exact(bc="fixed", realizations=3)
    a, b = make_engine(scene), make_engine(scene)
    steps = [1, 2, 5, 6, 7, 19, 40]
    samples = a.advance_sampled(steps, flows=True, flags=True)
    assert samples.energy.shape == samples.stuck.shape == (len(steps), 3)
    assert samples.slipping.shape == (len(steps), 3, 64)
    for k, step in enumerate(steps):
        b.advance(step - b.steps_done)
        e, c = b.measure()
        assert samples.times[k] == b.time
        assert np.array_equal(samples.energy[k], e)
        assert np.array_equal(samples.stuck[k], c)
        assert np.array_equal(samples.slipping[k], b.get_slipping())
        assert not samples.work[k].any() and not samples.dissipated[k].any()
    assert a.steps_done == b.steps_done == 40
    assert np.array_equal(a.get_state().x, b.get_state().x)


def test_advance_sampled_goes_in_parts_within_its_memory_bound(ts, monkeypatch):
    scene = exact()
    a, b = make_engine(scene), make_engine(scene)
    monkeypatch.setattr(exact_engine, "SAMPLE_BYTES", 3 * 2 * 16)  # 3 a part
    parts = []
    sampled = exact_engine.FastExactEngine._sampled

    def counted(self, todo, flags):
        parts.append(todo.size)
        return sampled(self, todo, flags)

    monkeypatch.setattr(exact_engine.FastExactEngine, "_sampled", counted)
    many = a.advance_sampled(range(1, 11))
    assert parts == [3, 3, 3, 1]
    monkeypatch.setattr(exact_engine, "SAMPLE_BYTES", 1 << 30)
    once = b.advance_sampled(range(1, 11))
    assert np.array_equal(many.energy, once.energy)
    assert np.array_equal(many.stuck, once.stuck)


def test_two_realizations_run_at_the_same_time_on_two_cores(ts, monkeypatch):
    import threading

    engine = make_engine(exact(realizations=2))
    engine._cores = 2
    both = threading.Barrier(2, timeout=30)  # broken unless both run at once
    sampled = LoopLattice.advance_sampled

    def meet(self, *args):
        both.wait()
        sampled(self, *args)

    monkeypatch.setattr(LoopLattice, "advance_sampled", meet)
    engine.advance_sampled([1, 2, 3])
    assert engine.steps_done == 3


@pytest.mark.parametrize(
    "bad", [[0], [3, 3], [5, 4], [2.5], [-1]], ids=["now", "twice", "back", "half", "neg"]
)
def test_advance_sampled_refuses_steps_that_do_not_increase(ts, bad):
    engine = make_engine(exact())
    with pytest.raises(ValueError):
        engine.advance_sampled(bad)
    assert engine.steps_done == 0


def test_no_samples_is_an_empty_record(ts):
    engine = make_engine(exact())
    samples = engine.advance_sampled([], flags=True)
    assert samples.times.shape == (0,) and samples.energy.shape == (0, 2)
    assert samples.slipping.shape == (0, 2, 64) and engine.steps_done == 0


#: What the recorded energy may differ by from the energy of the state (relative).
ENERGY_RTOL = 1e-12


def state_energy(engine) -> np.ndarray:
    """The energy of the engine's state, block by block (the old record)."""
    state = engine.get_state()
    return total_energy(state.x, state.v, engine.scene.bc, engine.scene.dim)


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"bc": "fixed", "realizations": 3},
        {"bc": "free", "realizations": 3},
        {"mu": 1.5, "size": 33, "realizations": 3},
    ],
    ids=["periodic", "fixed", "free", "mu-1.5"],
)
def test_the_recorded_energy_is_the_states_to_rounding(ts, changes):
    scene = exact(**changes, t_end=60.0)
    engine = make_engine(scene)
    assert engine.samples_at_once
    samples = engine.advance_sampled(range(1, 61))
    twin = make_engine(scene)
    for k in range(60):
        twin.advance(1)
        e = state_energy(twin)
        np.testing.assert_allclose(samples.energy[k], e, rtol=ENERGY_RTOL, atol=0)
        assert np.array_equal(twin.measure()[0], samples.energy[k])  # to the bit
    assert np.array_equal(engine.get_state().x, twin.get_state().x)


def lattice_of(x, v, slipping, bc):
    nbr = neighbour_table(1, len(x), bc)
    return LoopLattice(
        np.array(x, dtype=float),
        np.array(v, dtype=float),
        np.array(slipping),
        nbr,
        bc == "periodic",
        0.0,
        0.05,
        16.0,
        1e-9,
    )


@pytest.mark.parametrize(
    "bc, slipping",
    [
        ("periodic", [True] * 6),  # a ring: a zero mode
        ("free", [True] * 6),  # both ends free: a zero mode
        ("free", [True, True, True, False, False, False]),  # free - held
        ("free", [False, False, True, True, True, True]),  # held - free
        ("fixed", [True, True, False, True, True, True]),  # walls at both ends
        ("periodic", [False, True, True, True, False, True]),  # held - held
    ],
    ids=["ring", "free-free", "free-held", "held-free", "walls", "held-held"],
)
def test_every_kind_of_cluster_has_the_energy_of_its_state(ts, bc, slipping):
    """Each kind of end, its springs at X_eq counted once: the energy from the
    invariants against the state's, at times between the events (the clusters
    start with velocities and off their equilibria; none sticks this early)."""
    x = [0.31, -0.22, 0.45, 0.1, -0.37, 0.28]
    v = [0.2, -0.1, 0.05, 0.3, -0.25, 0.15]
    lattice = lattice_of(x, v, slipping, bc)
    for t in (0.0, 0.013, 0.021, 0.034):
        lattice.advance_to(t)
        xs, vs, _ = lattice.state()
        want = total_energy(xs[None], vs[None], bc, 1)[0]
        assert lattice.energy() == pytest.approx(want, rel=ENERGY_RTOL, abs=0)
    assert lattice.counts["stick"] + lattice.counts["slip"] == 0  # between events


def test_a_non_finite_sample_stops_the_run_at_the_first_one(ts, monkeypatch):
    from taichi_slider.solvers.protocol import SimulationError

    engine = make_engine(exact(realizations=3))
    sampled = LoopLattice.advance_sampled
    lattices = list(engine.lattices)

    def spoiled(self, times, energy, slipping, flags):
        sampled(self, times, energy, slipping, flags)
        if self is lattices[1]:
            energy[3:] = np.nan  # from the fourth sample on (T = 4)

    monkeypatch.setattr(LoopLattice, "advance_sampled", spoiled)
    with pytest.raises(SimulationError, match=r"realization\(s\) \[1\] at T = 4 "):
        engine.advance_sampled(range(1, 9))
