"""Pictures of runs: 2D snapshots, 1D space-time diagrams, panels, captions.

Everything here runs a solver (:class:`~taichi_slider.Solver`: the Taichi engine, the
exact solver, the numpy reference) and reads its state through the paint kernel
(:mod:`.paint`); images are numpy ``uint8`` arrays (H, W, 3).
"""

import math
from collections.abc import Iterator, Sequence

import numpy as np

from ..model.lattice import boundary_of
from ..model.scene import stability_limit
from .paint import Painter, default_slipping_white


class Renderer:
    """Paints one engine's state; keeps one painter (and its compiled kernels).

    Parameters
    ----------
    engine : Engine
    realization : int
        Which ensemble member to show.
    scale : int
        Pixels per block (2D: per side; 1D: rows per block of a space-time diagram).
    mode : {"state", "velocity", "energy"}
    vmax : float, optional
        Colour-scale limit for velocity / energy (default from ``mu``).
    slipping_white : bool, optional
        Stuck/slipping colours; default the paper's (2D white, 1D black slipping).
    columns : int
        Width of a 1D space-time diagram, in samples.
    """

    def __init__(
        self,
        engine,
        realization=0,
        scale=4,
        mode="state",
        vmax=None,
        slipping_white=None,
        columns=1000,
    ):
        scene = engine.scene
        if not 0 <= realization < scene.realizations:
            raise ValueError(
                f"realization = {realization}: allowed 0 .. {scene.realizations - 1}"
            )
        if scale < 1:
            raise ValueError(f"scale = {scale}: must be >= 1")
        self.engine, self.scene = engine, scene
        self._mirror = None
        self.realization, self.scale = realization, scale
        self.mode = mode
        self.mode_index = Painter.mode_index(mode)
        self.vmax = float(self.default_vmax(mode, scene.mu) if vmax is None else vmax)
        self.slipping_white = (
            default_slipping_white(scene.dim)
            if slipping_white is None
            else bool(slipping_white)
        )
        if scene.dim == 2:
            side = scene.size * scale
            self.painter = Painter(side, side)
        else:
            if columns < 1:
                raise ValueError(f"columns = {columns}: must be >= 1")
            self.columns = columns
            self.painter = Painter(scene.size * scale, columns)

    @staticmethod
    def default_vmax(mode: str, mu: float) -> float:
        """The colour-scale limit for ``mode`` at energy ``mu``: 2 sqrt(2 mu) for
        velocity (twice the initial rms speed), 4 mu for a block's energy."""
        return 2 * math.sqrt(2 * mu) if mode == "velocity" else 4 * mu

    def snapshot(self) -> np.ndarray:
        """The current state of a 2D lattice, (L*scale, L*scale, 3) uint8."""
        if self.scene.dim != 2:
            raise ValueError(
                "a snapshot needs a 2D scene; 1D scenes render as a space-time diagram"
            )
        self.painter.paint_lattice(
            self.fields(),
            self.realization,
            self.scale,
            self.mode_index,
            self.vmax,
            int(self.slipping_white),
        )
        return self.painter.to_numpy()

    def spacetime(self, n_steps: int, progress=None) -> np.ndarray:
        """Advance ``n_steps`` and paint a 1D space-time diagram: time runs left to
        right over ``columns`` samples (the first is the current state), blocks top
        to bottom (Fig. 1). Returns (N*scale, columns, 3) uint8."""
        if self.scene.dim != 1:
            raise ValueError("a space-time diagram needs a 1D scene")
        start = self.engine.steps_done
        every = n_steps / max(1, self.columns - 1)
        for column in range(self.columns):
            self._advance_to(start + int(round(column * every)), progress)
            self.painter.paint_column(
                self.fields(),
                self.realization,
                column,
                self.scale,
                self.mode_index,
                self.vmax,
                int(self.slipping_white),
            )
        return self.painter.to_numpy()

    def frames(self, n_steps: int, n_frames: int, progress=None) -> Iterator[np.ndarray]:
        """Snapshots of a 2D lattice at ``n_frames`` evenly spaced times over the next
        ``n_steps`` steps (the first is the current state)."""
        start = self.engine.steps_done
        every = n_steps / max(1, n_frames - 1)
        for frame in range(n_frames):
            self._advance_to(start + int(round(frame * every)), progress)
            yield self.snapshot()

    def fields(self):
        """The Taichi engine whose fields the painter reads: the solver itself, or,
        for a solver without Taichi fields (the exact solver, the numpy reference),
        a mirror engine loaded with its present state."""
        from ..solvers.taichi.engine import Engine

        if isinstance(self.engine, Engine):
            return self.engine
        if self._mirror is None:
            scene = self.scene
            dt = min(scene.dt, 0.5 * stability_limit("verlet", scene.dim, scene.k_plate))
            self._mirror = Engine(
                scene.replace(integrator="verlet", dt=dt, t_end=max(scene.t_end, dt))
            )
        self._mirror.set_state(self.engine.get_state(), self.engine.time)
        return self._mirror

    def _advance_to(self, step: int, progress=None) -> None:
        """Advance the engine to step number ``step`` (if it is not there yet)."""
        n = step - self.engine.steps_done
        if n > 0:
            self.engine.advance(n)
            if progress is not None:
                progress.update(n)

    def stuck_fraction(self) -> float:
        """Stuck fraction of the shown realization now."""
        return float(self.engine.measure()[1][self.realization])


