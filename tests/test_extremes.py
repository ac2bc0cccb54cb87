"""The engine at the extremes: tiny and huge mu, the smallest lattices, each boundary."""

import numpy as np
import pytest

from taichi_slider import Scene, simulate
from taichi_slider.solvers.reference import ReferenceEngine


def test_tiny_mu_nothing_ever_slips(ts):
    scene = Scene(size=64, mu=1e-4, t_end=50, realizations=2, seed=1)
    engine = ts.Engine(scene)
    before = engine.get_state()
    assert not before.slipping.any()
    engine.advance(1000)
    after = engine.get_state()
    np.testing.assert_array_equal(after.x, before.x)
    np.testing.assert_array_equal(after.v, 0)
    assert not after.slipping.any()


def test_huge_mu_stays_finite_and_conserves_energy(ts):
    scene = Scene(dim=2, size=16, mu=1e4, t_end=20, realizations=2, seed=2)
    run = simulate(scene)
    assert np.all(np.isfinite(run.state.x))
    assert run.stuck_fraction[:, -1].max() < 0.05  # almost everything slips
    assert run.energy_relative_change < 1e-2


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize("size", [1, 2, 3])
def test_smallest_lattices_match_the_oracle(ts, bc, size):
    if size == 1 and bc != "fixed":
        with pytest.raises(ValueError, match="no spring"):
            Scene(size=size, bc=bc)
        return
    scene = Scene(size=size, bc=bc, mu=3.0, t_end=10, realizations=3, seed=4)
    engine = ts.Engine(scene)
    ref = ReferenceEngine(scene)
    engine.advance(200)
    ref.step(200)
    state = engine.get_state()
    np.testing.assert_array_equal(state.slipping, ref.slipping)
    np.testing.assert_allclose(state.x, ref.x, atol=1e-11)
    np.testing.assert_allclose(engine.measure()[0], ref.energy(), rtol=1e-12)


@pytest.mark.parametrize("integrator", ["verlet", "rk4"])
def test_stable_but_inaccurate_dt_is_flagged_not_silent(ts, integrator, tmp_path, capsys):
    from taichi_slider import AccuracyWarning, stability_limit
    from taichi_slider.cli.main import main

    dt = 0.99 * stability_limit(integrator, 1)
    scene = Scene(
        size=32,
        mu=2.0,
        dt=dt,
        t_end=500,
        realizations=2,
        seed=3,
        integrator=integrator,
        record_interval=10,
    )
    with pytest.warns(AccuracyWarning, match="energy moved by"):
        run = simulate(scene)
    assert np.all(np.isfinite(run.state.x))  # stable: no NaN ...
    assert run.energy_relative_excursion > 0.5  # ... but the energy is garbage
    assert run.summary()["warnings"]
    assert (
        main(
            [
                "run",
                "--size",
                "32",
                "--dt",
                f"{dt}",
                "--integrator",
                integrator,
                "--t-end",
                "500",
                "--no-progress",
                "--out",
                str(tmp_path / "r"),
            ]
        )
        == 0
    )
    assert "taichi-slider: warning: energy moved by" in capsys.readouterr().err


def test_f32_long_run_energy_bound(ts):
    # 4 x 10^5 Verlet steps (T = 20000, dt = 0.05): f32 rounding adds nothing visible
    # to Verlet's own bounded offset (measured 2.46e-3 in f32 and in f64).
    import warnings

    scene = Scene(
        size=64,
        mu=2.0,
        dt=0.05,
        t_end=20000,
        realizations=2,
        seed=3,
        dtype="f32",
        record_interval=50,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no accuracy warning either
        f32 = simulate(scene)
        f64 = simulate(scene.replace(dtype="f64"))
    assert f32.energy_relative_excursion < 5e-3
    assert abs(f32.energy_relative_excursion - f64.energy_relative_excursion) < 2e-4
