"""The taichi-slider command line."""

import json
import subprocess
import sys

import pytest

from taichi_slider.cli.main import main


def test_console_script_end_to_end(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "taichi_slider.cli.main",
            "run",
            "--dim",
            "1",
            "--size",
            "32",
            "--mu",
            "2",
            "--t-end",
            "5",
            "--realizations",
            "2",
            "--seed",
            "1",
            "--integrator",
            "rk4",
            "--dtype",
            "f32",
            "--bc",
            "free",
            "--dt",
            "0.1",
            "--arch",
            "cpu",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "stuck fraction" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["integrator"] == "rk4"
    assert summary["scene"]["dtype"] == "f32"
    assert summary["scene"]["bc"] == "free"
    assert summary["command"].startswith("taichi-slider run")


def test_toml_with_flag_override(ts, tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text("dim = 2\nsize = 6\nmu = 2.5\nt_end = 3\nrealizations = 2\n")
    out = tmp_path / "run"
    assert main(["run", str(scene), "--mu", "1.5", "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["mu"] == 1.5 and summary["scene"]["dim"] == 2
    assert summary["energy_initial_mean"] == pytest.approx(36 * 1.5)


@pytest.mark.parametrize(
    "args, message",
    [
        # The error names the flag the user typed, not the Python field.
        (["--mu", "-1"], "--mu -1.0: must be > 0"),
        (["--size", "0"], "--size 0: must be >= 1"),
        (["--dt", "2"], "--dt 2.0: must satisfy"),
        (["--t-end", "0.01"], "--t-end 0.01: must be >= dt"),
    ],
)
def test_bad_values_exit_nonzero_with_one_line(ts, tmp_path, capsys, args, message):
    out = tmp_path / "run"
    assert main(["run", "--out", str(out), "--no-progress"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("taichi-slider: error:") and message in err
    assert len(err.splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_malformed_toml_and_missing_file(ts, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("size = [1,\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert "malformed TOML" in err and len(err.splitlines()) == 1
    assert main(["run", str(tmp_path / "none.toml"), "--out", str(tmp_path / "r")]) == 2
    assert "no such scene file" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_existing_output_is_not_clobbered(ts, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["run", "--size", "8", "--t-end", "1", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert (out / "keep.txt").read_text() == "mine"


def test_help_lists_every_integrator(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    from taichi_slider.model.scene import INTEGRATOR_NOTES, INTEGRATORS

    for name in INTEGRATORS:  # one line each, with its accuracy and cost
        assert f"{name} {' '.join(INTEGRATOR_NOTES[name].split())}" in text, name


def test_run_with_the_exact_integrator_reports_events(tmp_path, capsys):
    out = tmp_path / "exact"
    assert (
        main(
            [
                "run",
                "--integrator",
                "exact",
                "--size",
                "32",
                "--t-end",
                "10",
                "--dt",
                "0.5",
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    line = capsys.readouterr().out
    assert "on numpy (events)" in line and "events in" in line
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["integrator"] == "exact"
    assert summary["energy_relative_change"] < 1e-12
    assert set(summary["events"]) >= {"stick", "slip", "searches"}


def test_the_exit_statuses_the_code_uses_are_those_the_docstring_lists():
    """Every status a command returns (``return N``, ``N if … else M``), and every
    interruption's (``STOP_SIGNALS``), is listed in ``cli/main.py``'s docstring,
    and nothing else is."""
    import ast
    import re
    from pathlib import Path

    import taichi_slider.cli.main as cli_main
    from taichi_slider.cli.errors import STOP_SIGNALS

    used = set(STOP_SIGNALS.values())
    folder = Path(cli_main.__file__).parent
    for name in ("main.py", "commands.py", "errors.py"):
        for node in ast.walk(ast.parse((folder / name).read_text())):
            if isinstance(node, ast.Return) and node.value is not None:
                values = [node.value]
                if isinstance(node.value, ast.IfExp):
                    values = [node.value.body, node.value.orelse]
                used |= {
                    v.value
                    for v in values
                    if isinstance(v, ast.Constant) and type(v.value) is int
                }
    doc = cli_main.__doc__.split("Exit statuses:")[1]
    listed = {int(n) for n in re.findall(r"(?:^|[;,] )(\d+) ", " ".join(doc.split()))}
    assert listed == used, (sorted(listed), sorted(used))
