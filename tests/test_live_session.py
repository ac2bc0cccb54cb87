"""The live view's simulation and controls (taichi_slider/live/session.py), without a
server or a browser; and its access rules (token, cookie, origin)."""

import numpy as np
import pytest

from taichi_slider import Scene
from taichi_slider.live.access import Access, is_loopback, origin_allowed


@pytest.fixture
def live(ts):
    from taichi_slider.live import session

    return session


@pytest.fixture(scope="module")
def shared(ts):
    """One 2D session for the tests that only need one (each costs a compile)."""
    from taichi_slider.live.session import LiveSession

    return LiveSession(small(), steps_per_frame=5)


def small(dim=2, **changes):
    size = 16 if dim == 2 else 24
    return Scene(dim=dim, size=size, mu=2.5, t_end=10, seed=3, **changes)


def test_2d_frames_are_the_offscreen_paint_at_block_resolution(live, tmp_path):
    from taichi_slider.render import Renderer

    s = live.LiveSession(small(), steps_per_frame=7, frames_dir=tmp_path)
    frame = s.advance()
    assert s.engine.steps_done == 7 and frame.kind == live.WHOLE
    assert frame.pixels.shape == (16, 16, 3)
    np.testing.assert_array_equal(frame.pixels, Renderer(s.engine, scale=1).snapshot())
    again = live.Frame.from_bytes(frame.to_bytes())
    np.testing.assert_array_equal(again.pixels, frame.pixels)
    status = s.status()
    assert status["steps"] == 7 and status["mu"] == 2.5 and not status["paused"]
    assert 0 <= status["stuck_fraction"] <= 1
    assert status["energy_change"] < 1e-2  # verlet's bounded energy error
    assert len(s.history) == 2 and s.history[0][0] == 0.0


def test_controls_pause_step_speed_mode_reset_and_mu(live):
    s = live.LiveSession(small(), steps_per_frame=5)
    assert s.apply({"type": "pause"}) == (None, None) and s.paused
    frame, reply = s.apply({"type": "step"})
    assert frame is not None and reply is None and s.engine.steps_done == 5
    s.apply({"type": "speed", "value": 12})
    assert s.steps_per_frame == 12
    before = s.image().copy()
    frame, _ = s.apply({"type": "mode", "value": "velocity"})
    assert s.mode == "velocity" and not np.array_equal(frame.pixels, before)
    run = s.run
    s.apply({"type": "reset"})
    assert s.scene.seed == 4 and s.engine.steps_done == 0 and s.run == run + 1
    engine = s.engine
    s.apply({"type": "mu", "value": 3.5})
    assert s.scene.mu == 3.5 and s.scene.seed == 4 and s.engine.steps_done == 0
    # The engine is kept (nothing recompiled) and holds the new initial state.
    from taichi_slider.model.initial import initial_state

    assert s.engine is engine and s.engine.scene == s.scene
    np.testing.assert_allclose(s.engine.get_state().x, initial_state(s.scene).x)
    assert s.renderer.vmax == s.renderer.default_vmax("velocity", 3.5)
    assert s.mode == "velocity" and s.paused  # the controls outlive a reset
    s.apply({"type": "resume"})
    assert not s.paused


@pytest.mark.parametrize(
    "message, says",
    [
        ([], "a JSON object"),
        ({"kind": "pause"}, '"type"'),
        ({"type": "jump"}, "unknown command 'jump'; allowed: pause"),
        ({"type": "speed", "value": 0}, "speed = 0: must be an integer in 1 .. 500"),
        ({"type": "speed", "value": 2.5}, "speed = 2.5: must be an integer"),
        ({"type": "speed", "value": True}, "speed = True"),
        ({"type": "mu", "value": "2"}, "mu = '2': must be a number in 0.1 .. 32"),
        ({"type": "mu", "value": float("nan")}, "mu = nan"),
        ({"type": "mu"}, "mu = None"),
        ({"type": "reset", "seed": -1}, "seed = -1"),
        ({"type": "mode", "value": "rainbow"}, "mode 'rainbow': allowed: state"),
    ],
)
def test_a_bad_command_is_one_line_and_changes_nothing(live, shared, message, says):
    s = shared
    before = (s.scene, s.steps_per_frame, s.mode, s.run)
    with pytest.raises(live.CommandError, match=None) as error:
        s.apply(message)
    assert says in str(error.value) and "\n" not in str(error.value)
    assert (s.scene, s.steps_per_frame, s.mode, s.run) == before


