"""The gap to the paper at mu = 2: each hypothesis measured as a paired difference.

Every variant is the Fig. 3 scene (1D, 4096 blocks, periodic, 25 realizations, seed 2,
velocity Verlet, dt = 0.05, mu = 2) with one change; its number is each realization's
mean stuck fraction over the horizon window T = 4000 .. 5000 (well past the steady-state
criterion's T = 1765 at mu = 2), and its difference to the base scene is taken
realization by realization (same seeds), with the standard error of the mean
difference.  Variants are saved to ``{out-dir}/NAME.npz`` as they finish and skipped
when present; ``--only NAME ...`` runs some.  The table (markdown) is printed and
written to ``{out-dir}/table.md``.

    python scripts/gap_hypotheses.py [--quick] [--out-dir runs/gap]
"""

import argparse
import json
import os
import time
from pathlib import Path

import figcommon
import numpy as np

import taichi_slider as ts

#: The Fig. 3 scene (taichi_slider/scenes/fig3.toml) at mu = 2, to T = 5000.
BASE = figcommon.setup("fig3").scene.replace(mu=2.0, t_end=5000.0).to_dict()
HORIZON = (4000.0, 5000.0)
PAPER_MU2 = 0.58

#: name: (what it tests, scene changes)
VARIANTS: dict[str, tuple[str, dict]] = {
    "base": ("the Fig. 3 scene (turning-point rule, |F|, Gaussian start, dt 0.05)", {}),
    "dt0.1": ("time step 0.1", dict(dt=0.1)),
    "dt0.025": ("time step 0.025", dict(dt=0.025)),
    "dt0.0125": ("time step 0.0125", dict(dt=0.0125)),
    "rk4-dt0.05": (
        "RK4, dt 0.05 (a 'Runge-Kutta scheme' as the paper's)",
        dict(integrator="rk4"),
    ),
    "naive-dt0.05": (
        "naive stick rule (V = 0 at the step after the sign change), dt 0.05",
        dict(stick_rule="naive"),
    ),
    "naive-dt0.1": ("naive stick rule, dt 0.1", dict(stick_rule="naive", dt=0.1)),
    "naive-dt0.2": ("naive stick rule, dt 0.2", dict(stick_rule="naive", dt=0.2)),
    "naive-rk4-dt0.1": (
        "naive stick rule with RK4, dt 0.1",
        dict(stick_rule="naive", integrator="rk4", dt=0.1),
    ),
    "uniform": (
        "uniform initial displacements (same energy mu)",
        dict(random_distribution="uniform"),
    ),
    "signed": (
        "signed threshold as printed: F < 1 sticks, F > 1 slips",
        dict(threshold="signed"),
    ),
    "free": ("free boundaries", dict(bc="free")),
    "N1024": ("N = 1024 (periodic)", dict(size=1024)),
    "N16384": ("N = 16384 (periodic)", dict(size=16384)),
    "mu1": ("mu = 1 (the paper's mu = 2 if its mu is twice ours)", dict(mu=1.0)),
    "mu4": (
        "mu = 4 (the paper's mu = 2 if its mu is half ours)",
        dict(mu=4.0, t_end=10000.0),
    ),
}
#: Variants whose horizon is later (a longer transient).
HORIZONS = {"mu4": (9000.0, 10000.0)}


class ZeroVelocity:
    """Observer: the fraction of blocks with V = 0 exactly (another reading of
    "stuck"), per realization, averaged over the records in the horizon window."""

    def __init__(self, scene: ts.Scene, window: tuple[float, float]):
        self.dt, self.window = scene.dt, window
        self.samples: list[np.ndarray] = []

    def __call__(self, engine) -> None:
        t = engine.steps_done * self.dt
        if self.window[0] <= t <= self.window[1] + 1e-9:
            v = engine.get_state().v
            self.samples.append((v.reshape(v.shape[0], -1) == 0).mean(axis=1))


def run_variant(name: str, changes: dict, out: Path, quick: bool, progress: bool) -> None:
    path = out / f"{name}.npz"
    if path.exists():
        print(f"have {path}", flush=True)
        return
    fields = dict(BASE, **changes)
    window = HORIZONS.get(name, HORIZON)
    if quick:
        fields.update(size=max(64, fields["size"] // 16), realizations=4)
        fields["t_end"] = fields["t_end"] / 5
        window = (window[0] / 5, window[1] / 5)
    scene = ts.Scene(**fields)
    zero_v = ZeroVelocity(scene, window)
    start = time.time()
    run = ts.simulate(scene, progress=progress, on_record=zero_v)
    late = (run.t >= window[0]) & (run.t <= window[1] + 1e-9)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}.npz")
    np.savez(
        tmp,
        cs=run.stuck_fraction[:, late].mean(axis=1),
        zero_v=np.mean(zero_v.samples, axis=0),
        energy_change=run.energy_relative_change,
        wall_seconds=time.time() - start,
        scene=json.dumps(scene.to_dict(), default=str),
        window=np.array(window),
    )
    os.replace(tmp, path)
    print(f"wrote {path}: Cs {run.stuck_fraction[:, late].mean():.4f}", flush=True)


def table(out: Path) -> str:
    base = np.load(out / "base.npz")
    rows = [
        "| variant | what it tests | Cs (T window) | difference to base (paired) | "
        "Cs with 'stuck' = V = 0 | energy change | wall (s) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, (what, _) in VARIANTS.items():
        path = out / f"{name}.npz"
        if not path.exists():
            continue
        d = np.load(path)
        cs, zero_v = d["cs"], d["zero_v"]
        n = cs.size
        se = cs.std(ddof=1) / np.sqrt(n)
        if name == "base":
            diff = "-"
        else:
            delta = cs - base["cs"] if cs.size == base["cs"].size else None
            if delta is None:
                diff = "n/a"
            else:
                diff = f"{delta.mean():+.4f} +- {delta.std(ddof=1) / np.sqrt(n):.4f}"
        lo, hi = d["window"]
        rows.append(
            f"| {name} | {what} | {cs.mean():.4f} +- {se:.4f} ({lo:g}-{hi:g}) | {diff} | "
            f"{zero_v.mean():.4f} | {float(d['energy_change']):.1e} | "
            f"{float(d['wall_seconds']):.0f} |"
        )
    return "\n".join(rows) + "\n"


def main():
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--quick", action="store_true", help="small sizes, for smoke tests")
    p.add_argument("--out-dir", default=None, help="default runs/gap (runs/gap-quick)")
    p.add_argument("--only", nargs="*", help="variant names (default all)")
    p.add_argument("--table", action="store_true", help="only print the table")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    args = p.parse_args()
    out = Path(args.out_dir or ("runs/gap-quick" if args.quick else "runs/gap"))
    out.mkdir(parents=True, exist_ok=True)
    if not args.table:
        ts.init("cpu")
        names = args.only or list(VARIANTS)
        unknown = sorted(set(names) - set(VARIANTS))
        if unknown:
            raise SystemExit(f"unknown variants {unknown}; known: {', '.join(VARIANTS)}")
        for name in ["base"] + [n for n in names if n != "base"]:
            run_variant(name, VARIANTS[name][1], out, args.quick, args.progress)
    text = table(out)
    (out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
