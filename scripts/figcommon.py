"""The figure scripts' common parts: one parser with the same flags for every figure,
and the figures' set-ups, read from scene files.

A figure's scene file (shipped in ``taichi_slider/scenes``, e.g. ``fig2.toml``, so
that ``taichi-slider run fig2`` runs it too) holds the scene, ``[scene]``; what the
figure varies and how long it runs, ``[figure]`` (its ``mu`` values, its
``[figure.steady]`` criterion: :class:`taichi_slider.UntilSteady`'s fields, and the
figure's own keys); and the changes of ``--quick`` mode, ``[quick.scene]`` and
``[quick.figure]`` (a key given there replaces the whole of that key in
``[figure]``).  Only script-level input and output live here; the runs, samples,
panels and the files a figure writes are in :mod:`taichi_slider.render.paper`, the
physics in taichi_slider.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import taichi_slider as ts
from taichi_slider import scenes
from taichi_slider.model.scene import read_toml


def parser(doc: str, scene: str | None = None) -> argparse.ArgumentParser:
    """The figure scripts' parser; with ``scene``, a ``--scene`` option too: the
    figure's scene file (a path or a shipped scene's name), ``scene`` by default."""
    p = argparse.ArgumentParser(
        description=doc.strip().splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=doc,
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="small sizes (seconds to minutes on 2 cores), for smoke tests",
    )
    p.add_argument(
        "--out-dir",
        default="out/figures",
        help="where the PNG and data go (default out/figures, ignored by git; "
        "--out-dir media refreshes the committed figures, on purpose only)",
    )
    p.add_argument("--arch", default="cpu", help="Taichi backend (default cpu)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument(
        "--cache",
        default="runs/cache",
        help="folder of cached steady runs, shared between figures",
    )
    if scene is not None:
        p.add_argument(
            "--scene",
            default=scene,
            help=f"the figure's scene file, or a shipped scene's name (default {scene})",
        )
    return p


@dataclass(frozen=True)
class Setup:
    """A figure's set-up, read from its scene file by :func:`setup`.

    Attributes
    ----------
    scene : taichi_slider.Scene
        The ``[scene]`` table (with ``[quick.scene]``'s changes in quick mode).
    until : taichi_slider.UntilSteady or None
        The ``[figure.steady]`` criterion; None without one.
    figure : dict
        The other keys of ``[figure]``, e.g. ``figure["mu"]``.
    steady : dict
        The ``[figure.steady]`` table itself (``until``'s keyword arguments).
    source : Path
        The scene file.
    """

    scene: ts.Scene
    until: ts.UntilSteady | None
    figure: dict[str, Any]
    steady: dict[str, Any]
    source: Path


def setup(name: str, quick: bool = False) -> Setup:
    """The set-up of the figure whose scene file is ``name`` (a path, or the name of
    a scene shipped in ``taichi_slider/scenes``), in quick mode if ``quick``.

    Raises
    ------
    ValueError
        One line naming the file and the table, for a file without ``[figure]``, an
        unknown table or a bad value.
    """
    source = scenes.resolve(name)
    data = read_toml(source)
    if not isinstance(data.get("figure"), dict):
        raise ValueError(f"{source}: [figure] missing: not a figure's scene file")
    unknown = sorted(set(data) - {"scene", "figure", "quick"})
    if unknown:
        raise ValueError(
            f"{source}: a figure's scene file has [scene], [figure] and [quick] "
            f"tables only; unknown: {', '.join(unknown)}"
        )
    scene = ts.Scene.from_toml(source)
    figure = dict(data["figure"])
    if quick:
        changes = data.get("quick", {})
        try:
            scene = ts.Scene.from_dict({**scene.to_dict(), **changes.get("scene", {})})
        except ValueError as exc:
            raise ValueError(f"{source}: [quick.scene]: {exc}") from None
        figure.update(changes.get("figure", {}))
    steady = dict(figure.pop("steady", {}))
    try:
        until = ts.UntilSteady(**steady) if steady else None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: [figure.steady]: {exc}") from None
    return Setup(scene, until, figure, steady, source)


def chain_config(setup: Setup, with_mu: bool = False) -> dict[str, Any]:
    """The steady chain of ``setup`` as :mod:`taichi_slider.render.paper`'s cluster
    functions take it: ``size``, ``realizations``, the ``[figure]`` ``mu`` values as
    ``mus`` if ``with_mu``, and ``until``, the ``[figure.steady]`` table.

    Those functions build the chain's scene from its size and realizations
    (``tests/test_scripts.py`` checks that it is the scene file's ``[scene]``)."""
    config: dict[str, Any] = dict(
        size=setup.scene.size, realizations=setup.scene.realizations
    )
    if with_mu:
        config["mus"] = list(setup.figure["mu"])
    config["until"] = dict(setup.steady)
    return config
