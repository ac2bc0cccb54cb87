"""The solver contract (taichi_slider/solver.py): every solver passes these tests.

A new solver is added to ``SOLVER_CASES`` and must pass them unchanged.
"""

import numpy as np
import pytest

from taichi_slider.model.initial import State
from taichi_slider.model.scene import Scene
from taichi_slider.solvers.protocol import SimulationError, Solver
from taichi_slider.solvers.registry import SOLVERS, make_engine

#: (id, solver name or None for the table's default, scene changes)
SOLVER_CASES = [
    ("taichi-verlet", None, {"integrator": "verlet"}),
    ("taichi-rk4", None, {"integrator": "rk4"}),
    ("taichi-verlet-2d", None, {"integrator": "verlet", "dim": 2, "size": 8}),
    ("exact", None, {"integrator": "exact"}),
    ("exact-2d", None, {"integrator": "exact", "dim": 2, "size": 6, "bc": "fixed"}),
    ("exact-reference", "exact-reference", {"integrator": "exact", "bc": "free"}),
    ("reference-verlet", "reference", {"integrator": "verlet"}),
    ("reference-rk4", "reference", {"integrator": "rk4", "bc": "free"}),
    # Verlet to T = 2.5 (step 50 of 100), the exact solver after.
    ("hybrid", "hybrid", {"integrator": "verlet", "exact_from": 2.5}),
    ("hybrid-steady", "hybrid", {"integrator": "rk4", "exact_from": "steady"}),
]

BASE = dict(
    dim=1,
    size=24,
    bc="periodic",
    mu=2.0,
    dt=0.05,
    t_end=10.0,
    realizations=3,
    record_interval=1.0,
)


@pytest.fixture(params=SOLVER_CASES, ids=[c[0] for c in SOLVER_CASES])
def case(request, ts):
    _, solver, changes = request.param
    scene = Scene(**{**BASE, **changes})
    return scene, (lambda state=None: make_engine(scene, state=state, solver=solver))


def test_every_registered_solver_has_a_case():
    named = {
        c[1] or ("exact" if c[2]["integrator"] == "exact" else "taichi")
        for c in SOLVER_CASES
    }
    assert named == set(SOLVERS)


def test_conforms_to_the_protocol(case):
    scene, make = case
    solver = make()
    assert isinstance(solver, Solver)
    assert solver.scene == scene and solver.steps_done == 0 and solver.time == 0
    assert isinstance(solver.arch, str) and isinstance(solver.stepping, str)
    assert solver.dt == pytest.approx(scene.dt)


def test_advance_moves_the_clock_by_whole_units(case):
    scene, make = case
    solver = make()
    solver.compile()
    solver.advance(7)
    solver.advance(13)
    assert solver.steps_done == 20
    assert solver.time == pytest.approx(20 * scene.dt, rel=1e-12)


def test_one_clock_time_is_t0_plus_steps_times_dt(case):
    scene, make = case
    solver = make()
    state = solver.get_state()
    solver.set_state(state, time=3.0)
    for _ in range(10):
        solver.advance(1)
    # Written once, never accumulated: ten steps of 1 read as t0 + 10 dt exactly.
    assert solver.steps_done == 10
    assert solver.time == 3.0 + 10 * scene.dt


def test_a_new_step_is_a_restart_that_keeps_the_past(case):
    scene, make = case
    solver = make()
    solver.advance(20)
    before = solver.time
    with pytest.raises(AttributeError):
        solver.dt = scene.dt / 5  # no setter: it would rewrite the clock's past
    assert solver.time == before
    solver.set_state(solver.get_state(), time=before, dt=scene.dt / 5)
    assert (solver.dt, solver.time, solver.steps_done) == (scene.dt / 5, before, 0)
    assert solver.scene == scene.replace(dt=scene.dt / 5)
    solver.advance(5)
    assert solver.time == pytest.approx(before + scene.dt, rel=1e-12)


def test_advance_refuses_what_is_not_a_whole_number_of_steps(case):
    _, make = case
    solver = make()
    for bad in (-1, 2.5, "3", True):
        with pytest.raises(ValueError, match="n_steps"):
            solver.advance(bad)
    assert solver.steps_done == 0


def test_state_shapes_and_round_trip(case):
    scene, make = case
    solver = make()
    solver.advance(10)
    state = solver.get_state()
    for array in (state.x, state.v, state.slipping):
        assert array.shape == scene.shape
    assert state.slipping.dtype == bool
    assert np.array_equal(solver.get_slipping(), state.slipping)
    assert np.all(state.v[~state.slipping] == 0)
    other = make()
    other.set_state(state, time=solver.time)
    again = other.get_state()
    assert np.allclose(again.x, state.x, rtol=0, atol=1e-12)
    assert np.array_equal(again.slipping, state.slipping)
    assert other.time == pytest.approx(solver.time)


