"""Figures that explain themselves: axes, keys and colour bars around the painted
pictures (pixel for pixel), readable log axes, Greek letters."""

import numpy as np
import pytest

from taichi_slider import Scene

pytest.importorskip("matplotlib")
pytest.importorskip("PIL")


def _stripes(h, w, seed=0):
    """A black-and-white test picture, (h, w, 3) uint8."""
    rng = np.random.default_rng(seed)
    return ((rng.random((h, w, 1)) < 0.5) * 255).repeat(3, axis=2).astype(np.uint8)


@pytest.mark.parametrize(
    "shape, n, columns, mode",
    [
        ((200, 400), 1, 3, "state"),
        ((64, 64), 6, 3, "velocity"),
        ((750, 1000), 1, 3, "energy"),
    ],
)
def test_compose_places_pictures_pixel_for_pixel_inside_a_frame(shape, n, columns, mode):
    from taichi_slider.render.figure import Axis, Key, Layout, compose

    images = [_stripes(*shape, seed=k) for k in range(n)]
    titles = [f"T = {k}, stuck fraction 0.5" for k in range(n)]
    out = compose(
        images,
        Axis("x", 0, 10),
        Axis("y", -0.5, shape[0] - 0.5),
        Key(mode, 2.0, True),
        titles,
        "a title",
        columns,
    )
    layout = Layout.of([shape] * n, columns, "a title", titles)
    assert out.shape == (layout.height, layout.width, 3) and out.dtype == np.uint8
    # Margins for the axes, their labels and the key.
    assert out.shape[0] >= shape[0] + 60 and out.shape[1] >= shape[1] + 200
    for image, (top, left, h, w) in zip(images, layout.boxes):
        np.testing.assert_array_equal(out[top : top + h, left : left + w], image)
        # The one-pixel frame lies just outside, on all four sides.
        for edge in (
            out[top - 1, left : left + w],
            out[top + h, left : left + w],
            out[top : top + h, left - 1],
            out[top : top + h, left + w],
        ):
            assert np.all(edge < 200)


def test_axes_labels_key_and_colour_bars():
    from taichi_slider.render.figure import (
        COLOUR_LABELS,
        TIME_LABEL,
        Axis,
        Key,
        block_axes,
        figure_around,
    )
    from taichi_slider.render.ticks import tick_label_overlaps

    time = Axis(TIME_LABEL, 0, 5000)
    block = Axis("block $i$", -0.5, 749.5)
    fig, _ = figure_around([(750, 1000)], time, block, Key("state", 1.0, False))
    (ax,) = fig.axes
    assert "time" in ax.get_xlabel() and "sqrt{m/k}" in ax.get_xlabel()
    assert "block" in ax.get_ylabel()
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["slipping", "stuck"]
    # 1D: slipping black, stuck white (the paper's Fig. 1), as painted.
    faces = [tuple(p.get_facecolor()[:3]) for p in legend.get_patches()]
    assert faces == [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]
    assert tick_label_overlaps(fig) == []
    ticks = [float(t) for t in ax.get_xticks() if 0 <= t <= 5000]
    assert len(ticks) >= 4 and ticks[0] == 0 and ticks[-1] == 5000

    for mode, low in (("velocity", -3.0), ("energy", 0.0)):
        x, y = block_axes(64)
        fig, _ = figure_around(
            [(256, 256)] * 6, x, y, Key(mode, 3.0, True), ["T = 0"] * 6, "t", 3
        )
        bars = [a for a in fig.axes if getattr(a, "_colorbar", None) is not None]
        assert len(bars) == 1 and not fig.legends
        norm = bars[0]._colorbar.norm
        assert (norm.vmin, norm.vmax) == (low, 3.0)
        assert COLOUR_LABELS[mode] in [t.get_text() for t in fig.texts]
        panels = [a for a in fig.axes if a not in bars]
        assert len(panels) == 6
        # Axis labels on the outer panels only; every panel titled.
        assert [bool(a.get_xlabel()) for a in panels] == [False] * 3 + [True] * 3
        assert [bool(a.get_ylabel()) for a in panels] == [True, False, False] * 2
        assert all(a.get_title(loc="left") == "T = 0" for a in panels)
        assert tick_label_overlaps(fig) == []


def test_colour_bars_use_the_painted_colours(ts):
    from matplotlib.colors import Normalize

    from taichi_slider.render import Renderer
    from taichi_slider.render.figure import colormap

    engine = ts.Engine(Scene(dim=2, size=12, mu=2.5, t_end=10, seed=4))
    engine.advance(150)
    state = engine.get_state()
    for mode, values, low in (
        ("velocity", state.v[0], -1.0),
        ("energy", engine.block_energy()[0], 0.0),
    ):
        renderer = Renderer(engine, mode=mode, scale=1)
        pixels = renderer.snapshot().astype(float)
        vmax = renderer.vmax
        rgb = colormap(mode)(Normalize(low * vmax, vmax, clip=True)(values))[..., :3]
        assert np.abs(pixels - 255 * rgb).max() <= 3, mode


