"""This tree's exact solver against a baseline checkout: same-run ratios, same events.

A refactoring of the exact wing must not slow it nor change an event.  Each round
runs every case in both trees, in alternating subprocesses (baseline, this tree,
baseline, ...), through the public API only (``ts.make_engine``), so any two
versions compare; each round gives one ratio (this tree's seconds over the
baseline's), and the table shows the median ratio and its spread (min - max).  The
event counts of the two trees must be equal, or the script says so.

Cases (1D periodic, mu = 2, one realization, advanced in steps of one time unit as
a run recording at the default interval does):

* **transient**: the random start of ``--size`` blocks to ``--transient-t``;
* **steady**: ``--steady-t`` time units from an MD state at ``--steady-from``
  (made once, by this tree's Verlet engine, and handed to both trees as a file).

Compilation is excluded (``compile()`` first: numba's cache).  Each tree's numba
cache is its own folder (numba keys its cache by the source file).

    git worktree add /tmp/base 7f74327
    python bench/exact_tree_speed.py --baseline /tmp/base [--rounds 5]
"""

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from common import interleaved, machine

ROOT = Path(__file__).resolve().parents[1]

TIMER = r"""
import json, sys, time
import numpy as np
import taichi_slider as ts
kw, t_span, state_file = json.loads(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
scene = ts.Scene(**kw)
state = None
if state_file:
    data = np.load(state_file)
    state = ts.State(data["x"], data["v"], data["slipping"])
engine = ts.make_engine(scene, state=state)
engine.compile()
steps = int(round(1.0 / scene.dt))
start = time.perf_counter()
for _ in range(int(round(t_span))):
    engine.advance(steps)
seconds = time.perf_counter() - start
counts = {k: int(v) for k, v in engine.event_counts.items() if k in ("stick", "slip")}
print(json.dumps({"seconds": seconds, "counts": counts}))
"""


def run_case(tree: Path, kw: dict, t_span: float, state_file: str) -> dict:
    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())}
    proc = subprocess.run(
        [sys.executable, "-c", TIMER, json.dumps(kw), str(t_span), state_file],
        capture_output=True,
        text=True,
        env=env,
        cwd=tree,
        timeout=1800,
    )
    if proc.returncode:
        raise RuntimeError(proc.stderr[-2000:])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def md_state(size: int, t_from: float, folder: Path) -> str:
    """An MD (Verlet) state at ``t_from``, saved for both trees to load."""
    sys.path.insert(0, str(ROOT))
    import taichi_slider as ts

    run = ts.simulate(ts.Scene(size=size, t_end=t_from, record_interval=t_from))
    path = folder / "md_state.npz"
    np.savez(path, x=run.state.x, v=run.state.v, slipping=run.state.slipping)
    return str(path)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="baseline checkout")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--size", type=int, default=4096)
    parser.add_argument("--transient-t", type=float, default=300.0)
    parser.add_argument("--steady-from", type=float, default=3000.0)
    parser.add_argument("--steady-t", type=float, default=500.0)
    args = parser.parse_args(argv)
    base = dict(size=args.size, mu=2.0, integrator="exact", realizations=1, seed=0)
    print(f"# {machine()}; {args.rounds} interleaved rounds\n")
    print("| case | baseline s (median) | this tree s (median) | ratio median | spread |")
    print("| --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        cases = {
            f"transient to T = {args.transient_t:g}": (
                dict(base, t_end=args.transient_t),
                args.transient_t,
                "",
            ),
            f"steady, {args.steady_t:g} from T = {args.steady_from:g}": (
                dict(base, t_end=args.steady_t),
                args.steady_t,
                md_state(args.size, args.steady_from, Path(tmp)),
            ),
        }
        for name, (kw, span, state_file) in cases.items():
            rounds = interleaved(
                {
                    "baseline": lambda kw=kw, s=span, f=state_file: run_case(
                        args.baseline, kw, s, f
                    ),
                    "here": lambda kw=kw, s=span, f=state_file: run_case(ROOT, kw, s, f),
                },
                args.rounds,
            )
            if any(r["counts"] != rounds["baseline"][0]["counts"] for r in rounds["here"]):
                print(f"| {name} | events differ: {rounds} |")
                continue
            here = [r["seconds"] for r in rounds["here"]]
            before = [r["seconds"] for r in rounds["baseline"]]
            ratios = [h / b for h, b in zip(here, before)]
            print(
                f"| {name} | {statistics.median(before):.3f} | {statistics.median(here):.3f}"
                f" | {statistics.median(ratios):.3f} | {min(ratios):.3f} - "
                f"{max(ratios):.3f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