def test_save_frame_follows_the_output_rules(live, tmp_path):
    from taichi_slider.render import read_png_metadata

    s = live.LiveSession(small(), scale=3, frames_dir=tmp_path / "frames")
    frame, reply = s.apply({"type": "save"})
    path = tmp_path / "frames" / "frame-2d-mu2.5-T000000.0.png"
    assert reply == {"type": "saved", "path": str(path)} and path.is_file()
    from PIL import Image

    with Image.open(path) as image:
        assert image.size == (48, 48)
        np.testing.assert_array_equal(np.asarray(image)[::3, ::3], s.image())
    assert read_png_metadata(path)["scene"]["mu"] == 2.5
    with pytest.raises(live.CommandError, match="save frame: .*exists"):
        s.apply({"type": "save"})  # never replaces a file


def test_1d_scrolls_a_ring_of_columns(live, tmp_path):
    s = live.LiveSession(small(dim=1, bc="fixed"), columns=5, frames_dir=tmp_path)
    frames = [s.advance() for _ in range(7)]
    assert all(f.kind == live.COLUMNS and f.pixels.shape == (24, 1, 3) for f in frames)
    assert [f.x for f in frames] == [1, 2, 3, 4, 0, 1, 2]
    assert s.start == 3 and s.image().shape == (24, 5, 3)
    np.testing.assert_array_equal(s.image()[:, 2], frames[-1].pixels[:, 0])
    whole = s.frame()
    assert whole.kind == live.WHOLE and whole.start == 3
    path = s.save_frame()
    from PIL import Image

    with Image.open(path) as image:  # oldest column first
        np.testing.assert_array_equal(np.asarray(image), np.roll(s.image(), -3, axis=1))


def test_the_cs_curve_is_thinned_and_the_rate_counts_wall_seconds(live, monkeypatch):
    monkeypatch.setattr(live, "HISTORY_POINTS", 8)
    now = [0.0]
    s = live.LiveSession(small(), steps_per_frame=1, clock=lambda: now[0])
    for _ in range(40):
        now[0] += 0.01
        s.advance()
    assert 4 <= len(s.history) <= 8 and s.history[0][0] == 0.0
    times = [t for t, _ in s.history]
    assert times == sorted(times) and times[-1] > 0.5 * s.engine.time
    assert s.steps_per_second() == pytest.approx(100.0)
    assert s.status()["block_updates_per_s"] == pytest.approx(100.0 * 256)
    now[0] += 10
    assert s.steps_per_second() == 0.0  # nothing lately


def test_the_exact_solver_is_refused_in_one_line(live):
    with pytest.raises(ValueError, match="steps a time-stepping integrator") as error:
        live.LiveSession(small(integrator="exact"))
    assert "\n" not in str(error.value)


# ---------------------------------------------------------------------- access
def test_the_token_is_unguessable_and_checked_in_constant_time():
    a, b = Access(8765), Access(8765)
    assert a.token != b.token and len(a.token) >= 40
    assert a.matches(a.token) and not a.matches(b.token)
    assert not a.matches(None) and not a.matches("") and not a.matches(a.token[:-1])
    assert a.allows(a.token, None) and a.allows(None, a.token)
    assert not a.allows(None, None) and not a.allows(b.token, b.token)


def test_the_cookie_is_per_port_http_only_and_strict():
    access = Access(9001, token="abc")
    assert access.cookie == "taichi_slider_9001"
    options = access.cookie_options()
    assert options["httponly"] is True and options["samesite"] == "Strict"
    assert access.url("127.0.0.1", 9001) == "http://127.0.0.1:9001/?token=abc"
    assert access.url("0.0.0.0", 9001, with_token=False) == "http://localhost:9001/"
    assert access.url("::1", 9001).startswith("http://[::1]:9001/")


@pytest.mark.parametrize(
    "origin, host, allowed",
    [
        (None, "127.0.0.1:8765", True),  # not a browser
        ("http://127.0.0.1:8765", "127.0.0.1:8765", True),
        ("http://LOCALHOST:8765", "localhost:8765", True),
        ("http://127.0.0.1:8766", "127.0.0.1:8765", False),  # another port
        ("http://evil.example", "127.0.0.1:8765", False),
        ("https://127.0.0.1:8765", "127.0.0.1:8765", False),
        ("null", "127.0.0.1:8765", False),
        ("http://127.0.0.1:8765", None, False),
    ],
)
def test_a_websocket_opens_only_from_the_servers_own_page(origin, host, allowed):
    assert origin_allowed(origin, host) is allowed


def test_loopback_hosts():
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.1.2.3")
    assert not is_loopback("example.org")
