"""The one reader of the package's TOML files: scene, render, sweep and figure files.

Every file is read by :func:`read_toml`, which refuses, before anything slow
happens, a file over :data:`MAX_FILE_BYTES` and one whose keys or values nest
deeper than :data:`MAX_NESTING` (a cheap scan of the text: the program reads
nothing deeper than 3, and the time Python's TOML parser takes grows with the
square of a dotted key's depth, 0.3 s for one key 3200 deep).
:func:`scene_tables` then checks a scene file's tables against what the program
reads, so that nothing a file says is dropped unread: an unknown table or key, or
a table or array where a field's single value belongs, is a one-line
``ValueError`` naming the file, the table and the key, with the closest known
name where one is close.

Taichi-free and free of the scene itself (:mod:`.scene` builds on it).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from .fields import FIELDS, NumberOr

#: Largest TOML file read (bytes): the shipped files are a few KB; a file of
#: megabytes is a mistake (the wrong file named), refused before it is parsed.
MAX_FILE_BYTES = 1 << 20

#: Deepest nesting of keys and values the reader parses: the count of dots in one
#: key, or of open brackets and braces at one place.  The deepest file the program
#: reads, ``[quick.figure]`` with ``steady = {window = 300}``, nests 3 deep.
MAX_NESTING = 8

#: The tables of a scene file beside ``[scene]``, and who reads them.
SCENE_FILE_TABLES = {
    "scene": "the scene's fields",
    "render": "what to picture (taichi-slider render)",
    "figure": "the figure scripts' settings (scripts/figcommon.py)",
    "quick": "the figure scripts' --quick changes: [quick.scene], [quick.figure]",
    "sweep": "a sweep file's grid (taichi-slider sweep; check-dt reads its [scene])",
}

#: The subtables of ``[quick]``.
QUICK_TABLES = ("scene", "figure")

_KEY_CHARS = frozenset(
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-. \t"
)


def did_you_mean(name: str, known: Iterable[str], shown: str | None = None) -> str:
    """``name`` (or ``shown``), with the closest of ``known`` suggested (difflib)
    where there is one: ``"mue (did you mean mu?)"``."""
    import difflib

    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    shown = name if shown is None else shown
    return f"{shown} (did you mean {close[0]}?)" if close else shown


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of a TOML file.

    Raises
    ------
    ValueError
        One line naming the file: a folder, over :data:`MAX_FILE_BYTES`, not UTF-8,
        nested deeper than :data:`MAX_NESTING`, or malformed TOML.
    FileNotFoundError
        When the file is missing.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not a TOML file")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ValueError(
            f"{path}: {size} bytes: a TOML file the program reads is at most "
            f"{MAX_FILE_BYTES} bytes"
        )
    raw = path.read_bytes()
    if len(raw) > MAX_FILE_BYTES:  # grown since it was measured
        raise ValueError(f"{path}: more than {MAX_FILE_BYTES} bytes: not a TOML file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{path}: not UTF-8 text (byte {exc.start}): a TOML file is UTF-8"
        ) from None
    deepest, line = nesting(text)
    if deepest > MAX_NESTING:
        raise ValueError(
            f"{path}: line {line}: keys or values nested {deepest} deep: the "
            f"program reads at most {MAX_NESTING}"
        )
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None


def nesting(text: str) -> tuple[int, int]:
    """The deepest nesting in TOML ``text`` and the line where it is first reached.

    One pass over the characters outside strings and comments: the depth at a
    place is the count of open brackets and braces there, or the count of dots in
    one key (a run of key characters, dots and quoted parts; a float's dot counts
    too).  Bounding both bounds the parser's work on every key, which grows
    with the square of a dotted key's depth.  The scan stops at the first place over
    :data:`MAX_NESTING`.

    Returns
    -------
    (int, int)
        The depth and the 1-based line number.
    """
    deepest, where = 0, 1
    line, brackets, dots = 1, 0, 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in "\"'":
            end = _string_end(text, i)
            line += text.count("\n", i, end)  # a multi-line string's lines
            i = end
            continue
        if c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        if c == "\n":
            line += 1
            dots = 0
        elif c in "[{":
            brackets += 1
            dots = 0
        elif c in "]}":
            brackets = max(brackets - 1, 0)
            dots = 0
        elif c == ".":
            dots += 1
        elif c not in _KEY_CHARS:
            dots = 0
        depth = max(brackets, dots)
        if depth > deepest:
            deepest, where = depth, line
            if deepest > MAX_NESTING:
                break
        i += 1
    return deepest, where


def _string_end(text: str, i: int) -> int:
    """The index just past the TOML string that opens at ``text[i]`` (the end of
    the text, or of the line, where it is not closed: the parser reports that)."""
    quote = text[i]
    if text.startswith(quote * 3, i):
        end = i + 3
        while True:
            end = text.find(quote * 3, end)
            if end < 0:
                return len(text)
            if quote == "'" or not _escaped(text, end):
                # A closing run may be 4 or 5 quotes long: the string keeps 1 or 2.
                while text.startswith(quote * 4, end) and end + 3 < len(text):
                    end += 1
                return end + 3
            end += 1
    end = i + 1
    while end < len(text):
        c = text[end]
        if c == "\n":
            return end
        if c == "\\" and quote == '"':
            end += 2
            continue
        if c == quote:
            return end + 1
        end += 1
    return end


def _escaped(text: str, i: int) -> bool:
    """Whether ``text[i]`` follows an odd run of backslashes."""
    run = 0
    while i - run - 1 >= 0 and text[i - run - 1] == "\\":
        run += 1
    return run % 2 == 1


def _shape(value: Any) -> str:
    """What a TOML value is, in words, for the messages."""
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return f"{value!r}"


def _kind_words(name: str) -> str:
    """What one value of the scene field ``name`` is, in words."""
    kind = FIELDS[name].kind
    if isinstance(kind, NumberOr):
        return kind.text
    return {int: "an integer", float: "a number", str: "a string"}.get(kind, kind.__name__)


def scene_fields(table: Mapping[str, Any], path: Path | str, where: str) -> None:
    """Check that every key of ``table`` is a scene field holding one value.

    ``where`` names the table in the messages (``"[scene]"``, ``"the top level"``).

    Raises
    ------
    ValueError
        One line naming the file, the table and the key.
    """
    unknown = [did_you_mean(name, FIELDS) for name in table if name not in FIELDS]
    if unknown:
        raise ValueError(
            f"{path}: {where}: unknown scene field(s): {', '.join(unknown)}; known: "
            f"{', '.join(FIELDS)}"
        )
    for name, value in table.items():
        if isinstance(value, (dict, list)):
            raise ValueError(
                f"{path}: {where}: {name} is {_shape(value)}, where one value "
                f"belongs ({_kind_words(name)})"
            )


def _plain_values(table: Mapping[str, Any], path: Path | str, where: str) -> None:
    """Check that no value of ``table`` is itself a table (arrays of plain values
    are the ``[render]`` table's lists)."""
    for name, value in table.items():
        items = value if isinstance(value, list) else [value]
        if any(isinstance(v, (dict, list)) for v in items):
            raise ValueError(
                f"{path}: {where}: {name} holds a table or an array of them, "
                f"where a value or a list of values belongs"
            )


def _unknown_table(name: str, known: Iterable[str], path: Path | str, what: str) -> str:
    """One line for the unknown table ``[name]``, with the closest known one."""
    import difflib

    known = list(known)
    close = difflib.get_close_matches(name.lower(), known, n=1, cutoff=0.6)
    hint = f" (did you mean [{close[0]}]?)" if close else ""
    return (
        f"{path}: unknown table [{name}]{hint}: {what} has the tables "
        f"{', '.join(f'[{k}]' for k in known)}"
    )


def scene_tables(data: Mapping[str, Any], path: Path | str) -> dict[str, Any]:
    """The scene's fields of a scene file's tables, every table checked.

    A scene file holds its fields in ``[scene]`` or at its top level (not both),
    and may hold the tables of :data:`SCENE_FILE_TABLES`; anything else is refused,
    so that no key the file gives is left unread.

    Parameters
    ----------
    data : dict
        The file's tables (:func:`read_toml`).
    path : Path or str
        The file, for the messages.

    Returns
    -------
    dict
        The scene's fields as the file gives them (empty if it gives none).

    Raises
    ------
    ValueError
        One line naming the file, the table and the key.
    """
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    loose = {k: v for k, v in data.items() if not isinstance(v, dict)}
    for name in tables:
        if name in SCENE_FILE_TABLES:
            continue
        if name in FIELDS:
            scene_fields({name: tables[name]}, path, "the top level")
        raise ValueError(_unknown_table(name, SCENE_FILE_TABLES, path, "a scene file"))
    if "scene" in tables and loose:
        name = next(iter(loose))
        hint = (
            "move it into [scene]"
            if name in FIELDS
            else f"unknown {did_you_mean(name, FIELDS, repr(name))}"
        )
        raise ValueError(f"{path}: the top level: {name} beside a [scene] table: {hint}")
    fields = tables.get("scene", loose)
    scene_fields(fields, path, "[scene]" if "scene" in tables else "the top level")
    _plain_values(tables.get("render", {}), path, "[render]")
    quick = tables.get("quick", {})
    for name, value in quick.items():
        if name not in QUICK_TABLES or not isinstance(value, dict):
            raise ValueError(
                _unknown_table(
                    f"quick.{name}", [f"quick.{q}" for q in QUICK_TABLES], path, "[quick]"
                )
            )
    scene_fields(quick.get("scene", {}), path, "[quick.scene]")
    return dict(fields)


def read_scene_file(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """A scene file's scene fields and all its tables, every table checked
    (:func:`scene_tables`); ``ValueError`` naming the file otherwise."""
    data = read_toml(path)
    return scene_tables(data, path), data


__all__ = [
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "SCENE_FILE_TABLES",
    "did_you_mean",
    "nesting",
    "read_scene_file",
    "read_toml",
    "scene_tables",
]
