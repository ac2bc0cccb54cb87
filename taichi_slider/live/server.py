"""The running simulation in a browser: a local server (tornado) and its page.

``taichi-slider view SCENE --web`` serves one :class:`~.session.LiveSession` at
``http://127.0.0.1:PORT/`` (:func:`serve`).  The page (``page.html``, ``page.js``;
the view itself in ``view.js``, which the notebook widget shares) gets frames at
block resolution over a websocket and scales them with crisp pixels;
it sends the controls back as JSON (the commands of :mod:`.session`).

* The simulation runs while at least one page is open (and not paused), at most
  ``max_fps`` frames a second; with no page open it waits.
* Several pages may watch one simulation: they share it, every command acts at once
  on the one simulation (the last command wins), and every page gets the new state
  of the controls (broadcast); a new page gets the present frame at once.
* A page that falls behind skips frames (never the simulation: it never waits for
  a page), and gets the present picture, whole, once it has caught up.
* Access: :mod:`.access` (token, cookie, origin).  A malformed message gets an error
  reply on its own connection; too long a message (over 64 KiB) ends that
  connection alone.
"""

from __future__ import annotations

import asyncio
import errno
import json
import logging
import socket
import warnings
from importlib import resources
from typing import Any

import tornado.web
import tornado.websocket
from tornado.httpserver import HTTPServer
from tornado.netutil import bind_sockets

from .access import SSH_LINE, Access, is_loopback, origin_allowed
from .loop import command, hello, run_frames
from .session import Frame, LiveSession

_LOG = logging.getLogger(__name__)
#: The longest control message accepted (bytes); a longer one ends its connection.
MAX_MESSAGE = 64 * 1024
#: What the page may load: only this server's script and websocket.
POLICY = (
    "default-src 'none'; script-src 'self'; style-src 'unsafe-inline'; "
    "img-src 'self'; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; "
    "form-action 'none'"
)


class PortInUse(ValueError):
    """The port is taken: one line, exit status 2."""


class OpenHostWarning(UserWarning):
    """The server listens beyond this machine."""


def bind(host: str, port: int) -> list[socket.socket]:
    """The listening sockets (port 0: a free one), or one-line errors."""
    try:
        return bind_sockets(port, address=host)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            raise PortInUse(
                f"--port {port}: the port is in use on {host}; give another one "
                f"(--port 0 picks a free one)"
            ) from None
        raise ValueError(f"--host {host}: cannot listen there ({exc})") from None


