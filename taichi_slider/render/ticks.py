"""Readable axes for the figures: log axes whose tick labels never collide, and a
check that finds colliding labels.

Matplotlib's default log axis labels the minor ticks (``2x10^0 3x10^0 4x10^0 ...``)
when an axis spans about a decade, and they run into each other.  :func:`log_axis`
gives the axis a locator that, each time the axis is drawn, takes the densest of
these sets of ticks whose labels stand clear of each other at the axis's size in
pixels: evenly stepped round numbers (``6 8 10 12 ...``, within about a decade),
1, 2, 5 x 10^k or 1, 3 x 10^k (plain numbers, up to two and a half decades), or
every first, second, ... power of ten (``10^1 10^2 ...``).  Minor ticks stay
unlabelled.  Object API only: no backend, no pyplot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from matplotlib.ticker import (
    FixedLocator,
    Formatter,
    FuncFormatter,
    Locator,
    LogFormatterSciNotation,
    LogLocator,
    MaxNLocator,
    NullFormatter,
)


def _plain(value: float) -> str:
    return f"{value:g}"


class ReadableLogLocator(Locator):
    """Major ticks of a log axis whose labels do not overlap (see the module)."""

    def __init__(self) -> None:
        self.decades = False  # whether the last ticks were powers of ten only

    def __call__(self) -> Sequence[float]:
        axis: Any = self.axis
        low, high = sorted(axis.get_view_interval())
        return self.tick_values(low, high)

    def tick_values(self, vmin: float, vmax: float) -> Sequence[float]:
        low, high = sorted((vmin, vmax))
        if not (low > 0 and high > low and math.isfinite(high)):
            self.decades = True
            return LogLocator(base=10).tick_values(max(low, 1e-300), max(high, 1e-299))
        span = math.log10(high / low)
        best: list[float] = []
        for decades, ticks in self._candidates(low, high, span):
            inside = [t for t in ticks if low * (1 - 1e-9) <= t <= high * (1 + 1e-9)]
            if len(inside) >= 2 and self._clear(inside, low, span, decades):
                best, self.decades = inside, decades
                break
        if not best:  # nothing fits: the two ends' decades, as powers of ten
            self.decades = True
            best = [10.0 ** math.ceil(math.log10(low))]
        return best

    def _candidates(self, low: float, high: float, span: float):
        """(powers of ten only?, ticks) from the densest set to the sparsest."""
        if span <= 1.2:
            for nbins in (10, 8, 6, 5, 4, 3, 2):
                ticks = MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]).tick_values(
                    low, high
                )
                yield False, [float(t) for t in ticks if t > 0]
        first, last = math.floor(math.log10(low)), math.ceil(math.log10(high))
        for subs in ((1.0, 2.0, 5.0), (1.0, 3.0)) if span <= 2.5 else ():
            yield (
                False,
                [m * 10.0**k for k in range(first, last + 1) for m in subs],
            )
        for step in (1, 2, 3, 4, 5, 10, 20, 50, 100):
            start = step * math.floor(first / step)
            yield True, [10.0**k for k in range(start, last + 1, step)]

    def _clear(self, ticks: list[float], low: float, span: float, decades: bool) -> bool:
        """Whether the labels of ``ticks`` stand apart along the axis."""
        axis: Any = self.axis
        ax = axis.axes
        size = ax.bbox.width if axis.axis_name == "x" else ax.bbox.height
        if not size or not span:
            return True
        em = _label_points(axis) * ax.figure.dpi / 72
        positions = [size * math.log10(t / low) / span for t in ticks]
        if axis.axis_name == "x":
            widths = [(4.6 if decades else len(_plain(t))) * 0.62 * em for t in ticks]
        else:
            widths = [(1.6 if decades else 1.2) * em] * len(ticks)
        pad = 0.6 * em
        return all(
            positions[i + 1] - positions[i] >= (widths[i] + widths[i + 1]) / 2 + pad
            for i in range(len(ticks) - 1)
        )


def _label_points(axis: Any) -> float:
    """The tick labels' font size in points (``tick_params(labelsize=...)`` or the
    rc default), read without asking the axis for its ticks (which would call the
    locator again)."""
    from matplotlib import rcParams
    from matplotlib.font_manager import FontProperties

    default = rcParams["xtick.labelsize" if axis.axis_name == "x" else "ytick.labelsize"]
    size = getattr(axis, "_major_tick_kw", {}).get("labelsize", default)
    return float(FontProperties(size=size).get_size_in_points())


class _ReadableFormatter(Formatter):
    """Powers of ten as ``10^k`` where the locator chose them, plain numbers else."""

    def __init__(self, locator: ReadableLogLocator) -> None:
        self.locator = locator
        self.sci = LogFormatterSciNotation()

    def set_axis(self, axis: Any) -> None:
        super().set_axis(axis)
        self.sci.set_axis(axis)

    def set_locs(self, locs: Any) -> None:
        super().set_locs(locs)
        self.sci.set_locs(locs)

    def __call__(self, value: float, pos: int | None = None) -> str:
        return self.sci(value, pos) if self.locator.decades else _plain(value)


def log_axis(ax: Any, which: str = "x", ticks: Sequence[float] | None = None) -> None:
    """Put ``ax``'s ``which`` axis (``"x"`` or ``"y"``) on a log scale with labels
    that do not collide (:class:`ReadableLogLocator`), minor ticks unlabelled.

    ``ticks`` labels exactly those values instead (plain numbers, e.g. the time steps
    of a ladder).
    """
    if which not in ("x", "y"):
        raise ValueError(f"which = {which!r}: allowed 'x', 'y'")
    axis = ax.xaxis if which == "x" else ax.yaxis
    (ax.set_xscale if which == "x" else ax.set_yscale)("log")
    if ticks is not None:
        axis.set_major_locator(FixedLocator(list(ticks)))
        axis.set_major_formatter(FuncFormatter(lambda value, _: _plain(value)))
    else:
        locator = ReadableLogLocator()
        axis.set_major_locator(locator)
        axis.set_major_formatter(_ReadableFormatter(locator))
    axis.set_minor_locator(LogLocator(base=10, subs="auto"))
    axis.set_minor_formatter(NullFormatter())


def tick_label_overlaps(fig: Any) -> list[tuple[str, str]]:
    """The pairs of visible tick labels of the same axis that overlap when ``fig`` is
    drawn (an Agg canvas of its own is attached if it has none); empty when every
    label stands clear."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    pairs = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            low, high = sorted(axis.get_view_interval())
            labels = [
                tick.label1
                for tick in axis.get_major_ticks() + axis.get_minor_ticks()
                if tick.label1.get_visible()
                and tick.label1.get_text()
                and low <= tick.get_loc() <= high
            ]
            boxes = [label.get_window_extent(renderer) for label in labels]
            for i in range(len(labels)):
                for j in range(i + 1, len(labels)):
                    if boxes[i].overlaps(boxes[j]):
                        pairs.append((labels[i].get_text(), labels[j].get_text()))
    return pairs


__all__ = ["ReadableLogLocator", "log_axis", "tick_label_overlaps"]
