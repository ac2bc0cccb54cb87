"""The exact (event-driven) solver's cost against the default MD, per realization.

Issue 15's two ratios, measured in one run on 1D 4096 periodic, mu = 2 (by default):

* **steady**: from an MD state at ``--steady-from`` (T = 3000), ``--steady-t`` (500)
  time units more: the exact solver (one realization: realization 0 of the MD
  ensemble's state) against MD (verlet, dt = 0.025, an ``--md-realizations``
  ensemble, 8, from the same states; its time divided by the ensemble size);
* **transient**: from the random start to ``--transient-t`` (T = 1000), the exact
  solver (one realization, seed 0) against MD (the same ensemble size, seeds 0..7).

Each round times every solver once, in turn (``common.interleaved``: A B A B ...),
so that the machine's slow drifts fall on all alike; the ratio of a round is exact /
MD of that round, and the table gives the median and the spread (min - max) of the
ratios over ``--rounds``.  The exact solvers are ``exact`` (taichi_slider.exact_fast,
the default of ``integrator = "exact"``) and, with ``--reference``, the plain
``exact-reference`` (taichi_slider.exact: slow, for the per-event comparison).
Events per time unit per block and seconds per event are reported per solver (and,
in the JSON, the searches' sampling work of the compiled solver).
Compilation is excluded (Taichi: one warm-up step; numba: ``compile()`` on a small
scene, which loads the kernels from numba's cache); the exact solvers' construction
(the first search of every cluster) is included.

    python bench/exact_cost.py                        # both phases, 3 rounds
    python bench/exact_cost.py --phases steady --reference --steady-t 200
    python bench/exact_cost.py --quick                # 1024 blocks, short spans
    python bench/exact_cost.py --dim 2 --size 64      # 2D 64 x 64
    python bench/exact_cost.py --json bench/results/exact_cost.json

Run it on a quiet machine: ratios on a loaded one are only rough.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Stopwatch, interleaved, machine_info

import taichi_slider as ts
from taichi_slider.initial import State
from taichi_slider.solver import make_engine


def md_scene(args, realizations):
    return ts.Scene(
        dim=args.dim,
        size=args.size,
        bc="periodic",
        mu=args.mu,
        dt=0.025,
        t_end=1.0,
        realizations=realizations,
        seed=0,
    )


def exact_scene(args):
    return md_scene(args, 1).replace(integrator="exact", dt=1.0)


def md_state(args):
    """The MD ensemble's state at ``--steady-from`` (from the random start)."""
    engine = make_engine(md_scene(args, args.md_realizations))
    engine.compile()
    engine.advance(int(round(args.steady_from / 0.025)))
    return engine.get_state()


def md_measure(args, state, span):
    """Seconds per realization of MD over ``span`` (from ``state``, or the random
    start)."""
    scene = md_scene(args, args.md_realizations)
    engine = make_engine(scene, state=state)
    engine.compile()
    engine.advance(1)  # compiles the kernels
    steps = int(round(span / scene.dt))
    with Stopwatch() as watch:
        engine.advance(steps - 1)
    return watch.seconds / scene.realizations


def exact_measure(args, solver, state, span, record):
    """Seconds of one realization of the exact solver over ``span`` (construction
    included); its event counts go to ``record``."""
    scene = exact_scene(args)
    make_engine(scene.replace(size=16), solver=solver).compile()  # numba's cache
    with Stopwatch() as watch:
        engine = make_engine(scene, state=state, solver=solver)
        engine.advance(int(round(span)))
    record[solver] = dict(engine.event_counts)
    return watch.seconds


def phase(args, name, md_start, exact_start, span):
    solvers = ["exact"] + (["exact-reference"] if args.reference else [])
    events: dict[str, dict] = {}
    measures = {"md": lambda: md_measure(args, md_start, span)}
    for solver in solvers:
        measures[solver] = lambda solver=solver: exact_measure(
            args, solver, exact_start, span, events
        )
    times = interleaved(measures, args.rounds)
    rows = []
    for solver in solvers:
        ratios = [e / m for e, m in zip(times[solver], times["md"])]
        counts = events[solver]
        n_events = counts.get("stick", 0) + counts.get("slip", 0)
        seconds = statistics.median(times[solver])
        rows.append(
            {
                "phase": name,
                "solver": solver,
                "span": span,
                "seconds": times[solver],
                "md_seconds_per_realization": times["md"],
                "ratio_median": statistics.median(ratios),
                "ratio_min": min(ratios),
                "ratio_max": max(ratios),
                "events": n_events,
                "searches": counts.get("searches", 0),
                # (samples taken + row samples) x modes: the searches' sampling work
                "work": counts.get("work", 0),
                "events_per_time_per_block": n_events / span / args.size**args.dim,
                "seconds_per_event": seconds / max(n_events, 1),
            }
        )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dim", type=int, choices=(1, 2), default=1)
    parser.add_argument("--size", type=int, default=4096, help="blocks (2D: per side)")
    parser.add_argument("--mu", type=float, default=2.0)
    parser.add_argument("--md-realizations", type=int, default=8)
    parser.add_argument("--steady-from", type=float, default=3000.0)
    parser.add_argument("--steady-t", type=float, default=500.0)
    parser.add_argument("--transient-t", type=float, default=1000.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--phases", default="steady,transient")
    parser.add_argument("--reference", action="store_true", help="also exact-reference")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    if args.quick:
        args.size, args.steady_from, args.steady_t, args.transient_t = 1024, 500, 50, 10
        args.rounds = 1
    rows = []
    phases = args.phases.split(",")
    if "steady" in phases:
        state = md_state(args)
        first = State(state.x[:1], state.v[:1], state.slipping[:1])
        rows += phase(args, "steady", state, first, args.steady_t)
    if "transient" in phases:
        rows += phase(args, "transient", None, None, args.transient_t)
    print(
        f"{args.dim}D {args.size} periodic, mu = {args.mu:g}; MD: verlet dt = 0.025, "
        f"{args.md_realizations} realizations (per realization); exact: 1 realization; "
        f"{args.rounds} interleaved rounds"
    )
    print(
        "| phase | solver | T span | exact / MD (median) | spread | events | "
        "events / (T block) | s / event |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['phase']} | {r['solver']} | {r['span']:g} | {r['ratio_median']:.3g} | "
            f"{r['ratio_min']:.3g} - {r['ratio_max']:.3g} | {r['events']} | "
            f"{r['events_per_time_per_block']:.2e} | {r['seconds_per_event']:.2e} |"
        )
    if args.json:
        info = machine_info()
        args.json.write_text(
            json.dumps(
                {
                    "machine": info,
                    "args": vars(args) | {"json": str(args.json)},
                    "rows": rows,
                },
                indent=1,
                default=float,
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
