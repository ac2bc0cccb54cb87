"""The scene of a command: a scene file (or a shipped scene's name) and the flags,
merged before the accuracy level is resolved.  The flags are derived from the field
table (:data:`taichi_slider.model.fields.FIELDS`)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..model.fields import EVERY_SCENE_COMMAND, FIELDS
from ..model.files import read_scene_file
from ..model.scene import Scene
from ..solvers.taichi.runtime import ARCHS
from .errors import CliError


def flag_of(field: str) -> str:
    """The flag of a field: ``t_end`` -> ``--t-end``."""
    return "--" + field.replace("_", "-")


def scene_flags() -> dict[str, type]:
    """Scene field -> the type of its flag, for the fields that have one."""
    return {f.name: f.kind for f in FIELDS.values() if f.flag}


def add_scene_flags(parser: argparse.ArgumentParser, recording: bool = False) -> None:
    """The flags of the scene fields (``recording``: with those of the commands that
    record a series, ``--record-interval``), and ``--arch``."""
    groups: dict[str, argparse._ActionsContainer] = {}
    for f in FIELDS.values():
        if not f.flag or (f.flag != EVERY_SCENE_COMMAND and not recording):
            continue
        where = parser if not f.group else groups.get(f.group)
        if where is None:
            where = groups[f.group] = parser.add_argument_group(f.group)
        options: dict[str, Any] = {"dest": f.name, "help": f.help}
        if f.kind is not str:
            options["type"] = f.kind
        if f.choices:
            options["choices"] = f.choices
        where.add_argument(flag_of(f.name), **options)
    parser.add_argument("--arch", choices=ARCHS, default="cpu", help="backend")


def scene_file(name: str) -> Path:
    """A scene argument as a file: a path, or the name of a shipped scene
    (``patches``: :mod:`taichi_slider.scenes`); one line listing the shipped scenes
    otherwise."""
    from ..scenes import resolve

    try:
        return resolve(name)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def scene_from_args(args: argparse.Namespace, path=None) -> Scene:
    """The scene: the TOML file's fields as given (a path or a shipped scene's
    name), overridden by the flags given, then resolved once (the accuracy level
    fills what neither gave).  An error in a value that a flag gave names the flag
    (``--mu -1: ...``); one from the file names the field."""
    data: dict = {}
    path = path if path is not None else getattr(args, "scene", None)
    if path:
        source = scene_file(path)
        data = Scene.from_toml(source).to_dict(explicit_only=True)
        check_other_tables(source)
        if getattr(args, "command", None) != "render" and not read_scene_file(source)[0]:
            raise CliError(
                f"{source}: no scene field (no [scene] table, no top-level key): "
                f"{args.command} reads only the scene, so it would run the default "
                f"scene; leave the file out for that, or give its fields"
            )
    given = {}
    for name in scene_flags():
        value = getattr(args, name, None)
        if value is not None:
            data[name] = given[name] = value
    try:
        return Scene.from_dict(data)
    except ValueError as exc:
        raise CliError(
            as_flags(str(exc), "Scene", {n: flag_of(n) for n in given})
        ) from None


def as_flags(message: str, owner: str, flags: dict[str, str]) -> str:
    """``message`` with ``Owner.field = value`` written ``--flag value`` for the
    fields that ``flags`` maps (field -> the flag the user typed)."""
    import re

    def flag(match: re.Match) -> str:
        name = flags.get(match.group(1))
        if name is None:
            return match.group(0)
        return name + (" " if match.group(2) else "")

    return re.sub(rf"\b{owner}\.(\w+)( = )?", flag, message)


def check_other_tables(path: Path) -> None:
    """A scene file's ``[render]`` and ``[sweep]`` tables checked by their own
    readers, so that a command that reads only the scene still refuses a bad key
    there rather than leave it unread (``ValueError`` naming the file)."""
    from ..model.files import read_toml

    tables = read_toml(path)
    if "render" in tables:
        from ..render.spec import RenderSpec

        RenderSpec.from_toml(path)
    if "sweep" in tables:
        from ..sweep import Sweep

        Sweep.from_toml(path)
