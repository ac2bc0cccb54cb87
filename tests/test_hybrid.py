"""The hybrid (``exact_from``): the scene's integrator through the transient, the
exact solver after (taichi_slider/solvers/hybrid.py).

Each part is checked against the solvers it is made of, run on their own: the
state at the switch is the Taichi engine's at that step, and the events after it
are those of a FastExactEngine started from that state at that time.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from taichi_slider.model.scene import Scene
from taichi_slider.solvers.registry import make_engine

BASE = dict(size=24, mu=2.0, dt=0.05, t_end=10.0, realizations=3, record_interval=1.0)


def md_alone(scene: Scene, steps: int):
    """The Taichi engine of ``scene`` without the switch, ``steps`` steps on."""
    md = make_engine(scene.replace(exact_from=None))
    md.advance(steps)
    return md


def test_make_engine_builds_the_hybrid_for_exact_from_and_only_for_it(ts):
    from taichi_slider.solvers.hybrid import HybridEngine
    from taichi_slider.solvers.taichi.engine import Engine

    scene = Scene(**BASE, exact_from=2.5)
    engine = make_engine(scene)
    assert isinstance(engine, HybridEngine) and isinstance(engine.md, Engine)
    assert engine.phase == "md" and engine.switch_time is None
    with pytest.raises(ValueError, match="hybrid solver runs the scenes with exact_from"):
        make_engine(scene, solver="taichi")
    with pytest.raises(ValueError, match="hybrid solver runs the scenes with exact_from"):
        make_engine(scene.replace(exact_from=None), solver="hybrid")


def test_the_switch_hands_the_md_state_over_and_the_exact_events_follow(ts):
    from taichi_slider.solvers.exact.engine import FastExactEngine
    from taichi_slider.solvers.hybrid import HybridEngine

    scene = Scene(**BASE, exact_from=2.5)  # step 50
    hybrid = HybridEngine(scene, md_alone(scene, 0), log_events=True)
    hybrid.advance(30)
    hybrid.advance(20)  # ends at the switch
    assert hybrid.phase == "exact" and hybrid.switch_time == pytest.approx(2.5)
    md = md_alone(scene, 50)
    at_switch = md.get_state()
    got = hybrid.get_state()
    assert np.array_equal(got.slipping, at_switch.slipping)
    assert np.allclose(got.x, at_switch.x, rtol=0, atol=1e-12)
    hybrid.advance(150)
    exact = FastExactEngine(
        scene.replace(integrator="exact", exact_from=None), at_switch, log_events=True
    )
    exact.set_state(at_switch, md.time)
    exact.advance(150)
    for r in range(scene.realizations):
        assert hybrid.event_log(r) == exact.event_log(r) and exact.event_log(r)
    for name in ("x", "v", "slipping"):
        assert np.array_equal(
            getattr(hybrid.get_state(), name), getattr(exact.get_state(), name)
        )
    assert hybrid.time == pytest.approx(exact.time, rel=1e-14)


def test_the_switch_falls_on_the_step_nearest_to_exact_from_in_any_chunks(ts):
    scene = Scene(**BASE, exact_from=1.01)  # step 20 (1.01 / 0.05 = 20.2)
    for chunks in ((19,), (19, 1), (7, 7, 7), (100,)):
        engine = make_engine(scene)
        for n in chunks:
            engine.advance(n)
        assert engine.phase == ("exact" if sum(chunks) >= 20 else "md")
        assert engine.switch_time == (
            pytest.approx(1.0) if engine.phase == "exact" else None
        )


def test_a_clock_started_at_or_after_exact_from_starts_exact(ts):
    scene = Scene(**BASE, exact_from=0)
    engine = make_engine(scene)
    assert engine.phase == "exact" and engine.switch_time == 0.0
    engine = make_engine(scene.replace(exact_from=5.0))
    engine.set_state(engine.get_state(), time=6.0)
    assert engine.phase == "exact"
    engine.set_state(engine.get_state(), time=4.0)
    assert engine.phase == "md"
    engine.advance(20)
    assert engine.phase == "exact" and engine.switch_time == pytest.approx(5.0)


def _stopped_run(scene: Scene, path, at: float):
    """A checkpoint of ``scene``'s run, stopped at the first record at or after ``at``."""
    from taichi_slider.run.simulate import simulate

    class Stop(Exception):
        pass

    def stop(engine):
        if engine.time >= at:
            raise Stop

    with pytest.raises(Stop):
        simulate(scene, checkpoint=path, checkpoint_every=1.0, on_record=stop)
    assert path.exists()


