"""simulate() -> Run, its summary and its files."""

import json

import numpy as np
import pytest

from taichi_slider import Run, Scene, SimulationError, State, simulate

SUMMARY_KEYS = {
    "scene",
    "version",
    "stuck_fraction_final_mean",
    "stuck_fraction_final_std",
    "energy_relative_change",
    "wall_seconds",
    "block_updates_per_second",
}


@pytest.fixture(scope="module")
def run(ts):
    scene = Scene(
        dim=2,
        size=8,
        mu=2.5,
        dt=0.05,
        t_end=20,
        realizations=3,
        seed=2,
        record_interval=0.7,
    )
    return simulate(scene)


def test_run_records_series(run):
    scene = run.scene
    assert run.t[0] == 0 and run.t[-1] == pytest.approx(20.0)
    # every 14 steps (0.7 / 0.05), plus the final step
    assert run.t[1] == pytest.approx(0.7)
    assert run.stuck_fraction.shape == run.energy.shape == (3, len(run.t))
    np.testing.assert_allclose(run.energy[:, 0], scene.n_blocks * scene.mu, rtol=1e-12)
    assert run.state.x.shape == (3, 8, 8)
    assert run.block_updates_per_second > 0
    assert run.stepping_seconds < run.wall_seconds
    assert 0 <= run.energy_relative_change < 1e-2


def test_summary_and_files_roundtrip(run, tmp_path):
    out = run.save(tmp_path / "run")
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["scene"] == run.scene.to_dict()
    final = run.stuck_fraction[:, -1]
    assert summary["stuck_fraction_final_mean"] == pytest.approx(final.mean())
    assert summary["stuck_fraction_final_std"] == pytest.approx(final.std())
    expected = np.max(np.abs(run.energy[:, -1] / run.energy[:, 0] - 1))
    assert summary["energy_relative_change"] == pytest.approx(expected)
    with np.load(out / "series.npz") as series:
        assert set(series.files) == {"t", "stuck_fraction", "energy"}
    with np.load(out / "state.npz") as state:
        assert set(state.files) == {"x", "v", "slipping"}
    back = Run.load(out)
    assert back.scene == run.scene
    np.testing.assert_array_equal(back.energy, run.energy)
    np.testing.assert_array_equal(back.state.slipping, run.state.slipping)
    assert (
        back.summary()["stuck_fraction_final_mean"] == summary["stuck_fraction_final_mean"]
    )


def test_save_refuses_to_clobber_and_leaves_no_temporary(run, tmp_path):
    target = tmp_path / "run"
    run.save(target)
    with pytest.raises(FileExistsError):
        run.save(target)
    run.save(target, overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_nan_stops_the_run_naming_realization(ts):
    scene = Scene(size=8, bc="fixed", realizations=3, t_end=2, dt=0.05, record_interval=1)
    x = np.zeros((3, 8))
    x[1, 3] = np.inf
    with pytest.raises(ValueError, match="NaN or Inf"):
        simulate(scene, state=State(x, np.zeros_like(x), np.zeros((3, 8), bool)))
    # A state that goes non-finite during the run: a huge value overflows f32.
    scene32 = scene.replace(dtype="f32")
    x = np.zeros((3, 8))
    x[2, 3] = 3e38
    with pytest.raises(SimulationError, match=r"realization\(s\) \[2\] by step"):
        simulate(scene32, state=State(x, np.zeros_like(x), np.ones((3, 8), bool)))


def test_mode_run_conserves_energy(ts):
    scene = Scene(
        size=12,
        bc="fixed",
        initial="mode",
        mode_size=6,
        dt=0.05,
        t_end=30,
        integrator="rk4",
    )
    run = simulate(scene)
    # RK4 damps an oscillator by (w dt)^6 / 72 in energy per step: 600 steps at
    # w dt = 0.099 give 7.8e-6.
    assert 5e-6 < run.energy_relative_change < 1e-5
    np.testing.assert_array_equal(run.stuck_fraction[0], 0.5)


def test_until_steady_stops_when_steady_or_at_the_cap(ts):
    from taichi_slider import UntilSteady

    scene = Scene(
        size=128, mu=2.0, dt=0.1, t_end=100, realizations=3, seed=11, record_interval=5
    )
    run = simulate(scene, until_steady=UntilSteady(window=400, tolerance=0.03, t_cap=6000))
    steady = run.info["steady"]
    assert steady["reached"] and not steady["cap_hit"]
    assert 100 < steady["t_steady"] < run.t[-1] < 6000
    assert 0.4 < steady["stuck_fraction_mean"] < 0.6
    assert run.summary()["steps"] == round(run.t[-1] / scene.dt)
    capped = simulate(
        scene, until_steady=UntilSteady(window=150, tolerance=1e-4, t_cap=300)
    )
    assert capped.info["steady"]["cap_hit"] and capped.t[-1] == pytest.approx(300)
    with pytest.raises(ValueError, match="window"):
        UntilSteady(window=0)


def test_the_recorder_stamps_the_solvers_own_clock():
    from taichi_slider import make_engine
    from taichi_slider.run.simulate import Recorder

    scene = Scene(size=16, t_end=1, dt=0.05)
    solver = make_engine(scene, solver="reference")
    solver.set_state(solver.get_state(), time=5.0, dt=0.01)
    solver.advance(3)
    recorder = Recorder(scene, turnover=False)
    recorder.sample(solver)
    # Not steps_done * scene.dt (0.15): the time the solver says it is.
    assert recorder.lists["times"] == [solver.time] == [5.0 + 3 * 0.01]