def caption(image: np.ndarray, text: str, height: int | None = None) -> np.ndarray:
    """The image with a white strip below it holding ``text`` (black, in matplotlib's
    DejaVu Sans where matplotlib is installed: it has the Greek letters)."""
    from PIL import Image, ImageDraw, ImageFont

    width = image.shape[1]
    height = height or max(18, min(28, width // 20))
    size = max(12, height - 5)
    try:
        from .figure import _font

        font = _font(size * 72 / 100)
    except ImportError:  # no matplotlib
        font = ImageFont.load_default(size=size)
    strip = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(strip)
    draw.text((3, height - 4), text, fill="black", font=font, anchor="ls")
    return np.concatenate([image, np.asarray(strip)], axis=0)


def montage(
    images: Sequence[np.ndarray], columns: int = 3, gap: int = 4, background: int = 150
) -> np.ndarray:
    """Images in a grid, ``columns`` wide, separated by grey gaps (grey, so that both
    colour conventions show where a panel ends)."""
    if not images:
        raise ValueError("montage of no image")
    h = max(im.shape[0] for im in images)
    w = max(im.shape[1] for im in images)
    rows = -(-len(images) // columns)
    cols = min(columns, len(images))
    out = np.full(
        (rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), background, np.uint8
    )
    for k, im in enumerate(images):
        r, c = divmod(k, columns)
        y, x = r * (h + gap), c * (w + gap)
        out[y : y + im.shape[0], x : x + im.shape[1]] = im
    return out


def describe(
    scene,
    time: float | None = None,
    stuck: float | None = None,
    what: str = "full",
    greek: bool = True,
) -> str:
    """A caption.  ``what``: ``full``
    ``2D 64×64 periodic, μ = 2.5, T = 1200, stuck fraction 0.743``; ``scene`` (without
    time and stuck fraction); ``lattice`` (without ``μ`` either); ``time``
    ``T = 1200, stuck fraction 0.743``; ``mu`` ``μ = 2.5, T = 1200, stuck fraction
    0.743``.  ``greek=False`` writes ``mu`` and ``x`` (for fonts without them)."""
    mu, by = ("μ", "×") if greek else ("mu", "x")
    if scene.dim == 2:
        lattice = f"2D {scene.size}{by}{scene.size} {scene.bc}"
    else:
        lattice = f"1D {scene.size} blocks"
        lattice += " periodic" if boundary_of(scene.bc).wraps else f", {scene.bc} edges"
    params = [f"{mu} = {scene.mu:g}"]
    if scene.has_plate:
        params.append(f"k_plate = {scene.k_plate:g}")
        if scene.v_plate:
            params.append(f"v_plate = {scene.v_plate:g}")
    if scene.has_friction:
        params.append(f"f_dyn = {scene.f_dynamic:g}")
    tail = [] if time is None else [f"T = {time:g}"]
    if stuck is not None:
        tail.append(f"stuck fraction {stuck:.3f}")
    parts = {
        "lattice": [lattice] + params[1:],
        "scene": [lattice] + params,
        "time": tail,
        "mu": params[:1] + tail,
    }.get(what, [lattice] + params + tail)
    return ", ".join(parts)
