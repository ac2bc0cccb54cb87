"""Shared plumbing of the figure scripts: arguments, output files, plotting set-up.

Only input/output lives here; the physics and observables come from taichi_slider.
"""

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np


def parser(doc: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=doc.strip().splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=doc,
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="small sizes (seconds to minutes on 2 cores), for smoke tests",
    )
    p.add_argument("--out-dir", default="media", help="where the PNG and data go")
    p.add_argument("--arch", default="cpu", help="Taichi backend (default cpu)")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument(
        "--cache",
        default="runs/cache",
        help="folder of cached steady runs, shared between figures",
    )
    return p


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def steady_run(scene, until, cache_dir="runs/cache", progress=True):
    """The scene run until steady, from ``cache_dir`` when an identical run (same
    scene and criterion) was saved there before; else simulated and saved."""
    import hashlib

    import taichi_slider as ts

    key = hashlib.sha1(
        json.dumps([scene.to_dict(), until.__dict__], sort_keys=True, default=str).encode()
    ).hexdigest()[:12]
    path = Path(cache_dir) / f"{scene.dim}d-{scene.size}-mu{scene.mu:g}-{key}"
    if (path / "summary.json").exists():
        return ts.Run.load(path)
    run = ts.simulate(scene, until_steady=until, progress=progress)
    run.save(path, overwrite=True)
    return run


def transient_curves(ax, scenes, until, progress=True):
    """Run each scene until steady (or the cap) and plot its mean Cs(T) on ``ax``.
    Returns the arrays and one summary row per scene."""
    import taichi_slider as ts

    data, rows = {}, []
    for scene in scenes:
        run = ts.simulate(scene, until_steady=until, progress=progress)
        mu = scene.mu
        ax.plot(run.t, run.stuck_fraction.mean(axis=0), label=f"mu = {mu:g}")
        data[f"t_mu{mu:g}"], data[f"cs_mu{mu:g}"] = run.t, run.stuck_fraction
        steady = run.info["steady"]
        rows.append(
            dict(
                mu=mu,
                t_final=run.t[-1],
                steady=steady["reached"],
                t_steady=steady["t_steady"],
                cs_f=steady["stuck_fraction_mean"],
                cs_f_std=steady["stuck_fraction_std"],
                wall_seconds=round(run.wall_seconds, 1),
            )
        )
        print(rows[-1], flush=True)
    return data, rows


def save(
    fig,
    out_dir: str,
    name: str,
    data: dict,
    rows: list[dict] | None = None,
    meta: dict | None = None,
) -> Path:
    """Write ``name.png``, ``name.npz`` (arrays), ``name.csv`` (rows) and
    ``name.json`` (how it was made) into ``out_dir``; returns the PNG's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png = out / f"{name}.png"
    fig.savefig(png, dpi=110, bbox_inches="tight")
    np.savez_compressed(out / f"{name}.npz", **{k: np.asarray(v) for k, v in data.items()})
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
