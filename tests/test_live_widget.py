"""The live view in a notebook (taichi_slider.view, taichi_slider/live/widget.py),
without a browser or a kernel: the widget's messages and traits, driven on an event
loop of the main thread as a kernel's would be; then in a real kernel (slow)."""

import asyncio
import time

import numpy as np
import pytest

from taichi_slider import Scene

pytest.importorskip("anywidget", reason="the web extra (anywidget) is not installed")


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.fixture(scope="module")
def loop():
    loop = asyncio.new_event_loop()
    yield loop
    loop.close()


def run(loop, seconds):
    loop.run_until_complete(asyncio.sleep(seconds))


@pytest.fixture(scope="module")
def made(ts, loop, tmp_path_factory):
    """One 2D 16x16 widget made on the running loop, its messages recorded."""
    import taichi_slider

    clock = Clock()
    frames = tmp_path_factory.mktemp("frames")

    async def make():
        return taichi_slider.view(
            Scene(dim=2, size=16, mu=2.5, t_end=10, seed=3),
            steps_per_frame=3,
            frames_dir=frames,
            max_fps=100,
        )

    widget = loop.run_until_complete(make())
    widget.clock = clock
    sent = []
    widget._send = lambda msg, buffers=None: sent.append((msg, buffers))
    yield widget, sent, clock
    widget.close()


def customs(sent):
    return [(m["content"], b) for m, b in sent if m.get("method") == "custom"]


def errors(sent):
    return [c["message"] for c, _ in customs(sent) if c.get("type") == "error"]


def test_a_view_opening_gets_the_curve_and_the_present_frame(made, loop):
    from taichi_slider.live.session import Frame

    widget, sent, clock = made
    assert widget.running and widget.session.engine.steps_done == 0
    run(loop, 0.2)
    assert widget.session.engine.steps_done == 0  # no view open: it waits
    widget.command({"type": "pause"})
    sent.clear()
    widget.command({"type": "open", "view": "a"})
    (hello, _), (frame, buffers) = customs(sent)[:2]
    assert hello["type"] == "hello" and hello["dim"] == 2 and hello["scale"] == 8
    assert frame == {"type": "frame"} and len(buffers) == 1
    np.testing.assert_array_equal(
        Frame.from_bytes(bytes(buffers[0])).pixels, widget.session.image()
    )
    assert widget.status["viewers"] == 1 and widget.status["paused"]
    updates = [m for m, _ in sent if m.get("method") == "update"]
    assert updates and updates[-1]["state"]["status"]["viewers"] == 1


def test_frames_flow_while_a_view_is_open_and_pause_stops_them(made, loop):
    widget, sent, clock = made
    widget.command({"type": "open", "view": "a"})
    widget.command({"type": "resume"})
    before, held = widget.frames, widget.session.engine.steps_done
    run(loop, 0.5)
    assert widget.frames > before + 3 and widget.session.engine.steps_done > held
    assert widget.status["steps"] == widget.session.engine.steps_done
    widget.command({"type": "pause"})
    held = widget.session.engine.steps_done
    run(loop, 0.3)
    assert widget.session.engine.steps_done == held and widget.status["paused"]
    widget.command({"type": "step"})  # one frame's steps, paused
    assert widget.session.engine.steps_done == held + 3
    widget.command({"type": "resume"})


def test_a_mu_change_resets_the_scene_for_every_view(made, loop):
    widget, sent, clock = made
    widget.command({"type": "open", "view": "a"})
    run_before = widget.status["run"]
    widget.command({"type": "mu", "value": 3.5})
    s = widget.session
    assert s.scene.mu == 3.5 and s.scene.seed == 3 and widget.status["mu"] == 3.5
    assert widget.status["run"] == run_before + 1
    assert s.engine.steps_done < 3 * 10  # started over (and running again)


@pytest.mark.parametrize(
    "message, says",
    [
        ([], "a JSON object"),
        ("pause", "a JSON object"),
        (None, "a JSON object"),
        ({"type": "jump"}, "unknown command 'jump'"),
        ({"type": "mu", "value": "2"}, "mu = '2'"),
        ({"type": "speed", "value": 10**9}, "speed = 1000000000"),
        ({"type": "open"}, "a view names itself"),
        ({"type": "open", "view": "x" * 65}, "a view names itself"),
    ],
)
def test_garbage_is_refused_in_one_line_and_the_session_lives_on(made, loop, message, says):
    widget, sent, clock = made
    widget.command({"type": "open", "view": "a"})
    scene, run_no = widget.session.scene, widget.session.run
    sent.clear()
    widget._handle_custom_msg(message, [])  # as the comm delivers it
    (error,) = errors(sent)
    assert says in error and "\n" not in error
    assert widget.session.scene == scene and widget.session.run == run_no
    steps = widget.session.engine.steps_done
    run(loop, 0.2)
    assert widget.running and widget.session.engine.steps_done > steps


