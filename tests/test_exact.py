"""The semianalytical ("exact") integrator: exact solutions, events, invariants."""

import math

import numpy as np
import pytest

from taichi_slider import Scene, State
from taichi_slider.model.initial import mode_frequency
from taichi_slider.model.lattice import force
from taichi_slider.solvers.exact.plain import ExactEngine, neighbour_table
from taichi_slider.solvers.reference import ReferenceEngine


def exact_scene(**kw):
    base = dict(integrator="exact", dt=0.5, t_end=10.0)
    base.update(kw)
    return Scene(**base)


def one_block(x0, v0):
    scene = exact_scene(dim=1, size=1, bc="fixed")
    return scene, State(np.array([[x0]]), np.array([[v0]]), np.array([[True]]))


@pytest.mark.parametrize("dim,size,mode", [(1, 14, 8), (2, 7, 3)])
def test_cluster_mode_is_exact_after_long_time(dim, size, mode):
    scene = exact_scene(
        dim=dim, size=size, bc="fixed", initial="mode", mode_size=mode, dt=1.0, t_end=1000
    )
    engine = ExactEngine(scene)
    start = engine.get_state()
    engine.advance(1000)
    final = engine.get_state()
    omega = mode_frequency(scene)
    np.testing.assert_allclose(final.x, start.x * math.cos(omega * 1000), atol=1e-11)
    assert engine.event_counts["stick"] == engine.event_counts["slip"] == 0
    assert (final.slipping == start.slipping).all()


def test_single_block_between_walls_sticks_at_its_turning_point():
    # x'' = -2x: amplitude A = sqrt(x0^2 + v0^2/2); |F| = 2A < 1 there, so it sticks.
    x0, v0 = 0.3, 0.5
    amplitude = math.sqrt(x0**2 + v0**2 / 2)
    t_turn = (math.pi / 2 - math.atan2(-v0 / math.sqrt(2), x0) * -1) / math.sqrt(2)
    scene, state = one_block(x0, v0)
    engine = ExactEngine(scene, state=state)
    e0, _ = engine.measure()
    engine.advance(20)  # T = 10
    final = engine.get_state()
    assert not final.slipping[0, 0]
    assert final.x[0, 0] == pytest.approx(amplitude, abs=1e-12)
    assert final.v[0, 0] == 0
    e1, stuck = engine.measure()
    assert e1[0] == pytest.approx(e0[0], rel=1e-13)
    assert stuck[0] == 1.0
    assert engine.event_counts["stick"] == 1
    assert 0 < t_turn < 10


def test_single_block_over_the_threshold_never_sticks():
    scene, state = one_block(0.8, 0.0)  # |F| = 1.6 at every turning point
    engine = ExactEngine(scene, state=state)
    engine.advance(20)
    final = engine.get_state()
    assert final.slipping[0, 0]
    assert final.x[0, 0] == pytest.approx(0.8 * math.cos(math.sqrt(2) * 10), abs=1e-12)


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize("dim,size", [(1, 48), (2, 6)])
def test_energy_is_conserved_to_rounding_through_many_events(dim, size, bc):
    scene = exact_scene(
        dim=dim, size=size, bc=bc, mu=2.0, realizations=2, seed=1, t_end=30.0, dt=1.0
    )
    engine = ExactEngine(scene)
    e0, _ = engine.measure()
    engine.advance(30)
    e1, _ = engine.measure()
    counts = engine.event_counts
    assert counts["stick"] > 5 and counts["slip"] > 5
    np.testing.assert_allclose(e1, e0, rtol=1e-12)
    state = engine.get_state()
    assert (state.v[~state.slipping] == 0).all()
    # Stuck blocks hold: |F| <= 1 (to the slip margin) wherever a block is stuck.
    f = force(state.x, bc, dim)
    assert (np.abs(f[~state.slipping]) <= 1 + 1e-9).all()


def test_fine_rk4_converges_to_it_before_chaos():
    # The time-stepping rules start a slip up to one step late, so RK4 differs from
    # the exact trajectory by O(dt) (the constant depends on where in its step each
    # event falls): a quarter of the time step gives well under two thirds the difference.
    scene = exact_scene(dim=1, size=64, bc="periodic", mu=2.0, seed=0, dt=0.5, t_end=4)
    engine = ExactEngine(scene)
    engine.advance(6)  # T = 3
    state = engine.get_state()
    counts = engine.event_counts
    assert counts["stick"] >= 1 and counts["slip"] >= 5
    errors = []
    for dt in (0.002, 0.0005):
        reference = ReferenceEngine(scene.replace(integrator="rk4", dt=dt))
        reference.step(int(round(3 / dt)))
        assert (state.slipping == reference.slipping).all()
        errors.append(np.abs(state.x - reference.x).max())
    assert errors[1] < 1e-3
    assert errors[1] < 0.6 * errors[0]


def test_neighbour_table_matches_the_force_of_the_lattice():
    rng = np.random.default_rng(0)
    for dim, size in [(1, 1), (1, 2), (1, 5), (2, 1), (2, 2), (2, 4)]:
        for bc in ("periodic", "fixed", "free"):
            nbr = neighbour_table(dim, size, bc)
            x = rng.standard_normal(size**dim)
            own = np.arange(x.size)[:, None]
            valid = (nbr >= 0) & (nbr != own)
            degree = ((nbr == -1) | valid).sum(axis=1)
            f = np.where(valid, x[np.where(valid, nbr, 0)], 0).sum(axis=1) - degree * x
            expected = force(x.reshape((1,) + (size,) * dim), bc, dim).reshape(-1)
            np.testing.assert_allclose(
                f, expected, atol=1e-12, err_msg=f"{dim} {size} {bc}"
            )


def test_simulate_and_set_state_with_the_exact_integrator(tmp_path):
    from taichi_slider import simulate
    from taichi_slider.run.simulate import Run

    scene = exact_scene(
        dim=1,
        size=32,
        bc="fixed",
        mu=2.0,
        realizations=2,
        t_end=5,
        dt=0.5,
        record_interval=1.0,
    )
    run = simulate(scene)
    assert run.t.tolist() == [0, 1, 2, 3, 4, 5]
    assert run.energy_relative_change < 1e-12
    assert run.info["stepping"] == "events" and run.info["events"]["searches"] > 0
    loaded = Run.load(run.save(tmp_path / "run"))
    assert loaded.scene.integrator == "exact"
    engine = ExactEngine(scene)
    engine.set_state(run.state, time=5.0)
    assert engine.time == 5.0
    np.testing.assert_allclose(engine.measure()[0], run.energy[:, -1], rtol=1e-13)


def test_scene_rules_for_the_exact_integrator():
    with pytest.raises(ValueError, match="dtype.*float64"):
        exact_scene(dtype="f32")
    scene = exact_scene(dt=50.0, t_end=100.0)  # no stability limit
    assert scene.stability_limit == math.inf
    with pytest.raises(ValueError, match="integrator"):
        ExactEngine(scene.replace(integrator="verlet", dt=0.1))
