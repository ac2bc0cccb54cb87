"""The live view inline in a notebook: an ``anywidget`` widget (the ``web`` extra).

:class:`LiveView` wraps one :class:`~.session.LiveSession` as the browser server
does, with the kernel's comm in place of a websocket, so it works wherever the
notebook's own widgets do (JupyterLab, classic notebooks, VS Code, JupyterHub):

* Frames travel as binary buffers at block resolution (the header and bytes of
  :meth:`.Frame.to_bytes`) in custom messages ``{"type": "frame"}``; the status is
  the synced trait :attr:`LiveView.status`; the page's script (``view.js``) draws
  them, scaled with crisp pixels, beside the same controls, numbers and ``Cs(T)``.
* The simulation runs on the kernel's event loop (the main thread's, as Taichi
  requires), between and during the cells' ``await``\\ s: it never blocks the
  kernel.  It runs while a view is open and not paused; each view says it is open,
  then alive every 2 s, and gone when the notebook removes it; a view not heard
  from for :data:`SILENT` seconds (a closed browser tab) counts as gone.
* Several views of one widget share its simulation: the last command wins and every
  view follows it (as the browser pages do).  Replies and errors reach every view
  (one comm serves them all).
* :meth:`LiveView.close` stops the simulation and removes the views.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Mapping
from importlib import resources
from typing import Any

import anywidget
import traitlets

from ..model.scene import Scene
from ..render.frames import describe
from .loop import advance, command, hello, run_frames
from .session import Frame, LiveSession

#: Seconds after which a view that has not said it is alive counts as closed.
SILENT = 10.0
#: Messages about the views themselves (not commands to the simulation).
VIEW_MESSAGES = ("open", "alive", "close")


def _script() -> str:
    """The widget's ES module: the shared view, then the widget's glue."""
    folder = resources.files(__package__ or "taichi_slider.live")
    return "\n".join((folder / name).read_text() for name in ("view.js", "widget.js"))


class LiveView(anywidget.AnyWidget):
    """One scene running live in a notebook (display it: the cell's last line).

    Parameters
    ----------
    scene : Scene
        A time-stepping scene (the exact solver is refused in one line, as by the
        GGUI viewer).
    max_fps : float
        Frames per second at most (each advances ``steps_per_frame`` time steps).
    clock : callable
        Wall time in seconds (the views' heartbeats; tests give their own).
    **options
        Passed to :class:`~.session.LiveSession`: ``steps_per_frame``, ``mode``,
        ``columns``, ``scale``, ``frames_dir`` (where "save frame" writes, under the
        output rules of every other output).

    Attributes
    ----------
    session : LiveSession
        The simulation and its controls.
    status : dict
        The numbers and the controls' state (:meth:`.LiveSession.status`, with
        ``viewers``: the views open), synced to the views.
    frames : int
        Frames sent so far.
    """

    _esm = traitlets.Unicode(_script()).tag(sync=True)
    status = traitlets.Dict().tag(sync=True)

    def __init__(
        self,
        scene: Scene,
        max_fps: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
        **options: Any,
    ):
        if not max_fps > 0:
            raise ValueError(f"max_fps = {max_fps!r}: must be > 0")
        session = LiveSession(scene, **options)  # refuses the exact solver first
        super().__init__()
        self.session, self.max_fps, self.clock = session, float(max_fps), clock
        self.views: dict[str, float] = {}  # view id -> when last heard from
        self.frames = 0
        self._wake = asyncio.Event()
        self._task: asyncio.Task | None = None
        self.on_msg(self._on_message)
        self.status = self._status()
        self._start()

    # ------------------------------------------------------------------ running
    def _start(self) -> None:
        """Run the frame loop on the running event loop (a kernel's), if any and
        not running yet; without one, frames come only from :meth:`advance`."""
        if self._task is not None and not self._task.done():
            return
        try:
            loop = asyncio.get_running_loop()
        except RuntimeError:
            return
        self._task = loop.create_task(
            run_frames(self.session, self._watched, self._wake, self.publish, self.max_fps)
        )

    @property
    def running(self) -> bool:
        """Whether the frame loop is there (it advances while a view is open)."""
        return self._task is not None and not self._task.done()

    def _watched(self) -> bool:
        """Whether a view is open; views silent too long are dropped first."""
        now = self.clock()
        silent = [v for v, heard in self.views.items() if now - heard > SILENT]
        for view in silent:
            del self.views[view]
        if silent:
            self.status = self._status()
        return bool(self.views)

    def advance(self, frames: int = 1) -> LiveView:
        """Advance ``frames`` frames now (paused or not, views open or not) and send
        them to the views; returns the widget (a cell's last line shows it)."""
        for _ in range(int(frames)):
            advance(self.session, self.publish)
        return self

    def close(self) -> None:
        """Stop the simulation and remove the views (the widget's comm closes)."""
        task = getattr(self, "_task", None)  # None: refused before it was made
        if task is not None:
            task.cancel()
            self._task = None
        getattr(self, "views", {}).clear()
        super().close()

    # ------------------------------------------------------------------ messages
    def _status(self) -> dict[str, Any]:
        return dict(self.session.status(), viewers=len(self.views))

    def publish(self, frame: Frame | None, extra: dict | None = None) -> None:
        """``frame`` (if any), then the status, to every view; ``extra`` after."""
        if frame is not None:
            self.send({"type": "frame"}, buffers=[frame.to_bytes()])
            self.frames += 1
        self.status = self._status()
        if extra is not None:
            self.send(extra)

    def _on_message(self, widget: Any, content: Any, buffers: Any) -> None:
        """A view's message: about the view itself, or a command.  Anything else
        gets an error message (one line); nothing raises into the kernel."""
        try:
            self.command(content)
        except Exception as exc:  # never a traceback in the notebook for a message
            self.send({"type": "error", "message": " ".join(str(exc).split())})

    def command(self, message: Any) -> None:
        """Apply ``message`` as a view's message (a dict, as JSON decodes it): a
        command of :mod:`.session`, or ``open``/``alive``/``close`` with ``view``
        (an id).  A bad one is answered with an ``error`` message and changes
        nothing."""
        if isinstance(message, Mapping) and message.get("kind") == "anywidget-command":
            return  # anywidget's own (it answers them)
        if isinstance(message, Mapping) and message.get("type") in VIEW_MESSAGES:
            self._view_message(message)
            return
        frame, reply, error = command(self.session, message)
        if error is not None:
            self.send({"type": "error", "message": error})
            return
        self.publish(frame, reply)
        if not self.session.paused:
            self._wake.set()

    def _view_message(self, message: Mapping[str, Any]) -> None:
        view = message.get("view")
        if not isinstance(view, str) or not 0 < len(view) <= 64:
            self.send({"type": "error", "message": "a view names itself: a short string"})
            return
        kind = message["type"]
        if kind == "close":
            self.views.pop(view, None)
        elif kind == "open" or view not in self.views:
            # A new view, or one counted gone (silent too long, a kernel restart):
            # it gets the curve so far and the present frame.
            self.views[view] = self.clock()
            self.send(hello(self.session))
            self.publish(self.session.frame())
        else:
            self.views[view] = self.clock()
        self.status = self._status()
        self._start()
        self._wake.set()

    # ------------------------------------------------------------------ display
    def __repr__(self) -> str:
        s = self.session
        return (
            f"<LiveView {describe(s.scene, what='scene')}: step {s.engine.steps_done}, "
            f"T = {s.engine.time:g}, {len(self.views)} views open>"
        )
