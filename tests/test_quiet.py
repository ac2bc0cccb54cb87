"""A quiet, conventional command line: no banner, no noise on stderr."""

import subprocess
import sys

import pytest

from taichi_slider.cli.main import main


def test_python_m_help_and_import_print_no_banner():
    done = subprocess.run(
        [sys.executable, "-m", "taichi_slider", "--help"], capture_output=True, text=True
    )
    assert done.returncode == 0 and "usage: taichi-slider" in done.stdout
    assert "[Taichi]" not in done.stdout + done.stderr
    done = subprocess.run(
        [sys.executable, "-c", "import taichi_slider"], capture_output=True, text=True
    )
    assert done.stdout == "" and "[Taichi]" not in done.stderr


def test_a_run_prints_no_taichi_lines(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "taichi_slider",
            "run",
            "--size",
            "8",
            "--t-end",
            "1",
            "--no-progress",
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "[Taichi]" not in done.stdout + done.stderr


@pytest.mark.parametrize(
    "argv,suggestion",
    [
        (["run", "--szie", "8"], "--size"),
        (["render", "x.toml", "--colour", "velocity"], "--color"),
        (["sweep", "s.toml", "--worker", "2"], "--workers"),
    ],
)
def test_a_misspelled_flag_gets_one_line_and_a_suggestion(capsys, argv, suggestion):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"did you mean {suggestion}?" in err[0]


def test_abbreviations_are_not_taken_for_flags(capsys):
    assert main(["run", "--t", "10"]) == 2  # not silently --t-end
    assert "unrecognized" in capsys.readouterr().err


def test_defaults_are_shown_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "(default: auto)" in out and "(default: cpu)" in out
    with pytest.raises(SystemExit):
        main(["view", "--help"])
    assert "GGUI window" in capsys.readouterr().out
