"""Frames per second that ``taichi-slider view --web`` delivers to one page.

The scene is 2D 64 x 64 periodic, mu = 2.5, viewed at 8 px per block: the server
sends block-resolution frames (64 x 64 RGB, 12 KiB plus a 20-byte header) and the
page scales them.  One websocket client, on the same event loop as the server (the
main thread's, as Taichi requires), receives frames for ``--seconds`` after a
warm-up and counts them; the simulation's own rate (block-updates per second, from
the status messages) is printed beside it.  Run once at the server's default cap
(60 frames/s) and once uncapped, to show the headroom.

    python bench/live_web_fps.py [--seconds 10] [--steps-per-frame 20]
"""

import argparse
import asyncio
import json
import time

from common import machine

import taichi_slider
from taichi_slider import Scene
from taichi_slider.live.access import Access
from taichi_slider.live.server import LiveServer, bind
from taichi_slider.live.session import LiveSession


async def watch(port: int, access: Access, seconds: float, warmup: float) -> dict:
    """Connect as a page would, count frames over ``seconds`` after ``warmup``."""
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect

    headers = {"Cookie": f"{access.cookie}={access.token}"}
    ws = await websocket_connect(HTTPRequest(f"ws://127.0.0.1:{port}/ws", headers=headers))
    start = time.perf_counter()
    frames, nbytes, status = 0, 0, {}
    counting_from = start + warmup
    end = counting_from + seconds
    while (now := time.perf_counter()) < end:
        message = await ws.read_message()
        if isinstance(message, bytes):
            if now >= counting_from:
                frames += 1
                nbytes += len(message)
        elif message is not None:
            status = json.loads(message)
    ws.close()
    return {
        "frames_per_s": frames / seconds,
        "bytes_per_frame": nbytes / max(frames, 1),
        "block_updates_per_s": status.get("block_updates_per_s", 0.0),
        "steps_per_s": status.get("steps_per_s", 0.0),
    }


async def measure(max_fps: float, args) -> dict:
    scene = Scene(dim=2, size=64, mu=2.5, t_end=6000, seed=0)
    session = LiveSession(scene, steps_per_frame=args.steps_per_frame, scale=8)
    sockets = bind("127.0.0.1", 0)
    port = sockets[0].getsockname()[1]
    server = LiveServer(session, Access(port), max_fps=max_fps)
    task = asyncio.ensure_future(server.run(sockets))
    try:
        return await watch(port, server.access, args.seconds, args.warmup)
    finally:
        server.stop()
        await task
        for sock in sockets:
            sock.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--warmup", type=float, default=2.0)
    parser.add_argument("--steps-per-frame", type=int, default=20)
    args = parser.parse_args()
    taichi_slider.init("cpu")
    print(f"machine: {machine()}")
    print("2D 64x64 periodic, mu = 2.5, verlet, 8 px per block (scaled in the page)")
    for cap in (60.0, 10_000.0):
        got = asyncio.run(measure(cap, args))
        label = "default cap 60/s" if cap == 60.0 else "uncapped"
        print(
            f"{label:>16}: {got['frames_per_s']:6.1f} frames/s delivered (of "
            f"{got['steps_per_s'] / args.steps_per_frame:.0f} made), "
            f"{got['bytes_per_frame']:.0f} bytes each; simulation "
            f"{got['block_updates_per_s']:.3g} block-updates/s "
            f"({got['steps_per_s']:.0f} steps/s, {args.steps_per_frame} steps/frame)"
        )


if __name__ == "__main__":
    main()
