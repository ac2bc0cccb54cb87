"""What recording costs the exact solver: a run that records every time unit against
one that records every 100, per realization, for ensembles of 1, 2 and 8.

The scene of ``bench/exact_cost.py``'s steady phase: 1D 4096 periodic, mu = 2, from
the MD ensemble's state at ``--steady-from`` (T = 3000; verlet, dt = 0.025, 8
realizations; ``--dim 2``: 2D ``--size`` x ``--size``, 64 by default), ``--span`` (2000) time units more with the exact solver, as
``ts.simulate`` runs them (construction, the compiled kernels loaded from numba's
cache beforehand, sampling and recording included: the run's wall time divided by
its realizations).  The cases, for each ``--realizations`` R (the ensemble's first
R states):

* ``every-1``: ``record_interval = 1`` (the default), each realization through all
  the samples in one compiled call (``advance_sampled``);
* ``every-100``: ``record_interval = 100``;
* ``every-1-one-by-one``: ``record_interval = 1`` with an observer
  (``on_record``), which keeps the sample-by-sample path (an advance and a measure
  per time unit: the path every run took before).

Each round runs every case once, in turn (``common.interleaved``); the table gives,
per R, the median and the spread (min - max) over ``--rounds`` of the ratios of a
round: every-1 / every-100 and every-1-one-by-one / every-100.  The records of the
cases are checked to agree, bit for bit: every-1 both ways, and every-100 with
every-1 at its times (the energy in 1D is the clusters' modal invariants, which
change only at events).

    python bench/exact_recording.py                  # R = 1, 2, 8; 5 rounds
    python bench/exact_recording.py --realizations 2 --rounds 9
    python bench/exact_recording.py --quick          # 1024 blocks, short spans
    python bench/exact_recording.py --json bench/results/exact_recording.json
    python bench/exact_recording.py --md-state /tmp/md3000.npz   # made once, reused
    python bench/exact_recording.py --dim 2 --mu 2.5 --steady-from 6000 --span 500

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

CASES = ("every-1", "every-100", "every-1-one-by-one")


def md_state(args) -> State:
    """The MD ensemble's state at ``--steady-from`` (from the random start), read
    from ``--md-state`` if that file exists (and written there if not)."""
    made = np.array([args.size, args.mu, args.steady_from, args.md_realizations])
    if args.dim != 1:  # a 1D state's file keeps its key
        made = np.append(made, args.dim)
    if args.md_state is not None and args.md_state.exists():
        with np.load(args.md_state) as saved:
            if not np.array_equal(saved["made"], made):
                raise SystemExit(f"{args.md_state} is the state of another scene")
            return State(saved["x"], saved["v"], saved["slipping"])
    scene = ts.Scene(
        dim=args.dim, size=args.size, bc="periodic", mu=args.mu, dt=0.025, t_end=1.0,
        realizations=args.md_realizations, seed=0,
    )  # fmt: skip
    engine = make_engine(scene)
    engine.compile()
    engine.advance(int(round(args.steady_from / 0.025)))
    state = engine.get_state()
    if args.md_state is not None:
        np.savez(args.md_state, x=state.x, v=state.v, slipping=state.slipping, made=made)
    return state


def exact_scene(args, realizations: int, interval: float) -> ts.Scene:
    return ts.Scene(
        dim=args.dim, size=args.size, bc="periodic", mu=args.mu, dt=1.0, t_end=args.span,
        realizations=realizations, seed=0, integrator="exact",
        record_interval=interval,
    )  # fmt: skip


def observer(engine) -> None:
    """Looks at nothing: it only keeps the run on the sample-by-sample path."""


def measure(args, state: State, realizations: int, case: str, runs: dict) -> float:
    """Seconds per realization of one run of ``case``; the run goes to ``runs``."""
    interval = 100.0 if case == "every-100" else 1.0
    scene = exact_scene(args, realizations, interval)
    on_record = observer if case == "every-1-one-by-one" else None
    with Stopwatch() as watch:
        run = ts.simulate(scene, state=state, on_record=on_record)
    runs[case] = run
    return watch.seconds / realizations


def check_agree(runs: dict) -> None:
    """every-1 both ways bit for bit; every-100's samples among every-1's."""
    a, b, c = (runs[name] for name in CASES[:1] + CASES[2:] + CASES[1:2])
    for name in ("t", "energy", "stuck_fraction"):
        if not np.array_equal(getattr(a, name), getattr(b, name)):
            raise SystemExit(f"every-1 at once and one by one differ in {name}")
    at = np.searchsorted(a.t, c.t)
    if not (
        np.array_equal(a.t[at], c.t)
        and np.array_equal(a.stuck_fraction[:, at], c.stuck_fraction)
        and np.array_equal(a.energy[:, at], c.energy)  # it changes only at events
    ):
        raise SystemExit("every-100's samples are not every-1's at the same times")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dim", type=int, choices=(1, 2), default=1)
    parser.add_argument("--size", type=int, help="blocks (2D: per side; 4096, 2D 64)")
    parser.add_argument("--mu", type=float, default=2.0)
    parser.add_argument("--md-realizations", type=int, default=8)
    parser.add_argument(
        "--realizations", default="1,2,8", help="ensembles, comma-separated"
    )
    parser.add_argument("--steady-from", type=float, default=3000.0)
    parser.add_argument("--span", type=float, default=2000.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--md-state",
        type=Path,
        help=".npz of the MD state: read if it exists, else made and written (the "
        "same state for runs of this script on two trees)",
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    if args.size is None:
        args.size = 4096 if args.dim == 1 else 64
    if args.quick:
        args.size, args.steady_from, args.span, args.rounds = 1024, 500.0, 200.0, 2
        if args.dim == 2:
            args.size = 16
    ensembles = [int(r) for r in args.realizations.split(",")]
    if not all(1 <= r <= args.md_realizations for r in ensembles):
        parser.error(f"--realizations must be 1 to {args.md_realizations}")
    state = md_state(args)
    make_engine(exact_scene(args, 1, 1.0).replace(size=16)).compile()  # numba's cache
    ts.simulate(exact_scene(args, 1, 1.0).replace(t_end=5.0), state=None)  # warm
    rows = []
    for r in ensembles:
        first = State(state.x[:r], state.v[:r], state.slipping[:r])
        runs: dict = {}
        times = interleaved(
            {
                case: lambda case=case, first=first, r=r, runs=runs: measure(
                    args, first, r, case, runs
                )
                for case in CASES
            },
            args.rounds,
        )
        check_agree(runs)
        row: dict = {"realizations": r, "seconds_per_realization": times}
        for case in ("every-1", "every-1-one-by-one"):
            ratios = [a / b for a, b in zip(times[case], times["every-100"])]
            row[case] = {
                "ratio_median": statistics.median(ratios),
                "ratio_min": min(ratios),
                "ratio_max": max(ratios),
            }
        rows.append(row)
    cores = os.cpu_count() or 1
    print(
        f"{args.dim}D {args.size} periodic, mu = {args.mu:g}, from MD's state at T = "
        f"{args.steady_from:g}, {args.span:g} time units of exact runs; {cores} cores; "
        f"{args.rounds} interleaved rounds; costs per realization (median s)"
    )
    print(
        "| R | every 1 | every 100 | every 1 one by one | every 1 / every 100 "
        "(spread) | one by one / every 100 (spread) |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for row in rows:
        med = {c: statistics.median(row["seconds_per_realization"][c]) for c in CASES}
        a, b = row["every-1"], row["every-1-one-by-one"]
        print(
            f"| {row['realizations']} | {med['every-1']:.3f} | {med['every-100']:.3f} | "
            f"{med['every-1-one-by-one']:.3f} | {a['ratio_median']:.2f} "
            f"({a['ratio_min']:.2f} - {a['ratio_max']:.2f}) | {b['ratio_median']:.2f} "
            f"({b['ratio_min']:.2f} - {b['ratio_max']:.2f}) |"
        )
    if args.json:
        paths = {"json": str(args.json), "md_state": str(args.md_state)}
        args.json.write_text(
            json.dumps(
                {"machine": machine_info(), "args": vars(args) | paths,
                 "rows": rows},
                indent=1,
                default=float,
            )
        )  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
