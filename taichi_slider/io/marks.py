"""Marks of ours and the looks at a path that every check of an output uses.

The lowest layer of :mod:`taichi_slider.io`: the tag every output of ours carries
(:func:`tag`), the errors an output check raises, and quiet ``lstat``-based looks
(never following a link) at what a path is.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

#: The value of ``written_by`` in every mark and tag of ours.
WRITTEN_BY = "taichi-slider"


class OutputError(ValueError):
    """An output that may not be written or replaced: one line, exit status 2."""


class OutputExists(OutputError, FileExistsError):
    """The output exists and the caller did not ask to replace it."""


class OutputLocked(OutputError):
    """Another live process holds the output's lock."""


def tag(kind: str) -> dict[str, str]:
    """What every file of ours carries: ``{"written_by": "taichi-slider", "kind": …}``."""
    return {"written_by": WRITTEN_BY, "kind": kind}


def is_tagged(data: Any, kind: str | None = None) -> bool:
    """Whether ``data`` (a parsed JSON value) carries our tag (of ``kind``)."""
    return (
        isinstance(data, dict)
        and data.get("written_by") == WRITTEN_BY
        and (kind is None or data.get("kind") == kind)
    )


def describe_mode(mode: int) -> str:
    """``a folder``, ``a file``, ``a FIFO``, ``a character device``, …"""
    for test, what in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISREG, "a file"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return what
    return "not a file"


def _is_file(path: Path) -> bool:
    st = _lstat_quiet(path)
    return st is not None and stat.S_ISREG(st.st_mode)


def _is_folder(path: Path) -> bool:
    st = _lstat_quiet(path)
    return st is not None and stat.S_ISDIR(st.st_mode)


def _lstat_quiet(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except OSError:
        return None


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _tail(path: Path, n: int) -> bytes:
    try:
        with open(path, "rb") as f:
            f.seek(max(0, os.fstat(f.fileno()).st_size - n))
            return f.read(n)
    except OSError:
        return b""


def _head(path: Path, n: int) -> bytes:
    try:
        with open(path, "rb") as f:
            return f.read(n)
    except OSError:
        return b""


def _is_link(path: Path) -> bool:
    st = _lstat_quiet(path)
    return st is not None and stat.S_ISLNK(st.st_mode)


__all__ = [
    "WRITTEN_BY",
    "OutputError",
    "OutputExists",
    "OutputLocked",
    "describe_mode",
    "is_tagged",
    "tag",
]
