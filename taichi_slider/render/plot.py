"""Plotting helpers for the usual pictures of a run, drawn with matplotlib.

Each function draws on the Axes it is given, or on the Axes of a new figure
(``matplotlib.pyplot.subplots``, so that a notebook shows it inline), and returns
that Axes.  Nothing here sets a backend or touches other pyplot state.  Axes are
labelled with their units: the model's scaled ones (docs/MODEL.md, eq. 5), time in
``sqrt(m/k)`` and energy in ``f_s^2/k``.  The colours follow the paper: in 1D
slipping blocks are black and stuck ones white, in 2D slipping white and stuck black.

Needs matplotlib (the ``analysis`` extra)::

    import taichi_slider as ts
    from taichi_slider.render import plot

    history = plot.SlippingHistory()
    run = ts.simulate(ts.Scene(size=256, t_end=500, realizations=4), on_record=history)
    plot.cs_curve(run)
    plot.spacetime(history)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.initial import State
from ..model.lattice import block_energy

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from ..run.result import Run

__all__ = ["SlippingHistory", "cs_curve", "energy", "frame", "spacetime"]

TIME_LABEL = "time T  [√(m/k)]"
#: Colour maps of the stuck/slipping flags (True, slipping, is 1): 1D black, 2D white.
FLAG_CMAP = {1: "gray_r", 2: "gray"}


def _axes(ax: Axes | None) -> Axes:
    """``ax``, or the Axes of a new pyplot figure (shown inline in a notebook)."""
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(6.4, 4.0), layout="constrained")[1]


def cs_curve(
    run: Run,
    ax: Axes | None = None,
    *,
    band: str | None = "sem",
    label: str | None = None,
    **line: Any,
) -> Axes:
    """The ensemble-mean stuck fraction ``Cs(T)`` with a band around it.

    Parameters
    ----------
    run : Run
        Its ``stuck_fraction`` (R, nT) against ``t`` (nT,).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new figure).
    band : {"sem", "std", None}
        Shade ± the standard error of the mean (std / sqrt(R)), ± one standard
        deviation over realizations, or nothing.  No band for R = 1.
    label : str, optional
        The line's legend entry (default ``μ = <mu>``).
    **line
        Passed to :meth:`~matplotlib.axes.Axes.plot` (``color``, ``lw``, ...).

    Returns
    -------
    matplotlib.axes.Axes
    """
    if band not in ("sem", "std", None):
        raise ValueError(f"band = {band!r}: allowed: 'sem', 'std', None")
    ax = _axes(ax)
    cs = np.asarray(run.stuck_fraction, dtype=float)
    mean = cs.mean(axis=0)
    label = label if label is not None else f"μ = {run.scene.mu:g}"
    (drawn,) = ax.plot(run.t, mean, label=label, **line)
    r = cs.shape[0]
    if band is not None and r > 1:
        spread = cs.std(axis=0, ddof=1)
        if band == "sem":
            spread = spread / np.sqrt(r)
        ax.fill_between(
            run.t, mean - spread, mean + spread, color=drawn.get_color(), alpha=0.25, lw=0
        )
    what = {"sem": "mean ± s.e.", "std": "mean ± std", None: "mean"}[
        band if r > 1 else None
    ]
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(f"stuck fraction Cs  ({what} of {r})")
    ax.legend()
    return ax


def energy(
    run: Run,
    ax: Axes | None = None,
    *,
    relative: bool = True,
    **line: Any,
) -> Axes:
    """The total energy of each realization against time.

    Parameters
    ----------
    run : Run
        Its ``energy`` (R, nT), float64.
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new figure).
    relative : bool
        Plot ``E(T)/E(0) - 1`` (the conservation error; for scenes with a plate or
        friction the balance ``(E - E(0) - W + D) / E(0)``), else ``E(T)`` itself.
    **line
        Passed to :meth:`~matplotlib.axes.Axes.plot`.

    Returns
    -------
    matplotlib.axes.Axes
    """
    ax = _axes(ax)
    e = np.asarray(run.energy, dtype=float)
    line = {"lw": 1.0, "alpha": 0.8, **line}
    with np.errstate(divide="ignore", invalid="ignore"):
        values = run.energy_balance / e[:, :1] if relative else e
    for r, series in enumerate(values):
        ax.plot(run.t, series, label=f"realization {r}" if r < 10 else None, **line)
    ax.set_xlabel(TIME_LABEL)
    if relative:
        balance = run.work is not None or run.dissipated is not None
        ax.set_ylabel(
            "energy balance (E − E₀ − W + D) / E₀"
            if balance
            else "energy change E / E₀ − 1"
        )
    else:
        ax.set_ylabel("total energy E  [f_s²/k]")
    ax.set_title(f"μ = {run.scene.mu:g}, {run.scene.integrator} dt = {run.scene.dt:g}")
    if 1 < len(values) <= 10:
        ax.legend(fontsize="small")
    return ax


class SlippingHistory:
    """Records the stuck/slipping flags at every sample of a run, for
    :func:`spacetime`: pass it as ``simulate(..., on_record=history)``.

    Attributes
    ----------
    times : list of float
        The recorded times.
    flags : list of ndarray of bool
        The flags at each time, shape (R, N) each (True: slipping).
    """

    def __init__(self) -> None:
        self.times: list[float] = []
        self.flags: list[np.ndarray] = []

    def __call__(self, engine: Any) -> None:
        self.times.append(float(engine.time))
        self.flags.append(np.array(engine.get_slipping(), dtype=bool))

    @property
    def t(self) -> np.ndarray:
        """The recorded times, shape (nT,)."""
        return np.array(self.times)

    @property
    def slipping(self) -> np.ndarray:
        """The flags, shape (nT, R, N) (True: slipping)."""
        return np.array(self.flags, dtype=bool)


def spacetime(
    history: SlippingHistory | np.ndarray,
    t: np.ndarray | None = None,
    ax: Axes | None = None,
    *,
    realization: int = 0,
    key: bool = True,
) -> Axes:
    """A space-time diagram of a chain: time to the right, blocks top to bottom,
    slipping black and stuck white (the paper's Fig. 1).

    Parameters
    ----------
    history : SlippingHistory or array_like of bool
        The flags: a :class:`SlippingHistory`, or an array of shape (nT, N) or
        (nT, R, N) (True: slipping).
    t : array_like, shape (nT,), optional
        The times of the rows (default: the history's, or 0 .. nT - 1).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new figure).
    realization : int
        Which realization of an ensemble's flags.
    key : bool
        Add a legend saying which colour is stuck and which slipping.

    Returns
    -------
    matplotlib.axes.Axes
    """
    if isinstance(history, SlippingHistory):
        t = history.t if t is None else t
        flags = history.slipping
    else:
        flags = np.asarray(history, dtype=bool)
    if flags.ndim == 3:
        flags = flags[:, realization]
    if flags.ndim != 2 or flags.shape[0] < 1:
        raise ValueError(
            f"flags of shape {flags.shape}: a space-time diagram needs (nT, N) or "
            f"(nT, R, N) flags of a chain (2D lattices: plot.frame)"
        )
    times = np.arange(flags.shape[0], dtype=float) if t is None else np.asarray(t, float)
    ax = _axes(ax)
    n = flags.shape[1]
    end = times[-1] if times.size > 1 and times[-1] > times[0] else times[0] + 1
    ax.imshow(
        flags.T,
        cmap=FLAG_CMAP[1],
        vmin=0,
        vmax=1,
        aspect="auto",
        interpolation="nearest",
        extent=(times[0], end, n - 0.5, -0.5),
    )
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel("block index i")
    _integer_ticks(ax.yaxis)
    if key:
        _flag_key(ax, dim=1)
    return ax


def _flag_key(ax: Axes, dim: int) -> None:
    """A legend of the two flag colours, outside the picture (above it)."""
    from matplotlib.patches import Patch

    slipping, stuck = ("black", "white") if dim == 1 else ("white", "black")
    ax.legend(
        handles=[
            Patch(facecolor=slipping, edgecolor="0.4", label="slipping"),
            Patch(facecolor=stuck, edgecolor="0.4", label="stuck"),
        ],
        loc="lower right",
        bbox_to_anchor=(1.0, 1.0),
        ncols=2,
        frameon=False,
        fontsize="small",
    )


def frame(
    state: Run | State,
    ax: Axes | None = None,
    *,
    realization: int = 0,
    color: str = "state",
    bc: str | None = None,
) -> Axes:
    """One state of a square array: stuck/slipping (slipping white, stuck black, the
    paper's Figs. 10 and 12), or the velocity or energy of every block with a colour
    bar.

    Parameters
    ----------
    state : Run or State
        A run (its final state) or a :class:`~taichi_slider.State` of shape
        (R, L, L).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default: a new figure).
    realization : int
        Which realization.
    color : {"state", "velocity", "energy"}
        What the colours show.  ``energy``: each block's spring and kinetic energy
        (:func:`taichi_slider.model.lattice.block_energy`; a plate's springs not counted).
    bc : str, optional
        The boundary, for ``energy`` from a bare State (a Run knows its own;
        default periodic).

    Returns
    -------
    matplotlib.axes.Axes
    """
    if color not in ("state", "velocity", "energy"):
        raise ValueError(f"color = {color!r}: allowed: state, velocity, energy")
    if not isinstance(state, State):
        bc = bc or state.scene.bc
        state = state.state
    if state.x.ndim != 3:
        raise ValueError(
            f"state of shape {state.x.shape}: a frame needs a 2D lattice, (R, L, L) "
            f"(chains: plot.spacetime)"
        )
    ax = _axes(ax)
    r = realization
    labels = {"column": "column j (block index)", "row": "row i (block index)"}
    if color == "state":
        ax.imshow(
            state.slipping[r], cmap=FLAG_CMAP[2], vmin=0, vmax=1, interpolation="nearest"
        )
        _flag_key(ax, dim=2)
    else:
        if color == "velocity":
            values = np.asarray(state.v[r], dtype=float)
            vmax = float(np.max(np.abs(values))) or 1.0
            image = ax.imshow(values, cmap="coolwarm", vmin=-vmax, vmax=vmax)
            label = "velocity V  [f_s/√(k m)]"
        else:
            values = block_energy(
                state.x[r : r + 1], state.v[r : r + 1], bc or "periodic", 2
            )[0]
            image = ax.imshow(values, cmap="inferno", vmin=0)
            label = "block energy  [f_s²/k]"
        ax.figure.colorbar(image, ax=ax, label=label)
    ax.set_xlabel(labels["column"])
    ax.set_ylabel(labels["row"])
    _integer_ticks(ax.xaxis, ax.yaxis)
    return ax


def _integer_ticks(*axes: Any) -> None:
    """Block indices are whole numbers: no ticks between them."""
    from matplotlib.ticker import MaxNLocator

    for axis in axes:
        axis.set_major_locator(MaxNLocator(integer=True))
