"""The accuracy levels measured where the 1D rules were not: 2D and the scene options.

For each level (``taichi_slider.model.methods.ACCURACY_LEVELS``) and each case, one
ensemble (8 realizations, mu = 2, T = 2000, seed 0) at the level's settings for that
case, and the level's rule checked: the energy change (or, with plate work or
friction, the energy balance error) below the level's bound.  Prints a table and
writes ``bench/results/levels.json``.

    python bench/levels.py [--quick]
"""

import argparse
import json
import sys
import warnings
from pathlib import Path

from common import machine_info

import taichi_slider as ts
from taichi_slider.model.methods import ACCURACY_LEVELS

CASES = {
    "1D 4096 periodic": dict(dim=1, size=4096),
    "2D 64x64 periodic": dict(dim=2, size=64),
    "1D 4096, moving plate k = 0.1, v = 0.01": dict(
        dim=1, size=4096, k_plate=0.1, v_plate=0.01
    ),
    "1D 4096, friction 0.01": dict(dim=1, size=4096, f_dynamic=0.01),
}


def measure(case: dict, level: str, t_end: float, realizations: int) -> dict:
    scene = ts.Scene(
        mu=2.0,
        t_end=t_end,
        realizations=realizations,
        seed=0,
        record_interval=10.0,
        accuracy=level,
        **case,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = ts.simulate(scene)
    error = (
        run.energy_balance_error
        if not scene.conservative or scene.has_plate
        else run.energy_relative_change
    )
    return {
        "level": level,
        "integrator": scene.integrator,
        "dt": scene.dt,
        "error": error,
        "bound": ACCURACY_LEVELS[level].energy_bound,
        "ns_per_update": 1e9 / run.block_updates_per_second,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="T = 100, 2 realizations")
    args = parser.parse_args(argv)
    ts.init("cpu")
    t_end, reps = (100.0, 2) if args.quick else (2000.0, 8)
    rows = []
    print("| case | level | integrator | dt | error | bound | met | ns / update |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, case in CASES.items():
        for level in ("quick", "figure", "publication"):
            row = dict(case=name, **measure(case, level, t_end, reps))
            rows.append(row)
            print(
                f"| {name} | {level} | {row['integrator']} | {row['dt']:g} | "
                f"{row['error']:.2e} | {row['bound']:.0e} | "
                f"{'yes' if row['error'] < row['bound'] else 'NO'} | "
                f"{row['ns_per_update']:.2f} |",
                flush=True,
            )
    if not args.quick:
        out = Path(__file__).parent / "results" / "levels.json"
        out.write_text(json.dumps({"info": machine_info(), "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
