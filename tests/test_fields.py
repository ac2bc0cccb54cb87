"""The scene's fields are declared once, in the field table
(``taichi_slider.model.fields.FIELDS``): ``Scene``'s validation and docstring, the
command line's flags, the labelled data's attributes and the README's table are
all derived from it.

``Scene`` itself is written out as a frozen dataclass (type checkers and readers
see its fields and their types) with its defaults read from the table; the test
below holds its fields to the table, so that a field added to one and not the
other fails here rather than in a user's hands.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from taichi_slider.model import fields as fields_module
from taichi_slider.model.fields import FIELDS, FROM_LEVEL, Field, markdown_table
from taichi_slider.model.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


def mismatches(cls, table: dict[str, Field]) -> list[str]:
    """How a dataclass's fields differ from the table: names in order, defaults,
    annotated types."""
    found = []
    names = [f.name for f in dataclasses.fields(cls)]
    if names != list(table):
        found.append(f"fields {names} != table {list(table)}")
    for f in dataclasses.fields(cls):
        row = table.get(f.name)
        if row is None:
            continue
        kind = row.kind.__name__ + (" | None" if row.optional else "")
        if f.type != kind:
            found.append(f"{f.name}: annotated {f.type}, table {kind}")
        if f.default is not row.default and f.default != row.default:
            found.append(f"{f.name}: default {f.default!r}, table {row.default!r}")
    return found


def test_the_scene_has_exactly_the_tables_fields_types_and_defaults():
    assert mismatches(Scene, FIELDS) == []


def test_the_scene_docstring_describes_every_field_from_the_table():
    doc = Scene.__doc__ or ""
    for name, f in FIELDS.items():
        assert re.search(rf"^\s*{name} : ", doc, re.M), name
        first_words = " ".join((f.doc or f.help).split()[:4])
        assert first_words in " ".join(doc.split()), name


def test_the_readme_holds_exactly_the_generated_field_table():
    text = (ROOT / "README.md").read_text()
    section = text.split("### Scene fields", 1)[1].lstrip("\n").splitlines()
    rows = []
    for line in section:
        if not line.startswith("|"):
            break
        rows.append(line + "\n")
    assert "".join(rows) == markdown_table(), (
        "README.md's scene field table is generated: paste "
        "taichi_slider.model.fields.markdown_table() under '### Scene fields'"
    )


@pytest.mark.parametrize("name", [n for n, f in FIELDS.items() if f.choices])
def test_a_value_outside_the_choices_is_refused_naming_them(name):
    allowed = re.escape(FIELDS[name].allowed_text)
    with pytest.raises(ValueError, match=rf"Scene\.{name} = 'bogus': allowed: {allowed}$"):
        Scene(**{name: "bogus"})


@pytest.mark.parametrize(
    "name", [n for n, f in FIELDS.items() if f.minimum is not None or f.below]
)
def test_a_value_outside_the_range_is_refused_saying_the_range(name):
    f = FIELDS[name]
    bad = f.minimum - 1 if f.minimum is not None else f.below
    with pytest.raises(
        ValueError, match=rf"Scene\.{name} = .*: must .*{re.escape(f.range_text)}"
    ):
        Scene(**{name: f.kind(bad)})


@pytest.mark.parametrize("name", [n for n, f in FIELDS.items() if f.kind in (int, float)])
def test_a_value_of_the_wrong_type_is_refused(name):
    with pytest.raises(ValueError, match=rf"Scene\.{name} = 'x': "):
        Scene(**{name: "x"})
    with pytest.raises(ValueError, match=rf"Scene\.{name} = True: "):
        Scene(**{name: True})


def test_every_field_with_a_flag_is_offered_with_its_help(capsys):
    from taichi_slider.cli.main import main

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    for name, f in FIELDS.items():
        flag = "--" + name.replace("_", "-")
        assert (flag in text) == bool(f.flag), name
        if f.flag:
            assert " ".join(f.help.split()) in text, name


NEW = Field(
    "spring_noise",
    float,
    0.0,
    "spread of the spring constants",
    "spring noise",
    "1",
    minimum=0.0,
)


def test_a_field_added_to_the_table_reaches_flags_attrs_markdown_and_the_check(
    monkeypatch,
):
    from taichi_slider.cli.main import build_parser
    from taichi_slider.run.labelled import scene_attrs

    monkeypatch.setitem(FIELDS, NEW.name, NEW)
    args = build_parser().parse_args(["run", "--spring-noise", "0.5"])
    assert args.spring_noise == 0.5
    assert scene_attrs()["spring_noise"] == {
        "units": "1",
        "long_name": "spring noise",
        "description": "spread of the spring constants",
    }
    assert "| `spring_noise` | spread of the spring constants |" in markdown_table()
    assert "spring_noise : float" in fields_module.numpydoc_parameters()
    assert any("spring_noise" in m for m in mismatches(Scene, FIELDS))


def test_the_level_fields_are_those_whose_default_is_the_level():
    from taichi_slider.model.scene import LEVEL_FIELDS

    assert set(LEVEL_FIELDS) == {"integrator", "dtype", "dt"}
    assert all(FIELDS[n].default is FROM_LEVEL for n in LEVEL_FIELDS)
