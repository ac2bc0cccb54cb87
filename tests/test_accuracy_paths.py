"""The accuracy level is resolved once, after every source of a scene is merged.

The level (``Scene.accuracy``) fills ``integrator``, ``dtype`` and ``dt`` only where
no source gave them: not the scene file, not a flag, not a Python keyword, not a
sweep axis, not :meth:`Scene.replace`.  Every front door that builds a scene must
therefore give the same resolved scene, and the same ``in_force`` record, for the
same explicit fields.  Each path is exercised by the function its command uses to
build the scene; nothing is simulated, so the matrix stays quick.

Before the level was resolved once, ``run file.toml --accuracy publication`` ran
Verlet at dt = 0.025 (the file's resolved fields looked explicit before the flags
were applied), ``run file_with_level.toml --dim 2`` kept the 1D level's dt, and
``Scene.replace(dim=2)`` did the same; ``in_force`` compared values, so an explicit
value equal to the level's read "level".
"""

from __future__ import annotations

from pathlib import Path

import pytest

from taichi_slider.cli.main import build_parser, scene_file, scene_from_args
from taichi_slider.model.scene import LEVEL_FIELDS, Scene
from taichi_slider.sweep import Sweep

#: Scene files: what they set (besides a small, short lattice).
FILES: dict[str, dict] = {
    "no file": {},
    "file without a level": {"size": 16, "t_end": 10.0},
    "file with a level": {"size": 16, "t_end": 10.0, "accuracy": "publication"},
    "file with a level and dt at the level's value": {
        "size": 16,
        "t_end": 10.0,
        "accuracy": "figure",
        "dt": 0.025,
    },
}

#: Flags, as typed and as the fields they set.
FLAGS: dict[str, tuple[list[str], dict]] = {
    "no flag": ([], {}),
    "--accuracy": (["--accuracy", "publication"], {"accuracy": "publication"}),
    "--dim": (["--dim", "2"], {"dim": 2}),
    "--k-plate": (["--k-plate", "0.5"], {"k_plate": 0.5}),
    "--integrator": (["--integrator", "rk4"], {"integrator": "rk4"}),
    "--dt": (["--dt", "0.01"], {"dt": 0.01}),
}


def _toml(fields: dict) -> str:
    return "".join(
        f"{k} = {v!r}\n".replace("'", '"') if isinstance(v, str) else f"{k} = {v}\n"
        for k, v in fields.items()
    )


@pytest.fixture(params=list(FILES))
def file_case(request, tmp_path) -> tuple[Path | None, dict]:
    fields = FILES[request.param]
    if not fields:
        return None, {}
    path = tmp_path / "scene.toml"
    path.write_text(_toml(fields))
    return path, fields


@pytest.fixture(params=list(FLAGS))
def flag_case(request) -> tuple[list[str], dict]:
    return FLAGS[request.param]


def _cli_scene(command: str, path: Path | None, argv: list[str]) -> Scene:
    """The scene that ``taichi-slider <command>`` builds (``render``: per scene
    argument, as its command does)."""
    words = [command] + ([str(path)] if path else []) + argv
    args = build_parser().parse_args(words)
    if command == "render":
        return scene_from_args(args, scene_file(args.scenes[0]))
    return scene_from_args(args)


def _sweep_scene(path: Path | None, fields: dict, flags: dict) -> Scene:
    """The scene of a sweep whose [scene] is the file and whose axes are the flags
    (one value each), and the scene its worker rebuilds from the task."""
    axes = {k: [v] for k, v in flags.items()} or {"seed": [0]}
    sweep = Sweep.from_dict({"scene": dict(fields), "sweep": axes})
    (point,) = sweep.points
    return point.scene


def _paths(path, fields, argv, flags) -> dict[str, Scene]:
    """The scene each front door builds for the same explicit fields."""
    scenes = {
        "Scene(...)": Scene(**{**fields, **flags}),
        "Scene.replace": (Scene.from_toml(path) if path else Scene()).replace(**flags),
        "run": _cli_scene("run", path, argv),
        "view": _cli_scene("view", path, argv),
        "check-dt": _cli_scene("check-dt", path, argv),
        "sweep": _sweep_scene(path, fields, flags),
    }
    if path is not None:  # render needs a scene file
        scenes["render"] = _cli_scene("render", path, argv)
    return scenes


def test_every_path_gives_the_same_scene_and_in_force(file_case, flag_case):
    path, fields = file_case
    argv, flags = flag_case
    given = set(fields) | set(flags)
    expected_in_force = {
        name: "explicit" if name in given else "level" for name in LEVEL_FIELDS
    }
    scenes = _paths(path, fields, argv, flags)
    reference = scenes["Scene(...)"]
    for name, scene in scenes.items():
        assert scene.to_dict() == reference.to_dict(), name
        assert scene.accuracy_report["in_force"] == expected_in_force, name


def test_a_flag_level_fills_what_the_file_left_unset(tmp_path):
    path = tmp_path / "my.toml"
    path.write_text("size = 16\nt_end = 10\n")
    scene = _cli_scene("run", path, ["--accuracy", "publication"])
    assert (scene.integrator, scene.dt) == ("rk4", 0.0125)
    assert set(scene.accuracy_report["in_force"].values()) == {"level"}


