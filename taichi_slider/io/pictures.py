"""Pictures of ours: the tag each picture carries inside itself, and its sidecar.

A PNG carries our tag in its ``taichi-slider`` text chunk.  A GIF ends with a
comment block holding the tag (:data:`GIF_MARK`), an MP4 with a top-level ``free``
box holding it (:data:`MP4_MARK`): both go into the file before it is renamed into
place, so that an animation is recognised as ours without its ``.json`` sidecar (a
kill between the two renames leaves the animation alone).  A ``free`` box is the
container's own padding, which every reader skips; ffmpeg's metadata tags would
need ffmpeg's cooperation to write and a parse of the ``moov`` box to read.

The sidecar beside an animation is ours when it carries our tag (or, written before
the tag, a scene); one of the user's is never replaced (:func:`check_sidecar`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .marks import (
    OutputError,
    _head,
    _is_file,
    _json,
    _lstat_quiet,
    _tail,
    describe_mode,
    is_tagged,
    tag,
)

#: The end of every GIF of ours: a comment extension holding our tag, then the trailer.
_TAG = json.dumps(tag("picture")).encode()
GIF_MARK = b"\x21\xfe" + bytes([len(_TAG)]) + _TAG + b"\x00\x3b"
#: The end of every MP4 of ours: a ``free`` box (size, type, payload) holding our tag.
MP4_MARK = (8 + len(_TAG)).to_bytes(4, "big") + b"free" + _TAG
#: The suffixes of animations (a ``.json`` sidecar beside them).
ANIMATIONS = (".gif", ".mp4")


def is_our_picture(path: Path) -> bool:
    """Whether ``path`` is a picture that :mod:`taichi_slider.render` wrote: a PNG
    whose ``taichi-slider`` text chunk carries our tag (or, written before the tag,
    a scene), a GIF or MP4 ending with our tag (:data:`GIF_MARK`,
    :data:`MP4_MARK`), or a GIF / MP4 whose ``.json`` sidecar does."""
    path = Path(path)
    if not _is_file(path):
        return False
    suffix = path.suffix.lower()
    if suffix == ".png":
        return _png_is_ours(path)
    magic = _head(path, 12)
    if suffix == ".gif" and not magic.startswith((b"GIF87a", b"GIF89a")):
        return False
    if suffix == ".mp4" and magic[4:8] != b"ftyp":
        return False
    mark = {".gif": GIF_MARK, ".mp4": MP4_MARK}.get(suffix)
    if mark is not None and _tail(path, len(mark)) == mark:
        return True
    return is_our_sidecar(sidecar_of(path))


def _png_is_ours(path: Path) -> bool:
    try:
        from PIL import Image

        with Image.open(path) as image:
            if image.format != "PNG":
                return False
            text = image.info.get("taichi-slider")
    except Exception:  # not an image, or an unreadable one: not ours to replace
        return False
    try:
        data = json.loads(text) if isinstance(text, str) else None
    except ValueError:
        return False
    return _picture_record(data)


def _picture_record(data: Any) -> bool:
    return is_tagged(data, "picture") or (
        isinstance(data, dict)
        and "written_by" not in data
        and isinstance(data.get("scene"), dict)
    )


def sidecar_of(path: Path) -> Path:
    """``a.gif.json`` beside ``a.gif``."""
    return Path(f"{path}.json")


def is_our_sidecar(path: Path) -> bool:
    """Whether ``path`` is an animation's ``.json`` sidecar that we wrote."""
    return _is_file(path) and _picture_record(_json(path))


def check_sidecar(path: Path) -> None:
    """Refuse, before any work, to write the animation ``path`` where its sidecar's
    name holds something not ours (a user's file, a link, a FIFO, a folder).  A
    sidecar of ours is replaced with its animation, also one whose animation is gone
    (what is left of ours is ours to replace)."""
    if Path(path).suffix.lower() not in ANIMATIONS:
        return
    sidecar = sidecar_of(path)
    st = _lstat_quiet(sidecar)
    if st is None or is_our_sidecar(sidecar):
        return
    what = describe_mode(st.st_mode)
    why = (
        "not an animation's sidecar written by taichi-slider" if _is_file(sidecar) else what
    )
    raise OutputError(
        f"{sidecar} exists and is {why}: rendering {Path(path).name} would replace "
        f"it; move it away first"
    )


def mark_animation(path: Path) -> None:
    """Put our tag into the GIF or MP4 at ``path`` (:data:`GIF_MARK`: a comment
    before the GIF's trailer; :data:`MP4_MARK`: a ``free`` box after the MP4's
    last box), so that the file is recognised as ours without its sidecar."""
    path = Path(path)
    with open(path, "r+b") as handle:
        if path.suffix.lower() == ".mp4":
            if handle.read(8)[4:8] != b"ftyp":
                raise ValueError(f"{path}: not an MP4 (no ftyp box)")
            handle.seek(0, os.SEEK_END)
            handle.write(MP4_MARK)
            return
        handle.seek(-1, os.SEEK_END)
        if handle.read(1) != b"\x3b":
            raise ValueError(f"{path}: not a complete GIF (no trailer)")
        handle.seek(-1, os.SEEK_END)
        handle.write(GIF_MARK)


#: The GIF's marking under its earlier name.
mark_gif = mark_animation


__all__ = [
    "GIF_MARK",
    "MP4_MARK",
    "check_sidecar",
    "is_our_picture",
    "is_our_sidecar",
    "mark_animation",
    "mark_gif",
    "sidecar_of",
]