class LiveServer:
    """Serves one session to any number of pages.

    :meth:`run` is a coroutine: it serves on the running event loop, which must be
    the main thread's (Taichi allocates fields, as a reset does, on the main thread
    only); a notebook's kernel loop is one.

    Parameters
    ----------
    session : LiveSession
    access : Access
    max_fps : float
        Frames per second at most (the simulation advances one frame's steps each).
    """

    def __init__(self, session: LiveSession, access: Access, max_fps: float = 60.0):
        self.session, self.access, self.max_fps = session, access, max_fps
        self.clients: set[LiveSocket] = set()
        folder = resources.files(__package__ or "taichi_slider.live")
        self.files = {
            name: (folder / name).read_bytes()
            for name in ("page.html", "page.js", "view.js")
        }
        self.loop: asyncio.AbstractEventLoop | None = None
        self.port = access.port
        self.frames = 0

    def application(self) -> tornado.web.Application:
        routes: list[Any] = [
            (r"/", PageHandler, {"server": self, "name": "page.html"}),
            (r"/page\.js", PageHandler, {"server": self, "name": "page.js"}),
            (r"/view\.js", PageHandler, {"server": self, "name": "view.js"}),
            (r"/ws", LiveSocket, {"server": self}),
        ]
        return tornado.web.Application(
            routes, websocket_max_message_size=MAX_MESSAGE, log_function=_log_request
        )

    # ------------------------------------------------------------------ running
    async def run(self, sockets: list[socket.socket], on_ready=None) -> None:
        """Serve on ``sockets`` until :meth:`stop` (or the task is cancelled);
        ``on_ready()`` is called once the loop serves them (the URL is announced
        there, so that a Ctrl-C right after it finds the loop running)."""
        self.loop = asyncio.get_running_loop()
        self._wake, self._stop = asyncio.Event(), asyncio.Event()
        http = HTTPServer(self.application())
        http.add_sockets(sockets)
        if on_ready is not None:
            on_ready()
        task = asyncio.create_task(self._simulate())
        try:
            await self._stop.wait()
        finally:
            task.cancel()
            http.stop()
            for client in list(self.clients):
                client.close()
            await http.close_all_connections()

    def stop(self) -> None:
        """End :meth:`run` (from any thread)."""
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)

    async def _simulate(self) -> None:
        watched = lambda: bool(self.clients)  # noqa: E731
        await run_frames(self.session, watched, self._wake, self.broadcast, self.max_fps)

    # ------------------------------------------------------------------ pages
    def status(self) -> str:
        return json.dumps(dict(self.session.status(), viewers=len(self.clients)))

    def join(self, client: LiveSocket) -> None:
        """A new page: the history of ``Cs(T)``, the status, the present frame."""
        self.clients.add(client)
        s = self.session
        client.send(json.dumps(hello(s)))
        client.send_frame(s.frame(), self.status())
        self.broadcast(None)  # everyone sees the number of viewers
        self._wake.set()

    def leave(self, client: LiveSocket) -> None:
        self.clients.discard(client)
        if self.clients:
            self.broadcast(None)

    def broadcast(self, frame: Frame | None, extra: dict | None = None) -> None:
        """``frame`` (if any), then the status, to every page; ``extra`` after."""
        status = self.status()
        for client in list(self.clients):
            if frame is not None:
                client.send_frame(frame, status)
            elif not client.stale:  # a page behind gets it with the frame it lacks
                client.send(status)
            if extra is not None:
                client.send(json.dumps(extra))
        if frame is not None:
            self.frames += 1

    def command(self, client: LiveSocket, message: str | bytes) -> None:
        """Apply one page's command; an error goes back to that page alone."""
        data, error = decode(message)
        frame = reply = None
        if error is None:
            frame, reply, error = command(self.session, data)
        if error is not None:
            client.send(json.dumps({"type": "error", "message": error}))
            return
        self.broadcast(frame)
        if reply is not None:
            client.send(json.dumps(reply))
        if not self.session.paused:
            self._wake.set()


class PageHandler(tornado.web.RequestHandler):
    """``/``, ``/page.js``, ``/view.js``: the token exchanged for the cookie, then the
    files."""

    def initialize(self, server: LiveServer, name: str) -> None:
        self.server, self.name = server, name

    def set_default_headers(self) -> None:
        self.set_header("Content-Security-Policy", POLICY)
        self.set_header("X-Frame-Options", "DENY")
        self.set_header("Referrer-Policy", "no-referrer")
        self.set_header("Cache-Control", "no-store")
        self.set_header("X-Content-Type-Options", "nosniff")

    def get(self) -> None:
        access = self.server.access
        token = self.get_query_argument("token", None)
        if access.matches(token):
            self.set_cookie(access.cookie, access.token, **access.cookie_options())
            self.redirect(self.request.path)
            return
        if not access.allows(None, self.get_cookie(access.cookie)):
            refuse(self)
            return
        kind = "text/html" if self.name.endswith(".html") else "text/javascript"
        self.set_header("Content-Type", f"{kind}; charset=utf-8")
        self.finish(self.server.files[self.name])


def refuse(handler: tornado.web.RequestHandler) -> None:
    handler.set_status(403)
    handler.set_header("Content-Type", "text/plain; charset=utf-8")
    handler.finish(
        "403: this page needs the server's token: open the URL that "
        "`taichi-slider view --web` printed (it holds ?token=...)\n"
    )


