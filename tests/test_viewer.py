"""The GGUI viewer, through GGUI's offscreen mode (needs a Vulkan driver: .ci/run
installs Debian's mesa-vulkan-drivers; skipped with the reason where it is missing)."""

import functools
import subprocess
import sys

import numpy as np
import pytest

from taichi_slider import Scene

PROBE = (
    "import taichi as ti; ti.init(arch=ti.cpu, log_level=ti.ERROR); "
    "ti.ui.Window('probe', (8, 8), show_window=False); print('vulkan ok')"
)


@functools.lru_cache(maxsize=1)
def vulkan_available() -> bool:
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    return proc.returncode == 0 and "vulkan ok" in proc.stdout


@pytest.fixture
def gui(ts, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # GGUI writes imgui.ini into the working folder
    if not vulkan_available():
        pytest.skip(
            "no Vulkan driver here: GGUI cannot open (install Debian's "
            "mesa-vulkan-drivers and libvulkan1, as .ci/run does)"
        )
    from taichi_slider.render import viewer

    return viewer


def as_image(buffer):
    """GGUI's (width, height, 4) float buffer, bottom-up -> (H, W, 3) uint8, top-down."""
    return np.round(np.flipud(buffer[..., :3].transpose(1, 0, 2)) * 255).astype(np.uint8)


def test_ggui_offscreen_frame_equals_offscreen_writer(gui, tmp_path):
    from taichi_slider.render import Renderer

    scene = Scene(dim=2, size=16, mu=2.5, t_end=10, seed=3)
    view = gui.Viewer(
        scene, show_window=False, scale=4, controls=False, frames_dir=tmp_path
    )
    view.frame()  # advances one frame's steps, then draws
    written = Renderer(view.engine, scale=4).snapshot()  # the offscreen path
    np.testing.assert_array_equal(as_image(view.image()), written)
    assert view.engine.steps_done == view.steps_per_frame
    view.paused = True
    view.frame()
    assert view.engine.steps_done == view.steps_per_frame  # paused: no step
    view.step()
    assert view.engine.steps_done == 2 * view.steps_per_frame
    saved = view.save_frame()
    assert saved.exists() and saved.parent == tmp_path
    view.reset(seed=9, mu=1.5)
    assert view.engine.steps_done == 0 and view.scene.seed == 9 and view.scene.mu == 1.5


def test_ggui_1d_scrolls_a_spacetime_diagram(gui):
    scene = Scene(size=30, bc="fixed", mu=2.0, t_end=10, seed=1)
    view = gui.Viewer(scene, show_window=False, controls=True, columns=20)
    for _ in range(3):
        view.frame()
    image = as_image(view.image())
    assert image.shape == (30, 20, 3)
    assert view.column == 4  # the initial column and three frames


def test_missing_vulkan_message_points_to_offscreen(ts, monkeypatch, capsys):
    import taichi as ti

    from taichi_slider.cli.main import main

    def no_vulkan(*args, **kwargs):
        raise RuntimeError("[vulkan_device_creator.cpp] Vulkan is not available")

    monkeypatch.setattr(ti.ui, "Window", no_vulkan)
    monkeypatch.setenv("DISPLAY", ":0")  # a display, but no Vulkan
    assert main(["view", "--dim", "2", "--size", "8", "--t-end", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "needs Vulkan" in err and "taichi-slider render" in err


class FakeWindow:
    """Enough of ``ti.ui.Window`` for the viewer to be built without Vulkan."""

    def __init__(self, *args, **kwargs):
        self.running = False

    def get_canvas(self):
        return None

    def get_gui(self):
        return None


def test_save_frame_takes_the_files_lock_and_replaces_only_a_frame_of_ours(
    ts, tmp_path, monkeypatch
):
    """ "save frame" holds the frame's OutputLock: while another writer holds it the
    save is refused and nothing is written; once free the frame is written (and
    saved again over our own frame), while a PNG of the user's of that name is
    never replaced.  Runs without a GGUI window (no Vulkan needed)."""
    import taichi as ti
    from PIL import Image

    from taichi_slider.io.lock import OutputLock
    from taichi_slider.io.outputs import OutputError, OutputLocked
    from taichi_slider.render import viewer

    monkeypatch.setattr(ti.ui, "Window", FakeWindow)
    scene = Scene(dim=2, size=8, mu=2.5, t_end=10, seed=3)
    view = viewer.Viewer(scene, show_window=False, scale=2, frames_dir=tmp_path)
    path = tmp_path / f"frame-2d-mu2.5-T{view.engine.time:08.1f}.png"
    with OutputLock(path):
        with pytest.raises(OutputLocked, match="being written by another"):
            view.save_frame()
    assert not path.exists() and view.saved == []
    assert view.save_frame() == path and path.is_file()
    assert view.save_frame() == path  # our own frame, replaced
    Image.new("RGB", (4, 4)).save(path)
    mine = path.read_bytes()
    with pytest.raises(OutputError, match="not a picture written by taichi-slider"):
        view.save_frame()
    assert path.read_bytes() == mine


def test_view_without_a_display_is_one_line_pointing_to_the_browser(monkeypatch, capsys):
    import sys

    from taichi_slider.cli.main import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert main(["view", "--size", "16"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "needs a display" in lines[0] and "--web" in lines[0]


def test_a_display_or_an_offscreen_viewer_needs_no_check(monkeypatch):
    from taichi_slider.render.viewer import check_display

    monkeypatch.setenv("DISPLAY", ":0")
    check_display(show_window=True)
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    check_display(show_window=False)  # offscreen: no window, no display needed
