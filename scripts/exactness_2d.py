"""What exactness buys in 2D: the steady state with no time step beside Verlet and RK4.

For each ``--mu``, ``--reps`` realizations of Fig. 11's scene (64 x 64 periodic, the
seed of taichi_slider/scenes/fig11.toml) run with velocity Verlet at the figure
level (dt = 0.025) from the random start to ``--t-switch`` (6000 by default: in the
steady state for mu up to 3, docs/REPRODUCTION.md, Fig. 11).  From that one state,
paired by realization, three solvers go on for ``--window`` time units, recording
every time unit:

* ``figure``: velocity Verlet, dt = 0.025 (the figure level, the default);
* ``publication``: RK4, dt = 0.0088 (the publication level in 2D);
* ``exact``: the event-driven exact solver (no time step), as the hybrid
  ``exact_from = t_switch`` runs it after its switch (docs/MODEL.md).

Over the window each gives, per realization, the mean stuck fraction ``Cs_w``, the
stuck fraction at its end, the mean cluster size at its end (Fig. 9's n-bar) and
the energy's relative change.  The table gives, for each pair of solvers, the mean
of the paired differences and its standard error (over realizations), and the
wall time of each.

Resumable: every (mu, realization, solver) piece is written to its own file in
``--out-dir`` when it ends, and a rerun skips the pieces there (a kill loses at most
the piece in progress).  ``--table`` prints the table from what is there.

    python scripts/exactness_2d.py --mu 1 2.5 --reps 16      # 13 min on 2 cores
    python scripts/exactness_2d.py --table                  # the table so far
    python scripts/exactness_2d.py --quick                  # 16 x 16, seconds
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider import observe

#: The solvers from the switch on: (integrator, dt) or the exact solver.
SOLVERS = {
    "figure": ("verlet", 0.025),
    "publication": ("rk4", 0.0088),
    "exact": ("exact", None),
}
ROOT = Path(__file__).resolve().parents[1]
PAIRS = (("exact", "figure"), ("exact", "publication"), ("publication", "figure"))
QUANTITIES = ("cs_window", "cs_end", "cluster_size_end", "energy_change")


def base_scene(size: int) -> ts.Scene:
    """Fig. 11's scene (its seed, boundary and size), one realization at a time."""
    scene = figcommon.setup("fig11").scene
    return scene.replace(size=size, dt=0.025, record_interval=1.0, realizations=1)


def piece_path(out: Path, mu: float, rep: int, solver: str) -> Path:
    return out / f"mu{mu:g}-r{rep}-{solver}.json"


def write_json(path: Path, data: dict) -> None:
    """Atomically: a piece is there whole or not at all."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def switch_state(scene: ts.Scene, t_switch: float, progress: bool) -> ts.State:
    """Verlet at the figure level from the random start to the switch."""
    return ts.simulate(scene.replace(t_end=t_switch), state=None, progress=progress).state


def run_piece(scene: ts.Scene, solver: str, state: ts.State, window: float,
              t_switch: float, progress: bool) -> dict:  # fmt: skip
    """One solver over the window from the switch's state; the window's numbers."""
    integrator, dt = SOLVERS[solver]
    changes: dict = dict(t_end=window, integrator=integrator)
    if dt is not None:
        changes["dt"] = dt
    piece = scene.replace(**changes)
    began = time.perf_counter()
    run = ts.simulate(piece, state=state, progress=progress and solver)
    seconds = time.perf_counter() - began
    cs = run.stuck_fraction[0]
    sizes = observe.cluster_sizes(run.state.slipping, piece.bc)
    return dict(
        solver=solver,
        integrator=integrator,
        dt=dt,
        t_switch=t_switch,
        window=window,
        cs_window=float(np.mean(cs[1:])),
        cs_end=float(cs[-1]),
        cluster_size_end=float(observe.mean_cluster_size(sizes)),
        energy_change=float(run.energy_relative_change),
        seconds=seconds,
        version=ts.__version__,
    )


def compute(args, out: Path) -> None:
    ts.init(args.arch)
    for mu in args.mu:
        scene = base_scene(args.size).replace(mu=mu)
        for rep in range(args.reps):
            todo = [s for s in SOLVERS if not piece_path(out, mu, rep, s).exists()]
            if not todo:
                continue
            one = scene.replace(seed=scene.seed + rep)
            state = switch_state(one, args.t_switch, args.progress)
            for solver in todo:
                data = run_piece(one, solver, state, args.window, args.t_switch,
                                 args.progress)  # fmt: skip
                data.update(mu=mu, rep=rep, seed=one.seed, size=args.size)
                write_json(piece_path(out, mu, rep, solver), data)
                print(
                    f"mu = {mu:g} r{rep} {solver:11s} Cs_w {data['cs_window']:.4f} "
                    f"n-bar {data['cluster_size_end']:.1f} dE {data['energy_change']:+.1e} "
                    f"{data['seconds']:.0f} s",
                    flush=True,
                )


def table(out: Path) -> str:
    """The paired differences so far, per mu: mean +- standard error (realizations
    with every solver done), and each solver's mean wall time."""
    pieces = [json.loads(p.read_text()) for p in sorted(out.glob("mu*-r*-*.json"))]
    lines = []
    for mu in sorted({p["mu"] for p in pieces}):
        by = {(p["rep"], p["solver"]): p for p in pieces if p["mu"] == mu}
        reps = sorted({r for r, _ in by if all((r, s) in by for s in SOLVERS)})
        if not reps:
            continue
        first = by[(reps[0], "exact")]
        lines.append(
            f"mu = {mu:g}: {len(reps)} realizations, {first['size']} x {first['size']}, "
            f"switch at T = {first['t_switch']:g}, window {first['window']:g}"
        )
        for s in SOLVERS:
            cs = np.array([by[(r, s)]["cs_window"] for r in reps])
            sec = np.mean([by[(r, s)]["seconds"] for r in reps])
            lines.append(
                f"  {s:11s} Cs_w {cs.mean():.5f} (sd {cs.std(ddof=1):.4f})   "
                f"{sec:.1f} s a realization"
            )
        for a, b in PAIRS:
            cells = []
            for q in QUANTITIES:
                d = np.array([by[(r, a)][q] - by[(r, b)][q] for r in reps])
                se = d.std(ddof=1) / np.sqrt(len(d)) if len(d) > 1 else float("nan")
                cells.append(f"{q} {d.mean():+.2e} +- {se:.1e}")
            lines.append(f"  {a} - {b}: " + ", ".join(cells))
    return "\n".join(lines) if lines else "no finished realization yet"


def main() -> None:
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--mu", type=float, nargs="+", default=[1.0, 2.5])
    p.add_argument("--reps", type=int, default=4)
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--t-switch", type=float, default=6000.0)
    p.add_argument("--window", type=float, default=500.0)
    p.add_argument(
        "--out-dir",
        default=str(ROOT / "runs" / "exactness_2d"),
        help="where the pieces go (default runs/exactness_2d, ignored by git)",
    )
    p.add_argument("--arch", default="cpu")
    p.add_argument("--table", action="store_true", help="print the table and exit")
    p.add_argument("--quick", action="store_true", help="16 x 16, 2 realizations, short")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    args = p.parse_args()
    if args.quick:
        args.size, args.reps, args.t_switch, args.window = 16, 2, 100.0, 20.0
        args.mu = args.mu[:1]
        args.out_dir = str(Path(args.out_dir).with_name("exactness_2d_quick"))
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not args.table:
        compute(args, out)
    print(table(out))


if __name__ == "__main__":
    main()
