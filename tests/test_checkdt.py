"""Accuracy levels and check-dt."""

import json

import pytest

from taichi_slider import checkdt
from taichi_slider.checkdt import check_dt, judge, paired
from taichi_slider.cli.main import main
from taichi_slider.model.methods import ACCURACY_LEVELS
from taichi_slider.model.scene import Scene, level_settings


@pytest.mark.parametrize("level", list(ACCURACY_LEVELS))
def test_each_level_maps_to_its_documented_settings(level):
    lv = ACCURACY_LEVELS[level]
    for dim in (1, 2):
        scene = Scene(dim=dim, size=16, accuracy=level)
        assert (scene.integrator, scene.dtype, scene.dt) == (
            lv.integrator,
            lv.dtype,
            lv.dt[dim],
        )
        report = scene.accuracy_report
        assert report["level"] == level
        assert set(report["in_force"].values()) == {"level"}


def test_documented_numbers_of_the_levels():
    assert level_settings("quick", 1) == {"integrator": "verlet", "dtype": "f64", "dt": 0.1}
    assert level_settings("figure", 1)["dt"] == 0.025 == Scene().dt
    assert level_settings("publication", 1) == {
        "integrator": "rk4",
        "dtype": "f64",
        "dt": 0.0125,
    }
    assert level_settings("publication", 2)["dt"] == 0.0088
    # A plate makes the modes faster: the step shrinks by omega / sqrt(omega^2 + k).
    assert level_settings("figure", 1, k_plate=12.0)["dt"] == pytest.approx(0.0125)