def test_the_simulation_waits_once_no_view_is_open(made, loop):
    widget, sent, clock = made
    widget.command({"type": "open", "view": "a"})
    widget.command({"type": "open", "view": "b"})
    assert widget.status["viewers"] == 2
    widget.command({"type": "close", "view": "a"})
    steps = widget.session.engine.steps_done
    run(loop, 0.2)
    assert widget.session.engine.steps_done > steps  # b still watches
    clock.now += 5
    widget.command({"type": "alive", "view": "b"})
    clock.now += 8  # b silent for 8 s: still counted
    run(loop, 0.1)
    assert widget.status["viewers"] == 1
    clock.now += 3  # silent for 11 s: a closed tab
    run(loop, 0.1)
    steps = widget.session.engine.steps_done
    run(loop, 0.3)
    assert widget.session.engine.steps_done == steps and widget.status["viewers"] == 0
    assert widget.running  # waiting, not ended
    sent.clear()
    widget.command({"type": "alive", "view": "b"})  # back after all: a whole frame
    assert [c["type"] for c, _ in customs(sent)][:2] == ["hello", "frame"]
    assert widget.status["viewers"] == 1
    widget.command({"type": "close", "view": "b"})


def test_save_frame_and_advance_from_code(made, loop):
    widget, sent, clock = made
    widget.command({"type": "pause"})
    steps = widget.session.engine.steps_done
    assert widget.advance(2) is widget
    assert widget.session.engine.steps_done == steps + 6
    sent.clear()
    widget.command({"type": "save"})
    (reply,) = [c for c, _ in customs(sent) if c.get("type") == "saved"]
    assert reply["path"].endswith(".png") and reply["path"] in map(
        str, widget.session.saved
    )
    assert "<LiveView 2D 16×16" in repr(widget)
    widget.command({"type": "resume"})


def test_close_ends_the_frame_loop(ts, loop, tmp_path):
    import taichi_slider

    async def make():
        return taichi_slider.view(Scene(dim=2, size=8, seed=1), frames_dir=tmp_path)

    widget = loop.run_until_complete(make())
    task = widget._task
    widget.close()
    run(loop, 0.05)
    assert task.done() and not widget.running and widget.comm is None


def test_the_exact_solver_is_refused_in_one_line(ts):
    import taichi_slider

    with pytest.raises(ValueError, match="steps a time-stepping integrator") as error:
        taichi_slider.view(Scene(dim=2, size=8, integrator="exact"))
    assert "\n" not in str(error.value)


@pytest.mark.slow  # a kernel of its own: its start and Taichi's compile (about 15 s)
def test_in_a_kernel_frames_flow_while_the_kernel_runs_other_cells():
    """A real kernel, the frontend played by this test: the view opens over the comm,
    frames arrive as buffers while the kernel is idle, and a cell that runs
    meanwhile is not held up."""
    import os
    import sys

    client = pytest.importorskip("jupyter_client.manager")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    km, kc = client.start_new_kernel(kernel_name="python3", env=env)
    try:
        replies = _execute(
            kc,
            "import taichi_slider as ts\n"
            "w = ts.view(ts.Scene(dim=2, size=16, seed=2), max_fps=50)\n"
            "w.comm.comm_id",
        )
        comm_id = replies[-1].strip("'")
        open_ = {"method": "custom", "content": {"type": "open", "view": "test"}}
        kc.session.send(
            kc.shell_channel.socket,
            kc.session.msg("comm_msg", {"comm_id": comm_id, "data": open_}),
        )
        frames = _frames(kc, comm_id, 2.0)
        assert frames >= 10
        started = time.monotonic()
        assert _execute(kc, "1 + 1")[-1] == "2"
        assert time.monotonic() - started < 2.0
    finally:
        km.shutdown_kernel(now=True)


def _execute(kc, code):
    msg_id = kc.execute(code)
    out = []
    while True:
        m = kc.get_iopub_msg(timeout=60)
        if m["parent_header"].get("msg_id") != msg_id:
            continue
        if m["msg_type"] == "error":
            raise AssertionError("\n".join(m["content"]["traceback"]))
        if m["msg_type"] == "execute_result":
            out.append(m["content"]["data"]["text/plain"])
        if m["msg_type"] == "status" and m["content"]["execution_state"] == "idle":
            return out


def _frames(kc, comm_id, seconds):
    frames, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            m = kc.get_iopub_msg(timeout=max(0.01, end - time.monotonic()))
        except Exception:
            break
        data = m["content"].get("data", {})
        if m["msg_type"] == "comm_msg" and m["content"].get("comm_id") == comm_id:
            if data.get("content", {}).get("type") == "frame" and m.get("buffers"):
                frames += 1
    return frames


