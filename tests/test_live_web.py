"""The live view in a browser (taichi-slider view --web): the server's access rules
through plain HTTP and websocket clients, then the page in headless Chromium
(Debian's /usr/bin/chromium, driven by playwright; skipped, saying why, where either
is missing).

The server runs on an event loop of the main thread (Taichi allocates fields there
only, as a reset does); each test drives that loop until its own coroutine ends, the
browser included (playwright's async API)."""

import asyncio
import json
import shutil
import socket
import time

import numpy as np
import pytest

from taichi_slider import Scene

pytest.importorskip("tornado", reason="the web extra (tornado) is not installed")

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None)


class Live:
    """The served session, its loop, and the way in."""

    def __init__(self, loop, server):
        self.loop, self.server = loop, server
        self.session, self.access, self.port = server.session, server.access, server.port
        self.base = f"http://127.0.0.1:{self.port}"

    def run(self, coroutine, timeout=90):
        return self.loop.run_until_complete(asyncio.wait_for(coroutine, timeout))


@pytest.fixture(scope="module")
def live(ts, tmp_path_factory):
    """One 2D 24x24 scene served for the whole module."""
    from taichi_slider.live.access import Access
    from taichi_slider.live.server import LiveServer, bind
    from taichi_slider.live.session import LiveSession

    scene = Scene(dim=2, size=24, mu=2.5, t_end=10, seed=5)
    frames = tmp_path_factory.mktemp("frames")
    session = LiveSession(scene, steps_per_frame=4, frames_dir=frames)
    sockets = bind("127.0.0.1", 0)
    server = LiveServer(session, Access(sockets[0].getsockname()[1]), max_fps=30)
    loop = asyncio.new_event_loop()
    task = loop.create_task(server.run(sockets))
    env = Live(loop, server)
    env.run(asyncio.sleep(0.05))
    yield env
    server.stop()
    loop.run_until_complete(task)
    loop.close()
    for sock in sockets:
        sock.close()


async def get(live, path, headers=None):
    from tornado.httpclient import AsyncHTTPClient

    client = AsyncHTTPClient(force_instance=True)
    try:
        response = await client.fetch(
            live.base + path, headers=headers, follow_redirects=False, raise_error=False
        )
    finally:
        client.close()
    return response.code, response.headers, response.body


def cookie(live):
    return {"Cookie": f"{live.access.cookie}={live.access.token}"}


async def socket_session(live, headers, messages=(), wait=2.0):
    """Open the websocket with ``headers``, send ``messages``, and collect what comes
    back for ``wait`` seconds: (text messages decoded, number of binary frames)."""
    from tornado.httpclient import HTTPRequest
    from tornado.websocket import websocket_connect

    request = HTTPRequest(f"ws://127.0.0.1:{live.port}/ws", headers=headers)
    ws = await websocket_connect(request)
    for message in messages:
        await ws.write_message(message, binary=isinstance(message, bytes))
    texts, frames = [], 0
    end = time.monotonic() + wait
    while time.monotonic() < end:
        try:
            got = await asyncio.wait_for(ws.read_message(), end - time.monotonic())
        except asyncio.TimeoutError:
            break
        if got is None:
            break
        if isinstance(got, bytes):
            frames += 1
        else:
            texts.append(json.loads(got))
    ws.close()
    return texts, frames


# ---------------------------------------------------------------------- no browser
def test_without_token_or_cookie_every_request_is_refused(live):
    for path in ("/", "/page.js", "/view.js", "/?token=wrong", "/ws"):
        status, _, body = live.run(get(live, path))
        assert status == 403, path
        assert b"token" in body
    wrong = {"Cookie": f"{live.access.cookie}=wrong"}
    assert live.run(get(live, "/", wrong))[0] == 403


