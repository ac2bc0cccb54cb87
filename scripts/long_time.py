"""Long runs: the ensemble stuck fraction Cs(T) far past the steady-state criterion.

For each mu, one ensemble (25 realizations, 1D 4096 periodic or 2D 64 x 64 periodic,
seed 2, the Fig. 3 scene) is run to ``--t-end`` with Cs recorded every 5 time units,
and at log-spaced epochs the clusters are counted and sized and their persistence
over ``--persist`` time units measured (coarsening).  Each point is saved as it
finishes (``{out-dir}/{dim}d-mu{mu}-{integrator}-dt{dt}-T{t_end}.npz``) and skipped when
present, so an interrupted call resumes by running again.  ``--report`` reads the
points and writes the figure, the table and the fits (docs/LONG_TIME.md).

    python scripts/long_time.py --dim 1 --mu 1 2 4 8 --t-end 1e5
    python scripts/long_time.py --dim 2 --mu 1 2.5 --t-end 3e4
    python scripts/long_time.py --report [--out-dir runs/long_time]
"""

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import taichi_slider as ts
from taichi_slider import observe

SNAPSHOTS_PER_DECADE = 8


def epochs(t_end: float, first: float = 100.0) -> np.ndarray:
    """Log-spaced sample times from ``first`` to ``t_end``, on the 5-unit record grid."""
    n = int(np.floor(np.log10(t_end / first) * SNAPSHOTS_PER_DECADE)) + 1
    return np.unique(np.round(first * 10 ** (np.arange(n) / SNAPSHOTS_PER_DECADE) / 5) * 5)


def scene_for(args, mu: float) -> ts.Scene:
    size = args.size or (4096 if args.dim == 1 else 64)
    fields = dict(
        dim=args.dim,
        size=size,
        bc=args.bc,
        mu=mu,
        dt=args.dt,
        integrator=args.integrator,
        t_end=args.t_end,
        realizations=args.reps,
        seed=args.seed,
        record_interval=5,
    )
    for item in args.set or []:
        key, value = item.split("=", 1)
        fields[key] = json.loads(value) if value[:1] in "0123456789-[{tfn" else value
    return ts.Scene(**fields)


class Snapshots:
    """The observer: at each epoch, cluster count and sizes; ``persist`` later, the
    share of those clusters unchanged."""

    def __init__(self, scene: ts.Scene, persist: float):
        self.bc = scene.bc
        self.epochs = epochs(scene.t_end - persist)
        self.later = self.epochs + persist
        self.pending: dict[float, np.ndarray] = {}
        self.rows: list[dict] = []
        self.dt = scene.dt

    def __call__(self, engine) -> None:
        t = round(engine.steps_done * self.dt, 6)
        if np.any(np.isclose(self.epochs, t)):
            flags = engine.get_slipping()
            sizes = observe.cluster_sizes(flags, self.bc)
            self.pending[t] = flags
            self.rows.append(
                dict(
                    t=t,
                    n_clusters=[len(s) for s in sizes],
                    mean_size=[float(s.mean()) if len(s) else np.nan for s in sizes],
                    weighted_size=[
                        float((s**2).sum() / s.sum()) if len(s) else np.nan for s in sizes
                    ],
                )
            )
        hit = np.flatnonzero(np.isclose(self.later, t))
        if hit.size:
            t0 = float(self.epochs[hit[0]])
            before = self.pending.pop(t0)
            share = observe.cluster_persistence(before, engine.get_slipping(), self.bc)
            for row in self.rows:
                if row["t"] == t0:
                    row["persistence"] = share.tolist()


def point_path(out: Path, scene: ts.Scene, tag: str) -> Path:
    name = f"{scene.dim}d-mu{scene.mu:g}-{scene.integrator}-dt{scene.dt:g}-T{scene.t_end:g}"
    return out / f"{name}{'-' + tag if tag else ''}.npz"


def run_point(args, mu: float, out: Path) -> None:
    scene = scene_for(args, mu)
    path = point_path(out, scene, args.tag)
    if path.exists():
        print(f"have {path}", flush=True)
        return
    snaps = Snapshots(scene, args.persist)
    start = time.time()
    run = ts.simulate(scene, progress=args.progress, on_record=snaps)
    wall = time.time() - start
    rows = [r for r in snaps.rows if "persistence" in r]
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.npz")
    np.savez_compressed(
        tmp,
        t=run.t,
        cs=run.stuck_fraction.astype(np.float32),
        energy=run.energy,
        snap_t=np.array([r["t"] for r in rows]),
        n_clusters=np.array([r["n_clusters"] for r in rows]),
        mean_size=np.array([r["mean_size"] for r in rows]),
        weighted_size=np.array([r["weighted_size"] for r in rows]),
        persistence=np.array([r["persistence"] for r in rows]),
        persist=args.persist,
        wall_seconds=wall,
        scene=json.dumps(scene.to_dict(), default=str),
        energy_change=run.energy_relative_change,
    )
    os.replace(tmp, path)
    print(
        f"wrote {path}: final Cs {run.stuck_fraction[:, -1].mean():.4f}, "
        f"energy change {run.energy_relative_change:.2e}, {wall:.0f} s",
        flush=True,
    )


def main():
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--dim", type=int, default=1, choices=(1, 2))
    p.add_argument("--mu", type=float, nargs="+", default=[2.0])
    p.add_argument("--t-end", type=float, default=2e4)
    p.add_argument("--dt", type=float, default=0.05)
    p.add_argument("--integrator", default="verlet")
    p.add_argument("--size", type=int, default=None)
    p.add_argument("--bc", default="periodic")
    p.add_argument("--reps", type=int, default=25)
    p.add_argument("--seed", type=int, default=2)
    p.add_argument("--persist", type=float, default=100.0)
    p.add_argument("--set", nargs="*", help="further scene fields, key=value")
    p.add_argument("--tag", default="", help="suffix of the point's file name")
    p.add_argument("--out-dir", default="runs/long_time")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    p.add_argument("--report", action="store_true")
    p.add_argument("--arch", default="cpu")
    args = p.parse_args()
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if args.report:
        from long_time_report import report

        report(out)
        return
    ts.init(args.arch)
    for mu in args.mu:
        run_point(args, mu, out)


if __name__ == "__main__":
    main()