class LiveSocket(tornado.websocket.WebSocketHandler):
    """``/ws``: frames and status out, commands in."""

    def initialize(self, server: LiveServer) -> None:
        self.server = server
        self.pending: Any = None
        self.stale = False

    async def get(self, *args: Any, **kwargs: Any) -> None:
        access = self.server.access
        if not access.allows(
            self.get_query_argument("token", None), self.get_cookie(access.cookie)
        ):
            refuse(self)
            return
        await super().get(*args, **kwargs)

    def check_origin(self, origin: str) -> bool:
        return origin_allowed(origin, self.request.host)

    def open(self, *args: str, **kwargs: str) -> None:
        self.set_nodelay(True)
        self.server.join(self)

    def on_message(self, message: str | bytes) -> None:
        self.server.command(self, message)

    def on_close(self) -> None:
        self.server.leave(self)

    def send(self, text: str) -> None:
        self._write(text, binary=False)

    def send_frame(self, frame: Frame, status: str) -> None:
        """The frame and the status, unless the last frame is still on its way (then
        this one is skipped; in 1D the next one is the whole diagram)."""
        if self.pending is not None and not self.pending.done():
            self.stale = True
            return
        if self.stale:
            frame, self.stale = self.server.session.frame(), False
        self.pending = self._write(frame.to_bytes(), binary=True)
        if self.pending is not None:
            self.pending.add_done_callback(self._caught_up)
        self.send(status)

    def _caught_up(self, future: Any) -> None:
        """The last frame is out: a page that skipped some gets the present one (so
        that a paused page shows what the status says)."""
        if self.stale and self in self.server.clients:
            self.send_frame(self.server.session.frame(), self.server.status())

    def _write(self, data: str | bytes, binary: bool) -> Any:
        try:
            future = self.write_message(data, binary=binary)
        except tornado.websocket.WebSocketClosedError:
            self.server.leave(self)
            return None
        future.add_done_callback(_quiet)
        return future


def decode(message: str | bytes) -> tuple[Any, str | None]:
    """A page's message as JSON data, or the one-line error to send back."""
    if isinstance(message, bytes):
        return None, "a command is JSON text; a binary message is not one"
    try:
        return json.loads(message), None
    except ValueError as exc:
        return None, f"not JSON ({exc})"


def _log_request(handler: tornado.web.RequestHandler) -> None:
    """Requests in the package's log at debug level (-v): refusals included."""
    request = handler.request
    _LOG.debug(
        "%d %s %s (%s)",
        handler.get_status(),
        request.method,
        request.uri.split("?")[0],
        request.remote_ip,
    )


def _quiet(future: asyncio.Future) -> None:
    """Retrieve a send's error (a page that closed meanwhile): nothing to report."""
    if not future.cancelled():
        future.exception()


def announce(access: Access, host: str, port: int, scene_text: str) -> None:
    """The URL (once) and how to reach it from another machine."""
    if not is_loopback(host):
        warnings.warn(
            f"--host {host}: the server listens beyond this machine; anyone who "
            f"reaches it with the token can steer the simulation",
            OpenHostWarning,
            stacklevel=2,
        )
    print(f"taichi-slider: {scene_text} live at {access.url(host, port)}", flush=True)
    ssh = SSH_LINE.format(port=port, host=socket.gethostname())
    print(
        f"taichi-slider: from another machine: {ssh}, then open that URL there; "
        f"Ctrl-C stops the server",
        flush=True,
    )


def serve(
    scene,
    host: str = "127.0.0.1",
    port: int = 8765,
    max_fps: float = 60.0,
    **options: Any,
) -> int:
    """Serve ``scene`` live until Ctrl-C (which propagates, as KeyboardInterrupt).

    ``options`` go to :class:`LiveSession` (``steps_per_frame``, ``mode``,
    ``columns``, ``scale``, ``frames_dir``).  Returns 0."""
    from ..render.frames import describe

    sockets = bind(host, port)
    try:
        session = LiveSession(scene, **options)
        port = sockets[0].getsockname()[1]
        server = LiveServer(session, Access(port), max_fps=max_fps)
        text = describe(scene, what="scene")
        ready = lambda: announce(server.access, host, port, text)  # noqa: E731
        asyncio.run(server.run(sockets, on_ready=ready))
    finally:
        for sock in sockets:
            sock.close()
    return 0
