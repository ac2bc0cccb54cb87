"""Energy change and speed of the engine's integrators on the paper's 1D set-up.

For each integrator and time step: a random start, 4096 blocks, periodic, mu = 2, to
T = 2000, 2 realizations; the relative energy change |E(T)/E(0) - 1| (max over
realizations) and the Taichi engine's block-updates per second.  For comparison the
paper's naive stick rule (V set to 0 at the step's end) runs in the numpy reference at
the same time steps (``--naive``; slow: numpy).

    python bench/engine_check.py [--naive] [--t-end 2000] [--size 4096]
"""

import argparse

import numpy as np
from common import Stopwatch, machine

import taichi_slider as ts
from taichi_slider.solvers.reference import ReferenceEngine


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--naive", action="store_true", help="also run the naive rule")
    parser.add_argument("--t-end", type=float, default=2000.0)
    parser.add_argument("--size", type=int, default=4096)
    parser.add_argument("--realizations", type=int, default=2)
    args = parser.parse_args()
    arch = ts.init("cpu")
    print(f"# {machine()}, arch={arch}, taichi-slider {ts.__version__}")
    print(f"# 1D N={args.size} periodic mu=2 T={args.t_end:g} R={args.realizations}")
    print("| scheme | dt | energy change | final stuck fraction | M block-updates/s |")
    print("| --- | --- | --- | --- | --- |")
    for integrator in ("verlet", "rk4"):
        for dt in (0.1, 0.05, 0.025):
            scene = ts.Scene(
                size=args.size,
                mu=2.0,
                dt=dt,
                t_end=args.t_end,
                realizations=args.realizations,
                seed=0,
                integrator=integrator,
            )
            run = ts.simulate(scene)
            print(
                f"| {integrator} (turning point) | {dt} | "
                f"{run.energy_relative_change:.3g} | "
                f"{run.stuck_fraction[:, -1].mean():.3f} | "
                f"{run.block_updates_per_second / 1e6:.0f} |",
                flush=True,
            )
            if args.naive:
                ref = ReferenceEngine(scene, stick_rule="naive")
                e0 = ref.energy()
                with Stopwatch() as watch:
                    ref.step(scene.n_steps)
                wall = watch.seconds
                change = np.max(np.abs(ref.energy() / e0 - 1))
                speed = scene.realizations * scene.n_blocks * scene.n_steps / wall / 1e6
                print(
                    f"| {integrator} (naive, numpy) | {dt} | {change:.3g} | "
                    f"{1 - ref.slipping.mean():.3f} | {speed:.0f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
