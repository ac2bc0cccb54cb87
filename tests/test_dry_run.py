"""``--dry-run``: every command that simulates checks its whole input and output path,
prints one line saying what it would do, and exits 0 having simulated and written
nothing; a bad input is refused in one line, exit 2, exactly as without it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from taichi_slider.cli.main import main

SCENE = "[scene]\ndim = 1\nsize = 16\nmu = 2\nt_end = 10\n"
SWEEP = "[scene]\nsize = 16\nt_end = 10\n[sweep]\nmu = [1, 2, 4]\nseed = [0, 1]\n"


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.toml").write_text(SCENE)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path


def files_in(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def only_line(text: str) -> str:
    lines = text.splitlines()
    assert len(lines) == 1, text
    return lines[0]


def test_a_dry_run_says_what_would_run_and_writes_nothing(in_tmp, capsys):
    before = files_in(in_tmp)
    assert main(["run", "s.toml", "--dry-run"]) == 0
    out, err = capsys.readouterr()
    line = only_line(out)
    assert re.fullmatch(
        r"would run: 1D 16 periodic, mu = 2, verlet dt = [\d.]+, T = 10, "
        r"1 realization -> runs/1d-N16-periodic-mu2-verlet-seed0-[\d-]+",
        line,
    ), line
    assert err == ""
    assert files_in(in_tmp) == before


def test_a_dry_run_of_the_default_scene_names_its_out(in_tmp, capsys):
    assert main(["run", "--dry-run", "--out", "here", "--realizations", "3"]) == 0
    line = only_line(capsys.readouterr().out)
    assert line.startswith("would run: 1D 4096 periodic, mu = ") and line.endswith(
        "T = 1000, 3 realizations -> here"
    )
    assert not (in_tmp / "here").exists()


def test_a_dry_run_of_a_render_names_the_picture_and_its_kind(in_tmp, capsys):
    before = files_in(in_tmp)
    assert main(["render", "s.toml", "--out", "st.png", "--dry-run"]) == 0
    line = only_line(capsys.readouterr().out)
    assert line.startswith("would render: 1D 16 periodic") and line.endswith(
        ", spacetime -> st.png"
    )
    assert files_in(in_tmp) == before


def test_a_dry_run_of_a_sweep_counts_its_points(in_tmp, capsys):
    before = files_in(in_tmp)
    assert main(["sweep", "sweep.toml", "--dry-run"]) == 0
    line = only_line(capsys.readouterr().out)
    assert line == "would sweep: 6 point(s) of mu, seed -> runs/sweeps/sweep"
    assert files_in(in_tmp) == before


def test_a_dry_run_of_check_dt_names_its_reference_and_json(in_tmp, capsys):
    before = files_in(in_tmp)
    assert main(["check-dt", "s.toml", "--reference", "exact", "--dry-run"]) == 0
    line = only_line(capsys.readouterr().out)
    assert line.startswith("would check dt: 1D 16 periodic") and line.endswith(
        "reference exact -> runs/check-dt/s.json"
    )
    assert files_in(in_tmp) == before


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "bad.toml", "--dry-run"],
        ["render", "bad.toml", "--out", "x.png", "--dry-run"],
        ["check-dt", "bad.toml", "--dry-run"],
        ["sweep", "bad.toml", "--dry-run"],
    ],
    ids=lambda argv: argv[0],
)
def test_a_dry_run_of_a_bad_file_exits_2_with_one_line(in_tmp, capsys, argv):
    (in_tmp / "bad.toml").write_text('[scene]\nmu = "two"\n[sweep]\nseed = [1, 2]\n')
    before = files_in(in_tmp)
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert re.fullmatch(r"taichi-slider: error: bad\.toml: [^\n]*mu = 'two'[^\n]*\n", err)
    assert out == ""
    assert files_in(in_tmp) == before


def test_a_dry_run_still_checks_the_output_path(in_tmp, capsys):
    (in_tmp / "taken").mkdir()
    (in_tmp / "taken" / "notes.txt").write_text("mine")
    assert main(["run", "s.toml", "--out", "taken", "--dry-run"]) == 2
    assert "taken" in only_line(capsys.readouterr().err)


@pytest.mark.parametrize("command", ["run", "render", "check-dt"])
def test_a_dry_run_reads_the_initial_file_as_the_run_would(in_tmp, capsys, command):
    """``initial_file`` naming a folder (or a file that is not an array) was
    accepted by ``--dry-run`` (exit 0, "would run") and refused only by the run:
    it is read and checked as the run reads it."""
    (in_tmp / "idir").mkdir()
    (in_tmp / "not.npy").write_text("not an array")
    for name, words in (("idir", "a folder"), ("not.npy", "cannot read")):
        (in_tmp / "i.toml").write_text(
            f'size = 16\nt_end = 2\ninitial = "file"\ninitial_file = "{name}"\n'
            '[render]\noutput = "i.png"\n'
        )
        assert main([command, "i.toml", "--dry-run"]) == 2
        err = only_line(capsys.readouterr().err)
        assert f"Scene.initial_file = '{in_tmp / name}'" in err or name in err, err
        assert words in err, err
    assert not (in_tmp / "runs").exists()


@pytest.mark.parametrize(
    "command", [["run", "--dry-run"], ["check-dt", "--dry-run"], ["view"]]
)
def test_a_file_with_no_scene_field_is_refused_by_a_command_that_reads_only_the_scene(
    in_tmp, capsys, command
):
    (in_tmp / "r.toml").write_text('[render]\nkind = "spacetime"\n')
    before = files_in(in_tmp)
    assert main([command[0], "r.toml", *command[1:]]) == 2
    line = only_line(capsys.readouterr().err)
    assert "no scene field" in line and "default scene" in line
    assert files_in(in_tmp) == before


def test_render_reads_a_file_that_has_only_a_render_table(in_tmp, capsys):
    (in_tmp / "r.toml").write_text('[render]\nkind = "spacetime"\n')
    assert main(["render", "r.toml", "--out", "r.png", "--dry-run"]) == 0
