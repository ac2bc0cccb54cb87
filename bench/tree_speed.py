"""This tree's engine against a baseline checkout: same-run ratios, no loss of speed.

A refactoring of the engine (the solver contract, the step's parameter struct, the
named option slots) must not slow the plain scenes.  Each round times every scene in
both trees, in alternating subprocesses (baseline, this tree, baseline, ...), so
slow drifts of this shared machine fall on both; each round gives one ratio, and the
table shows the median ratio and its spread (min - max) over the rounds.

    git worktree add /tmp/base ae06856
    python bench/tree_speed.py --baseline /tmp/base [--rounds 5] [--seconds 2]

Figures are block-updates per second, compilation excluded (options_cost.TIMER).
"""

import argparse
import statistics
import sys
from functools import partial
from pathlib import Path

from common import interleaved, machine
from options_cost import SCENES, rate

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, required=True, help="baseline checkout")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--only", default="", help="the scenes whose name holds this")
    args = parser.parse_args(argv)
    print(f"# {machine()}; {args.rounds} interleaved rounds of {args.seconds:g} s\n")
    print(
        "| scene | baseline M/s (median) | this tree M/s (median) | ratio median "
        "| ratio spread |"
    )
    print("| --- | --- | --- | --- | --- |")
    for name, kw in SCENES.items():
        if args.only not in name:
            continue
        rounds = interleaved(
            {
                "baseline": partial(rate, args.baseline, kw, args.seconds),
                "here": partial(rate, ROOT, kw, args.seconds),
            },
            args.rounds,
        )
        ratios = [h / b for h, b in zip(rounds["here"], rounds["baseline"])]
        print(
            f"| {name} | {statistics.median(rounds['baseline']) / 1e6:.0f} "
            f"| {statistics.median(rounds['here']) / 1e6:.0f} "
            f"| {statistics.median(ratios):.2f} | {min(ratios):.2f} - {max(ratios):.2f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
