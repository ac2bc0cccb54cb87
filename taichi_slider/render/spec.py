"""What to render: a validated ``RenderSpec`` (the ``[render]`` table of a scene
file), and :func:`render`, which runs the scene and writes the picture or animation.
"""

import dataclasses
import datetime as _dt
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model.checks import Checks
from ..model.clock import steps_in
from ..model.files import read_scene_file
from ..model.scene import from_fields
from .paint import MODES
from .writer import check_suffix, write_animation, write_png

KINDS = ("auto", "spacetime", "panels", "animation", "steady")


_CHECKS = Checks("RenderSpec")
_fail = _CHECKS.fail


@dataclass(frozen=True)
class RenderSpec:
    """How to picture a scene.

    Parameters
    ----------
    kind : {"auto", "spacetime", "panels", "animation", "steady"}
        ``spacetime``: a 1D space-time diagram (Fig. 1), PNG. ``panels``: 2D snapshots
        at ``times`` (Fig. 10), PNG. ``animation``: 2D frames from T = 0 to t_end, GIF
        or MP4. ``steady``: the final state of a 2D run for each of ``mu`` (Fig. 12),
        PNG. ``auto``: spacetime for 1D, panels (PNG) or animation (GIF, MP4) for 2D.
    output : str or None
        File name (``.png``, ``.gif``, ``.mp4``), relative to the output folder.
    columns : int
        Samples (pixel columns) of a space-time diagram.
    times : list of float or None
        Times of the panels; default six, evenly from 0 to t_end.
    frames, fps : int, float
        Animation length and frame rate.
    mu : list of float or None
        Energies of the ``steady`` panels.
    scale : int or None
        Pixels per block (default 4 in 2D, 1 in 1D).
    color : {"state", "velocity", "energy"}
    realization : int
    caption : bool
        Axes (time in the model's units, block indices), the scene and each panel's
        time and stuck fraction as titles, and a stuck/slipping key or a colour bar
        (``velocity``, ``energy``) beside the pictures; without it, the bare pixels.
    panel_columns : int
        Panels per row.
    """

    kind: str = "auto"
    output: str | None = None
    columns: int = 1000
    times: list[float] | None = None
    frames: int = 120
    fps: float = 15.0
    mu: list[float] | None = None
    scale: int | None = None
    color: str = "state"
    realization: int = 0
    caption: bool = True
    panel_columns: int = 3

    def __post_init__(self):
        check = _CHECKS
        check.choice("kind", self.kind, KINDS)
        check.choice("color", self.color, MODES)
        for name in ("columns", "frames", "panel_columns"):
            check.integer(name, getattr(self, name), minimum=1)
        if self.scale is not None:
            check.integer("scale", self.scale, minimum=1)
        check.integer("realization", self.realization, minimum=0)
        check.number("fps", self.fps, above=0, at_most=120)
        for name in ("times", "mu"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, check.numbers(name, value))
        if self.times is not None and min(self.times) < 0:
            _fail("times", self.times, "must be >= 0")
        if self.mu is not None and min(self.mu) <= 0:
            _fail("mu", self.mu, "must be > 0")
        if self.kind == "steady" and self.mu is None:
            _fail("mu", self.mu, "kind = 'steady' needs a list of mu")
        if self.output is not None:
            if not isinstance(self.output, str) or not self.output:
                _fail("output", self.output, "must be a file name")
            check_suffix(self.output)
            if Path(self.output).is_absolute() or ".." in Path(self.output).parts:
                _fail(
                    "output",
                    self.output,
                    "must be a name inside the output folder (no absolute path, no '..')",
                )

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "RenderSpec":
        return from_fields(cls, data, "render")

    @classmethod
    def from_toml(cls, path) -> "RenderSpec":
        """The ``[render]`` table of a scene file (defaults if there is none).

        The whole file is checked as a scene file
        (:func:`taichi_slider.model.files.read_scene_file`): an unknown table or key
        is a one-line ``ValueError`` naming the file, never left unread.
        """
        path = Path(path)
        _, data = read_scene_file(path)
        try:
            return cls.from_dict(data.get("render", {}))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: [render]: {exc}") from None

    def replace(self, **changes) -> "RenderSpec":
        return dataclasses.replace(self, **changes)


