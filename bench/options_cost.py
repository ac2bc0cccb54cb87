"""What the scene options cost: off (against the engine before they existed) and on.

The driver plate and dynamic friction are compile-time switches: a scene without
them must run as fast as before the options were added.  This script times the
engine of this tree and of a baseline tree (a checkout of the commit before the
options, e.g. ``git worktree add /tmp/base 2151c21``) on the same scenes, in
alternating subprocesses (A B A B ...) so that slow drifts of the machine fall on
both, and prints the ratio; then the cost of each option when it is on.

    git worktree add /tmp/base 2151c21
    python bench/options_cost.py --baseline /tmp/base [--repeats 3] [--seconds 2]

Figures are block-updates per second, best of the repeats, compilation excluded.
"""

import argparse
import json
import subprocess
import sys
from functools import partial
from pathlib import Path

from common import interleaved

ROOT = Path(__file__).resolve().parents[1]

SCENES = {
    "1D 4096 x 25 verlet f64": dict(dim=1, size=4096, realizations=25),
    "1D 4096 x 25 rk4 f64": dict(dim=1, size=4096, realizations=25, integrator="rk4"),
    "2D 64x64 x 25 verlet f64": dict(dim=2, size=64, realizations=25),
    "1D 4096 x 25 verlet f32": dict(dim=1, size=4096, realizations=25, dtype="f32"),
}
OPTIONS = {
    "plate": dict(k_plate=0.1),
    "moving plate": dict(k_plate=0.1, v_plate=0.01),
    "friction": dict(f_dynamic=0.05),
    "plate + friction": dict(k_plate=0.1, v_plate=0.01, f_dynamic=0.05),
}

TIMER = r"""
import json, sys, time
import taichi_slider as ts
ts.init("cpu")
kw, seconds = json.loads(sys.argv[1]), float(sys.argv[2])
scene = ts.Scene(mu=2.0, dt=0.05, t_end=1.0, seed=0, **kw)
engine = ts.Engine(scene)
engine.compile()
engine.advance(200)                       # warm up, leave the first transient
t0 = time.perf_counter(); engine.advance(50); one = (time.perf_counter() - t0) / 50
n = max(1, int(seconds / max(one, 1e-7)))
t0 = time.perf_counter(); engine.advance(n); wall = time.perf_counter() - t0
print(json.dumps(scene.realizations * scene.n_blocks * n / wall))
"""


def rate(tree: Path, kw: dict, seconds: float) -> float:
    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())}
    proc = subprocess.run(
        [sys.executable, "-c", TIMER, json.dumps(kw), str(seconds)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tree,
        timeout=600,
    )
    if proc.returncode:
        raise RuntimeError(proc.stderr[-2000:])
    return float(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--baseline",
        type=Path,
        required=True,
        help="checkout of the engine before the options",
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args(argv)
    print("### Options off: this tree against the baseline (M block-updates/s)\n")
    print("| scene | baseline | this tree | ratio |")
    print("| --- | --- | --- | --- |")
    for name, kw in SCENES.items():
        rounds = interleaved(
            {
                "baseline": partial(rate, args.baseline, kw, args.seconds),
                "here": partial(rate, ROOT, kw, args.seconds),
            },
            args.repeats,
        )
        base, here = max(rounds["baseline"]), max(rounds["here"])
        print(
            f"| {name} | {base / 1e6:.0f} | {here / 1e6:.0f} | {here / base:.2f} |",
            flush=True,
        )
    print("\n### Options on, this tree (M block-updates/s; ratio to options off)\n")
    print("| scene | off | " + " | ".join(OPTIONS) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in OPTIONS) + " |")
    for name, kw in list(SCENES.items())[:3]:
        off = max(rate(ROOT, kw, args.seconds) for _ in range(args.repeats))
        cells = []
        for opts in OPTIONS.values():
            on = max(rate(ROOT, {**kw, **opts}, args.seconds) for _ in range(args.repeats))
            cells.append(f"{on / 1e6:.0f} ({on / off:.2f})")
        print(f"| {name} | {off / 1e6:.0f} | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
