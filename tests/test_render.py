"""Rendering: the paint kernel against the stick flags, files offscreen, the CLI."""

import json

import numpy as np
import pytest

from taichi_slider import Scene
from taichi_slider.cli.main import main

pytest.importorskip("imageio")
pytest.importorskip("PIL")


@pytest.fixture(scope="module")
def engine2d(ts):
    engine = ts.Engine(Scene(dim=2, size=12, mu=2.5, realizations=3, t_end=10, seed=4))
    engine.advance(150)
    return engine


@pytest.mark.parametrize("slipping_white", [True, False])
def test_2d_pixels_match_flags(engine2d, slipping_white):
    from taichi_slider.render import Renderer

    state = engine2d.get_state()
    assert 0 < state.slipping.mean() < 1
    for r in (0, 2):  # realizations in different lanes
        renderer = Renderer(engine2d, realization=r, scale=3, slipping_white=slipping_white)
        image = renderer.snapshot()
        assert image.shape == (36, 36, 3) and image.dtype == np.uint8
        # Crisp blocks: every 3x3 pixel square is one colour.
        blocks = image.reshape(12, 3, 12, 3, 3)
        assert np.all(blocks == blocks[:, :1, :, :1, :])
        white = np.all(image[::3, ::3] == 255, axis=-1)
        black = np.all(image[::3, ::3] == 0, axis=-1)
        assert np.all(white | black)
        expected = state.slipping[r] if slipping_white else ~state.slipping[r]
        np.testing.assert_array_equal(white, expected)


@pytest.mark.parametrize("slipping_white", [None, True])
def test_1d_spacetime_columns_match_flags(ts, slipping_white):
    from taichi_slider.render import Renderer

    scene = Scene(size=40, bc="fixed", mu=2.0, realizations=2, t_end=20, seed=2)
    engine = ts.Engine(scene)
    renderer = Renderer(
        engine, realization=1, scale=2, columns=5, slipping_white=slipping_white
    )
    # Paint the initial column, then compare with the flags at the last column.
    first_flags = engine.get_state().slipping[1]
    image = renderer.spacetime(200)
    last_flags = engine.get_state().slipping[1]
    assert image.shape == (80, 5, 3)
    white = np.all(image[::2] == 255, axis=-1)
    # The paper's 1D default: slipping black.
    slip_is_white = bool(slipping_white)
    np.testing.assert_array_equal(white[:, 0], first_flags == slip_is_white)
    np.testing.assert_array_equal(white[:, -1], last_flags == slip_is_white)
    assert engine.steps_done == 200


def test_colour_modes_and_bad_options(engine2d):
    from taichi_slider.render import Renderer

    state = engine2d.get_state()
    v = Renderer(engine2d, mode="velocity", scale=1).snapshot()
    still = state.v[0] == 0
    np.testing.assert_array_equal(v[still], 255)  # zero velocity is white
    e = Renderer(engine2d, mode="energy", scale=1).snapshot()
    assert e.shape == (12, 12, 3) and len(np.unique(e.reshape(-1, 3), axis=0)) > 5
    with pytest.raises(ValueError, match="colour mode"):
        Renderer(engine2d, mode="rainbow")
    with pytest.raises(ValueError, match="realization = 3"):
        Renderer(engine2d, realization=3)


def test_offscreen_files_decode(engine2d, tmp_path):
    import imageio.v3 as iio

    from taichi_slider.render import (
        Renderer,
        caption,
        read_png_metadata,
        write_animation,
        write_png,
    )

    renderer = Renderer(engine2d, scale=4)
    # Captioned with the time, as the render command does: a GIF merges identical
    # consecutive frames (Pillow), and captioned frames never are.
    frames = [caption(frame, f"T={k}") for k, frame in enumerate(renderer.frames(20, 5))]
    height = frames[0].shape[0]
    for suffix in (".gif", ".mp4"):
        path, count = write_animation(
            tmp_path / f"a{suffix}", iter(frames), fps=10, metadata={"scene": "test"}
        )
        assert count == 5
        back = iio.imread(path)
        assert back.shape == (5, height, 48, 3)
        assert json.loads((tmp_path / f"a{suffix}.json").read_text())["frames"] == 5
    png = write_png(tmp_path / "f.png", frames[0], {"made": "here"})
    assert iio.imread(png).shape == (height, 48, 3)
    assert read_png_metadata(png) == {"made": "here"}
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "a.gif",
        "a.gif.json",
        "a.mp4",
        "a.mp4.json",
        "f.png",
    ]


def test_render_cli_writes_each_kind(ts, tmp_path, capsys):
    import imageio.v3 as iio

    scene = tmp_path / "s.toml"
    scene.write_text(
        "dim = 2\nsize = 8\nmu = 2.5\nt_end = 4\n"
        '[render]\noutput = "anim.gif"\nframes = 4\nscale = 2\n'
    )
    assert (
        main(["render", str(scene), "--out-dir", str(tmp_path / "media"), "--no-progress"])
        == 0
    )
    assert iio.imread(tmp_path / "media" / "anim.gif").shape[0] == 4
    assert (
        main(
            [
                "render",
                str(scene),
                "--out",
                str(tmp_path / "p.png"),
                "--times",
                "0,2,4",
                "--no-progress",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "render",
                str(scene),
                "--out",
                str(tmp_path / "st.png"),
                "--kind",
                "steady",
                "--mu-list",
                "1,2",
                "--no-progress",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "render",
                str(scene),
                "--dim",
                "1",
                "--size",
                "16",
                "--columns",
                "10",
                "--out",
                str(tmp_path / "line.png"),
                "--no-progress",
            ]
        )
        == 0
    )
    line = iio.imread(tmp_path / "line.png")
    # 16 block rows, 10 columns, and the axes, title and key around them.
    assert line.shape[1] > 10 + 200 and line.shape[0] > 16 + 60
    out = capsys.readouterr().out
    assert out.count("wrote") == 4


@pytest.mark.parametrize(
    "args, message",
    [
        (["--out", "x.txt"], "unknown suffix '.txt'"),
        (["--out", "x"], "unknown suffix"),
        (["--dim", "1", "--out", "x.gif"], "space-time diagram: use .png"),
        (["--kind", "animation", "--out", "x.png"], "needs .gif or .mp4"),
        (["--kind", "steady", "--out", "x.png"], "needs a list of mu"),
    ],
)
def test_render_cli_bad_output_is_one_clear_line(ts, tmp_path, capsys, args, message):
    scene = tmp_path / "s.toml"
    scene.write_text("dim = 2\nsize = 8\nt_end = 2\n")
    argv = ["render", str(scene)] + [
        str(tmp_path / a) if a.startswith("x") else a for a in args
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]