def resolve_kind(scene, spec: RenderSpec, path) -> str:
    """The kind to render, checked against the scene's dimension and the file type."""
    suffix = check_suffix(path)
    kind = spec.kind
    if kind == "auto":
        kind = (
            "spacetime"
            if scene.dim == 1
            else ("panels" if suffix == ".png" else "animation")
        )
    if kind == "spacetime":
        if scene.dim != 1:
            raise ValueError("kind 'spacetime' needs a 1D scene (dim = 1)")
        if suffix != ".png":
            raise ValueError(
                f"output {str(path)!r}: a 1D scene renders as a space-time "
                "diagram: use .png"
            )
    elif kind in ("panels", "steady", "animation"):
        if scene.dim != 2:
            raise ValueError(
                f"kind {kind!r} needs a 2D scene (dim = 2); a 1D scene "
                "renders as a space-time diagram (.png)"
            )
        if kind == "animation" and suffix == ".png":
            raise ValueError(f"output {str(path)!r}: an animation needs .gif or .mp4")
        if kind != "animation" and suffix != ".png":
            raise ValueError(f"output {str(path)!r}: kind {kind!r} writes a .png")
    if kind == "panels" and spec.times is not None and max(spec.times) > scene.t_end:
        raise ValueError(
            f"RenderSpec.times = {spec.times}: beyond t_end = "
            f"{scene.t_end:g}; give times <= t_end (or a larger --t-end)"
        )
    if spec.realization >= scene.realizations:
        raise ValueError(
            f"RenderSpec.realization = {spec.realization}: the scene has "
            f"{scene.realizations} realization(s)"
        )
    return kind