def test_a_file_level_follows_a_dimension_given_by_flag(tmp_path):
    path = tmp_path / "level.toml"
    path.write_text('size = 16\nt_end = 10\naccuracy = "publication"\n')
    assert _cli_scene("run", path, ["--dim", "2"]).dt == 0.0088


def test_replace_rederives_what_the_level_filled_and_keeps_what_was_given():
    publication = Scene(accuracy="publication")
    assert publication.replace(dim=2).dt == 0.0088
    assert Scene().replace(accuracy="publication").integrator == "rk4"
    assert Scene().replace(accuracy="publication").dt == 0.0125
    given = Scene(dt=0.02, integrator="verlet")
    moved = given.replace(accuracy="publication", dim=2)
    assert (moved.integrator, moved.dt) == ("verlet", 0.02)
    assert moved.accuracy_report["in_force"]["dtype"] == "level"
    plated = Scene(k_plate=12.0)
    assert plated.dt == pytest.approx(0.0125)
    assert plated.replace(k_plate=0.0).dt == 0.025


def test_an_explicit_value_equal_to_the_levels_is_recorded_as_explicit():
    report = Scene(dt=0.025, integrator="verlet").accuracy_report
    assert report["in_force"] == {
        "integrator": "explicit",
        "dtype": "level",
        "dt": "explicit",
    }


def test_the_scene_as_given_resolves_to_the_same_scene_and_record():
    scene = Scene(size=16, accuracy="publication", dtype="f64")
    given = scene.to_dict(explicit_only=True)
    assert "dt" not in given and "integrator" not in given and given["dtype"] == "f64"
    again = Scene.from_dict(given)
    assert again == scene
    assert again.accuracy_report == scene.accuracy_report
    assert set(scene.to_dict()) == set(given) | {"dt", "integrator"}


def test_records_of_every_field_still_load_and_compare():
    """A record (summary.json, a checkpoint, sweep.json) holds every field resolved:
    it loads as that scene (its values explicit) and compares equal."""
    scene = Scene(size=16, accuracy="publication")
    record = scene.to_dict()
    loaded = Scene.from_dict(record)
    assert loaded == scene and scene.same_as(record) and loaded.same_as(record)
    older = {k: v for k, v in record.items() if k not in ("stick_rule", "threshold")}
    assert scene.same_as(older)


class _Captured(Exception):
    """Stops a sweep at its first task."""


@pytest.mark.parametrize("axis", [{"dim": [2]}, {"accuracy": ["publication"]}])
def test_a_sweep_worker_rebuilds_the_point_scene_and_its_in_force(
    tmp_path, monkeypatch, axis
):
    """A point travels to its worker as a dict (picklable, for Dask): the worker's
    scene (``Scene.from_dict(task.scene)``, as :func:`run_point` builds it) is the
    point's scene, with the same record of what was explicit."""
    import taichi_slider.sweep.execute as sweep_module
    from taichi_slider.sweep import run_sweep

    tasks = []

    def capture(task):
        tasks.append(task)
        raise _Captured

    monkeypatch.setattr(sweep_module, "run_point", capture)
    sweep = Sweep.from_dict({"scene": {"size": 16, "t_end": 10.0}, "sweep": axis})
    with pytest.raises(_Captured):
        run_sweep(sweep, tmp_path / "out")
    (point,) = sweep.points
    worker = Scene.from_dict(tasks[0].scene)
    assert worker.to_dict() == point.scene.to_dict()
    assert worker.accuracy_report == point.scene.accuracy_report
    assert set(worker.accuracy_report["in_force"].values()) == {"level"}


def test_a_recorded_scene_keeps_what_the_level_filled_in():
    """A run folder's summary.json holds every field and the accuracy report:
    :meth:`Scene.from_record` (what ``Run.load`` uses) gives back the scene with
    the same ``in_force``, so a loaded run reports what the user gave."""
    for scene in (
        Scene(size=16, accuracy="publication"),
        Scene(size=16, dt=0.025),  # explicit at the level's value
        Scene(size=16, dim=2, k_plate=0.5, integrator="rk4"),
    ):
        summary = {"scene": scene.to_dict(), "accuracy": scene.accuracy_report}
        loaded = Scene.from_record(summary["scene"], summary["accuracy"])
        assert loaded == scene
        assert loaded.accuracy_report == scene.accuracy_report
        assert loaded.replace(dim=2).to_dict() == scene.replace(dim=2).to_dict()
    # A record without a report, or with one that does not fit, reads as explicit.
    record = Scene(size=16).to_dict()
    assert Scene.from_record(record).level_filled == frozenset()
    wrong = {"in_force": {"dt": "level"}}
    assert Scene.from_record(dict(record, dt=0.02), wrong).dt == 0.02


def test_a_saved_run_loads_with_its_in_force(ts, tmp_path):
    from taichi_slider.run.simulate import Run, simulate

    run = simulate(Scene(size=8, t_end=1.0, accuracy="quick", integrator="verlet"))
    run.save(tmp_path / "run")
    loaded = Run.load(tmp_path / "run")
    assert loaded.scene.accuracy_report["in_force"] == {
        "integrator": "explicit",
        "dtype": "level",
        "dt": "level",
    }
