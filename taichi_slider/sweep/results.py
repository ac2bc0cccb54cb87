"""A sweep's record and results: ``sweep.json`` (the definition, the fits, every
invocation; checked, set aside and rebuilt when damaged), ``results.csv``,
``results.nc`` and the plots.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from ..io.outputs import (
    OutputError,
    foreign_entries,
    is_run_dir,
    marked,
    set_aside,
    write_marker,
    write_text_atomically,
    writing,
)
from .definition import (
    COLUMNS_BY_VERSION,
    METRICS_VERSION,
    RESULTS_CSV,
    RESULTS_NC,
    SWEEP_JSON,
    Sweep,
    _key,
)

_LOG = logging.getLogger("taichi_slider.sweep")


def written(out: str | os.PathLike) -> str:
    """What the last run of the sweep in ``out`` wrote, for the line that says so:
    ``results.csv (3 points), results.nc, cs_f.png, cluster_size.png`` (the table
    and plots it did not write left out)."""
    out = Path(out)
    try:
        meta = json.loads((out / SWEEP_JSON).read_text())
    except (OSError, ValueError):
        meta = {}
    count = len(meta.get("points", []))
    names = [f"{RESULTS_CSV} ({count} points)"]
    if meta.get("dataset"):
        names.append(str(meta["dataset"]))
    names += [str(n) for n in meta.get("plots", [])]
    return ", ".join(names)


def _definition(sweep: Sweep, metrics_version: int) -> dict:
    return {
        "metrics_version": metrics_version,
        "source": sweep.source,
        "base": sweep.base,
        "axes": sweep.axes,
        "points": [p.values for p in sweep.points],
        "point_scenes": {p.key: p.scene.to_dict() for p in sweep.points},
        "until_steady": dataclasses.asdict(sweep.until) if sweep.until else None,
        "checkpoint_interval": sweep.checkpoint_interval,
    }


def _conflict(sweep: Sweep, out: Path) -> str | None:
    """How the sweep recorded in ``out`` differs from ``sweep`` where it matters (a
    point's scene, the steady-state rules), or None: then ``out`` is resumed."""
    if not (out / SWEEP_JSON).exists():
        return None  # interrupted before sweep.json: points checked one by one
    problem = _record_problem(out)
    if problem:
        return f"a damaged {SWEEP_JSON}: {problem}"
    try:
        old = json.loads((out / SWEEP_JSON).read_text())
    except (OSError, ValueError):
        return f"unreadable {SWEEP_JSON}"
    until = dataclasses.asdict(sweep.until) if sweep.until else None
    if json.loads(json.dumps(until)) != old.get("until_steady"):
        return "other [sweep.steady] rules"
    scenes = old.get("point_scenes", {})
    for point in sweep.points:
        if point.key in scenes and not point.scene.same_as(scenes[point.key]):
            return f"point {point.key} has another scene"
    return None


def _write_definition(sweep: Sweep, target: Path) -> int:
    """``sweep.json`` from the start: what the folder holds (results come at the
    end); returns the folder's metrics version (the one it records, 1 if it records
    none, :data:`METRICS_VERSION` for a new folder)."""
    path = target / SWEEP_JSON
    meta: dict = {}
    if path.exists():
        try:
            meta = json.loads(path.read_text())
        except ValueError:
            meta = {}
    version = meta.get("metrics_version", 1) if meta else METRICS_VERSION
    if version not in COLUMNS_BY_VERSION:
        raise OutputError(
            f"{path}: metrics_version = {version!r} is not one this version knows "
            f"({', '.join(map(str, COLUMNS_BY_VERSION))})"
        )
    meta.update(_definition(sweep, version))
    meta.setdefault("invocations", [])
    write_text_atomically(path, json.dumps(meta, indent=2, default=str) + "\n")
    return version


# ---------------------------------------------------------------------- outputs
def write_results(
    sweep: Sweep,
    out: Path,
    rows: list[dict],
    seconds: float,
    how: dict,
    metrics_version: int = METRICS_VERSION,
) -> None:
    """``results.csv``, ``results.nc``, the plots and ``sweep.json``; the columns
    are those of ``metrics_version`` (:data:`COLUMNS_BY_VERSION`)."""
    names = sweep.names
    columns = names + ["key"] + list(COLUMNS_BY_VERSION[metrics_version])
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomically(out / RESULTS_CSV, buffer.getvalue())
    dataset_written = _write_dataset(sweep, out, rows)
    plotted: list[str] = []
    fits = _plots(sweep, out, rows, plotted)
    # Every invocation (first run, resumptions, reruns that skip) is kept.
    invocations = []
    if (out / SWEEP_JSON).exists():
        try:
            invocations = json.loads((out / SWEEP_JSON).read_text()).get("invocations", [])
        except ValueError:
            invocations = []
    invocations.append(
        {"seconds": seconds, **how, "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    )
    meta = {
        **_definition(sweep, metrics_version),
        "fits": fits,
        "plots": plotted,
        "dataset": RESULTS_NC if dataset_written else None,
        "invocations": invocations,
    }
    write_text_atomically(out / SWEEP_JSON, json.dumps(meta, indent=2, default=str) + "\n")


def _write_dataset(sweep: Sweep, out: Path, rows: list[dict]) -> bool:
    """The table as an xarray dataset (netCDF), over the grid's axes or points, each
    column with its dtype, units and description
    (:func:`taichi_slider.run.labelled.sweep_dataset`)."""
    from .._version import __version__
    from ..run.labelled import sweep_dataset

    try:
        dataset = sweep_dataset(
            rows,
            sweep.names,
            sweep.axes,
            attrs={
                "title": f"taichi-slider sweep {sweep.source}",
                "source": sweep.source,
                "base_scene": json.dumps(sweep.base),
                "version": __version__,
            },
        )
    except ImportError:
        print("(install xarray, or taichi-slider[sweep], for results.nc)", file=sys.stderr)
        return False
    with writing(out / RESULTS_NC, suffix=".nc") as tmp:
        dataset.to_netcdf(tmp, engine="scipy")
    return True


def power_law(x, y) -> dict | None:
    """Least-squares fit ``y = a x^b`` in log-log; None with fewer than 2 positive
    points."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return None
    b, log_a = np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)
    return {
        "prefactor": float(math.exp(log_a)),
        "exponent": float(b),
        "points": int(ok.sum()),
    }


def _plots(sweep: Sweep, out: Path, rows: list[dict], plotted: list[str]) -> dict:
    """``Cs_f`` and mean cluster size against the first numeric swept field
    (``mu`` when swept), one line per combination of the others; returns the power
    laws fitted to the cluster sizes; the names of the plots written are appended
    to ``plotted``.  Matplotlib's object API: no backend is set."""
    numeric = [
        n
        for n in sweep.names
        if all(
            isinstance(r.get(n), (int, float)) and not isinstance(r.get(n), bool)
            for r in rows
        )
    ]
    if not numeric:
        return {}
    x_name = "mu" if "mu" in numeric else numeric[0]
    others = [n for n in sweep.names if n != x_name]
    groups: dict = {}
    for row in rows:
        groups.setdefault(tuple(row.get(n) for n in others), []).append(row)
    lines = [_group_line(group, x_name, others, values) for values, group in groups.items()]
    fits = {line["label"] or "all": line["fit"] for line in lines}
    try:
        from matplotlib.figure import Figure
    except ImportError:
        print("(install matplotlib for the sweep's plots)", file=sys.stderr)
        return fits
    for name, plot in (("cs_f.png", _plot_cs_f), ("cluster_size.png", _plot_sizes)):
        with writing(out / name, suffix=".png") as tmp:
            plot(Figure(figsize=(5.5, 4)), lines, x_name).savefig(
                tmp, dpi=120, format="png"
            )
        plotted.append(name)
    return fits


def _group_line(group: list[dict], x_name: str, others: list[str], values) -> dict:
    """One line of the plots: x, Cs_f (mean, std), cluster size, label and fit."""
    group = sorted(group, key=lambda r: r[x_name])
    x = np.array([r[x_name] for r in group], dtype=float)
    size = np.array([r["mean_cluster_size"] for r in group])
    return {
        "x": x,
        "cs": np.array([r["cs_f_mean"] for r in group]),
        "cs_std": np.array([r["cs_f_std"] for r in group]),
        "size": size,
        "label": ", ".join(f"{n} = {v}" for n, v in zip(others, values)) or None,
        "fit": power_law(x, size),
    }


def _plot_cs_f(fig, lines: list[dict], x_name: str):
    from matplotlib.ticker import NullFormatter

    ax = fig.subplots()
    for line in lines:
        ax.errorbar(
            line["x"], line["cs"], line["cs_std"], fmt="o-", capsize=3, label=line["label"]
        )
    ax.set(
        xlabel="μ" if x_name == "mu" else x_name,
        ylabel="steady stuck fraction $C_{s,f}$ (mean, std)",
        xscale="log" if x_name == "mu" else "linear",
    )
    ax.xaxis.set_minor_formatter(NullFormatter())
    if len(lines) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _plot_sizes(fig, lines: list[dict], x_name: str):
    from matplotlib.ticker import NullFormatter

    ax = fig.subplots()
    for line in lines:
        x, fit = line["x"], line["fit"]
        (points,) = ax.plot(x, line["size"], "o", label=line["label"])
        if fit:
            grid = np.geomspace(x[x > 0].min(), x.max(), 50)
            ax.plot(
                grid,
                fit["prefactor"] * grid ** fit["exponent"],
                "-",
                color=points.get_color(),
                label=f"{fit['prefactor']:.3g} {'μ' if x_name == 'mu' else x_name}"
                f"^{fit['exponent']:.3f}",
            )
    ax.set(
        xlabel="μ" if x_name == "mu" else x_name,
        ylabel="mean cluster size (blocks)",
        xscale="log",
        yscale="log",
    )
    ax.xaxis.set_minor_formatter(NullFormatter())
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _record_problem(out: Path) -> str | None:
    """Why ``out/sweep.json`` cannot be this folder's record, or None (it is usable,
    or there is none): it must be a JSON object whose points are a list of tables,
    with a scene for each (``point_scenes``, where recorded) under its key, and each
    other entry of the type the sweep writes."""
    path = out / SWEEP_JSON
    if not (path.exists() or path.is_symlink()):
        return None
    if path.is_symlink() or not path.is_file():
        return "not a file"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        return "not UTF-8 text"
    except ValueError as error:
        return f"not JSON: {' '.join(str(error).split())}"
    if not isinstance(meta, dict):
        return f"a JSON {type(meta).__name__}, not an object"
    points = meta.get("points")
    if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
        return "its points are not a list of tables"
    types: dict[str, type | tuple[type, ...]] = {
        "point_scenes": dict,
        "until_steady": (dict, type(None)),
        "invocations": list,
        "plots": list,
        "fits": dict,
        "dataset": (str, type(None)),
        "metrics_version": int,
    }
    for name, kind in types.items():
        if name in meta and (
            not isinstance(meta[name], kind) or isinstance(meta[name], bool)
        ):
            return f"its {name} is a {type(meta[name]).__name__}"
    scenes = meta.get("point_scenes")
    if scenes is not None:
        keys = [_key(i, values) for i, values in enumerate(points)]
        if sorted(keys) != sorted(scenes) or not all(
            isinstance(v, dict) for v in scenes.values()
        ):
            return f"its {len(points)} points do not match its {len(scenes)} point scenes"
    if not points and _finished_runs(out):
        return "it lists no points, and points/ holds finished runs"
    return None


def _finished_runs(out: Path) -> list[Path]:
    """The run folders of ours in ``out/points``."""
    folder = out / "points"
    if folder.is_symlink() or not folder.is_dir():
        return []
    return [p for p in sorted(folder.iterdir()) if is_run_dir(p)]


def _damaged_record(out: Path) -> str | None:
    """Why ``out``'s ``sweep.json`` is damaged, where ``out`` is otherwise a sweep
    folder of ours (our mark, or nothing we did not write and finished runs of ours
    in ``points/``); None otherwise (then :func:`check_output` judges the folder)."""
    if out.is_symlink() or not out.is_dir():
        return None
    problem = _record_problem(out)
    if problem is None:
        return None
    if marked(out, "sweep") or (not foreign_entries(out, "sweep") and _finished_runs(out)):
        return problem
    return None


def _repair_record(sweep: Sweep, out: Path) -> None:
    """Set a damaged ``sweep.json`` aside (one warning line); the run rebuilds it,
    and every finished point is checked as it is found."""
    problem = _damaged_record(out)
    if problem is None:
        return
    write_marker(out, "sweep")  # first: a kill after leaves a folder still ours
    set_aside(
        out / SWEEP_JSON,
        f"damaged sweep record ({problem}); rebuilt from {sweep.source}, the "
        f"finished points kept (each checked)",
    )
