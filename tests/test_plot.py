"""taichi_slider.render.plot: the usual pictures on matplotlib Axes, with units and keys,
the
object-oriented API only and no backend set."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from taichi_slider.render import plot


@pytest.fixture(scope="module")
def recorded(ts):
    history = plot.SlippingHistory()
    run = ts.simulate(ts.Scene(size=12, t_end=5, realizations=3, mu=2.5), on_record=history)
    return run, history


@pytest.fixture(scope="module")
def square(ts):
    return ts.simulate(ts.Scene(dim=2, size=5, t_end=2, realizations=2))


def axes():
    return Figure().subplots()


def test_cs_curve_draws_the_mean_and_its_band(recorded):
    run, _ = recorded
    ax = plot.cs_curve(run, axes())
    (line,) = ax.get_lines()
    np.testing.assert_allclose(line.get_ydata(), run.stuck_fraction.mean(axis=0))
    assert len(ax.collections) == 1  # the standard-error band
    assert "√(m/k)" in ax.get_xlabel() and "Cs" in ax.get_ylabel()
    assert ax.get_legend().get_texts()[0].get_text() == "μ = 2.5"
    assert not plot.cs_curve(run, axes(), band=None).collections
    with pytest.raises(ValueError, match="band"):
        plot.cs_curve(run, axes(), band="iqr")


def test_energy_draws_one_line_per_realization(recorded):
    run, _ = recorded
    ax = plot.energy(run, axes())
    lines = ax.get_lines()
    assert len(lines) == 3
    expected = run.energy[1] / run.energy[1, 0] - 1
    np.testing.assert_allclose(lines[1].get_ydata(), expected, atol=1e-15)
    assert "E₀" in ax.get_ylabel() and "μ = 2.5" in ax.get_title()
    absolute = plot.energy(run, axes(), relative=False)
    assert "f_s²/k" in absolute.get_ylabel()


def test_spacetime_has_axes_and_a_stuck_slipping_key(recorded):
    run, history = recorded
    assert history.slipping.shape == (run.t.size, 3, 12)
    ax = plot.spacetime(history, ax=axes(), realization=1)
    (image,) = ax.get_images()
    np.testing.assert_array_equal(image.get_array(), history.slipping[:, 1].T)
    assert "time" in ax.get_xlabel() and "block" in ax.get_ylabel()
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["slipping", "stuck"]
    with pytest.raises(ValueError, match="frame"):
        plot.spacetime(np.zeros((4, 3, 3, 3), bool))


def test_frame_draws_a_2d_state_with_a_colour_bar_for_values(square):
    ax = plot.frame(square, axes())
    np.testing.assert_array_equal(ax.get_images()[0].get_array(), square.state.slipping[0])
    assert "block" in ax.get_xlabel() and ax.get_legend() is not None
    for color, unit in (("velocity", "√(k m)"), ("energy", "f_s²/k")):
        fig = Figure()
        ax = plot.frame(square.state, fig.subplots(), realization=1, color=color)
        assert len(fig.axes) == 2 and unit in fig.axes[1].get_ylabel()  # colour bar
    with pytest.raises(ValueError, match="spacetime"):
        plot.frame(square.state.__class__(np.zeros((1, 4)), np.zeros((1, 4)), None))


def test_helpers_use_no_pyplot_when_given_axes_and_never_set_a_backend(tmp_path):
    code = textwrap.dedent("""
        import sys
        import matplotlib
        from matplotlib.figure import Figure
        import taichi_slider as ts
        from taichi_slider import sweep
        from taichi_slider.render import plot, paper
        ts.init("cpu")
        history = plot.SlippingHistory()
        run = ts.simulate(ts.Scene(size=8, t_end=2, realizations=2), on_record=history)
        fig = Figure()
        a, b, c = fig.subplots(1, 3)
        plot.cs_curve(run, a); plot.energy(run, b); plot.spacetime(history, ax=c)
        fig.savefig(sys.argv[1])
        assert "matplotlib.pyplot" not in sys.modules, "pyplot imported"
        backend = dict.__getitem__(matplotlib.rcParams, "backend")  # without resolving it
        assert backend is matplotlib.rcsetup._auto_backend_sentinel, backend
        print("clean")
    """)
    done = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "p.png")],
        capture_output=True,
        text=True,
        env={k: v for k, v in __import__("os").environ.items() if k != "MPLBACKEND"},
    )
    assert done.returncode == 0 and "clean" in done.stdout, done.stderr[-2000:]
