"""Scene, render and sweep files: the one reader reads every table the program knows
and refuses, in one line naming the file, the table and the key, whatever it does
not read (an unknown or misspelt table or key, a table where a value belongs, a key
nested too deep, a file too large), so that no line of a file is dropped unread."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taichi_slider.cli.main import main
from taichi_slider.model.fields import FIELDS
from taichi_slider.model.files import MAX_FILE_BYTES, MAX_NESTING, nesting, read_toml
from taichi_slider.model.scene import Scene
from taichi_slider.render.spec import RenderSpec
from taichi_slider.sweep import Sweep, SweepError

ROOT = Path(__file__).resolve().parents[1]


def write(folder: Path, text: str, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


# ---------------------------------------------------------------- the defects


def test_a_misspelt_scene_table_is_refused_with_the_table_it_means(tmp_path):
    path = write(tmp_path, "[Scene]\nmu = 9\n")
    with pytest.raises(
        ValueError, match=r"s\.toml: unknown table \[Scene\] \(did you mean \[scene\]\?\)"
    ):
        Scene.from_toml(path)


def test_a_field_written_as_a_table_is_refused_naming_the_field(tmp_path):
    path = write(tmp_path, "mu = {value = 9}\n")
    with pytest.raises(ValueError, match=r"s\.toml: the top level: mu is a table"):
        Scene.from_toml(path)
    inside = write(tmp_path, "[scene]\nmu = {value = 9}\n", "inside.toml")
    with pytest.raises(ValueError, match=r"inside\.toml: \[scene\]: mu is a table"):
        Scene.from_toml(inside)


def test_a_field_written_as_an_array_is_refused_naming_the_field(tmp_path):
    path = write(tmp_path, "[scene]\nsize = [8, 16]\n")
    with pytest.raises(ValueError, match=r"\[scene\]: size is an array.*an integer"):
        Scene.from_toml(path)


def test_keys_nested_thousands_deep_are_refused_at_once(tmp_path):
    path = write(tmp_path, ".".join(["a"] * 5000) + " = 1\n")
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"s\.toml: line 1: keys or values nested"):
        Scene.from_toml(path)
    assert time.perf_counter() - start < 1.0


def test_brackets_nested_thousands_deep_are_refused_at_once(tmp_path):
    path = write(tmp_path, "mu = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ValueError, match="nested"):
        Scene.from_toml(path)


def test_a_file_over_the_size_bound_is_refused_before_it_is_parsed(tmp_path):
    path = write(tmp_path, "# " + "x" * MAX_FILE_BYTES + "\nmu = 2\n")
    with pytest.raises(ValueError, match=r"s\.toml: \d+ bytes: .* at most"):
        read_toml(path)


# ---------------------------------------------------------------- what is kept


def test_the_depth_scan_ignores_dots_and_brackets_in_strings_and_comments():
    text = (
        '[quick.figure]\ntitle = "a.b.c.d.e.f.g.h.i.j [[[[[[[[[["\n'
        "# a.b.c.d.e.f.g.h.i.j {{{{{{{{{{\n"
        "x = '''\n[[[[[[[[[[ a.b.c.d.e.f.g.h.i.j\n'''\n"
        "steady = { window = 300 }\n"
    )
    assert nesting(text)[0] <= 2
    assert nesting("a . b . c = 1\n")[0] == 2
    assert nesting('a."b.c".d = 1\n')[0] == 2


def test_top_level_fields_and_a_scene_table_both_still_load(tmp_path):
    top = Scene.from_toml(write(tmp_path, "size = 16\nmu = 2.5\n", "top.toml"))
    table = Scene.from_toml(write(tmp_path, "[scene]\nsize = 16\nmu = 2.5\n", "t.toml"))
    assert top == table == Scene(size=16, mu=2.5)


def test_a_file_of_render_settings_only_runs_the_default_scene(tmp_path):
    path = write(tmp_path, '[render]\noutput = "a.png"\n')
    assert Scene.from_toml(path) == Scene()
    assert RenderSpec.from_toml(path).output == "a.png"


def test_a_top_level_key_that_is_not_a_field_is_refused(tmp_path):
    path = write(tmp_path, "size = 16\nmue = 2\n")
    with pytest.raises(
        ValueError,
        match=r"the top level: unknown scene field\(s\): mue \(did you mean mu\?\)",
    ):
        Scene.from_toml(path)


def test_a_key_beside_a_scene_table_is_refused(tmp_path):
    path = write(tmp_path, "mu = 3\n[scene]\nsize = 16\n")
    with pytest.raises(
        ValueError, match=r"mu beside a \[scene\] table: move it into \[scene\]"
    ):
        Scene.from_toml(path)


def test_an_unknown_table_beside_the_scene_is_refused(tmp_path):
    path = write(tmp_path, "[scene]\nsize = 16\n[rendr]\nkind = 'auto'\n")
    with pytest.raises(
        ValueError, match=r"unknown table \[rendr\] \(did you mean \[render\]\?\)"
    ):
        Scene.from_toml(path)


def test_an_unknown_quick_table_is_refused(tmp_path):
    path = write(tmp_path, "[scene]\nsize = 16\n[quick.scenes]\nsize = 8\n")
    with pytest.raises(
        ValueError,
        match=r"unknown table \[quick\.scenes\] \(did you mean \[quick\.scene\]\?\)",
    ):
        Scene.from_toml(path)


def test_a_render_table_inside_render_is_refused(tmp_path):
    path = write(tmp_path, "[render]\noutput = 'a.png'\n[render.extra]\nx = 1\n")
    with pytest.raises(ValueError, match=r"\[render\]: extra holds a table"):
        Scene.from_toml(path)


def test_an_unknown_render_key_is_refused_by_the_render_reader(tmp_path):
    path = write(tmp_path, "[render]\noutptu = 'a.png'\n")
    with pytest.raises(
        ValueError,
        match=r"s\.toml: \[render\]: unknown render field.*outptu \(did you mean output",
    ):
        RenderSpec.from_toml(path)


def test_a_misspelt_sweep_table_is_refused_with_the_table_it_means(tmp_path):
    path = write(tmp_path, "[scene]\nsize = 16\n[Sweep]\nmu = [1, 2]\n")
    with pytest.raises(SweepError, match=r"\[Sweep\] \(did you mean sweep\?\)"):
        Sweep.from_toml(path)


def test_a_sweep_scene_field_written_as_a_table_is_refused(tmp_path):
    path = write(tmp_path, "[scene]\nsize = {n = 16}\n[sweep]\nmu = [1, 2]\n")
    with pytest.raises(SweepError, match=r"\[scene\]: size is a table"):
        Sweep.from_toml(path)


def test_a_scene_table_that_is_not_a_table_is_refused_by_the_sweep_reader(tmp_path):
    path = write(tmp_path, "scene = 3\n[sweep]\nmu = [1, 2]\n")
    with pytest.raises(SweepError, match=r"scene = 3: must be a table"):
        Sweep.from_toml(path)


SHIPPED = sorted(
    p
    for folder in ("taichi_slider/scenes", "examples", "tests")
    for p in (ROOT / folder).rglob("*.toml")
)
SWEEPS = sorted((ROOT / "scripts" / "sweeps").glob("*.toml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_scene_file_loads(path):
    scene = Scene.from_toml(path)
    assert isinstance(scene, Scene)
    RenderSpec.from_toml(path)


@pytest.mark.parametrize("path", SWEEPS, ids=lambda p: p.name)
def test_every_shipped_sweep_file_loads(path):
    assert Sweep.from_toml(path).points


# ---------------------------------------------------------------- generated files

KNOWN = ("scene", "render", "figure", "quick")
MISSPELT_TABLES = ("Scene", "scenes", "rendr", "Render", "figures", "quik", "sweeps")
FIELD_NAMES = tuple(FIELDS)
MISSPELT_KEYS = ("mue", "Size", "t-end", "dtt", "realisations", "bcs", "seeds")
#: Values that may be right for the field (the scene may still refuse them).
GOOD = {
    "dim": st.sampled_from([1, 2]),
    "size": st.integers(1, 64),
    "bc": st.sampled_from(["periodic", "fixed", "free"]),
    "mu": st.floats(0.1, 50),
    "dt": st.sampled_from([0.01, 0.025, 0.05]),
    "t_end": st.sampled_from([1, 10, 100.0]),
    "realizations": st.integers(1, 4),
    "seed": st.integers(0, 99),
    "integrator": st.sampled_from(["verlet", "rk4"]),
}
WRONG = st.one_of(
    st.dictionaries(st.sampled_from(["value", "x"]), st.integers(0, 9), min_size=1),
    st.lists(st.integers(0, 9), min_size=1, max_size=3),
    st.text("abc", min_size=1, max_size=4),
    st.booleans(),
)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"


@st.composite
def scene_entries(draw, wrong_share: float = 0.2):
    """A [scene] table's (or the top level's) entries, and whether one is wrong
    (a table or an array where a value belongs, an unknown key)."""
    entries: dict = {}
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(["good"] * 6 + ["wrong_type", "unknown"]))
        if kind == "unknown":
            entries[draw(st.sampled_from(MISSPELT_KEYS))] = draw(st.integers(1, 9))
        else:
            name = draw(st.sampled_from(sorted(GOOD)))
            if kind == "wrong_type":
                value = draw(WRONG)
            else:
                value = draw(GOOD[name])
            entries[name] = value
    # A later draw of a name replaces an earlier one: what is wrong is what is left.
    wrong = any(
        name in MISSPELT_KEYS or isinstance(value, (dict, list))
        for name, value in entries.items()
    )
    return entries, wrong


@st.composite
def scene_files(draw):
    """The text of a generated scene file, its scene entries, and whether the reader
    must refuse it whatever its values."""
    entries, wrong = draw(scene_entries())
    lines, refused = [], wrong
    in_table = draw(st.booleans())
    if in_table:
        lines.append("[scene]")
    lines += [f"{k} = {toml_value(v)}" for k, v in entries.items()]
    for table in draw(
        st.lists(st.sampled_from(KNOWN[1:] + MISSPELT_TABLES), max_size=2, unique=True)
    ):
        if table in MISSPELT_TABLES:
            refused = True
        if table == "quick":
            lines.append("[quick.scene]")
            lines.append(f"size = {draw(st.integers(1, 64))}")
        elif table == "render":
            lines.append("[render]")
            lines.append('output = "a.png"')
        else:
            lines.append(f"[{table}]")
            lines.append("mu = [1, 2]")
    if draw(st.integers(0, 9)) == 0:  # a deep dotted key
        depth = draw(st.integers(2, 40))
        lines.insert(0, ".".join(["deep"] * depth) + " = 1")
        refused = True
    return "\n".join(lines) + "\n", entries, refused


FLAGS = st.lists(
    st.one_of(
        st.tuples(st.just("--mu"), st.floats(0.1, 50).map(repr)),
        st.tuples(st.just("--size"), st.integers(1, 64).map(str)),
        st.tuples(st.just("--realizations"), st.integers(-1, 4).map(str)),
        st.tuples(st.just("--mue"), st.just("2")),
    ),
    max_size=2,
    unique_by=lambda f: f[0],
)


def expected(entries: dict, flags: list) -> dict:
    given = dict(entries)
    for flag, value in flags:
        name = flag[2:].replace("-", "_")
        given[name] = float(value) if name == "mu" else int(value)
    return given


def check_file(folder: Path, text: str, entries: dict, refused: bool, flags: list, capsys):
    path = write(folder, text)
    capsys.readouterr()
    argv = ["run", str(path), "--dry-run", "--out", str(folder / "run")]
    code = main(argv + [part for flag in flags for part in flag])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    if code == 0:
        assert not refused and "--mue" not in [f for f, _ in flags]
        assert err == "" and out.startswith("would run: ") and out.count("\n") == 1
        scene = Scene.from_toml(path).replace(**expected({}, flags))
        for name, value in expected(entries, flags).items():
            assert getattr(scene, name) == value, name  # no key dropped
    else:
        assert code == 2, err
        assert re.fullmatch(r"taichi-slider: error: [^\n]+\n", err), err
    assert not (folder / "run").exists()


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(scene_files(), FLAGS)
def test_every_generated_scene_file_is_read_whole_or_refused_in_one_line(
    tmp_path, capsys, case, flags
):
    text, entries, refused = case
    check_file(tmp_path, text, entries, refused, flags, capsys)


@pytest.mark.slow
@settings(
    max_examples=1000,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(scene_files(), FLAGS)
def test_many_generated_scene_files_are_read_whole_or_refused_in_one_line(
    tmp_path, capsys, case, flags
):
    text, entries, refused = case
    check_file(tmp_path, text, entries, refused, flags, capsys)


def test_the_bounds_are_those_the_shipped_files_leave_room_under():
    deepest = max(nesting(p.read_text())[0] for p in SHIPPED + SWEEPS)
    assert deepest < MAX_NESTING


def test_run_refuses_a_bad_render_or_sweep_key_it_does_not_read_itself(tmp_path, capsys):
    render = write(tmp_path, "size = 16\n[render]\noutptu = 'a.png'\n", "r.toml")
    assert main(["run", str(render), "--dry-run"]) == 2
    assert "outptu (did you mean output?)" in capsys.readouterr().err
    sweep = write(tmp_path, "[scene]\nsize = 16\n[sweep]\nmoo = [1, 2]\n", "w.toml")
    assert main(["check-dt", str(sweep), "--dry-run"]) == 2
    assert "unknown field 'moo'" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.toml", "w.toml"]


def test_a_dry_run_of_a_misspelt_scene_table_exits_2_in_one_line(tmp_path, capsys):
    path = write(tmp_path, "[Scene]\nmu = 9\n")
    assert main(["run", str(path), "--dry-run"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert "unknown table [Scene] (did you mean [scene]?)" in err
