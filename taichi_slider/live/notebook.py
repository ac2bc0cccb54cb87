"""``taichi_slider.view``: the live view inline in a notebook.

Kept apart from :mod:`.widget` so that importing the package needs no ``anywidget``
(the ``web`` extra): it is imported when a view is made.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..model.scene import Scene
    from .widget import LiveView


def view(
    scene: Scene,
    *,
    steps_per_frame: int = 20,
    mode: str = "state",
    columns: int = 800,
    scale: int | None = None,
    frames_dir: str | Path = "out/frames",
    max_fps: float = 30.0,
) -> LiveView:
    """Watch ``scene`` live in a notebook: the browser page's view as a widget.

    The lattice (2D) or a scrolling space-time diagram (1D), painted by the package's
    paint kernel at block resolution and scaled with crisp pixels, with the controls
    of ``taichi-slider view`` (pause, step, reset with a new seed, ``mu`` and speed,
    colour mode, save frame), the stuck fraction, energy change, steps per second
    and the ``Cs(T)`` curve.  The simulation runs on the kernel's event loop while a
    view of the widget is open, so the kernel stays free; ``close()`` stops it.
    Works wherever the notebook's widgets do (JupyterLab, classic notebooks, VS
    Code, JupyterHub: the kernel's own comm, no port to open).

    Parameters
    ----------
    scene : Scene
        A time-stepping scene; the exact solver is refused in one line
        (``ValueError``), as by the GGUI viewer.
    steps_per_frame : int
        Time steps between frames, 1 .. 500 (the speed slider changes it).
    mode : {"state", "velocity", "energy"}
        Colour mode.
    columns : int
        Width of the 1D space-time diagram, in samples (one a frame).
    scale : int, optional
        Pixels per block on screen and in saved frames (default 8 in 2D, 1 in 1D).
    frames_dir : path
        Where "save frame" writes its PNGs (never over an existing file).
    max_fps : float
        Frames per second at most.

    Returns
    -------
    LiveView
        The widget (an ``anywidget.AnyWidget``): display it, ``advance(n)`` it by
        ``n`` frames from code, read its ``status``, ``close()`` it.

    Examples
    --------
    >>> import taichi_slider as ts
    >>> ts.view(ts.Scene(dim=2, size=64, mu=2.5))  # doctest: +SKIP
    """
    try:
        from .widget import LiveView
    except ImportError as exc:
        raise ImportError(
            f"taichi_slider.view needs anywidget ({exc}): pip install 'taichi-slider[web]'"
        ) from None
    return LiveView(
        scene,
        max_fps=max_fps,
        steps_per_frame=steps_per_frame,
        mode=mode,
        columns=columns,
        scale=scale,
        frames_dir=frames_dir,
    )