def test_measure_block_energy_and_flows(case):
    scene, make = case
    solver = make()
    energy, stuck = solver.measure()
    assert energy.shape == stuck.shape == (scene.realizations,)
    assert energy.dtype == np.float64
    assert np.all((stuck >= 0) & (stuck <= 1))
    blocks = solver.block_energy()
    assert blocks.shape == scene.shape
    assert np.allclose(
        blocks.reshape(scene.realizations, -1).sum(axis=1), energy, rtol=1e-6
    )
    work, lost = solver.energy_flows()
    assert work.shape == lost.shape == (scene.realizations,)
    assert np.all(work == 0) and np.all(lost == 0)
    solver.advance(100)
    assert np.allclose(solver.measure()[0], energy, rtol=2e-2)  # conserved


def test_advance_sampled_samples_what_advance_and_measure_give(case):
    scene, make = case
    solver, twin = make(), make()
    solver.compile()
    steps = [3, 4, 9, 20]
    samples = solver.advance_sampled(steps, flows=True, flags=True)
    assert samples.energy.shape == samples.stuck.shape == (4, scene.realizations)
    assert samples.slipping.shape == (4, *scene.shape)
    for k, step in enumerate(steps):
        twin.advance(step - twin.steps_done)
        e, c = twin.measure()
        w, d = twin.energy_flows()
        assert samples.times[k] == twin.time
        for got, want in zip(
            (samples.energy, samples.stuck, samples.work, samples.dissipated), (e, c, w, d)
        ):
            assert np.array_equal(got[k], want)
        assert np.array_equal(samples.slipping[k], twin.get_slipping())
    assert solver.steps_done == 20 and solver.time == twin.time
    assert np.array_equal(solver.get_state().x, twin.get_state().x)
    bare = solver.advance_sampled([21])
    assert bare.work is None and bare.dissipated is None and bare.slipping is None
    for bad in ([21], [25, 25], [30, 26], [22.5]):
        with pytest.raises(ValueError, match="steps"):
            solver.advance_sampled(bad)
    assert solver.steps_done == 21


def test_check_finite_names_the_realization(case):
    _, make = case
    solver = make()
    energy = solver.measure()[0]
    energy[1] = np.nan
    with pytest.raises(SimulationError, match=r"\[1\]"):
        solver.check_finite(energy)


def test_checkpoint_restore_continues_the_same_trajectory(case):
    scene, make = case
    solver = make()
    solver.advance(40)
    data = {k: np.array(v) for k, v in solver.checkpoint().items()}
    solver.advance(60)
    expected = solver.get_state()
    other = make()
    other.restore(data)
    assert other.steps_done == 40
    other.advance(60)
    got = other.get_state()
    exact = scene.integrator == "exact"  # restarts from its state: equal to rounding
    for name in ("x", "v"):
        a, b = getattr(expected, name), getattr(got, name)
        assert np.allclose(a, b, rtol=0, atol=1e-9) if exact else np.array_equal(a, b)
    assert np.array_equal(expected.slipping, got.slipping)
    assert other.time == pytest.approx(solver.time)


def test_make_engine_refuses_a_solver_that_cannot_run_the_integrator(ts):
    scene = Scene(**BASE)
    with pytest.raises(ValueError, match="exact solver needs"):
        make_engine(scene, solver="exact")
    with pytest.raises(ValueError, match="cannot run integrator 'exact'"):
        make_engine(scene.replace(integrator="exact"), solver="reference")
    with pytest.raises(ValueError, match="allowed"):
        make_engine(scene, solver="magic")


def test_render_and_simulate_run_every_integrator_through_the_contract(ts, tmp_path):
    from taichi_slider.render import RenderSpec, render
    from taichi_slider.run.simulate import simulate

    for integrator in ("verlet", "rk4", "exact"):
        scene = Scene(**{**BASE, "integrator": integrator})
        run = simulate(scene)
        assert run.t[-1] == pytest.approx(scene.t_end)
        path = render(scene, RenderSpec(columns=8), tmp_path / f"{integrator}.png")
        assert path.is_file()
    state = State(np.zeros((3, 24)), np.zeros((3, 24)), np.zeros((3, 24), bool))
    assert make_engine(Scene(**BASE), state=state).measure()[0].tolist() == [0, 0, 0]