def test_an_explicit_value_wins_and_is_recorded(ts, tmp_path):
    scene = Scene(accuracy="publication", dt=0.02)
    assert scene.integrator == "rk4" and scene.dt == 0.02
    assert scene.accuracy_report["in_force"] == {
        "integrator": "level",
        "dtype": "level",
        "dt": "explicit",
    }
    out = tmp_path / "run"
    args = [
        "run",
        "--size",
        "16",
        "--t-end",
        "1",
        "--accuracy",
        "publication",
        "--dtype",
        "f32",
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["accuracy"] == "publication"
    assert summary["accuracy"]["in_force"] == {
        "integrator": "level",
        "dtype": "explicit",
        "dt": "level",
    }
    assert summary["scene"]["dtype"] == "f32" and summary["scene"]["dt"] == 0.0125


def test_help_lists_the_levels_with_error_and_cost(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    for level in ACCURACY_LEVELS:
        assert level in out
    assert "energy error < 1e-06" in out and "cost 8x figure" in out


def test_accuracy_warning_names_a_level_that_meets_the_bound(ts):
    from taichi_slider.run.simulate import AccuracyWarning, simulate

    scene = Scene(size=32, t_end=200, dt=0.9, realizations=2, record_interval=5)
    with pytest.warns(AccuracyWarning, match=r"accuracy = 'quick'.*dt = 0.1"):
        simulate(scene)


def test_paired_differences_and_verdicts():
    import numpy as np

    assert paired(np.zeros(4), np.zeros(4)) == (0.0, 0.0)
    m, se = paired(np.array([0.0, 0, 0, 0]), np.array([1.0, 1.1, 0.9, 1.0]))
    assert m == pytest.approx(1.0) and se > 0
    flat = {"dt": np.array([0.5, 0.6, 0.4, 0.5]), "dt/2": np.array([0.51, 0.59, 0.41, 0.5])}
    assert judge("cs_f", flat, 1e-3).converged
    shifted = {"dt": flat["dt"], "dt/2": flat["dt"] + 0.1 + np.array([0, 1e-3, -1e-3, 0])}
    verdict = judge("cs_f", shifted, 1e-3)
    assert not verdict.converged and "dt-dependent by 0.1" in verdict.text
    energy = {"dt": np.array([2e-4, 3e-4]), "dt/2": np.array([5e-5, 7e-5])}
    assert judge("energy_change_max", energy, 1e-3).converged
    assert not judge("energy_change_max", energy, 1e-4).converged


def test_check_dt_converged_far_below_and_dependent_near_the_limit(ts, tmp_path, capsys):
    fine = Scene(size=32, t_end=5, dt=0.002, realizations=4, record_interval=0.5)
    result = check_dt(fine)
    assert result.converged, result.table()
    rough = fine.replace(dt=0.9, t_end=20)
    result = check_dt(rough, reference="none")
    assert not result.converged
    by = {v.quantity: v for v in result.verdicts}
    assert not by["energy_change_max"].converged and not by["cs_f"].converged
    # The command: table on stdout, JSON file, exit status from the verdict.
    scene = tmp_path / "s.toml"
    scene.write_text("size = 32\nt_end = 20\nrealizations = 4\nrecord_interval = 1\n")
    out = tmp_path / "check.json"
    assert (
        main(
            [
                "check-dt",
                str(scene),
                "--dt",
                "0.9",
                "--reference",
                "none",
                "--json",
                str(out),
                "--no-progress",
            ]
        )
        == 1
    )
    printed = capsys.readouterr().out
    assert "| Cs_f |" in printed and "dt-dependent" in printed
    data = json.loads(out.read_text())
    assert data["converged"] is False and len(data["verdicts"]) == 4
    # Named as run.metrics names them (before, "mean_cluster_size" and
    # "energy_change", the same numbers): each realization's own mean cluster size,
    # and the largest energy balance over the record, not the end-point change.
    assert [v["quantity"] for v in data["verdicts"]] == [
        "cs_f",
        "transient_length",
        "mean_cluster_size_per_realization",
        "energy_change_max",
    ]
    assert "| energy change (largest balance) |" in printed
    fine_args = [
        "check-dt",
        str(scene),
        "--dt",
        "0.002",
        "--t-end",
        "5",
        "--json",
        str(out),
        "--no-progress",
    ]
    assert main(fine_args) == 2  # the JSON file exists
    assert main([*fine_args, "--overwrite"]) == 0
    assert json.loads(out.read_text())["converged"] is True


HYBRID = dict(size=64, t_end=20, realizations=3, record_interval=1, exact_from=10.0)


def test_the_exact_reference_of_a_hybrid_is_exact_throughout():
    from taichi_slider.checkdt import settings_of

    scene = Scene(**HYBRID)
    scenes = settings_of(scene, "exact")
    assert scenes["exact"].integrator == "exact" and scenes["exact"].exact_from is None
    # The runs at dt and dt/2 are hybrids: the step checked is the part's before it.
    assert scenes["dt"].exact_from == scenes["dt/2"].exact_from == 10.0
    assert settings_of(scene, "rk4")["rk4 dt/4"].exact_from == 10.0
    with pytest.raises(ValueError, match="exact_from = 0 runs the exact solver"):
        settings_of(scene.replace(exact_from=0.0), "exact")
    with pytest.raises(ValueError, match=r"stick_rule = 'naive'.*reference = 'rk4'"):
        settings_of(Scene(size=64, stick_rule="naive"), "exact")


def test_check_dt_of_a_hybrid_against_the_exact_solver(ts, tmp_path, capsys):
    lines: list[str] = []
    result = check_dt(Scene(**HYBRID), reference="exact", log=lines.append)
    assert len(result.verdicts) == 4
    assert list(result.settings) == ["dt", "dt/2", "exact"]
    for name in ("dt", "dt/2"):
        assert result.settings[name]["exact_from"] == 10.0
        assert result.settings[name]["switch_time"] == pytest.approx(10.0)
    assert "switch_time" not in result.settings["exact"]
    assert result.settings["exact"]["projected_seconds"] > 0
    # The exact reference runs first; each hybrid says where it switched.
    assert lines[0].startswith("exact reference: about ")
    assert lines[1].startswith("exact: exact dt = 0.025")
    assert "verlet dt = 0.025, exact from T = 10 done" in lines[2]
    scene = tmp_path / "h.toml"
    scene.write_text(
        "size = 64\nt_end = 20\nrealizations = 3\nrecord_interval = 1\nexact_from = 10\n"
    )
    out = tmp_path / "h.json"
    args = ["check-dt", str(scene), "--reference", "exact", "--json", str(out)]
    assert main([*args, "--no-progress"]) in (0, 1)
    printed = capsys.readouterr().out
    assert "| Cs_f |" in printed and "(verlet, exact from 10.0)" in printed
    data = json.loads(out.read_text())
    assert data["settings"]["dt/2"]["switch_time"] == pytest.approx(10.0)
    assert data["settings"]["exact"]["integrator"] == "exact"


SMALL_2D = dict(
    dim=2, size=8, bc="periodic", mu=2.5, t_end=10, realizations=2, record_interval=1
)


def test_a_small_2d_check_dt_with_the_exact_reference_gives_a_verdict(ts):
    lines: list[str] = []
    result = check_dt(Scene(**SMALL_2D), reference="exact", log=lines.append)
    assert [v.quantity for v in result.verdicts] == [
        "cs_f",
        "transient_length",
        "mean_cluster_size_per_realization",
        "energy_change_max",
    ]
    assert all(v.text for v in result.verdicts)
    assert [line.split(":")[0] for line in lines] == [
        "exact reference",
        "exact",
        "dt",
        "dt/2",
    ]
    assert "| exact - dt |" in result.table().splitlines()[0] + "|"


def test_the_exact_reference_says_its_pace_and_stops_past_the_limit(
    ts, monkeypatch, tmp_path, capsys
):
    from taichi_slider import checkdt

    scene = Scene(**SMALL_2D)
    lines: list[str] = []
    monkeypatch.setattr(checkdt, "PROBE_SECONDS", 0.0)  # one step
    with pytest.raises(
        checkdt.ExactTooSlow,
        match=r"at the pace of one realization to T = 0.025\): past check-dt's limit",
    ):
        check_dt(scene, reference="exact", log=lines.append, exact_limit=1e-9)
    assert lines == []  # refused before any run, in the error's one line
    # Within the limit before the run, past it during the run.
    pace = checkdt.ExactPace(scene, 1e-9)
    pace(engine=None)  # the first sample starts its clock
    with pytest.raises(checkdt.ExactTooSlow, match=r"was at T = 1 of 10 after 0 s"):
        pace(type("At", (), {"time": 1.0})())
    monkeypatch.setenv(checkdt.EXACT_LIMIT_ENV, "off")
    assert checkdt.default_exact_limit() is None
    monkeypatch.setenv(checkdt.EXACT_LIMIT_ENV, "2")
    assert checkdt.default_exact_limit() == 120.0
    monkeypatch.setenv(checkdt.EXACT_LIMIT_ENV, "soon")
    with pytest.raises(ValueError, match="a number of minutes"):
        checkdt.default_exact_limit()
    monkeypatch.delenv(checkdt.EXACT_LIMIT_ENV)
    assert checkdt.default_exact_limit() == checkdt.EXACT_LIMIT
    # The command: one line, exit 2, naming what to shrink and the override.
    monkeypatch.setenv(checkdt.EXACT_LIMIT_ENV, "1e-9")
    path = tmp_path / "s.toml"
    path.write_text(
        "dim = 2\nsize = 8\nbc = 'periodic'\nmu = 2.5\nt_end = 10\nrealizations = 2\n"
    )
    out = tmp_path / "c.json"
    args = ["check-dt", str(path), "--reference", "exact", "--json", str(out)]
    assert main([*args, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "ten times MD's or more" in err and checkdt.EXACT_LIMIT_ENV in err
    assert "--exact-limit" in err
    assert not out.exists()
    # The flag wins over the environment: a limit of a millionth of a minute refuses
    # though the environment says off.
    monkeypatch.setenv(checkdt.EXACT_LIMIT_ENV, "off")
    assert main([*args, "--no-progress", "--exact-limit", "1e-6"]) == 2
    assert "past check-dt's limit" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("value", ["soon", "0", "-3", "nan", "inf", ""])
def test_exact_limit_flag_refuses_what_is_not_minutes(value, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["check-dt", "fig3", "--reference", "exact", "--exact-limit", value])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--exact-limit" in err and "a number of minutes above 0" in err
    assert "Traceback" not in err


def test_exact_limit_flag_parses_minutes_and_off_and_states_the_default(capsys):
    import math

    from taichi_slider.cli.parser import build_parser

    parser = build_parser()
    base = ["check-dt", "fig3", "--reference", "exact"]
    assert parser.parse_args(base).exact_limit is None  # the environment's, or 30 min
    assert parser.parse_args([*base, "--exact-limit", "2.5"]).exact_limit == 150.0
    assert parser.parse_args([*base, "--exact-limit", "OFF"]).exact_limit == math.inf
    with pytest.raises(SystemExit):
        parser.parse_args(["check-dt", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"else {checkdt.EXACT_LIMIT / 60:g}" in text


def test_a_hybrid_reports_the_hybrids_cost():
    from taichi_slider.model.methods import EXACT_STEADY_COST

    report = Scene(size=64, t_end=4000, exact_from=1000.0).accuracy_report
    hybrid = report["hybrid"]
    assert hybrid["share_before_switch"] == 0.25
    # docs/BENCHMARKS.md, "The hybrid's cost": 0.37 and 0.58 measured.
    assert report["cost_relative_to_figure"] == pytest.approx(0.25 + 0.75 * 0.17)
    assert Scene(size=64, t_end=500, exact_from=1000.0).accuracy_report[
        "cost_relative_to_figure"
    ] == pytest.approx(1.0)
    steady = Scene(size=64, exact_from="steady").accuracy_report
    assert steady["cost_relative_to_figure"] is None
    assert steady["hybrid"]["cost_range"] == [EXACT_STEADY_COST[1], 1.0]
    two = Scene(dim=2, size=16, t_end=100, exact_from=50.0).accuracy_report
    assert two["cost_relative_to_figure"] == pytest.approx(0.5 + 0.5 * EXACT_STEADY_COST[2])
    assert "hybrid" not in Scene(size=64).accuracy_report