def render(
    scene,
    spec: RenderSpec,
    path,
    progress: bool = False,
    command: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Run ``scene`` and write what ``spec`` asks for to ``path``.

    Returns the path written.  Raises ``ValueError`` for a kind that does not fit the
    scene or the file type, and :class:`~taichi_slider.io.outputs.OutputError` for an
    existing ``path`` (unless ``overwrite``, and then only a picture of ours is
    replaced), before anything runs.  Holds the file's
    :class:`~taichi_slider.io.lock.OutputLock` while it renders and writes:
    another writer of the same path is refused at once.
    """
    from ..io.lock import OutputLock
    from ..io.outputs import check_output
    from ..run.simulate import progress_bar
    from ..solvers.taichi.runtime import ensure_initialized

    path = check_output(path, overwrite=overwrite, kind="picture")
    kind = resolve_kind(scene, spec, path)
    with OutputLock(path):  # one writer of the file; checked again once held
        check_output(path, overwrite=overwrite, kind="picture")
        ensure_initialized()
        job = _Job(scene, spec, kind, _metadata(scene, spec, kind, command, path))
        runs = len(spec.mu or ()) if kind == "steady" else 1
        bar = progress_bar(scene.n_steps * runs, progress, Path(path).name)
        try:
            return getattr(job, kind)(path, bar)
        finally:
            if bar is not None:
                bar.close()


def _metadata(scene, spec: RenderSpec, kind: str, command: str | None, path) -> dict:
    """How the picture was made: the scene, the render settings (with the file
    actually written as ``output``), version, command."""
    from .._version import __version__

    return {
        "scene": scene.to_dict(),
        "render": dict(spec.to_dict(), kind=kind, output=Path(path).name),
        "version": __version__,
        "command": command,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


class _Job:
    """One picture of one scene: a method per kind, each returning the path written."""

    def __init__(self, scene, spec: RenderSpec, kind: str, metadata: dict):
        self.scene, self.spec, self.kind, self.metadata = scene, spec, kind, metadata
        scale = spec.scale or (4 if scene.dim == 2 else 1)
        self.opts = dict(realization=spec.realization, scale=scale, mode=spec.color)

    def renderer(self, scene=None, **extra):
        from ..solvers.registry import make_engine
        from .frames import Renderer

        return Renderer(make_engine(scene or self.scene), **self.opts, **extra)

    def figure(self, images, renderer, x=None, y=None, titles=None, title=None):
        """The pictures with axes, titles and the colour key (``spec.caption``), or
        the bare pixels in a grid (without it)."""
        from .figure import Key, block_axes, compose
        from .frames import montage

        if not self.spec.caption:
            return (
                images[0] if len(images) == 1 else montage(images, self.spec.panel_columns)
            )
        if x is None:
            x, y = block_axes(self.scene.size)
        return compose(
            images, x, y, Key.of(renderer), titles, title, self.spec.panel_columns
        )

    def steady(self, path: Path, bar) -> Path:
        """The final state for each of ``spec.mu`` (Fig. 12)."""
        from .frames import Renderer, describe

        mus = self.spec.mu or []
        # One colour scale (that of the largest mu) for all panels: one colour bar.
        vmax = Renderer.default_vmax(self.spec.color, max(mus))
        images, titles = [], []
        for mu in mus:
            sub = self.scene.replace(mu=mu)
            renderer = self.renderer(sub, vmax=vmax)
            renderer.engine.advance(sub.n_steps)
            if bar is not None:
                bar.update(sub.n_steps)
            images.append(renderer.snapshot())
            titles.append(describe(sub, stuck=renderer.stuck_fraction(), what="mu"))
        title = f"{describe(self.scene, what='lattice')}, state at T = {self.scene.t_end:g}"
        image = self.figure(images, renderer, titles=titles, title=title)
        return write_png(path, image, self.metadata)

    def spacetime(self, path: Path, bar) -> Path:
        """A 1D space-time diagram (Fig. 1): time left to right, blocks top to bottom."""
        from .figure import BLOCK_LABELS, TIME_LABEL, Axis
        from .frames import describe

        renderer = self.renderer(columns=self.spec.columns)
        start = renderer.engine.time
        image = renderer.spacetime(self.scene.n_steps, progress=bar)
        end = renderer.engine.time
        half = 0.5 * (end - start) / max(1, self.spec.columns - 1)
        title = (
            f"{describe(self.scene, what='scene')}; stuck fraction at T = {end:g}: "
            f"{renderer.stuck_fraction():.3f}"
        )
        x = Axis(TIME_LABEL, start - half, end + half)
        y = Axis(BLOCK_LABELS["row"], -0.5, self.scene.size - 0.5)
        image = self.figure([image], renderer, x, y, title=title)
        return write_png(path, image, self.metadata)

    def panels(self, path: Path, bar) -> Path:
        """2D snapshots at ``spec.times`` (Fig. 10)."""
        from .frames import describe

        scene = self.scene
        renderer = self.renderer()
        engine = renderer.engine
        times = sorted(self.spec.times or [scene.t_end * k / 5 for k in range(6)])
        images, titles = [], []
        for time in times:
            n = steps_in(time, scene.dt, at_least=0) - engine.steps_done
            if n > 0:
                engine.advance(n)
                if bar is not None:
                    bar.update(n)
            images.append(renderer.snapshot())
            titles.append(describe(scene, engine.time, renderer.stuck_fraction(), "time"))
        self.metadata["render"]["times"] = times
        image = self.figure(
            images, renderer, titles=titles, title=describe(scene, what="scene")
        )
        return write_png(path, image, self.metadata)

    def animation(self, path: Path, bar) -> Path:
        """2D frames from T = 0 to ``t_end`` (GIF or MP4): the axes, title and key
        drawn once, each frame's picture and caption (time, stuck fraction) pasted."""
        from .figure import Frames, Key, block_axes
        from .frames import describe

        renderer = self.renderer()
        side = renderer.painter.height
        still = None
        if self.spec.caption:
            still = Frames(
                (side, side),
                *block_axes(self.scene.size),
                Key.of(renderer),
                describe(self.scene, what="scene"),
            )

        def frames():
            for frame in renderer.frames(
                self.scene.n_steps, self.spec.frames, progress=bar
            ):
                if still is None:
                    yield frame
                else:
                    time = round(renderer.engine.time, 1)
                    text = describe(self.scene, time, renderer.stuck_fraction(), "time")
                    yield still(frame, text)

        written, _ = write_animation(path, frames(), self.spec.fps, self.metadata)
        return written


__all__ = ["KINDS", "RenderSpec", "render", "resolve_kind"]
