"""Driver plate and dynamic friction: exact limits, energy balance, options off = plain."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from taichi_slider import Scene, State
from taichi_slider.model.initial import mode_frequency
from taichi_slider.model.lattice import applied_force

GOLDEN = Path(__file__).parent / "data" / "golden_plain.json"


def single_block(ts, x0, dt, t_end, **options):
    """One block; bc fixed (walls: omega^2 = 2) unless the options say otherwise."""
    kw = dict(dim=1, size=1, bc="fixed", dt=dt, t_end=t_end, integrator="verlet")
    kw.update(options)
    scene = Scene(**kw)
    state = State(np.array([[x0]]), np.zeros((1, 1)), np.array([[True]]))
    return scene, ts.Engine(scene, state=state)


def test_options_off_reproduce_the_plain_engine_bit_for_bit(ts):
    # Fingerprints written by tests/golden_plain.py with the engine before the
    # options existed; a scene with every option off must run the very same code.
    import hashlib

    from golden_plain import cpu_model

    golden = json.loads(GOLDEN.read_text())
    for entry in golden["cases"]:
        scene = Scene(
            mu=2.0,
            dt=0.05,
            t_end=entry["steps"] * 0.05,
            realizations=3,
            seed=5,
            **entry["case"],
        )
        engine = ts.Engine(scene)
        engine.advance(entry["steps"])
        state = engine.get_state()
        energy, _ = engine.measure()
        if cpu_model() == golden["cpu"]:
            digest = hashlib.sha256()
            for a in (state.x, state.v, state.slipping.astype(np.uint8)):
                digest.update(np.ascontiguousarray(a).tobytes())
            assert digest.hexdigest() == entry["sha256"], entry["case"]
        # On another CPU the compiler may contract a fast-math sum differently: one
        # ulp in one block of a step, which the chaotic dynamics grow over 400 steps
        # (to ~5e-6 of x_sum in the f32 RK4 case on an AMD EPYC against the Intel
        # record).  f64 keeps to rounding; f32 to what 400 steps make of one ulp.
        rel = 1e-6 if entry["case"]["dtype"] == "f64" else 1e-4
        np.testing.assert_allclose(energy, entry["energy"], rtol=1e-6)
        assert float(np.sum(state.x, dtype=np.float64)) == pytest.approx(
            entry["x_sum"], rel=rel
        )


def test_single_free_block_on_a_stationary_plate_oscillates_at_sqrt_k(ts):
    k, amplitude = 4.0, 0.6  # |F| = k A = 2.4 > 1: never sticks
    scene, engine = single_block(ts, amplitude, 0.002, 20.0, bc="free", k_plate=k)
    engine.advance(scene.n_steps)
    state = engine.get_state()
    assert state.slipping[0, 0]
    expected = amplitude * math.cos(math.sqrt(k) * 20.0)
    assert state.x[0, 0] == pytest.approx(expected, abs=1e-4)
    energy, _ = engine.measure()
    assert energy[0] == pytest.approx(0.5 * k * amplitude**2, rel=1e-5)  # Verlet


@pytest.mark.parametrize("integrator", ["verlet", "rk4"])
def test_cluster_mode_with_a_plate_has_frequency_sqrt_omega2_plus_k(ts, integrator):
    scene = Scene(
        dim=1,
        size=12,
        bc="fixed",
        initial="mode",
        mode_size=6,
        k_plate=0.5,
        dt=0.005,
        t_end=30.0,
        integrator=integrator,
    )
    omega = mode_frequency(scene)
    assert omega == pytest.approx(math.sqrt(4 * math.sin(6 * math.pi / 14) ** 2 + 0.5))
    engine = ts.Engine(scene)
    start = engine.get_state()
    engine.advance(scene.n_steps)
    final = engine.get_state()
    assert (final.slipping == start.slipping).all()
    np.testing.assert_allclose(final.x, start.x * math.cos(omega * 30.0), atol=2e-4)


@pytest.mark.parametrize("integrator", ["verlet", "rk4"])
def test_dynamic_friction_shrinks_the_amplitude_until_the_block_sticks(ts, integrator):
    # x'' = -2x - f sign(v): each half period the amplitude falls by 2 f / omega^2
    # = f; the block sticks at the first turning point with |F| = 2|x| < 1.
    f_dyn, x0 = 0.2, 3.0
    half_period = math.pi / math.sqrt(2.0)
    turning = [x0 - n * f_dyn for n in range(20)]
    n_stick = next(n for n, a in enumerate(turning) if 2 * a < 1)  # 13: |x| = 0.4
    scene, engine = single_block(
        ts, x0, 0.001, 40.0, f_dynamic=f_dyn, integrator=integrator
    )
    # Just before the sticking turning point: still slipping, at the previous one's
    # amplitude less one decrement, on the right side.
    engine.advance(int((n_stick - 0.5) * half_period / 0.001))
    assert engine.get_state().slipping[0, 0]
    engine.advance(int(1.0 * half_period / 0.001))
    state = engine.get_state()
    assert not state.slipping[0, 0]
    assert state.x[0, 0] == pytest.approx((-1) ** n_stick * turning[n_stick], abs=2e-3)
    energy, _ = engine.measure()
    _, lost = engine.energy_flows()
    assert energy[0] + lost[0] == pytest.approx(x0**2, rel=1e-5)  # E0 = x0^2


def test_dynamic_friction_amplitude_per_half_period(ts):
    f_dyn, x0, dt = 0.1, 2.0, 0.0005
    half_period = math.pi / math.sqrt(2.0)
    scene, engine = single_block(ts, x0, dt, 30.0, f_dynamic=f_dyn, integrator="rk4")
    peaks = []
    for n in range(1, 6):
        engine.advance(int(round(n * half_period / dt)) - engine.steps_done)
        peaks.append(abs(engine.get_state().x[0, 0]))
    np.testing.assert_allclose(peaks, [x0 - n * f_dyn for n in range(1, 6)], atol=1e-4)


BALANCE = {
    "stationary plate": dict(k_plate=0.2),
    "moving plate": dict(k_plate=0.2, v_plate=0.5),
    "friction": dict(f_dynamic=0.2),
    "plate and friction": dict(k_plate=0.2, v_plate=0.5, f_dynamic=0.1),
}


@pytest.mark.parametrize("integrator", ["verlet", "rk4"])
@pytest.mark.parametrize("case", list(BALANCE))
def test_energy_balance_holds_to_the_integrators_tolerance(ts, case, integrator):
    from taichi_slider import simulate

    scene = Scene(
        dim=1,
        size=64,
        bc="periodic",
        mu=2.0,
        dt=0.02,
        t_end=60.0,
        realizations=2,
        seed=2,
        integrator=integrator,
        record_interval=5.0,
        **BALANCE[case],
    )
    run = simulate(scene)
    flows = (run.work if run.work is not None else 0) + (
        run.dissipated if run.dissipated is not None else 0
    )
    assert run.energy_balance_error < (2e-3 if integrator == "verlet" else 5e-4)
    if scene.has_friction:
        assert run.dissipated[:, -1].min() > 0.05 * run.energy[:, 0].min()
    if scene.v_plate:
        # The plate's work is no rounding matter: it dwarfs the balance's residual.
        assert (
            np.abs(run.work[:, -1]).min()
            > 100 * run.energy_balance_error * run.energy[:, 0].max()
        )
    if case == "stationary plate":
        np.testing.assert_array_equal(run.work, 0.0)
    assert np.isfinite(flows).all()
    # Stuck blocks obey the threshold with the plate's force included.
    state = run.state
    f = applied_force(state.x, scene, run.t[-1])
    assert (np.abs(f[~state.slipping]) <= 1 + 1e-9).all()


def test_every_stepping_path_agrees_with_the_options_on(ts):
    scene = Scene(
        dim=2,
        size=14,
        bc="fixed",
        mu=2.0,
        dt=0.05,
        t_end=10.0,
        realizations=2,
        seed=1,
        k_plate=0.3,
        v_plate=0.02,
        f_dynamic=0.1,
    )
    results = []
    for kw in (
        dict(stepping="ensemble", lanes=2),
        dict(stepping="lattice"),
        dict(stepping="ensemble", lanes=2, pipeline=False),
    ):
        engine = ts.Engine(scene, **kw)
        engine.advance(200)
        results.append((engine.get_state(), engine.energy_flows()))
    for state, flows in results[1:]:
        np.testing.assert_allclose(state.x, results[0][0].x, atol=1e-12)
        np.testing.assert_allclose(flows, results[0][1], rtol=1e-9)


@pytest.mark.parametrize(
    "bad,match",
    [
        (dict(k_plate=-1.0), "k_plate"),
        (dict(f_dynamic=1.0), "f_dynamic"),
        (dict(f_dynamic=-0.1), "f_dynamic"),
        (dict(v_plate=0.1), "v_plate.*k_plate"),
        (dict(k_plate=1.0, integrator="exact", dt=1.0), "exact"),
        (dict(k_plate=1.0, dt=0.95), "stability limit.*k_plate"),
    ],
)
def test_bad_option_values_are_clear_errors(bad, match):
    kw = dict(dim=1, size=16, dt=0.05)
    kw.update(bad)
    with pytest.raises(ValueError, match=match):
        Scene(**kw)


def test_plate_lowers_the_stability_limit():
    assert Scene(k_plate=5.0).stability_limit == pytest.approx(2 / 3)
    assert Scene(dim=2, k_plate=1.0, size=8).stability_limit == pytest.approx(2 / 3)


@pytest.mark.parametrize("integrator", ["verlet", "rk4"])
@pytest.mark.parametrize("dim,bc", [(1, "periodic"), (2, "fixed")])
def test_engine_matches_the_numpy_oracle_with_plate_and_friction(ts, dim, bc, integrator):
    from oracle import step_with_oracle

    from taichi_slider.solvers.reference import ReferenceEngine

    scene = Scene(
        dim=dim,
        size=28 if dim == 1 else 14,
        bc=bc,
        mu=2.0,
        dt=0.05,
        t_end=10.0,
        realizations=2,
        seed=3,
        integrator=integrator,
        k_plate=0.3,
        v_plate=0.05,
        f_dynamic=0.1,
    )
    engine = ts.Engine(scene)
    ref = ReferenceEngine(scene)
    flips = step_with_oracle(engine, ref, rounds=4, steps=50, atol=1e-10)
    work, lost = engine.energy_flows()
    shape = (scene.realizations, -1)
    np.testing.assert_allclose(work, ref.work.reshape(shape).sum(1), rtol=1e-10)
    np.testing.assert_allclose(lost, ref.dissipated.reshape(shape).sum(1), rtol=1e-10)
    np.testing.assert_allclose(engine.measure()[0], ref.energy(), rtol=1e-10)
    assert flips > 0 and lost.min() > 0 and np.abs(work).min() > 0
