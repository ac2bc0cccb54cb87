"""The scene's fields are declared once, in the field table
(``taichi_slider.model.fields.FIELDS``): ``Scene``'s validation and docstring, the
command line's flags, the labelled data's attributes and the site's field table
(docs/site/scene-fields.md) are all derived from it.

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


def test_the_site_renders_the_generated_field_table():
    """The field table lives on the site (docs/site/scene-fields.md), rendered from
    ``markdown_table()`` when the site is built; README holds no copy to go stale."""
    page = ROOT / "docs" / "site" / "scene-fields.md"
    assert re.search(r"^```\{scene-fields\}\n```$", page.read_text(), re.M), (
        f"{page.name} does not hold the scene-fields directive"
    )
    assert "site/scene-fields" in (ROOT / "docs" / "index.md").read_text()
    directive = (ROOT / "docs" / "_ext" / "scene_fields.py").read_text()
    assert "fields.markdown_table()" in directive
    readme = (ROOT / "README.md").read_text()
    assert "| field | meaning |" not in readme, "README.md holds a copy of the table"
    assert "docs/site/scene-fields.md" in readme


def test_the_generated_field_table_has_a_row_of_five_cells_per_field():
    lines = markdown_table().splitlines()
    assert len(lines) == len(FIELDS) + 2
    for line, name in zip(lines[2:], FIELDS, strict=True):
        cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
        assert len(cells) == 5, line
        assert cells[0].strip() == f"`{name}`", line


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
