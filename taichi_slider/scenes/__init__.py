"""The scene files shipped with the package, usable by name.

``taichi-slider render patches`` finds ``patches.toml`` here; so does
``taichi_slider.Scene.from_toml(taichi_slider.scenes.path("patches"))``.  Each file is
a scene (top-level fields) with an optional ``[render]`` table: the paper's Figs. 1,
10 and 12 (``fig1a``, ``fig1b``, ``fig10``, ``fig12``), the patch animation
(``patches``, ``patches_mp4``), a 2D ensemble (``array64``) and the extensions'
pictures (``ext_*``, docs/EXTENSIONS.md).

The figure scripts' scenes (``scripts/``) are here too, so that their scenes run by
name without the scripts: the paper's Figs. 2-8 and 11 (``fig2`` .. ``fig8``,
``fig11``; Fig. 9 is drawn from ``fig8``'s runs) and the extensions' sweeps
(``extensions``).  Each is a ``[scene]`` table (what ``taichi-slider run fig2`` runs)
with a ``[figure]`` table (the ``mu`` values and the steady criterion the figure
runs it at) and ``[quick]`` changes for the scripts' ``--quick`` mode.
"""

from __future__ import annotations

import difflib
import os
from pathlib import Path

__all__ = ["FOLDER", "names", "path", "resolve"]

#: Where the shipped scene files are.
FOLDER = Path(__file__).resolve().parent


def names() -> list[str]:
    """The shipped scenes' names (file names without ``.toml``), sorted."""
    return sorted(p.stem for p in FOLDER.glob("*.toml"))


def path(name: str) -> Path:
    """The file of the shipped scene ``name`` (``"patches"`` or ``"patches.toml"``).

    Raises
    ------
    ValueError
        One line naming the shipped scenes (and the closest one) if there is none
        of that name.
    """
    stem = name[: -len(".toml")] if name.endswith(".toml") else name
    if stem in names():
        return FOLDER / f"{stem}.toml"
    close = difflib.get_close_matches(stem, names(), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    raise ValueError(
        f"{name}: no such scene file, and no shipped scene of that name{hint}; "
        f"shipped: {', '.join(names())}"
    )


def resolve(name: str | os.PathLike) -> Path:
    """A scene argument as a file: an existing path as it is, else a shipped scene
    of that name (a bare name, no folder); ``ValueError`` in one line otherwise."""
    given = Path(name)
    if given.is_file():
        return given
    if given.exists():
        raise ValueError(f"{given}: is a folder, not a scene file")
    if len(given.parts) == 1:
        return path(str(given))
    raise ValueError(f"{given}: no such scene file")
