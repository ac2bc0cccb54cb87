"""Is the late drift of Cs the model's or the time step's?  The exact solver says.

A few realizations of the long run's scene (1D 4096 periodic, mu = 2, seed 2: the
first realizations of its ensemble) are run with velocity Verlet (dt = 0.05) to
``--t-start``; from that state the exact event-driven solver (no time step) and
Verlet at dt = 0.05 go on to ``--t-end``.  Written to ``{out-dir}/exact-mu2.npz``:
both records of Cs and the slope per decade of each (observe.log_slope) over
[t_start, t_end].

    python scripts/long_time_exact.py [--reps 3] [--t-start 2000] [--t-end 20000]
"""

import argparse
import os
import time
from pathlib import Path

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider import observe


def main():
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--mu", type=float, default=2.0)
    p.add_argument("--t-start", type=float, default=2000.0)
    p.add_argument("--t-end", type=float, default=20000.0)
    p.add_argument("--out-dir", default="runs/long_time")
    args = p.parse_args()
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ts.init("cpu")
    # The Fig. 3 scene (taichi_slider/scenes/fig3.toml) at --mu, to --t-start.
    base = figcommon.setup("fig3").scene.replace(
        mu=args.mu, t_end=args.t_start, realizations=args.reps
    )
    start = ts.simulate(base).state
    records = {}
    for name, integrator in (("verlet", "verlet"), ("exact", "exact")):
        scene = base.replace(integrator=integrator, t_end=args.t_end - args.t_start)
        began = time.time()
        run = ts.simulate(scene, state=start)
        t = run.t + args.t_start
        slope, se = observe.log_slope(t, run.stuck_fraction, args.t_start, args.t_end)
        records[name] = dict(
            t=t,
            cs=run.stuck_fraction,
            slope=slope,
            se=se,
            seconds=time.time() - began,
            energy=run.energy_relative_change,
        )
        print(
            f"{name}: Cs {run.stuck_fraction[:, -1].mean():.4f} at T = {t[-1]:g}, "
            f"slope per decade {slope:+.4f} +- {se:.4f}, energy change "
            f"{run.energy_relative_change:.1e}, {records[name]['seconds']:.0f} s",
            flush=True,
        )
    path = out / f"exact-mu{args.mu:g}.npz"
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.npz")
    np.savez(
        tmp, **{f"{k}_{n}": np.asarray(v) for n, r in records.items() for k, v in r.items()}
    )
    os.replace(tmp, path)
    d = records["exact"]["cs"] - records["verlet"]["cs"]
    print(
        f"exact - verlet, paired by realization, mean over [t_start, t_end]: "
        f"{d.mean(axis=1).mean():+.4f} +- {d.mean(axis=1).std(ddof=1) / np.sqrt(args.reps):.4f}"
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