def test_the_token_becomes_an_http_only_strict_cookie_and_leaves_the_url(live):
    status, headers, _ = live.run(get(live, f"/?token={live.access.token}"))
    assert status == 302 and headers["Location"] == "/"
    set_cookie = headers["Set-Cookie"]
    assert set_cookie.startswith(f"{live.access.cookie}={live.access.token};")
    assert "HttpOnly" in set_cookie and "SameSite=Strict" in set_cookie
    status, headers, body = live.run(get(live, "/", cookie(live)))
    assert status == 200 and b'<div id="live">' in body and b"/view.js" in body
    assert "script-src 'self'" in headers["Content-Security-Policy"]
    assert live.run(get(live, "/page.js", cookie(live)))[0] == 200
    assert live.run(get(live, "/view.js", cookie(live)))[0] == 200


def test_a_websocket_from_another_origin_or_without_cookie_is_refused(live):
    from tornado.httpclient import HTTPClientError

    for headers in ({"Origin": "http://evil.example", **cookie(live)}, {}):
        with pytest.raises(HTTPClientError, match="403"):
            live.run(socket_session(live, headers))


def test_malformed_messages_get_an_error_and_the_connection_lives_on(live):
    bad = ["{not json", "[1, 2]", json.dumps({"type": "speed", "value": 0}), b"\x00"]
    step = json.dumps({"type": "step"})
    texts, frames = live.run(socket_session(live, cookie(live), [*bad, step]))
    errors = [t["message"] for t in texts if t["type"] == "error"]
    assert len(errors) == 4, errors
    assert errors[0].startswith("not JSON") and "a JSON object" in errors[1]
    assert "speed = 0" in errors[2] and "binary" in errors[3]
    assert texts[0]["type"] == "hello" and frames >= 2  # the first frame, the step's
    assert any(t["type"] == "status" for t in texts[-3:])  # still served after them


async def pages_gone(live, limit=5.0):
    """Run the loop until the server has dropped every page that closed (a closed
    socket goes when the loop next runs: an earlier test's may still be there)."""
    for _ in range(int(limit / 0.02)):
        if not live.server.clients:
            return
        await asyncio.sleep(0.02)


def test_the_simulation_runs_only_while_a_page_is_open(live):
    live.run(pages_gone(live))
    assert not live.server.clients
    held = live.session.engine.steps_done
    live.run(asyncio.sleep(0.5))
    assert live.session.engine.steps_done == held  # nobody watching: it waits
    texts, frames = live.run(socket_session(live, cookie(live), wait=1.0))
    assert frames >= 3 and live.session.engine.steps_done > held
    assert texts[0]["type"] == "hello" and texts[1]["steps"] == held  # the frame now


def test_the_url_is_printed_once_with_the_ssh_line_and_a_wide_host_warned(capsys):
    from taichi_slider.live.access import Access
    from taichi_slider.live.server import OpenHostWarning, announce

    access = Access(8765, token="tok")
    announce(access, "127.0.0.1", 8765, "2D 8×8 periodic")
    out = capsys.readouterr().out.splitlines()
    assert (
        out[0] == "taichi-slider: 2D 8×8 periodic live at http://127.0.0.1:8765/?token=tok"
    )
    assert "ssh -L 8765:localhost:8765 " in out[1] and len(out) == 2
    with pytest.warns(OpenHostWarning, match="--host 0.0.0.0: the server listens beyond"):
        announce(access, "0.0.0.0", 8765, "2D 8×8 periodic")
    assert "http://localhost:8765/?token=tok" in capsys.readouterr().out