def test_animation_frames_keep_the_overlay_and_change_the_caption():
    from taichi_slider.render.figure import Frames, Key, block_axes

    still = Frames((48, 48), *block_axes(12), Key("state", 1.0, True), "2D 12×12")
    (top, left, h, w) = still.layout.boxes[0]
    a, b = _stripes(48, 48, 1), _stripes(48, 48, 2)
    fa, fb = still(a, "T = 1, stuck fraction 0.5"), still(b, "T = 2, stuck fraction 0.4")
    assert fa.shape == still.template.shape and fa.shape[0] > 48 + 60
    np.testing.assert_array_equal(fa[top : top + h, left : left + w], a)
    np.testing.assert_array_equal(fb[top : top + h, left : left + w], b)
    caption = slice(top - 20, top)
    assert np.any(fa[caption] != still.template[caption])
    assert np.any(fa[caption] != fb[caption])
    outside = np.ones(fa.shape[:2], bool)
    outside[caption] = False
    outside[top : top + h, left : left + w] = False
    np.testing.assert_array_equal(fa[outside], still.template[outside])


def test_render_writes_axes_around_the_diagram(ts, tmp_path):
    import imageio.v3 as iio

    from taichi_slider.render import RenderSpec, render

    scene = Scene(size=16, bc="fixed", mu=2.0, t_end=4, seed=1)
    bare = iio.imread(
        render(scene, RenderSpec(columns=10, caption=False), tmp_path / "b.png")
    )
    full = iio.imread(render(scene, RenderSpec(columns=10), tmp_path / "f.png"))
    assert bare.shape == (16, 10, 3)
    assert full.shape[0] > 16 + 60 and full.shape[1] > 10 + 200
    # The diagram itself is in there, unchanged (same seed, same run).
    found = [
        (r, c)
        for r in range(full.shape[0] - 16)
        for c in range(full.shape[1] - 10)
        if np.array_equal(full[r : r + 16, c : c + 10], bare)
    ]
    assert found


def test_log_axis_labels_never_collide():
    from matplotlib.figure import Figure

    from taichi_slider.render.ticks import log_axis, tick_label_overlaps

    # The detector finds collisions: every integer from 2 to 32 labelled on a log
    # axis (matplotlib 3.11's default minor labels of Fig. 3's axis collided too;
    # 3.10's do not).
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ax.plot([2, 32], [0.5, 0.4])
    ax.set_xscale("log")
    ax.set_xticks(range(2, 33), [str(k) for k in range(2, 33)])
    assert tick_label_overlaps(fig)

    for (low, high), size in [
        ((2, 32), (6, 4)),  # Fig. 3
        ((0.5, 16), (5.6, 4.2)),  # Fig. 9, x
        ((4, 35), (5.6, 4.2)),  # Fig. 9, y
        ((5, 1e5), (6.4, 4.2)),  # Figs. 2, 11
        ((1e-13, 2), (5, 4)),  # accuracy Pareto plot
        ((1000, 9000), (3, 2.5)),
        ((0.001, 0.1), (2, 1.5)),
    ]:
        fig = Figure(figsize=size)
        ax = fig.subplots()
        ax.plot([low, high], [low, high], "o")
        log_axis(ax, "x")
        log_axis(ax, "y")
        assert tick_label_overlaps(fig) == [], (low, high, size)
        for axis in (ax.xaxis, ax.yaxis):
            v0, v1 = sorted(axis.get_view_interval())
            shown = [
                t
                for t in axis.get_major_ticks()
                if t.label1.get_text() and v0 <= t.get_loc() <= v1
            ]
            assert len(shown) >= 2, (low, high, size)
    with pytest.raises(ValueError, match="which"):
        log_axis(ax, "z")


def test_captions_write_mu_in_greek():
    from taichi_slider.render import describe

    scene = Scene(dim=2, size=64, mu=2.5)
    assert describe(scene) == "2D 64×64 periodic, μ = 2.5"
    assert describe(scene, 1200, 0.7431) == (
        "2D 64×64 periodic, μ = 2.5, T = 1200, stuck fraction 0.743"
    )
    assert describe(scene, 1200, 0.7431, "mu") == "μ = 2.5, T = 1200, stuck fraction 0.743"
    assert describe(scene, what="lattice") == "2D 64×64 periodic"
    assert describe(Scene(size=750, bc="fixed", mu=2), what="scene") == (
        "1D 750 blocks, fixed edges, μ = 2"
    )
    assert describe(scene, greek=False).isascii()
