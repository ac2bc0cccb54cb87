"""The figures of the paper: the runs, samples and panels the figure scripts share.

The scripts under ``scripts/`` parse their arguments, choose sizes and draw labels;
what more than one of them needs lives here: steady runs cached on disk
(:func:`steady_run`), the transient curves of Figs. 2 and 11
(:func:`transient_curves`), the cluster samples and energy panels of Figs. 6 and 7
(:func:`cluster_samples`, :func:`energy_panel`), the steady cluster sizes of Figs. 8
and 9 (:func:`steady_sizes`), and the files every figure writes (:func:`save`).

Importing this module starts nothing: no Taichi initialisation, no fields, and no
matplotlib backend.  Figures are :class:`matplotlib.figure.Figure` objects made by
:func:`figure` (no pyplot state, no display needed); the plotting functions draw on
an Axes they are given.  Times are in the model's nondimensional units
(docs/MODEL.md), energies in its energy unit.
"""

from __future__ import annotations

import csv
import hashlib
import json
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..model.clock import steps_in
from ..model.scene import Scene
from ..observe import cluster_centres, cluster_energies, cluster_sizes, label_lattice
from ..run import metrics
from ..run.record import UntilSteady
from ..run.result import Run
from ..run.simulate import simulate
from ..solvers.registry import make_engine

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "CLUSTER_ENERGY_FULL",
    "CLUSTER_ENERGY_QUICK",
    "CLUSTER_SIZES_FULL",
    "CLUSTER_SIZES_QUICK",
    "cluster_samples",
    "energy_panel",
    "figure",
    "save",
    "steady_run",
    "steady_sizes",
    "transient_curves",
]

#: Figs. 6 and 7 (and Fig. 5's cached run): lattice size (blocks), realizations and
#: the :class:`~taichi_slider.UntilSteady` criterion (keyword arguments), full mode.
CLUSTER_ENERGY_FULL: dict[str, Any] = dict(
    size=4096, realizations=25, until=dict(window=2000, tolerance=0.01, t_cap=1.5e5)
)
#: Figs. 6 and 7 in ``--quick`` mode (seconds to minutes on 2 cores).
CLUSTER_ENERGY_QUICK: dict[str, Any] = dict(
    size=512, realizations=4, until=dict(window=300, tolerance=0.03, t_cap=3000)
)
#: Figs. 8 and 9: lattice size, realizations, the values of mu and the steady
#: criterion, full mode (Fig. 9 adds mu = 8, 16).
CLUSTER_SIZES_FULL: dict[str, Any] = dict(
    size=4096,
    realizations=25,
    mus=[0.5, 1, 2, 4],
    until=dict(window=2000, tolerance=0.01, t_cap=1e5),
)
#: Figs. 8 and 9 in ``--quick`` mode.
CLUSTER_SIZES_QUICK: dict[str, Any] = dict(
    size=512,
    realizations=4,
    mus=[1, 2, 4],
    until=dict(window=300, tolerance=0.03, t_cap=3000),
)