@pytest.mark.slow  # a process of its own: Taichi's start and compile (about 10 s)
def test_ctrl_c_stops_the_server_in_one_line(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    command = [sys.executable, "-m", "taichi_slider", "view", "--size", "8", "--web"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(
        [*command, "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env=env,
    )
    try:
        line = proc.stdout.readline()
        assert "live at http://127.0.0.1:" in line and "?token=" in line
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130
    assert err == "taichi-slider: interrupted (SIGINT): the live server stopped\n"


def test_a_page_behind_skips_frames_then_gets_the_present_one(live):
    from taichi_slider.live.server import LiveSocket
    from taichi_slider.live.session import WHOLE, Frame

    page = object.__new__(LiveSocket)  # no connection: its writes are recorded
    page.server, page.pending, page.stale = live.server, None, False
    sent, futures = [], []

    def write(data, binary):
        sent.append((binary, data))
        futures.append(live.loop.create_future())
        return futures[-1]

    page._write = write
    live.session.paused = True  # only this test's frames
    live.server.clients.add(page)
    try:
        frame = live.session.frame()
        page.send_frame(frame, "{}")
        page.send_frame(frame, "{}")  # the first is still on its way: skipped
        assert len(sent) == 2 and page.stale
        live.server.broadcast(None)  # nor does a status overtake the missing frame
        assert len(sent) == 2
        futures[0].set_result(None)
        live.run(asyncio.sleep(0.01))  # the write's callbacks run
        binary, data = sent[2]
        assert binary and Frame.from_bytes(data).kind == WHOLE and not page.stale
        assert json.loads(sent[3][1])["type"] == "status"
    finally:
        live.server.clients.discard(page)
        live.session.paused = False


def test_a_port_in_use_is_one_line_and_exit_2(ts, capsys):
    from taichi_slider.cli.main import main

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["view", "--size", "4", "--web", "--port", str(port)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"taichi-slider: error: --port {port}: the port is in use on 127.0.0.1; "
        f"give another one (--port 0 picks a free one)"
    )


@pytest.mark.parametrize(
    "flags, says",
    [
        (["--web", "--integrator", "exact"], "steps a time-stepping integrator"),
        (["--port", "9000"], "--port and --host go with --web"),
        (["--web", "--port", "70000"], "--port 70000: allowed 0 .. 65535"),
        (["--web", "--steps-per-frame", "0"], "--steps-per-frame 0: allowed 1 .. 500"),
        (["--web", "--scale", "0"], "--scale 0: allowed 1 .. 64"),
    ],
)
def test_view_web_refusals_are_one_line(ts, capsys, flags, says):
    from taichi_slider.cli.main import main

    assert main(["view", "--size", "4", *flags]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1


# ---------------------------------------------------------------------- browser
@pytest.fixture(scope="module")
def browser(live):
    if CHROMIUM is None:
        pytest.skip("no Chromium here (.ci/run installs Debian's chromium)")
    async_api = pytest.importorskip(
        "playwright.async_api", reason="playwright is not installed (the test extra)"
    )
    driver = live.run(async_api.async_playwright().start())
    chromium = live.run(
        driver.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
    )
    yield chromium
    live.run(chromium.close())
    live.run(driver.stop())


@pytest.fixture(scope="module")
def opened(browser, live):
    """One page, opened with the token, shared by the browser tests."""

    async def open_page():
        context = await browser.new_context()
        page = await context.new_page()
        await page.goto(f"{live.base}/?token={live.access.token}")
        assert page.url == f"{live.base}/"  # the token left the URL
        await until(page, "window.live && live.frames >= 1 && live.status")
        return context, page

    context, page = live.run(open_page())
    yield context, page
    live.run(context.close())


async def until(page, expression, timeout=30.0):
    """Wait for a JavaScript expression to hold (polled through ``evaluate``:
    playwright's ``wait_for_function`` evaluates strings, which the page's
    Content-Security-Policy forbids, as it should)."""
    end = time.monotonic() + timeout
    while not await page.evaluate(f"() => Boolean({expression})"):
        assert time.monotonic() < end, f"timed out waiting for {expression}"
        await asyncio.sleep(0.05)


async def pixels(page):
    """The page's canvas at block resolution, (H, W, 3) uint8."""
    width, height, data = await page.evaluate(
        """() => { const c = document.getElementById('picture');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        return [c.width, c.height, Array.from(d)]; }"""
    )
    return np.array(data, np.uint8).reshape(height, width, 4)[..., :3]


async def steps(page):
    return await page.evaluate("live.status.steps")


def in_page(opened, live, scenario):
    """Run ``scenario(page)`` on the shared page, the simulation running after it."""

    async def run():
        try:
            await scenario(opened[1])
        finally:
            live.session.paused = False
            live.server.broadcast(None)

    live.run(run())


def test_frames_arrive_and_the_canvas_changes(opened, live):
    async def scenario(page):
        first, picture = await steps(page), await pixels(page)
        assert picture.shape == (24, 24, 3)
        await until(page, f"live.status.steps > {first + 40} && live.frames > 10")
        assert not np.array_equal(await pixels(page), picture)
        width = await page.evaluate(
            "getComputedStyle(document.getElementById('picture')).width"
        )
        assert width == f"{24 * 8}px"  # scaled in the page, 8 px per block
        assert await page.evaluate("live.status.block_updates_per_s") > 0

    in_page(opened, live, scenario)


def test_pause_stops_and_the_canvas_is_the_offscreen_frame(opened, live):
    from taichi_slider.render import Renderer

    async def scenario(page):
        await page.click("#pause")
        await until(page, "live.status.paused")
        held = await steps(page)
        await asyncio.sleep(0.5)
        assert await steps(page) == held == live.session.engine.steps_done
        offscreen = Renderer(live.session.engine, scale=1).snapshot()
        np.testing.assert_array_equal(await pixels(page), offscreen)  # block for block
        await page.click("#step")
        await until(page, f"live.status.steps === {held + 4}")
        await page.click("#pause")  # the button now resumes
        await until(page, f"!live.status.paused && live.status.steps > {held + 4}")

    in_page(opened, live, scenario)


def test_moving_mu_resets_the_scene_with_the_new_mu(opened, live):
    async def scenario(page):
        run = await page.evaluate("live.status.run")
        await page.fill("#mu", "3.5")  # a range input: set, then input and change
        await until(page, "live.status.mu === 3.5")
        assert live.session.scene.mu == 3.5 and live.session.scene.seed == 5
        assert await page.evaluate("live.status.run") == run + 1
        assert await page.evaluate("live.history[0][0]") == 0.0  # a new Cs(T) curve

    in_page(opened, live, scenario)


def test_another_pages_websocket_is_refused_in_the_browser(opened, live):
    other = "http://127.0.0.1:9/"  # the same site (the cookie goes along), not origin

    async def scenario():
        page = await opened[0].new_page()
        viewers = len(live.server.clients)
        await page.route(
            other, lambda route: route.fulfill(body="<p>x</p>", content_type="text/html")
        )
        await page.goto(other)
        result = await page.evaluate(
            f"""() => new Promise((done) => {{
              const ws = new WebSocket('ws://127.0.0.1:{live.port}/ws');
              ws.onopen = () => done('open');
              ws.onerror = () => done('refused');
              setTimeout(() => done('timeout'), 5000); }})"""
        )
        assert result == "refused"
        assert len(live.server.clients) == viewers  # none joined
        await page.close()

    live.run(scenario())


def test_a_malformed_message_from_the_page_gets_an_error(opened, live):
    async def scenario(page):
        await page.evaluate("live.socket.send('{oops')")
        await until(page, "live.errors.length === 1")
        assert (await page.evaluate("live.errors[0]")).startswith("not JSON")
        await until(page, "live.status.viewers === 1")
        box = await page.evaluate("document.getElementById('message').className")
        assert "error" in box.split()
        moving = await steps(page)
        await until(page, f"live.status.steps > {moving}")  # the page still runs

    in_page(opened, live, scenario)


def test_save_frame_from_the_page_writes_a_png(opened, live):
    async def scenario(page):
        await page.click("#save")
        await until(page, "live.replies.some((r) => r.type === 'saved')")
        text = await page.evaluate("document.getElementById('message').textContent")
        path = text.removeprefix("saved ")
        assert path.endswith(".png") and path in map(str, live.session.saved)
        assert live.session.saved[-1].parent == live.session.frames_dir

    in_page(opened, live, scenario)


def test_1d_scrolls_with_the_newest_column_at_the_right(browser, live):
    """A second server, 1D: once the ring of columns is full the page shows it
    rotated, oldest column first, equal to the session's diagram block for block."""
    from taichi_slider.live.access import Access
    from taichi_slider.live.server import LiveServer, bind
    from taichi_slider.live.session import LiveSession

    session = LiveSession(Scene(size=20, bc="fixed", seed=2), steps_per_frame=3, columns=12)
    sockets = bind("127.0.0.1", 0)
    port = sockets[0].getsockname()[1]
    server = LiveServer(session, Access(port), max_fps=30)

    async def scenario():
        task = asyncio.ensure_future(server.run(sockets))
        context = await browser.new_context()
        page = await context.new_page()
        await page.goto(f"http://127.0.0.1:{port}/?token={server.access.token}")
        await until(page, "window.live && live.frames > 20")
        await page.click("#pause")
        await until(page, "live.status.paused")
        if session.start == 0:  # the ring not rotated by chance: one more column
            await page.click("#step")
            await until(page, f"live.status.steps === {session.engine.steps_done}")
        assert session.filled == 12 and session.start > 0
        shown = await pixels(page)
        np.testing.assert_array_equal(shown, np.roll(session.image(), -session.start, 1))
        await context.close()
        server.stop()
        await task

    try:
        live.run(scenario())
    finally:
        for sock in sockets:
            sock.close()


def test_two_pages_share_one_simulation_and_the_last_command_wins(browser, live):
    """A server of its own, two pages (browsers apart, as two people): both get the
    frames; a command from either acts on the one simulation and both follow it
    (the last one wins); closing one page leaves the other running; with none open
    the simulation waits."""
    from taichi_slider.live.access import Access
    from taichi_slider.live.server import LiveServer, bind
    from taichi_slider.live.session import LiveSession

    session = LiveSession(Scene(dim=2, size=12, seed=7), steps_per_frame=2)
    sockets = bind("127.0.0.1", 0)
    port = sockets[0].getsockname()[1]
    server = LiveServer(session, Access(port), max_fps=30)
    url = f"http://127.0.0.1:{port}/?token={server.access.token}"

    async def both(pages, expression):
        for page in pages:
            await until(page, expression)

    async def scenario():
        task = asyncio.ensure_future(server.run(sockets))
        contexts = [await browser.new_context() for _ in range(2)]
        pages = [await context.new_page() for context in contexts]
        a, b = pages
        await a.goto(url)
        await until(a, "window.live && live.frames > 10")
        await b.goto(url)  # joins a running simulation: its Cs(T) curve so far too
        await until(b, "window.live && live.status && live.history.length > 10")
        assert await b.evaluate("live.history[0][0]") == 0.0
        await both(pages, "window.live && live.status && live.status.viewers === 2")
        counts = [await page.evaluate("live.frames") for page in pages]
        await until(a, f"live.frames > {counts[0] + 5}")
        await until(b, f"live.frames > {counts[1] + 5}")
        await a.fill("#mu", "3")
        await both(pages, "live.status.mu === 3")
        await b.fill("#mu", "4.5")  # the later command wins, for both
        await both(pages, "live.status.mu === 4.5")
        assert session.scene.mu == 4.5
        await a.click("#pause")
        await both(pages, "live.status.paused")
        held = session.engine.steps_done
        await both(pages, f"live.status.steps === {held}")
        for page in pages:  # both show the one paused state
            np.testing.assert_array_equal(await pixels(page), session.image())
        await b.click("#pause")  # b's page says "resume": b resumes it for both
        await both(pages, f"!live.status.paused && live.status.steps > {held}")
        await contexts[0].close()
        await until(b, "live.status.viewers === 1")
        moving = await steps(b)
        await until(b, f"live.status.steps > {moving + 10}")  # b runs on
        await contexts[1].close()
        end = time.monotonic() + 10
        while server.clients:
            assert time.monotonic() < end, "the closed pages still count"
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.1)
        held = session.engine.steps_done
        await asyncio.sleep(0.5)
        assert session.engine.steps_done == held  # nobody watching: it waits
        server.stop()
        await task

    try:
        live.run(scenario())
    finally:
        for sock in sockets:
            sock.close()
