"""The GGUI live viewer: the running simulation in a window (Vulkan).

Controls: pause / step, reset with a new seed, ``mu`` and speed sliders, colour
mode, a live stuck-fraction readout, and "save frame" (a PNG in ``out/frames/``).
1D scenes scroll a space-time diagram; 2D scenes show the lattice.  With
``show_window=False`` GGUI renders offscreen (the tests use that).
"""

import os
import sys
from pathlib import Path

import taichi as ti

from .frames import Renderer, describe
from .paint import MODES
from .writer import write_png


class NoWindow(RuntimeError):
    """GGUI cannot open a window here (said in one line, with what to do instead)."""


class VulkanMissing(NoWindow):
    """GGUI could not open: no Vulkan driver."""


class NoDisplay(NoWindow):
    """No display to open a window on (Linux: neither ``DISPLAY`` nor
    ``WAYLAND_DISPLAY``): GLFW would end the process with status 1."""


def check_display(show_window: bool) -> None:
    """Raise :class:`NoDisplay` where a window is asked for on a Linux machine with
    no display (over SSH, in a container, on a cluster node)."""
    has_display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if show_window and sys.platform.startswith("linux") and not has_display:
        raise NoDisplay(
            "the live viewer needs a display, and this session has none (DISPLAY "
            "and WAYLAND_DISPLAY are unset); watch it in a browser instead: "
            "taichi-slider view SCENE --web (it prints the URL and the ssh -L line), "
            "or render it: taichi-slider render SCENE --out FILE.gif"
        )


def refuse_exact(scene) -> None:
    """``ValueError`` in one line for the exact solver: a live view (this window, the
    browser's :mod:`taichi_slider.live`) steps a time-stepping integrator."""
    if scene.integrator == "exact":
        raise ValueError(
            "the live viewer steps a time-stepping integrator: use "
            "--integrator verlet or rk4 to watch, or render the exact "
            "solver offscreen (taichi-slider render SCENE --integrator "
            "exact --out FILE)"
        )


class Viewer:
    """A GGUI window on a running scene.

    Parameters
    ----------
    scene : Scene
    show_window : bool
        False renders offscreen (``window.get_image_buffer_as_numpy()``).
    scale : int, optional
        Pixels per block (default 8 in 2D, 1 in 1D).
    steps_per_frame : int
        Time steps advanced between frames (the speed slider changes it).
    controls : bool
        Draw the control panel (it covers part of the picture).
    columns : int
        Width of the scrolling 1D space-time diagram.
    """

    def __init__(
        self,
        scene,
        show_window=True,
        scale=None,
        steps_per_frame=20,
        controls=True,
        columns=800,
        mode="state",
        frames_dir="out/frames",
    ):
        from ..solvers.registry import make_engine

        refuse_exact(scene)
        check_display(show_window)
        self.scene = scene
        self.scale = scale or (8 if scene.dim == 2 else 1)
        self.steps_per_frame = steps_per_frame
        self.controls = controls
        self.columns = columns
        self.mode = mode
        self.frames_dir = Path(frames_dir)
        self.paused = False
        self.column = 0
        self.saved = []
        self.engine = make_engine(scene)
        self._renderer()
        height, width = self.renderer.painter.height, self.renderer.painter.width
        try:
            self.window = ti.ui.Window(
                "taichi-slider", (width, height), show_window=show_window, vsync=show_window
            )
        except Exception as exc:  # Taichi raises RuntimeError without a Vulkan driver
            raise VulkanMissing(
                f"the live viewer needs Vulkan, which is not available here ({exc}); "
                f"render offscreen instead: taichi-slider render SCENE.toml --out "
                f"FILE.gif (or .mp4, .png)"
            ) from None
        self.canvas = self.window.get_canvas()
        self.gui = self.window.get_gui()
        self._paint()

    def _renderer(self):
        self.renderer = Renderer(
            self.engine, scale=self.scale, mode=self.mode, columns=self.columns
        )

    def _paint(self):
        r = self.renderer
        if self.scene.dim == 2:
            r.snapshot()
        else:
            r.painter.paint_column(
                r.fields(),
                r.realization,
                self.column,
                r.scale,
                r.mode_index,
                r.vmax,
                int(r.slipping_white),
            )
            self.column = (self.column + 1) % self.columns

    def reset(self, seed=None, mu=None):
        """Restart from a new initial state (new seed and/or mu)."""
        from ..solvers.registry import make_engine

        changes = {}
        if seed is not None:
            changes["seed"] = seed
        if mu is not None:
            changes["mu"] = mu
        self.scene = self.scene.replace(**changes)
        self.engine = make_engine(self.scene)
        self.column = 0
        self._renderer()
        self._paint()

    def step(self, n=None):
        """Advance and repaint (one frame's worth of steps by default)."""
        self.engine.advance(self.steps_per_frame if n is None else n)
        self._paint()

    def save_frame(self) -> Path:
        """The current picture as a PNG in ``frames_dir`` (replacing only a frame of
        ours of the same name), under the file's lock."""
        path = (
            self.frames_dir / f"frame-{self.scene.dim}d-mu{self.scene.mu:g}-"
            f"T{self.engine.time:08.1f}.png"
        )
        from ..io.lock import OutputLock
        from ..io.outputs import check_output

        with OutputLock(path):  # one writer of the file; then checked as it stands
            check_output(path, overwrite=True, kind="picture")  # a frame of ours, or none
            write_png(
                path,
                self.renderer.painter.to_numpy(),
                {"scene": self.scene.to_dict(), "time": self.engine.time},
            )
        self.saved.append(path)
        return path

    def _panel(self):
        stuck = float(self.engine.measure()[1][0])
        with self.gui.sub_window("taichi-slider", 0.01, 0.01, 0.45, 0.42) as w:
            # GGUI's font has no Greek letters.
            w.text(describe(self.scene, self.engine.time, stuck, greek=False))
            if w.button("resume" if self.paused else "pause"):
                self.paused = not self.paused
            if self.paused and w.button("step"):
                self.step()
            self.steps_per_frame = w.slider_int(
                "steps / frame", self.steps_per_frame, 1, 500
            )
            mu = w.slider_float("mu", self.scene.mu, 0.1, 32.0)
            if w.button("reset (new seed)"):
                self.reset(seed=self.scene.seed + 1, mu=mu)
            elif abs(mu - self.scene.mu) > 1e-6 and w.button("apply mu"):
                self.reset(mu=mu)
            for mode in MODES:
                if w.button(f"colour: {mode}") and mode != self.mode:
                    self.mode = mode
                    self._renderer()
                    self._paint()
            if w.button("save frame"):
                w.text(f"saved {self.save_frame()}")

    def frame(self):
        """Advance (unless paused), draw, and show one frame."""
        if not self.paused:
            self.step()
        self.canvas.set_image(self.renderer.painter.canvas)
        if self.controls:
            self._panel()

    def image(self):
        """The window's pixels as numpy, (width, height, 4) float in [0, 1]."""
        return self.window.get_image_buffer_as_numpy()

    def run(self):
        """The interactive loop, until the window closes."""
        while self.window.running:
            self.frame()
            self.window.show()
