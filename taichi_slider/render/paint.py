"""One Taichi kernel family that paints an engine's state into an RGB image field.

It feeds everything visual: the GGUI window, PNG frames, animations and space-time
diagrams.  Rendering only reads the engine's fields; it never changes the physics.
"""

import numpy as np
import taichi as ti

from ..solvers.taichi.passes import SLIPPING
from ..solvers.taichi.runtime import padding_after

#: Colour modes: stuck/slipping (the paper's figures), velocity, energy.
MODES = ("state", "velocity", "energy")


def default_slipping_white(dim: int) -> bool:
    """The paper's convention: 1D (Fig. 1) slipping black, 2D (Figs. 10, 12) white."""
    return dim == 2


#: The colours of ``velocity`` (diverging, -vmax .. vmax) and ``energy`` (sequential,
#: 0 .. vmax): (position in [0, 1], RGB) stops, linear between them.  The kernel's
#: ``_colour`` paints these numbers; colour bars read them here (tests/test_render.py
#: checks that the two agree).
COLOUR_STOPS = {
    "velocity": (
        (0.0, (0.23, 0.30, 0.75)),
        (0.5, (1.0, 1.0, 1.0)),
        (1.0, (0.71, 0.02, 0.15)),
    ),
    "energy": (
        (0.0, (0.0, 0.0, 0.02)),
        (1 / 3, (0.47, 0.11, 0.43)),
        (2 / 3, (0.93, 0.41, 0.14)),
        (1.0, (0.99, 1.0, 0.64)),
    ),
}


def colour_stops(mode: str) -> tuple:
    """The (position, RGB) stops of the ``velocity`` or ``energy`` colours."""
    if mode not in COLOUR_STOPS:
        raise ValueError(
            f"colour mode {mode!r} has no colour scale; allowed: velocity, energy"
        )
    return COLOUR_STOPS[mode]


@ti.func
def _lerp(a, b, t):
    return a + (b - a) * t


@ti.func
def _colour(mode, slipping, value, vmax, slipping_white):
    """RGB in [0, 1] of one block."""
    rgb = ti.Vector([0.0, 0.0, 0.0])
    if mode == 0:
        white = (slipping != 0) == (slipping_white != 0)
        if white:
            rgb = ti.Vector([1.0, 1.0, 1.0])
    elif mode == 1:
        # Diverging: blue (negative) - white - red (positive).
        t = ti.min(ti.max(value / vmax, -1.0), 1.0)
        if t < 0:
            rgb = _lerp(ti.Vector([1.0, 1.0, 1.0]), ti.Vector([0.23, 0.30, 0.75]), -t)
        else:
            rgb = _lerp(ti.Vector([1.0, 1.0, 1.0]), ti.Vector([0.71, 0.02, 0.15]), t)
    else:
        # Sequential: black - purple - orange - pale yellow.
        t = ti.min(ti.max(value / vmax, 0.0), 1.0)
        if t < 1.0 / 3.0:
            rgb = _lerp(ti.Vector([0.0, 0.0, 0.02]), ti.Vector([0.47, 0.11, 0.43]), 3 * t)
        elif t < 2.0 / 3.0:
            rgb = _lerp(
                ti.Vector([0.47, 0.11, 0.43]), ti.Vector([0.93, 0.41, 0.14]), 3 * t - 1
            )
        else:
            rgb = _lerp(
                ti.Vector([0.93, 0.41, 0.14]), ti.Vector([0.99, 1.0, 0.64]), 3 * t - 2
            )
    return rgb


@ti.data_oriented
class Painter:
    """An RGB image field and the kernels that paint an engine's state into it.

    Parameters
    ----------
    height, width : int
        Image size in pixels (rows, columns).
    """

    def __init__(self, height: int, width: int):
        self.height, self.width = height, width
        self.image = ti.Vector.field(3, ti.u8, (height, width))
        # On a GPU the canvas must start on 8 bytes (runtime.padding_after).
        self._padding = padding_after(3 * height * width)
        # The same picture for GGUI's canvas: indexed (x, y) from the bottom left.
        self.canvas = ti.Vector.field(3, ti.f32, (width, height))
        self._canvas_padding = padding_after(12 * height * width)

    @staticmethod
    def mode_index(mode: str) -> int:
        if mode not in MODES:
            raise ValueError(f"colour mode {mode!r}: allowed: {', '.join(MODES)}")
        return MODES.index(mode)

    @ti.func
    def _block_colour(self, engine: ti.template(), r, J, mode, vmax, slipping_white):
        slipping = engine.value(engine.flag, r, J) == SLIPPING
        value = 0.0
        if mode == 1:
            value = ti.cast(engine.value(engine.v, r, J), ti.f32)
        elif mode == 2:
            value = ti.cast(engine.block_energy_of(r, J), ti.f32)
        return _colour(mode, slipping, value, vmax, slipping_white)

    @ti.func
    def _put(self, p, q, rgb):
        """Pixel at row ``p`` (from the top), column ``q``."""
        byte = ti.cast(ti.round(rgb * 255.0), ti.u8)
        self.image[p, q] = byte
        self.canvas[q, self.height - 1 - p] = ti.cast(byte, ti.f32) / 255.0

    @ti.kernel
    def paint_lattice(
        self,
        engine: ti.template(),
        r: ti.i32,
        scale: ti.i32,
        mode: ti.i32,
        vmax: ti.f32,
        slipping_white: ti.i32,
    ):
        """2D: block (i, j) of realization ``r`` fills pixels
        ``[i*scale:(i+1)*scale, j*scale:(j+1)*scale]`` (crisp, no smoothing)."""
        for p, q in ti.ndrange(engine.size * scale, engine.size * scale):
            rgb = self._block_colour(
                engine, r, ti.Vector([p // scale, q // scale]), mode, vmax, slipping_white
            )
            self._put(p, q, rgb)

    @ti.kernel
    def paint_column(
        self,
        engine: ti.template(),
        r: ti.i32,
        column: ti.i32,
        scale: ti.i32,
        mode: ti.i32,
        vmax: ti.f32,
        slipping_white: ti.i32,
    ):
        """1D: block i of realization ``r`` fills rows ``[i*scale:(i+1)*scale]`` of
        image column ``column`` (a space-time diagram grows column by column)."""
        for p in range(engine.size * scale):
            rgb = self._block_colour(
                engine, r, ti.Vector([p // scale]), mode, vmax, slipping_white
            )
            self._put(p, column, rgb)

    def to_numpy(self) -> np.ndarray:
        """The image, uint8, shape (height, width, 3)."""
        return self.image.to_numpy()