# ---------------------------------------------------------------------- figures
def figure(*args: Any, figsize: tuple[float, float], **kwargs: Any) -> tuple[Figure, Any]:
    """A new figure and its axes, without pyplot or a backend choice.

    Parameters
    ----------
    *args, **kwargs
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``nrows, ncols``,
        ``sharex``, ...).
    figsize : (float, float)
        Width and height in inches.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : Axes or ndarray of Axes
        As :meth:`~matplotlib.figure.Figure.subplots` returns them: one Axes, or an
        array of shape ``(nrows, ncols)`` squeezed of length-one dimensions.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def save(
    fig: Figure,
    out_dir: str | Path,
    name: str,
    data: dict[str, Any],
    rows: list[dict[str, Any]] | None = None,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write a figure with its data and provenance.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Saved as ``name.png`` (110 dpi, tight bounding box).
    out_dir : str or Path
        Folder of the outputs, created if missing; existing files of the same names
        are replaced.
    name : str
        Stem of the file names.
    data : dict of str to array_like
        Arrays of any shape, written to ``name.npz`` (compressed) under their keys.
    rows : list of dict, optional
        The figure's table, written to ``name.csv``; the columns are every key of
        every row, in order of first appearance.  No CSV without rows.
    meta : dict, optional
        How the figure was made (sizes, criteria, scenes), written to ``name.json``
        with the command line (``command``) and the local time (``created``).

    Returns
    -------
    Path
        The PNG's path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{name}.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    arrays: dict[str, Any] = {k: np.asarray(v) for k, v in data.items()}
    np.savez_compressed(out / f"{name}.npz", **arrays)
    if rows:
        with open(out / f"{name}.csv", "w", newline="") as fh:
            # Every key of every row (rows of different sweeps may differ), in order.
            fields = list(dict.fromkeys(k for r in rows for k in r))
            writer = csv.DictWriter(fh, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)
    meta = dict(
        meta or {},
        command=" ".join([Path(sys.argv[0]).name] + sys.argv[1:]),
        created=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    )
    (out / f"{name}.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    print(f"wrote {png}")
    return png


# ---------------------------------------------------------------------- runs
def steady_run(
    scene: Scene,
    until: UntilSteady,
    cache_dir: str | Path = "runs/cache",
    progress: bool = True,
) -> Run:
    """The scene run until steady, from a cache of runs shared between figures.

    Parameters
    ----------
    scene : Scene
    until : UntilSteady
        The stop criterion.
    cache_dir : str or Path
        Folder of cached runs.  A run is stored under
        ``{dim}d-{size}-mu{mu}-{key}``, where ``key`` hashes the scene and the
        criterion: an identical request is loaded, any other is simulated and saved.
    progress : bool
        Show a progress bar while simulating.

    Returns
    -------
    Run
        Its ``state`` is the final (steady, or capped at ``until.t_cap``) state;
        ``info["steady"]`` says which.
    """
    key = hashlib.sha1(
        json.dumps([scene.to_dict(), until.__dict__], sort_keys=True, default=str).encode()
    ).hexdigest()[:12]
    path = Path(cache_dir) / f"{scene.dim}d-{scene.size}-mu{scene.mu:g}-{key}"
    if (path / "summary.json").exists():
        return Run.load(path)
    run = simulate(scene, until_steady=until, progress=progress)
    run.save(path, overwrite=True)
    return run


def transient_curves(
    ax: Axes, scenes: Iterable[Scene], until: UntilSteady, progress: bool = True
) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
    """Run each scene until steady (or the cap) and plot its mean ``Cs(T)`` on ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        One line per scene, labelled ``mu = ...``.
    scenes : iterable of Scene
        Scenes of different ``mu`` (the keys below are made from ``mu``).
    until : UntilSteady
    progress : bool

    Returns
    -------
    data : dict of str to ndarray
        ``t_mu{mu}``: recorded times, shape ``(nT,)``; ``cs_mu{mu}``: the stuck
        fraction per realization, shape ``(R, nT)``.
    rows : list of dict
        Per scene: ``mu``, ``t_final``, ``steady``, ``t_steady``, ``cs_f``,
        ``cs_f_std`` (steady stuck fraction,
        :func:`taichi_slider.run.metrics.cs_f`, mean and std over realizations) and
        ``wall_seconds``; each row is also printed.
    """
    data: dict[str, np.ndarray] = {}
    rows: list[dict[str, Any]] = []
    for scene in scenes:
        run = simulate(scene, until_steady=until, progress=progress)
        mu = scene.mu
        ax.plot(run.t, run.stuck_fraction.mean(axis=0), label=f"μ = {mu:g}")
        data[f"t_mu{mu:g}"], data[f"cs_mu{mu:g}"] = run.t, run.stuck_fraction
        steady = run.info["steady"]
        cs_f = metrics.cs_f(run)
        rows.append(
            dict(
                mu=mu,
                t_final=run.t[-1],
                steady=steady["reached"],
                t_steady=steady["t_steady"],
                cs_f=float(cs_f.mean()),
                cs_f_std=float(cs_f.std()),
                wall_seconds=round(run.wall_seconds, 1),
            )
        )
        print(rows[-1], flush=True)
    return data, rows


# ---------------------------------------------------------------------- clusters
def _chain(config: dict[str, Any], mu: float, seed: int) -> Scene:
    """The figures' 1D periodic chain: ``config``'s size and realizations, dt = 0.05."""
    return Scene(
        dim=1,
        size=config["size"],
        bc="periodic",
        mu=mu,
        dt=0.05,
        t_end=1000,
        realizations=config["realizations"],
        seed=seed,
        record_interval=5,
    )


def cluster_samples(
    config: dict[str, Any],
    mus: Sequence[float],
    window: float = 12.0,
    *,
    cache_dir: str | Path = "runs/cache",
    progress: bool = True,
) -> dict[float, dict[str, Any]]:
    """Energies of the steady clusters (Figs. 6 and 7), per ``mu``.

    From the steady state of a 1D periodic chain (seed 6, dt = 0.05; cached by
    :func:`steady_run`), every cluster's energy ``E_cl``
    (:func:`taichi_slider.observe.cluster_energies`) is taken, and the central block
    of every odd cluster is followed for ``window`` time units: ``E_kem`` is its
    largest kinetic energy ``V^2 / 2`` over that time.

    Parameters
    ----------
    config : dict
        ``size`` (blocks), ``realizations`` and ``until`` (keyword arguments of
        :class:`~taichi_slider.UntilSteady`), e.g. :data:`CLUSTER_ENERGY_FULL`.
    mus : sequence of float
        Friction parameters, one steady run each.
    window : float
        Time followed after the steady state (several oscillation periods for
        ``E_kem``; one step suffices for ``E_cl`` alone).
    cache_dir : str or Path
        Folder of cached steady runs.
    progress : bool

    Returns
    -------
    dict of float to dict
        Per ``mu``: ``n_kem``, ``e_kem`` (size and ``E_kem`` of each odd cluster's
        central block, shape ``(K,)``), ``n_cl``, ``e_cl`` (size and ``E_cl`` of
        every cluster, shape ``(C,)``) over all realizations, and ``steady``
        (whether the run reached the steady state).
    """
    until = UntilSteady(**config["until"])
    out: dict[float, dict[str, Any]] = {}
    for mu in mus:
        scene = _chain(config, mu, seed=6)
        run = steady_run(scene, until, cache_dir, progress=progress)
        state = run.state
        ecl = cluster_energies(state.x, state.v, state.slipping, "periodic", 1)
        n_cl, e_cl, centres = [], [], []
        for r in range(scene.realizations):
            labels, _ = label_lattice(state.slipping[r], "periodic")
            sizes = np.bincount(labels)[1:]
            for lab, energy in ecl[r].items():
                n_cl.append(sizes[lab - 1])
                e_cl.append(energy)
            for lab, (k,) in cluster_centres(labels).items():
                centres.append((r, k, sizes[lab - 1]))
        engine = make_engine(scene, state=state)
        rs = np.array([c[0] for c in centres], int)
        ks = np.array([c[1] for c in centres], int)
        peak = np.zeros(len(centres))
        for _ in range(steps_in(window, scene.dt, at_least=0)):
            engine.advance(1)
            v = engine.get_state().v[rs, ks]
            peak = np.maximum(peak, 0.5 * v * v)
        out[mu] = dict(
            n_kem=np.array([c[2] for c in centres]),
            e_kem=peak,
            n_cl=np.array(n_cl),
            e_cl=np.array(e_cl),
            steady=run.info["steady"]["reached"],
        )
    return out


def energy_panel(
    ax: Axes,
    samples: dict[float, dict[str, Any]],
    key: str,
    theory: Callable[[np.ndarray], np.ndarray],
    power: float,
    n_min: int,
    equation: str,
) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
    """Plot ``E / (n+1)^power`` against cluster size ``n`` per ``mu``, with the theory.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    samples : dict
        :func:`cluster_samples`'s result.
    key : {"kem", "cl"}
        Which energy: the central block's ``E_kem`` or the cluster's ``E_cl``.
    theory : callable
        The theory's energy of a cluster of size ``n`` (array in, array out), e.g.
        :func:`taichi_slider.observe.e_kem_theory`.
    power : float
        Exponent of ``n + 1`` the energies are divided by.
    n_min : int
        Smallest cluster size plotted and compared.
    equation : str
        ``"eq17"``-style name of the theory: labels the curve and the ratio column.

    Returns
    -------
    data : dict of str to ndarray
        ``n_mu{mu}`` and ``e_{key}_mu{mu}``: sizes and energies, shape ``(K,)``,
        all clusters (also those below ``n_min``).
    rows : list of dict
        Per ``mu``: ``clusters`` compared, ``steady``, and
        ``median_ratio_to_{equation}`` (median of energy over theory; None without
        clusters); each row is also printed.
    """
    data: dict[str, np.ndarray] = {}
    rows: list[dict[str, Any]] = []
    for mu, s in samples.items():
        n, e = s[f"n_{key}"], s[f"e_{key}"]
        keep = n >= n_min
        ax.plot(
            n[keep],
            e[keep] / (n[keep] + 1) ** power,
            ".",
            ms=4,
            label=f"μ = {mu:g}" + ("" if s["steady"] else " (not steady)"),
        )
        data[f"n_mu{mu:g}"], data[f"e_{key}_mu{mu:g}"] = n, e
        ratio = e[keep] / theory(n[keep])
        rows.append(
            {
                "mu": mu,
                "clusters": int(keep.sum()),
                "steady": s["steady"],
                f"median_ratio_to_{equation}": float(np.median(ratio))
                if keep.any()
                else None,
            }
        )
        print(rows[-1], flush=True)
    grid = np.arange(n_min, max(int(s[f"n_{key}"].max()) for s in samples.values()) + 1)
    ax.plot(
        grid, theory(grid) / (grid + 1) ** power, "k-", lw=1, label=f"eq. {equation[2:]}"
    )
    return data, rows


def steady_sizes(
    config: dict[str, Any],
    mus: Sequence[float] | None = None,
    *,
    cache_dir: str | Path = "runs/cache",
    progress: bool = True,
) -> list[tuple[float, list[np.ndarray], Run]]:
    """Cluster sizes of the steady states (Figs. 8 and 9), per ``mu``.

    Parameters
    ----------
    config : dict
        ``size`` (blocks), ``realizations``, ``mus`` and ``until`` (keyword arguments
        of :class:`~taichi_slider.UntilSteady`), e.g. :data:`CLUSTER_SIZES_FULL`.
    mus : sequence of float, optional
        Instead of ``config["mus"]``.
    cache_dir : str or Path
        Folder of cached steady runs (:func:`steady_run`; 1D periodic chain, seed 5,
        dt = 0.05).
    progress : bool

    Returns
    -------
    list of (mu, sizes, run)
        ``sizes``: per realization, the cluster sizes (blocks) of the final state,
        as :func:`taichi_slider.observe.cluster_sizes` returns them; ``run``: the
        steady run.
    """
    until = UntilSteady(**config["until"])
    out = []
    for mu in mus or config["mus"]:
        scene = _chain(config, mu, seed=5)
        run = steady_run(scene, until, cache_dir, progress=progress)
        out.append((mu, cluster_sizes(run.state.slipping, "periodic"), run))
    return out