@pytest.mark.parametrize("stop_at", [1.5, 6.0], ids=["before", "after"])
def test_a_checkpoint_resumes_across_the_switch(ts, tmp_path, stop_at):
    from taichi_slider.run.simulate import simulate

    scene = Scene(**BASE, exact_from=3.0)
    path = tmp_path / "ck.npz"
    _stopped_run(scene, path, stop_at)
    with np.load(path) as data:
        assert int(data["engine_phase"]) == (1 if stop_at > 3 else 0)
    run = simulate(scene, checkpoint=path, checkpoint_every=1.0)
    assert run.info["resumed_from_checkpoint"] is True
    whole = simulate(scene)
    assert np.array_equal(run.t, whole.t)
    if stop_at < 3:  # the MD part bit for bit, then the same exact start
        assert np.array_equal(run.energy, whole.energy)
        assert np.array_equal(run.state.x, whole.state.x)
    else:  # the exact solver restarts from the state: equal to rounding
        assert np.allclose(run.energy, whole.energy, rtol=1e-12)
        assert np.allclose(run.state.x, whole.state.x, rtol=0, atol=1e-9)
    assert np.array_equal(run.stuck_fraction, whole.stuck_fraction)


def _first_steady_sample(scene: Scene, criterion, limit_steps: int) -> float | None:
    """When the criterion first holds on the MD engine's own record (an independent
    loop: samples every record interval, checks every quarter window)."""
    from taichi_slider.model.clock import steps_in
    from taichi_slider.observe.steady import detect_steady_state, flag_turnover

    md = make_engine(scene.replace(exact_from=None))
    every = scene.record_steps
    check = max(1, round(steps_in(criterion.window / 4, scene.dt) / every))
    times, stuck, churn, flags = [], [], [], None
    for k in range(limit_steps // every + 1):
        if k:
            md.advance(every)
        now = md.get_slipping()
        times.append(md.time)
        stuck.append(md.measure()[1])
        churn.append(np.zeros(len(now)) if flags is None else flag_turnover(flags, now))
        flags = now
        if k % check or times[-1] - times[0] < criterion.window:
            continue
        found = detect_steady_state(
            np.array(times),
            np.array(stuck).T,
            criterion.window,
            criterion.tolerance,
            np.array(churn).T,
            criterion.turnover_tolerance,
            criterion.significance,
        )
        if found.reached:
            return md.time
    return None


def test_steady_switches_when_the_md_stuck_fraction_is_steady(ts):
    from taichi_slider.solvers.hybrid import HybridEngine, SteadySwitch

    scene = Scene(**{**BASE, "size": 32, "mu": 1.0, "realizations": 4, "seed": 1})
    scene = scene.replace(exact_from="steady")
    criterion = SteadySwitch(window=50.0, tolerance=0.1)
    expected = _first_steady_sample(scene, criterion, 30_000)
    assert expected is not None and expected > criterion.window
    hybrid = HybridEngine(scene, md_alone(scene, 0), steady=criterion)
    while hybrid.phase == "md" and hybrid.steps_done < 30_000:
        hybrid.advance(333)  # chunks off the sampling grid
    assert hybrid.switch_time == pytest.approx(expected)
    # What a run records of it (summary.json's provenance).
    from taichi_slider.run.simulate import provenance

    assert provenance(hybrid)["switch_time"] == pytest.approx(expected)


def test_the_steady_record_keeps_its_shape_by_keeping_every_other_sample(ts, monkeypatch):
    from taichi_slider.solvers import hybrid as module

    monkeypatch.setattr(module, "WATCH_CAPACITY", 8)
    scene = Scene(**BASE, exact_from="steady")
    engine = make_engine(scene)
    shapes = {k: v.shape for k, v in engine.checkpoint().items()}
    engine.advance(20 * 20)  # 21 samples of every 20 steps
    watch = engine.watch
    n, stride, taken = (int(c) for c in watch.counts)
    assert (taken, stride) == (21, 4) and n == 6
    assert np.array_equal(watch.times[:n], np.arange(n) * stride * 1.0)
    assert {k: v.shape for k, v in engine.checkpoint().items()} == shapes


def test_simulate_and_render_reach_the_hybrid(ts, tmp_path):
    from taichi_slider.render import RenderSpec, render
    from taichi_slider.run.simulate import simulate

    scene = Scene(**BASE, exact_from=4.0)
    run = simulate(scene)
    assert run.t[-1] == pytest.approx(scene.t_end)
    assert run.info["stepping"].endswith("then events") and run.info["events"]
    assert abs(run.energy_relative_change) < 1e-2
    assert render(scene, RenderSpec(columns=8), tmp_path / "hybrid.png").is_file()
    data = run.to_xarray()
    assert json.loads(data.attrs["scene"])["exact_from"] == 4.0


def test_bad_values_are_refused_in_one_line(ts, tmp_path, capsys):
    from taichi_slider.cli.main import main

    for args, message in (
        (["--exact-from", "soon"], "--exact-from 'soon': allowed: >= 0 or 'steady'"),
        (["--exact-from", "-1"], "--exact-from -1.0: must be >= 0"),
        (["--exact-from", "5", "--integrator", "exact"], "with integrator = 'exact'"),
        (["--exact-from", "5", "--dtype", "f32"], "computes in float64"),
    ):
        out = tmp_path / "run"
        assert main(["run", "--out", str(out), "--no-progress", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("taichi-slider: error:") and message in err, err
        assert len(err.splitlines()) == 1 and not out.exists()
    for fields, message in (
        (dict(exact_from=1.0, k_plate=0.1), "paper's model only"),
        (dict(exact_from=1.0, stick_rule="naive"), "uses 'turning-point' only"),
        (dict(exact_from=True), "allowed: >= 0 or 'steady'"),
        (dict(exact_from=float("inf")), "allowed: >= 0 or 'steady'"),
    ):
        with pytest.raises(ValueError, match=message):
            Scene(**fields)


def test_the_field_reaches_the_flag_the_attrs_and_the_records(ts, tmp_path):
    from taichi_slider.cli.main import build_parser, main
    from taichi_slider.model.fields import FIELDS
    from taichi_slider.run.labelled import scene_attrs

    parse = build_parser().parse_args
    assert parse(["run", "--exact-from", "steady"]).exact_from == "steady"
    assert parse(["render", "s.toml", "--exact-from", "3000"]).exact_from == 3000.0
    assert scene_attrs()["exact_from"] == {
        "units": "sqrt(m/k)",
        "long_name": "exact from",
        "description": FIELDS["exact_from"].help,
    }
    toml = tmp_path / "scene.toml"
    toml.write_text('size = 16\nexact_from = "steady"\n')
    assert Scene.from_toml(toml).exact_from == "steady"
    old = Scene(size=16).to_dict()
    del old["exact_from"]  # a record made before the field
    assert Scene(size=16).same_as(old)
    out = tmp_path / "run"
    args = ["run", "--size", "16", "--t-end", "2", "--exact-from", "1", "--out", str(out)]
    assert main([*args, "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["exact_from"] == 1.0


def test_a_2d_hybrid_runs_the_exact_solver_in_numpy_after_the_switch(ts):
    scene = Scene(**{**BASE, "dim": 2, "size": 6, "bc": "fixed"}, exact_from=1.0)
    engine = make_engine(scene)
    e0 = engine.measure()[0]
    engine.advance(60)
    assert engine.phase == "exact" and engine.switch_time == pytest.approx(1.0)
    assert engine.get_state().x.shape == scene.shape
    assert np.allclose(engine.measure()[0], e0, rtol=1e-2)


def test_a_new_step_samples_the_steady_record_on_the_new_steps(ts):
    scene = Scene(**BASE, exact_from="steady")
    engine = make_engine(scene)
    assert engine.watch.every == 20
    engine.set_state(engine.get_state(), time=1.0, dt=scene.dt / 5)
    assert engine.watch.every == 100 and int(engine.watch.counts[2]) == 1
    engine.advance(200)
    assert int(engine.watch.counts[2]) == 3
    assert engine.watch.times[:3].tolist() == pytest.approx([1.0, 2.0, 3.0])


def test_the_run_records_when_the_hybrid_switched(ts, tmp_path):
    from taichi_slider.run.result import Run
    from taichi_slider.run.simulate import simulate

    run = simulate(Scene(**BASE, exact_from=4.0))
    assert run.info["switch_time"] == pytest.approx(4.0)
    assert run.summary()["switch_time"] == pytest.approx(4.0)
    again = Run.load(run.save(tmp_path / "r"))
    assert again.info["switch_time"] == pytest.approx(4.0)
    # Past the run's end it never switched: recorded as None.
    assert simulate(Scene(**BASE, exact_from=50.0)).info["switch_time"] is None
    assert "switch_time" not in simulate(Scene(**BASE)).info