# ---------------------------------------------------------------------- browser
#: A stand-in for the notebook's widget manager: the model anywidget gives render().
HARNESS = """async (esm) => {
  const url = URL.createObjectURL(new Blob([esm], { type: "text/javascript" }));
  const widget = (await import(url)).default;
  const handlers = {};
  const state = { status: {} };
  window.sent = [];
  const model = {
    get: (key) => state[key],
    on: (event, f) => { (handlers[event] = handlers[event] || []).push(f); },
    off: (event, f) => {
      handlers[event] = (handlers[event] || []).filter((g) => g !== f);
    },
    send: (message) => { window.sent.push(message); },
  };
  window.deliver = (message, bytes) => {
    const buffers = bytes ? [new DataView(new Uint8Array(bytes).buffer)] : [];
    (handlers["msg:custom"] || []).forEach((f) => f(message, buffers));
  };
  window.setStatus = (status) => {
    state.status = status;
    (handlers["change:status"] || []).forEach((f) => f());
  };
  const el = document.getElementById("root");
  window.cleanup = widget.render({ model, el });
  window.live = el.live;
}"""


def test_the_widgets_script_draws_frames_and_sends_the_controls(ts, loop, tmp_path):
    """The widget's own script (view.js and widget.js) in headless Chromium, with a
    stand-in for the widget manager that carries the real widget's messages both
    ways: the view opens, frames arrive and are drawn block for block, its pause
    button pauses the kernel's simulation, its mu slider resets the scene, and its
    removal says it is gone."""
    import shutil

    import taichi_slider
    from taichi_slider.live.widget import _script

    chromium = next(
        (p for p in map(shutil.which, ("chromium", "chromium-browser")) if p), None
    )
    if chromium is None:
        pytest.skip("no Chromium here (.ci/run installs Debian's chromium)")
    async_api = pytest.importorskip("playwright.async_api", reason="no playwright")

    async def scenario():
        widget = taichi_slider.view(
            Scene(dim=2, size=12, mu=2.5, seed=4), steps_per_frame=2, frames_dir=tmp_path
        )
        sent = []
        widget._send = lambda msg, buffers=None: sent.append((msg, buffers))
        driver = await async_api.async_playwright().start()
        browser = await driver.chromium.launch(
            executable_path=chromium, args=["--no-sandbox"]
        )
        try:
            page = await browser.new_page()
            await page.set_content('<div id="root"></div>')
            await page.evaluate(HARNESS, _script())
            bridge = Bridge(widget, sent, page)
            await bridge.until(
                "live.frames >= 1 && live.status && live.status.viewers === 1"
            )
            held = widget.session.engine.steps_done
            await bridge.until(f"live.status.steps > {held + 10}")
            await page.click("button[data-part=pause]")
            await bridge.until("live.status.paused")
            assert widget.session.paused
            await bridge.until(f"live.status.steps === {widget.session.engine.steps_done}")
            shown = await bridge.pixels()
            np.testing.assert_array_equal(shown, widget.session.image())
            width = await page.evaluate("getComputedStyle(live.parts.picture).width")
            assert width == f"{12 * 8}px"  # scaled in the page, 8 px per block
            await page.fill("input[data-part=mu]", "3.5")
            await bridge.until("live.status.mu === 3.5 && live.history.length <= 1")
            assert widget.session.scene.mu == 3.5
            await page.evaluate("window.sent.push({type: 'jump'})")
            await bridge.until("live.errors.length === 1")
            assert "unknown command 'jump'" in await page.evaluate("live.errors[0]")
            await page.evaluate("cleanup()")
            await bridge.pump()
            assert widget.views == {} and widget.status["viewers"] == 0
        finally:
            await browser.close()
            await driver.stop()
            widget.close()

    loop.run_until_complete(asyncio.wait_for(scenario(), 120))


class Bridge:
    """Carries the widget's messages to the page and the page's back, as the comm
    would (the status trait's updates as ``change:status``)."""

    def __init__(self, widget, sent, page):
        self.widget, self.sent, self.page = widget, sent, page

    async def pump(self):
        from_page = await self.page.evaluate("window.sent.splice(0)")
        for message in from_page:
            self.widget._handle_custom_msg(message, [])
        out, self.sent[:] = list(self.sent), []
        for message, buffers in out:
            if message.get("method") == "custom":
                data = list(bytes(buffers[0])) if buffers else None
                await self.page.evaluate(
                    "([m, b]) => deliver(m, b)", [message["content"], data]
                )
            elif message.get("method") == "update" and "status" in message["state"]:
                await self.page.evaluate("(s) => setStatus(s)", message["state"]["status"])

    async def until(self, expression, timeout=30.0):
        end = time.monotonic() + timeout
        while not await self.page.evaluate(f"() => Boolean({expression})"):
            assert time.monotonic() < end, f"timed out waiting for {expression}"
            await self.pump()
            await asyncio.sleep(0.03)

    async def pixels(self):
        width, height, data = await self.page.evaluate(
            """() => { const c = live.parts.picture;
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            return [c.width, c.height, Array.from(d)]; }"""
        )
        return np.array(data, np.uint8).reshape(height, width, 4)[..., :3]
