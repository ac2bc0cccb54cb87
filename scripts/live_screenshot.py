"""The user guide's picture of the live page (``taichi-slider view SCENE --web``).

Serves the ``patches`` scene (2D 64 x 64 periodic, mu = 2.5) as ``view --web`` does,
advanced first to ``--t-start`` (its ``Cs(T)`` curve recorded on the way), where the
patches have formed; opens the page in headless Chromium (Debian's
``/usr/bin/chromium``, driven by playwright), lets it run for ``--seconds``, pauses
it from the page and photographs the page.  The PNG carries
the scene and the command, as every picture of ours does, so that ``--overwrite``
may refresh it.

    python scripts/live_screenshot.py [--out media/live_view.png] [--seconds 4]
        [--t-start 2500] [--mu 2.5] [--overwrite]
"""

import argparse
import asyncio
import io
import shutil
import sys
import time
from pathlib import Path

import numpy as np

import taichi_slider
from taichi_slider import Scene
from taichi_slider.io.outputs import check_output
from taichi_slider.live.access import Access
from taichi_slider.live.server import LiveServer, bind
from taichi_slider.live.session import LiveSession
from taichi_slider.render.writer import write_png

VIEWPORT = {"width": 940, "height": 572}


async def until(page, expression: str, timeout: float = 30.0) -> None:
    """Wait for a JavaScript expression to hold (polled: the page's policy forbids
    the evaluated strings of ``wait_for_function``)."""
    end = time.monotonic() + timeout
    while not await page.evaluate(f"() => Boolean({expression})"):
        if time.monotonic() > end:
            raise TimeoutError(f"the page never reached {expression}")
        await asyncio.sleep(0.05)


async def photograph(server: LiveServer, sockets, chromium: str, seconds: float) -> bytes:
    """Serve, open the page, let it run, pause it, and return its PNG."""
    from playwright.async_api import async_playwright

    task = asyncio.ensure_future(server.run(sockets))
    driver = await async_playwright().start()
    browser = await driver.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
    try:
        page = await browser.new_page(viewport=VIEWPORT)
        await page.goto(f"http://127.0.0.1:{server.port}/?token={server.access.token}")
        await until(page, "window.live && live.frames >= 1 && live.status")
        await asyncio.sleep(seconds)
        await page.click("#pause")
        await until(page, "live.status.paused")
        await until(page, f"live.status.steps === {server.session.engine.steps_done}")
        await asyncio.sleep(0.2)  # the last status drawn
        return await page.screenshot(full_page=True)
    finally:
        await browser.close()
        await driver.stop()
        server.stop()
        await task


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="media/live_view.png")
    parser.add_argument("--seconds", type=float, default=4.0, help="wall time running")
    parser.add_argument(
        "--t-start", type=float, default=2500.0, help="time advanced to first"
    )
    parser.add_argument("--mu", type=float, default=2.5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--overwrite", action="store_true", help="replace our picture")
    args = parser.parse_args(argv)
    chromium = next(
        (p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None
    )
    if chromium is None:
        print(
            "live_screenshot: error: no Chromium (apt-get install chromium)",
            file=sys.stderr,
        )
        return 2
    out = check_output(args.out, overwrite=args.overwrite, kind="picture")
    taichi_slider.init("cpu")
    scene = Scene(dim=2, size=64, mu=args.mu, t_end=6000, seed=args.seed)
    session = LiveSession(scene, steps_per_frame=20, scale=8)
    while session.engine.time < args.t_start:
        session.advance(100)
    sockets = bind("127.0.0.1", 0)
    try:
        server = LiveServer(session, Access(sockets[0].getsockname()[1]))
        png = asyncio.run(photograph(server, sockets, chromium, args.seconds))
    finally:
        for sock in sockets:
            sock.close()
    from PIL import Image

    with Image.open(io.BytesIO(png)) as shot:
        image = np.asarray(shot.convert("RGB"))
    command = ["python", "scripts/live_screenshot.py", *(argv or sys.argv[1:])]
    meta = {"scene": scene.to_dict(), "time": session.engine.time, "command": command}
    write_png(Path(out), image, meta)
    print(f"wrote {out} ({image.shape[1]} x {image.shape[0]}, T = {session.engine.time:g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
