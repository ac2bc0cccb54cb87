"""A clean tree and a conventional command line: default outputs land in
ignored folders, the provenance names the file written, shipped scenes by name, -q and
-v, errors that name the flag typed, "did you mean" for fields, labelled bars."""

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from taichi_slider.cli.main import (
    build_parser,
    default_check_dt_json,
    default_out,
    default_sweep_out,
    main,
)
from taichi_slider.model.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--size", "8", "--t-end", "1", "--no-progress"]


def figure_script_defaults():
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import figcommon
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    return figcommon.parser("A figure.\n").parse_args([])


def default_outputs() -> list[Path]:
    """A file of every kind each command writes when not told where."""
    figures = figure_script_defaults()
    render = build_parser().parse_args(["render", "patches"])
    view = build_parser().parse_args(["view"])
    run = default_out(Scene())
    return [
        Path(figures.out_dir) / "fig2_transient.png",
        Path(figures.cache) / "steady-abc" / "summary.json",
        Path(render.out_dir) / "patches.gif",
        Path(render.out_dir) / "patches.gif.json",
        Path(view.frames_dir) / "frame-2d-mu2.5-T000010.0.png",
        run / "summary.json",
        run.with_name(f"{run.name}.checkpoint.npz"),
        default_sweep_out("scripts/sweeps/fig3.toml") / "results.nc",
        default_check_dt_json("fig3.toml"),
        ROOT / "examples" / "out" / "sweep-example" / "results.nc",
    ]


def test_every_default_output_is_ignored_by_git():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    paths = [str(p) for p in default_outputs()]
    done = subprocess.run(
        ["git", "check-ignore", "--no-index", "--stdin"],
        cwd=ROOT,
        input="\n".join(paths) + "\n",
        capture_output=True,
        text=True,
    )
    ignored = set(done.stdout.split())
    assert [p for p in paths if p not in ignored] == []


def test_figure_scripts_write_outside_media_by_default():
    out = Path(figure_script_defaults().out_dir)
    assert out.parts[0] != "media" and out == Path("out/figures")


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


ANIMATION = """dim = 2
size = 4
t_end = 1
[render]
kind = "animation"
output = "named_in_the_file.gif"
frames = 2
"""


def test_render_provenance_names_the_file_written_with_out(ts, in_tmp, capsys):
    pytest.importorskip("imageio")
    from taichi_slider.render import read_png_metadata

    (in_tmp / "a.toml").write_text(ANIMATION)
    assert main(["render", "a.toml", "--out", "sub/x.gif", "--no-progress"]) == 0
    sidecar = json.loads((in_tmp / "sub" / "x.gif.json").read_text())
    assert sidecar["render"]["output"] == "x.gif"
    assert not (in_tmp / "named_in_the_file.gif").exists()
    # A shipped scene, by name, to a PNG: its text chunk names it too.
    assert (
        main(
            ["render", "fig1a", "--size", "8", "--t-end", "2", "--columns", "3"]
            + ["--out", "y.png", "--no-progress"]
        )
        == 0
    )
    assert read_png_metadata(in_tmp / "y.png")["render"]["output"] == "y.png"
    assert capsys.readouterr().out.splitlines() == ["wrote sub/x.gif", "wrote y.png"]


def test_view_saves_frames_under_out(ts, in_tmp, monkeypatch):
    import taichi_slider.render.viewer as viewer

    seen = {}

    class Fake:
        def __init__(self, scene, **options):
            seen.update(options)

        def run(self):
            pass

    monkeypatch.setattr(viewer, "Viewer", Fake)
    assert main(["view", "--size", "4"]) == 0
    assert Path(seen["frames_dir"]) == Path("out/frames")


def test_shipped_scenes_by_name_and_one_line_for_an_unknown_one(ts, tmp_path, capsys):
    from taichi_slider import scenes

    assert {"patches", "fig1a", "fig10", "array64"} <= set(scenes.names())
    assert "default" not in scenes.names()  # renamed for what it is: array64
    out = tmp_path / "r"
    assert (
        main(
            ["run", "array64", "--size", "4", "--t-end", "1", "--out", str(out)]
            + ["--no-progress", "-q"]
        )
        == 0
    )
    scene = json.loads((out / "summary.json").read_text())["scene"]
    assert (scene["dim"], scene["mu"], scene["realizations"]) == (2, 2.5, 4)
    capsys.readouterr()
    assert main(["render", "pachtes"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean patches?" in err[0] and "fig12" in err[0]


def test_quiet_prints_nothing_and_verbose_says_more(ts, tmp_path, capsys):
    assert main(["run", *TINY, "-q", "--out", str(tmp_path / "q")]) == 0
    assert capsys.readouterr() == ("", "")
    assert main(["run", *TINY, "-v", "--out", str(tmp_path / "v")]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("wrote ")
    assert "scene: {" in captured.err and "compile" in captured.err
    with pytest.raises(SystemExit):
        main(["run", "-q", "-v"])
    assert "not allowed with" in capsys.readouterr().err


def test_errors_name_the_flag_typed_and_fields_get_suggestions(ts, tmp_path, capsys):
    def error(*argv):
        assert main(list(argv)) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1, lines
        return lines[0]

    out = str(tmp_path / "o.png")
    assert "--scale 0: " in error("render", "fig1a", "--scale", "0", "--out", out)
    assert "--realizations 0: must be >= 1" in error("run", "--realizations", "0")
    bad = tmp_path / "bad.toml"
    bad.write_text("mu = -1\n")
    assert "Scene.mu = -1" in error("run", str(bad))  # from the file: the field
    bad.write_text("mue = 2\nt_ned = 3\n")
    message = error("run", str(bad))
    assert "mue (did you mean mu?)" in message and "t_ned (did you mean t_end?)" in message
    sweep = tmp_path / "s.toml"
    sweep.write_text("[scene]\nsise = 4\n[sweep]\nmu = [1, 2]\n")
    assert "'sise' (did you mean size?)" in error("sweep", str(sweep))


def test_sweep_bar_is_labelled_and_point_lines_sit_above_it(ts, tmp_path, capsys):
    pytest.importorskip("tqdm")
    path = tmp_path / "fig-tiny.toml"
    path.write_text("[scene]\nsize = 8\nt_end = 2\n[sweep]\nmu = [2, 3]\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "fig-tiny: 100%" in err
    lines = [part.strip() for line in err.split("\n") for part in line.split("\r")]
    assert "p000-mu2: ran" in lines and "p001-mu3: ran" in lines
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "-q"]) == 0
    assert capsys.readouterr() == ("", "")


def test_a_notebook_without_ipywidgets_gets_a_plain_bar_and_no_warning():
    code = textwrap.dedent("""
        import sys, types, warnings
        from taichi_slider.io.progress import bar
        # What tqdm sees in a Jupyter kernel; ipywidgets missing.
        sys.modules["ipykernel.zmqshell"] = types.ModuleType("ipykernel.zmqshell")
        ipython = types.ModuleType("IPython")
        ipython.get_ipython = lambda: type("ZMQInteractiveShell", (), {})()
        sys.modules["IPython"] = ipython
        sys.modules["ipywidgets"] = None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            b = bar(3, desc="scene")
            b.update(3)
            b.close()
            from tqdm.auto import tqdm  # no "IProgress not found" either
            from tqdm.autonotebook import tqdm as chosen
        assert not caught, [str(w.message) for w in caught]
        assert type(b).__module__ == "tqdm.std" and chosen.__module__ == "tqdm.std"
        print("clean")
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and "clean" in done.stdout, done.stderr[-2000:]
    assert "IProgress" not in done.stderr and "scene: 100%" in done.stderr
