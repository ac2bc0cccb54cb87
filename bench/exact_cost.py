"""The exact (event-driven) solver's cost against the default MD, per realization.

Two cost ratios, measured in one run on 1D 4096 periodic, mu = 2 (by default):

* **steady**: from an MD state at ``--steady-from`` (T = 3000), ``--steady-t``
  (2000, the span the ratio was first stated for) time units more: the exact solver
  against MD (verlet, dt = 0.025), both on the same ``--md-realizations`` (8) states;
* **transient**: from the random start to ``--transient-t`` (T = 1000), the exact
  solver against MD on the same ensemble (seeds of realizations 0..7).

Both sides are costs per realization: the wall time of the ensemble divided by its
size, with every core busy on both sides (MD spreads its lanes over the cores; the
exact solver runs its realizations in threads, one per core at a time,
:class:`~taichi_slider.solvers.exact.engine.FastExactEngine`).  Each phase is
measured by the ``--protocols`` (both by default, in the same rounds):

* ``simulate``: as users run it, ``ts.simulate`` of the scene at its default
  ``record_interval`` (1 time unit) for both solvers: construction, sampling and
  the record included (the exact solver takes each realization through all its
  samples in one compiled call, the realizations in threads), except MD's fixed
  cost of a run (its kernels built for each new engine: a run of one time unit,
  timed in the same round and taken off);
* ``advance``: the engine's ``advance`` over the span at once (the protocol of
  the first measurements); ``--chunk C`` makes it calls of C time units each, as a
  driver that advances and reads the engine every C does (the viewer; before
  ``advance_sampled``, every run).

``--exact-realizations K`` runs
the exact solver on the ensemble's first K realizations only: ``1`` gives its
single-realization cost on one core, as in the first measurements of
docs/BENCHMARKS.md (which used a 500-unit steady span).

Each round times every solver once, in turn (``common.interleaved``: A B A B ...),
so that the machine's slow drifts fall on all alike; the ratio of a round is exact /
MD of that round, and the table gives the median and the spread (min - max) of the
ratios over ``--rounds``.  The exact solvers are ``exact`` (taichi_slider.solvers.exact.engine,
the default of ``integrator = "exact"``) and, with ``--reference``, the plain
``exact-reference`` (taichi_slider.solvers.exact.plain: slow, for the per-event comparison).
Events per time unit per block and seconds per event are reported per solver (and,
in the JSON, the searches' sampling work of the compiled solver).
Compilation is excluded (Taichi: one warm-up step; numba: ``compile()`` on a small
scene, which loads the kernels from numba's cache); the exact solvers' construction
(the first search of every cluster) is included.

    python bench/exact_cost.py                        # both phases and protocols, 3 rounds
    python bench/exact_cost.py --phases steady --reference --steady-t 200
    python bench/exact_cost.py --protocols advance --chunk 1   # advance(1) a unit at a time
    python bench/exact_cost.py --quick                # 1024 blocks, short spans
    python bench/exact_cost.py --dim 2 --size 64 --exact-realizations 1   # 2D 64 x 64
    python bench/exact_cost.py --json bench/results/exact_cost.json
    python bench/exact_cost.py --state-cache out/steady.npz   # MD state kept
    python bench/exact_cost.py --dim 2 --size 64 --mu 2.5 --modes --eigh  # 2D's tiers

Run it on a quiet machine: ratios on a loaded one are only rough.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Stopwatch, interleaved, machine_info

import taichi_slider as ts
from taichi_slider.model.initial import State
from taichi_slider.solvers.registry import make_engine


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
    return md_scene(args, args.exact_realizations).replace(integrator="exact", dt=1.0)


def advance_in_chunks(engine, steps, per_chunk):
    """``engine.advance(steps)`` in calls of ``per_chunk`` steps (the last one
    shorter), as a run that records every ``per_chunk`` does."""
    for done in range(0, steps, per_chunk):
        engine.advance(min(per_chunk, steps - done))


def md_state(args):
    """The MD ensemble's state at ``--steady-from`` (from the random start); with
    ``--state-cache PATH`` read from PATH when it is there (and written to it when
    not): an ``.npz`` of x, v and slipping, for the same dim, size, mu,
    realizations and steady-from (checked)."""
    key = np.array([args.dim, args.size, args.mu, args.md_realizations, args.steady_from])
    cache = args.state_cache
    if cache is not None and cache.exists():
        with np.load(cache) as saved:
            if np.array_equal(saved["key"], key):
                return State(saved["x"], saved["v"], saved["slipping"])
        print(f"{cache}: another scene's state; recomputing it", file=sys.stderr)
    engine = make_engine(md_scene(args, args.md_realizations))
    engine.compile()
    engine.advance(int(round(args.steady_from / 0.025)))
    state = engine.get_state()
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        np.savez(
            cache,
            key=key,
            x=np.asarray(state.x),
            v=np.asarray(state.v),
            slipping=np.asarray(state.slipping),
        )
    return state


def simulate_seconds(scene, state):
    """Seconds of ``ts.simulate(scene, state=state)`` (the record at the scene's
    ``record_interval``), as a user's run takes them, and the run's event counts
    (the exact solver's; empty for MD)."""
    with Stopwatch() as watch:
        run = ts.simulate(scene, state=state)
    if not np.isfinite(run.energy).all():
        raise SystemExit(f"{scene.integrator}: a non-finite energy in the record")
    return watch.seconds, dict(run.info.get("events", {}))


def md_measure(args, state, span, protocol="advance"):
    """Seconds per realization of MD over ``span`` (from ``state``, or the random
    start), by ``protocol`` (``simulate`` or ``advance``)."""
    scene = md_scene(args, args.md_realizations)
    if protocol == "simulate":
        # Each ts.simulate builds an engine, whose Taichi kernels are built again for
        # it (about 1 s for 1D 4096 x 8; the offline cache saves only their machine
        # code): that fixed cost, a run of one time unit, is taken off, so that the
        # ratio compares the spans (the exact side keeps its construction).
        setup = simulate_seconds(scene, state)[0]
        seconds = simulate_seconds(scene.replace(t_end=span), state)[0] - setup
        if seconds < setup:
            print(
                f"MD's span of {span:g} cost {seconds:.2f} s beyond its fixed "
                f"{setup:.2f} s: the simulate ratio is rough (a longer span is not)",
                file=sys.stderr,
            )
        return seconds / scene.realizations
    engine = make_engine(scene, state=state)
    engine.compile()
    engine.advance(1)  # compiles the kernels
    steps = int(round(span / scene.dt)) - 1
    per_chunk = steps if args.chunk is None else int(round(args.chunk / scene.dt))
    with Stopwatch() as watch:
        advance_in_chunks(engine, steps, per_chunk)
    return watch.seconds / scene.realizations


def exact_measure(args, solver, state, span, record, protocol="advance"):
    """Seconds per realization of the exact solver over ``span`` (construction
    included) by ``protocol``; its event counts, summed over the realizations, go to
    ``record``.
    ``exact-modes``: the exact solver on its cluster-mode tier in 2D (``series =
    False``: each cluster's modes, updated where a block joins or leaves);
    ``exact-eigh``: that tier with every 2D cluster's modes from a fresh ``eigh`` (no
    updates, ``engine.UPDATE_FROM`` out of reach), as before them."""
    from taichi_slider.solvers.exact import engine as exact_engine

    scene = exact_scene(args)
    name = solver
    modal = name in ("exact-modes", "exact-eigh")
    update_from = exact_engine.UPDATE_FROM
    if name == "exact-eigh":
        exact_engine.UPDATE_FROM = 1 << 62

    def build(scene, state=None):
        if modal:
            return exact_engine.FastExactEngine(scene, state=state, series=False)
        return make_engine(scene, state=state, solver=solver)

    try:
        build(scene.replace(size=16)).compile()  # numba's cache
        if protocol == "simulate":
            if solver != "exact":
                raise SystemExit(f"--protocols simulate: {solver} runs by advance only")
            seconds, record[f"{solver}/{protocol}"] = simulate_seconds(
                scene.replace(t_end=span), state
            )
            return seconds / scene.realizations
        units = int(round(span))
        per_chunk = units if args.chunk is None else args.chunk
        with Stopwatch() as watch:
            engine = build(scene, state)
            advance_in_chunks(engine, units, per_chunk)
    finally:
        exact_engine.UPDATE_FROM = update_from
    record[f"{name}/{protocol}"] = dict(engine.event_counts)
    return watch.seconds / scene.realizations


def phase(args, name, md_start, exact_start, span):
    """The rows of one phase: every protocol's solvers (the ``simulate`` protocol:
    ``exact`` only) against its MD, in the same interleaved rounds."""
    solvers = ["exact"] + (["exact-modes"] if args.modes else [])
    solvers += ["exact-eigh"] if args.eigh else []
    solvers += ["exact-reference"] if args.reference else []
    events: dict[str, dict] = {}
    measures = {}
    cases = []
    for protocol in args.protocols:
        measures[f"md/{protocol}"] = lambda protocol=protocol: md_measure(
            args, md_start, span, protocol
        )
        for solver in solvers if protocol == "advance" else ["exact"]:
            cases.append((protocol, solver))
            measures[f"{solver}/{protocol}"] = lambda s=solver, p=protocol: exact_measure(
                args, s, exact_start, span, events, p
            )
    times = interleaved(measures, args.rounds)
    rows = []
    for protocol, solver in cases:
        md = times[f"md/{protocol}"]
        ratios = [e / m for e, m in zip(times[f"{solver}/{protocol}"], md)]
        counts = events[f"{solver}/{protocol}"]
        n_events = (
            counts.get("stick", 0) + counts.get("slip", 0)
        ) / args.exact_realizations
        seconds = statistics.median(times[f"{solver}/{protocol}"])
        rows.append(
            {
                "phase": name,
                "protocol": protocol,
                "solver": solver,
                "span": span,
                "seconds": times[f"{solver}/{protocol}"],
                "md_seconds_per_realization": md,
                "ratio_median": statistics.median(ratios),
                "ratio_min": min(ratios),
                "ratio_max": max(ratios),
                # per realization
                "events": n_events,
                "searches": counts.get("searches", 0) / args.exact_realizations,
                # (samples taken + row samples) x modes: the searches' sampling work
                "work": counts.get("work", 0) / args.exact_realizations,
                "events_per_time_per_block": n_events / span / args.size**args.dim,
                # core seconds: the realizations share the cores
                "seconds_per_event": seconds * args.cores / max(n_events, 1),
            }
        )
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dim", type=int, choices=(1, 2), default=1)
    parser.add_argument("--size", type=int, default=4096, help="blocks (2D: per side)")
    parser.add_argument("--mu", type=float, default=2.0)
    parser.add_argument("--md-realizations", type=int, default=8)
    parser.add_argument(
        "--exact-realizations",
        type=int,
        help="exact solver's realizations: the MD ensemble's first ones (default: all)",
    )
    parser.add_argument(
        "--protocols",
        default="simulate,advance",
        help="simulate (ts.simulate at the default record interval, as users run "
        "it), advance (the engine's advance over the span), or both, comma-separated",
    )
    parser.add_argument(
        "--chunk",
        type=int,
        help="the advance protocol in calls of this many time units (a whole "
        "number), as a driver reading the engine that often does (default: each "
        "span at once)",
    )
    parser.add_argument("--steady-from", type=float, default=3000.0)
    parser.add_argument("--steady-t", type=float, default=2000.0)
    parser.add_argument(
        "--state-cache",
        type=Path,
        help="an .npz for the MD state at --steady-from: read when it is there (for "
        "the same scene), written when not (e.g. out/steady_2d64.npz)",
    )
    parser.add_argument("--transient-t", type=float, default=1000.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--phases", default="steady,transient")
    parser.add_argument("--reference", action="store_true", help="also exact-reference")
    parser.add_argument(
        "--modes",
        action="store_true",
        help="also exact-modes: in 2D the cluster-mode tier (series = False, modes "
        "updated where a block joins or leaves), in the same rounds",
    )
    parser.add_argument(
        "--eigh",
        action="store_true",
        help="also exact-eigh: the cluster-mode tier with 2D modes from eigh only "
        "(no updates), in the same rounds",
    )
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    if args.quick:
        args.size, args.steady_from, args.steady_t, args.transient_t = 1024, 500, 50, 10
        args.rounds = 1
    args.protocols = [p for p in args.protocols.split(",") if p]
    unknown = sorted(set(args.protocols) - {"simulate", "advance"})
    if unknown or not args.protocols:
        parser.error(f"--protocols: simulate and/or advance, not {unknown or 'none'}")
    if args.chunk is not None and "advance" not in args.protocols:
        parser.error("--chunk is the advance protocol's: add it to --protocols")
    if args.chunk is not None and args.chunk < 1:
        parser.error(f"--chunk must be 1 time unit or more, not {args.chunk}")
    if args.exact_realizations is None:
        args.exact_realizations = args.md_realizations
    if not 1 <= args.exact_realizations <= args.md_realizations:
        parser.error(
            f"--exact-realizations must be 1 to --md-realizations "
            f"({args.md_realizations}), not {args.exact_realizations}"
        )
    args.cores = min(args.exact_realizations, os.cpu_count() or 1)  # the exact side's
    rows = []
    phases = args.phases.split(",")
    if "steady" in phases:
        state = md_state(args)
        k = args.exact_realizations
        first = State(state.x[:k], state.v[:k], state.slipping[:k])
        rows += phase(args, "steady", state, first, args.steady_t)
    if "transient" in phases:
        rows += phase(args, "transient", None, None, args.transient_t)
    print(
        f"{args.dim}D {args.size} periodic, mu = {args.mu:g}; MD: verlet dt = 0.025, "
        f"{args.md_realizations} realizations; exact: {args.exact_realizations} "
        f"realization(s) on {args.cores} core(s); "
        f"costs per realization; {args.rounds} interleaved rounds"
    )
    chunk = "at once" if args.chunk is None else f"in calls of {args.chunk}"
    print(
        "protocols: simulate = ts.simulate recording every time unit (as users run "
        f"it); advance = the engine's advance, each span {chunk}"
    )
    print(
        "| phase | protocol | solver | T span | exact / MD (median) | spread | events "
        "per realization | events / (T block) | core s / event |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['phase']} | {r['protocol']} | {r['solver']} | {r['span']:g} | "
            f"{r['ratio_median']:.3g} | "
            f"{r['ratio_min']:.3g} - {r['ratio_max']:.3g} | {r['events']:.0f} | "
            f"{r['events_per_time_per_block']:.2e} | {r['seconds_per_event']:.2e} |"
        )
    if args.json:
        info = machine_info()
        args.json.write_text(
            json.dumps(
                {
                    "machine": info,
                    "args": vars(args)
                    | {"json": str(args.json), "state_cache": str(args.state_cache)},
                    "rows": rows,
                },
                indent=1,
                default=float,
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
