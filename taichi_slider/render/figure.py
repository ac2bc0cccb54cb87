"""Painted pictures with axes, titles and a key: the PNGs and animation frames.

The paint kernel's pixels are placed unscaled (:meth:`matplotlib.figure.Figure.figimage`,
one pixel per pixel, no resampling) and axes are drawn around them: time in the
model's units and block index for a space-time diagram, block indices for a 2D
panel; a stuck/slipping key for the ``state`` colours and a colour bar for
``velocity`` and ``energy``.  Matplotlib's object API only (an Agg canvas of our
own): no backend is chosen and no pyplot state is touched.

Sizes are in pixels at :data:`DPI`; text is at least :data:`TICK_PT` points (12 px),
legible at the output size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .paint import colour_stops

#: Pixels per inch of the composed figures (1 pt = DPI / 72 px).
DPI = 100
#: Font sizes (points): tick labels, axis labels and panel titles, the figure title.
TICK_PT, LABEL_PT, TITLE_PT = 9, 10, 12

#: Axis and colour-bar labels, with the units of docs/MODEL.md (eq. 5).
TIME_LABEL = r"time $T$ (units of $\sqrt{m/k}$)"
BLOCK_LABELS = {"row": r"block $i$", "column": r"block $j$"}
COLOUR_LABELS = {
    "velocity": "velocity $V$\n" r"(units of $f_s/\sqrt{km}$)",
    "energy": "block energy $E_i$\n" r"(units of $f_s^2/k$)",
}

# Margins (pixels) around the pictures, and the gaps between panels.
_LEFT, _BOTTOM, _RIGHT = 66, 50, 150
_TITLE, _PANEL_TITLE, _HGAP, _VGAP = 34, 22, 16, 14


@dataclass(frozen=True)
class Axis:
    """One axis of a picture: its label and the data values at the picture's edges
    (left and right, or top and bottom)."""

    label: str
    start: float
    stop: float


@dataclass(frozen=True)
class Key:
    """What the colours mean: the painter's mode, its colour-scale limit and the
    stuck/slipping convention."""

    mode: str
    vmax: float
    slipping_white: bool

    @classmethod
    def of(cls, renderer) -> Key:
        return cls(renderer.mode, renderer.vmax, renderer.slipping_white)


def colormap(mode: str):
    """The paint kernel's ``velocity`` or ``energy`` colours as a matplotlib colormap
    (the same stops, linear between them)."""
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list(mode, colour_stops(mode), N=256)


def block_axes(size: int) -> tuple[Axis, Axis]:
    """The axes of a 2D panel of an ``size`` x ``size`` array: columns j, rows i,
    integer ticks at the blocks' centres."""
    return (
        Axis(BLOCK_LABELS["column"], -0.5, size - 0.5),
        Axis(BLOCK_LABELS["row"], -0.5, size - 0.5),
    )


