"""The frame loop and the command path that every live front end shares.

The browser server (:mod:`.server`) and the notebook widget (:mod:`.widget`) both
drive one :class:`~.session.LiveSession` with :func:`run_frames` on an event loop of
the main thread (Taichi allocates fields, as a reset does, on the main thread only)
and apply their viewers' commands with :func:`command`; they differ only in how a
frame reaches the viewers (``publish``).
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping
from typing import Any

from .session import MU_RANGE, SPEED_RANGE, CommandError, Frame, LiveSession

#: ``publish(frame, extra)``: send ``frame`` (or None) and the status to every
#: viewer, then ``extra`` (a message, or None).
Publish = Callable[[Frame | None, dict | None], None]


def one_line(exc: BaseException) -> str:
    """An exception's text on one line."""
    return " ".join(str(exc).split())


async def run_frames(
    session: LiveSession,
    watched: Callable[[], bool],
    wake: asyncio.Event,
    publish: Publish,
    max_fps: float,
) -> None:
    """Advance ``session`` a frame at a time, at most ``max_fps`` frames a second,
    while ``watched()`` and not paused; otherwise wait until ``wake`` is set.

    Runs until cancelled.  A failed step pauses the session and is published as an
    ``error`` message (one line); the loop lives on."""
    loop = asyncio.get_running_loop()
    while True:
        if not watched() or session.paused:
            wake.clear()
            await wake.wait()
            continue
        started = loop.time()
        advance(session, publish)
        await asyncio.sleep(max(0.0, 1.0 / max_fps - (loop.time() - started)))


def advance(session: LiveSession, publish: Publish) -> None:
    """One frame's steps, published; a failure pauses and says why."""
    try:
        frame = session.advance()
    except Exception as exc:  # a failed simulation pauses and says why
        session.paused = True
        publish(None, {"type": "error", "message": one_line(exc)})
        return
    publish(frame, None)


def command(
    session: LiveSession, data: Mapping[str, Any]
) -> tuple[Frame | None, dict | None, str | None]:
    """Apply one viewer's decoded command.

    Returns
    -------
    frame : Frame or None
        What every viewer needs now (publish it, with the status).
    reply : dict or None
        The answer for the sender alone.
    error : str or None
        One line for the sender alone; then nothing changed, or (a failed reset or
        step) the session is paused.
    """
    try:
        frame, reply = session.apply(data)
    except CommandError as exc:
        return None, None, str(exc)
    except Exception as exc:  # a failed reset or step: said, the viewer lives on
        session.paused = True
        return None, None, one_line(exc)
    return frame, reply, None


def hello(session: LiveSession) -> dict[str, Any]:
    """What a new viewer needs before its first frame: the ``Cs(T)`` curve so far
    (of run number ``run``), pixels per block, the dimension and the controls'
    ranges."""
    return {
        "type": "hello",
        "history": session.history,
        "run": session.run,
        "scale": session.scale,
        "dim": session.scene.dim,
        "controls": {
            "mu": list(MU_RANGE),
            "speed": list(SPEED_RANGE),
            "columns": session.columns,
        },
    }