@dataclass(frozen=True)
class Layout:
    """Where the pictures sit (pixels from the top left) in a figure ``width`` x
    ``height``."""

    width: int
    height: int
    boxes: tuple[tuple[int, int, int, int], ...]  # (top, left, height, width)
    rows: int
    columns: int
    key_left: int  # where the key's column begins
    dpi: float  # DPI, or more for wide pictures: text grows with them

    @classmethod
    def of(
        cls,
        shapes: Sequence[tuple[int, int]],
        columns: int,
        title: str | None = None,
        panel_titles: Sequence[str] | None = None,
    ) -> Layout:
        """Pictures of ``shapes`` in a grid ``columns`` wide; a column is as wide as
        its widest picture or panel title, the figure as wide as its title.  Text and
        margins grow with pictures wider than 800 px in all (up to twice), so that
        they stay legible where the figure is shown scaled down."""
        h = max(s[0] for s in shapes)
        w = max(s[1] for s in shapes)
        cols = min(columns, len(shapes))
        rows = -(-len(shapes) // columns)
        zoom = min(2.0, max(1.0, (cols * w + (cols - 1) * _HGAP) / 800))
        dpi = DPI * zoom

        def px(n: float) -> int:
            return round(n * zoom)

        if panel_titles:
            w = max([w] + [_text_width(t, LABEL_PT, dpi) + 4 for t in panel_titles])
        left, hgap = px(_LEFT), px(_HGAP)
        panel_title = px(_PANEL_TITLE) if panel_titles is not None else 0
        top = (px(_TITLE) if title else 10) + panel_title
        vgap = px(_VGAP) + panel_title
        boxes = tuple(
            (
                top + (k // columns) * (h + vgap),
                left + (k % columns) * (w + hgap),
                shapes[k][0],
                shapes[k][1],
            )
            for k in range(len(shapes))
        )
        key_left = left + cols * w + (cols - 1) * hgap + px(16)
        width = key_left + px(_RIGHT - 16)
        if title:
            width = max(width, left + _text_width(title, TITLE_PT, dpi) + 10)
        height = top + rows * h + (rows - 1) * vgap + px(_BOTTOM)
        return cls(width, height, boxes, rows, cols, key_left, dpi)

    @property
    def zoom(self) -> float:
        return self.dpi / DPI


def _text_width(text: str, points: float, dpi: float = DPI) -> int:
    """The width in pixels of ``text`` at ``points`` (mathtext where it has ``$``)."""
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    width, _, _ = RendererAgg(1, 1, dpi).get_text_width_height_descent(
        text, FontProperties(size=points), ismath="$" in text
    )
    return math.ceil(width)


def compose(
    images: Sequence[np.ndarray],
    x: Axis,
    y: Axis,
    key: Key,
    titles: Sequence[str] | None = None,
    title: str | None = None,
    columns: int = 3,
) -> np.ndarray:
    """The ``images`` (each (H, W, 3) uint8, pixel for pixel) in a grid ``columns``
    wide, with axes ``x`` and ``y`` (labelled on the outer panels), a title per panel,
    a ``title`` above and the colour ``key`` at the right.  Returns (H', W', 3) uint8."""
    if not images:
        raise ValueError("a figure of no image")
    figure, layout = figure_around(
        [im.shape[:2] for im in images], x, y, key, titles, title, columns
    )
    for image, (top, left, h, _) in zip(images, layout.boxes):
        figure.figimage(
            np.ascontiguousarray(image), xo=left, yo=layout.height - top - h, zorder=0
        )
    return _pixels(figure)


class Frames:
    """Animation frames of one size with a still overlay: axes, title, key drawn once
    (matplotlib), the picture and its caption pasted per frame (numpy, Pillow)."""

    def __init__(
        self,
        shape: tuple[int, int],
        x: Axis,
        y: Axis,
        key: Key,
        title: str | None,
        widest: str = "T = 00000.0, stuck fraction 0.000",
    ):
        # Room above the picture for captions up to as wide as ``widest``.
        figure, self.layout = figure_around([shape], x, y, key, [widest], title, 1, False)
        self.template = _pixels(figure)
        self._font = _font(LABEL_PT * self.layout.zoom)

    def __call__(self, image: np.ndarray, caption: str = "") -> np.ndarray:
        from PIL import Image, ImageDraw

        top, left, h, w = self.layout.boxes[0]
        out = self.template.copy()
        out[top : top + h, left : left + w] = image
        if caption:
            above = round(_PANEL_TITLE * self.layout.zoom)
            strip = Image.fromarray(out[top - above : top])
            draw = ImageDraw.Draw(strip)
            base = above - round(5 * self.layout.zoom)
            draw.text((left, base), caption, fill="black", font=self._font, anchor="ls")
            out[top - above : top] = np.asarray(strip)
        return out


def figure_around(
    shapes: Sequence[tuple[int, int]],
    x: Axis,
    y: Axis,
    key: Key,
    titles: Sequence[str] | None = None,
    title: str | None = None,
    columns: int = 3,
    draw_titles: bool = True,
) -> tuple[Any, Layout]:
    """The :class:`matplotlib.figure.Figure` around pictures of ``shapes`` (rows,
    columns), with axes, titles and key but no pictures yet, and its :class:`Layout`
    (where the pictures go).  :func:`compose` places them."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    layout = Layout.of(shapes, columns, title, titles)
    W, H, dpi = layout.width, layout.height, layout.dpi
    figure = Figure(figsize=(W / dpi, H / dpi), dpi=dpi, facecolor="white")
    one = 72 / dpi  # one pixel, in points
    for k, (top, left, h, w) in enumerate(layout.boxes):
        # The axes rectangle reaches one pixel beyond the picture at the left and the
        # top: Agg draws its one-pixel frame on the pixels just outside the picture
        # (the right and bottom edges land there by themselves), never on it.
        ax = figure.add_axes(
            ((left - 1) / W, (H - top - h) / H, (w + 1) / W, (h + 1) / H), zorder=1
        )
        ax.patch.set_visible(False)
        dx, dy = (x.stop - x.start) / w, (y.stop - y.start) / h
        ax.set_xlim(x.start - dx, x.stop)
        ax.set_ylim(y.stop, y.start - dy)
        for spine in ax.spines.values():
            spine.set_linewidth(one)
            spine.set_color("0.35")
        steps = [1, 2, 2.5, 5, 10]
        bins_x, bins_y = _bins(w / layout.zoom), _bins(h / layout.zoom)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=bins_x, steps=steps, integer=True))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=bins_y, steps=steps, integer=True))
        ax.tick_params(labelsize=TICK_PT, direction="out", length=4, width=one)
        row, col = divmod(k, columns)
        last_row = row == layout.rows - 1 or k + columns >= len(shapes)
        ax.tick_params(labelbottom=last_row, labelleft=col == 0)
        if last_row:
            ax.set_xlabel(x.label, fontsize=LABEL_PT, labelpad=2)
        if col == 0:
            ax.set_ylabel(y.label, fontsize=LABEL_PT, labelpad=2)
        if draw_titles and titles is not None and titles[k]:
            ax.set_title(titles[k], fontsize=LABEL_PT, loc="left", pad=4)
    if title:
        figure.text(
            layout.boxes[0][1] / W,
            1 - 8 * layout.zoom / H,
            title,
            fontsize=TITLE_PT,
            ha="left",
            va="top",
        )
    top = layout.boxes[0][0]
    bottom = max(top + h for top, _, h, _ in layout.boxes)
    _key(figure, key, layout.key_left, top, bottom, layout.zoom)
    return figure, layout


def _bins(pixels: float) -> int:
    """Tick intervals on an axis ``pixels`` long: at most one per 60 px (labels of
    up to six digits never touch)."""
    return max(2, min(10, int(pixels // 60)))


def _key(figure, key: Key, left: int, top: int, bottom: int, zoom: float) -> None:
    """The stuck/slipping key (``state``) or a colour bar under its two-line label
    (``velocity``, ``energy``), in the column from pixel ``left`` (from the figure's
    left), between pixel rows ``top`` and ``bottom`` (from its top)."""
    W, H = figure.bbox.width, figure.bbox.height
    one = 72 / figure.dpi
    if key.mode == "state":
        from matplotlib.patches import Patch

        white, black = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)
        slip, stuck = (white, black) if key.slipping_white else (black, white)
        handles = [
            Patch(facecolor=slip, edgecolor="0.35", lw=one, label="slipping"),
            Patch(facecolor=stuck, edgecolor="0.35", lw=one, label="stuck"),
        ]
        figure.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=((left - 4 * zoom) / W, 1 - (top - 4 * zoom) / H),
            frameon=False,
            fontsize=LABEL_PT,
            handlelength=1.4,
            handleheight=1.4,
            borderaxespad=0,
        )
        return
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    figure.text(
        left / W,
        1 - top / H,
        COLOUR_LABELS[key.mode],
        fontsize=LABEL_PT,
        ha="left",
        va="top",
        linespacing=1.3,
    )
    bar_top = top + 46 * zoom
    bar_bottom = max(bottom, bar_top + 80 * zoom)
    cax = figure.add_axes(
        (left / W, 1 - bar_bottom / H, 14 * zoom / W, (bar_bottom - bar_top) / H)
    )
    bar = figure.colorbar(
        ScalarMappable(
            Normalize(-key.vmax if key.mode == "velocity" else 0.0, key.vmax),
            colormap(key.mode),
        ),
        cax=cax,
        extend="both" if key.mode == "velocity" else "max",
    )
    bar.ax.tick_params(labelsize=TICK_PT, width=one)
    bar.outline.set_linewidth(one)


def _pixels(figure) -> np.ndarray:
    """The figure drawn by an Agg canvas of its own, (H, W, 3) uint8."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _font(points: float):
    """Matplotlib's default font (DejaVu Sans, with Greek) for Pillow, at ``points``."""
    from matplotlib import font_manager
    from PIL import ImageFont

    path = font_manager.findfont(font_manager.FontProperties())
    return ImageFont.truetype(path, size=math.ceil(points * DPI / 72))


__all__ = [
    "BLOCK_LABELS",
    "COLOUR_LABELS",
    "DPI",
    "TIME_LABEL",
    "Axis",
    "Frames",
    "Key",
    "Layout",
    "block_axes",
    "colormap",
    "compose",
    "figure_around",
]
