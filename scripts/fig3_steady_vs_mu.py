"""Fig. 3: steady stuck fraction Cs_f against mu (mean and std over realizations).

Full mode: 4096 blocks, periodic, 25 realizations, mu = 2 .. 32, each run until its
stuck fraction is steady (docs/STEADY.md: drift below 0.01 per decade of T at two
standard errors, over a span of at least 2000 and of at least the time taken) or to
its cap, T = max(2 x 10^4, 4400 (mu/2)^1.4): about 2.5 times the transient.  Each row
also has what the run still did at its end (the slope of Cs per decade over the last
half of the record, and Cs there).  The paper's claim: Cs_f falls only from 0.58 to 0.48
over 2 < mu < 32.  The scene: taichi_slider/scenes/fig3.toml.

    python scripts/fig3_steady_vs_mu.py [--quick] [--mu 2 3 ...] [--out-dir media]
    python scripts/fig3_steady_vs_mu.py --integrator exact --mu 2 --out-dir out/fig3-exact
    python scripts/fig3_steady_vs_mu.py --integrator exact --exact-from 3000 --mu 2 4 8
"""

import dataclasses
import math
from pathlib import Path

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider import observe
from taichi_slider.render import paper
from taichi_slider.render.ticks import log_axis

#: Each point's time cap where the scene file's criterion has none: about 2.5 times
#: the transient.
CAP_RULE = "max(2e4, 4400 (mu/2)^1.4)"


def time_cap(until: ts.UntilSteady, mu: float) -> float:
    """The run's time cap: the criterion's ``t_cap``, or :data:`CAP_RULE` at ``mu``
    where it has none (infinite)."""
    if math.isfinite(until.t_cap):
        return until.t_cap
    return max(2e4, 4400 * (mu / 2) ** 1.4)


def plot(rows: list[dict], size: int, reps: int):
    """Cs_f against mu, and against 2 mu (the paper's mu if its eq. 10 counts each
    spring at both of its blocks: docs/LONG_TIME.md), with the paper's endpoints."""
    mu = np.array([r["mu"] for r in rows], float)
    cs = np.array([r["cs_f"] for r in rows], float)
    err = np.array([r["cs_f_std"] for r in rows], float)
    capped = np.array([str(r["cap_hit"]) == "True" for r in rows])
    fig, ax = paper.figure(figsize=(6.5, 4.3))
    for shown, label in ((~capped, "steady"), (capped, "at the time cap (still drifting)")):
        if shown.any():
            ax.errorbar(
                mu[shown],
                cs[shown],
                yerr=err[shown],
                fmt="o" if label == "steady" else "s",
                capsize=3,
                label=f"this work, {label}",
            )
    ax.errorbar(
        2 * mu,
        cs,
        yerr=err,
        fmt="^",
        mfc="none",
        capsize=3,
        color="0.45",
        label="this work at 2μ (the paper's μ, if twice ours)",
    )
    ax.plot([2, 32], [0.58, 0.48], "k--", lw=1, label="paper: 0.58 to 0.48 (its endpoints)")
    log_axis(ax, "x")
    ax.set_xlabel("energy per block μ (eq. 10)")
    ax.set_ylabel("stuck fraction $C_{s,f}$")
    ax.set_title(f"1D, {size} blocks, {reps} realizations (Fig. 3)")
    ax.legend(fontsize=8, loc="upper right")
    return fig


def replot(path: str, scene: str) -> None:
    """Redraw the figure from a saved ``fig3_steady_vs_mu.csv`` (next to it), a run of
    the figure's scene file ``scene`` in full mode."""
    import csv

    with open(path) as fh:
        rows = [
            {
                k: (v if k == "cap_hit" else float(v or "nan"))
                for k, v in r.items()
                if k in ("mu", "cs_f", "cs_f_std", "cap_hit")
            }
            for r in csv.DictReader(fh)
        ]
    full = figcommon.setup(scene).scene
    fig = plot(rows, full.size, full.realizations)
    out = Path(path).with_suffix(".png")
    fig.savefig(out, dpi=110, bbox_inches="tight")
    print(f"wrote {out}")


def hybrid(scene, t_from: float, t_end: float, progress):
    """Verlet (the scene) from the random start to ``t_from``, then the exact
    event-driven solver from that state to ``t_end``: one run of the scene with
    ``exact_from = t_from`` (taichi_slider/solvers/hybrid.py; 0: exact throughout).

    Returns ``t`` (nT,), ``Cs`` (R, nT), the exact part's energy change (from the
    first record at or after ``t_from``) and the run's wall seconds."""
    run = ts.simulate(scene.replace(exact_from=t_from, t_end=t_end), progress=progress)
    exact = run.energy[:, run.t >= t_from]
    change = float(np.max(np.abs(exact[:, -1] / exact[:, 0] - 1)))
    return run.t, run.stuck_fraction, change, run.wall_seconds


def hybrid_row(mu, scene, t_from, t_end, until, progress) -> dict:
    """One Fig. 3 point from :func:`hybrid`: ``Cs_f`` over the last quarter of the
    record (as for a run at its cap), the criterion applied to the whole record."""
    t, cs, energy_change, wall = hybrid(scene, t_from, t_end, progress)
    steady = observe.detect_steady_state(t, cs, until.window, until.tolerance)
    late = observe.late_drift(t, cs)
    cs_f = observe.late_stuck_fraction(t, cs)
    return dict(
        mu=mu,
        steady=steady.reached,
        cap_hit=True,
        t_steady=float(steady.t_steady) if steady.reached else None,
        t_final=float(t[-1]),
        cs_f=float(cs_f.mean()),
        cs_f_std=float(cs_f.std()),
        drift_per_decade=late["per_decade"],
        drift_per_decade_se=late["per_decade_se"],
        drifting=late["drifting"],
        cs_end=late["cs"],
        cs_end_se=late["cs_se"],
        energy_change=energy_change,
        integrator=f"verlet to T = {t_from:g}, then exact" if t_from else "exact",
        wall_seconds=round(wall, 1),
    )


def main():
    parser = figcommon.parser(__doc__, scene="fig3")
    parser.add_argument("--mu", type=float, nargs="+", help="the mu values")
    parser.add_argument("--replot", help="redraw from this saved CSV, and run nothing")
    parser.add_argument(
        "--integrator",
        default="verlet",
        choices=["verlet", "exact"],
        help="verlet (dt = 0.05, the default) or the exact event-driven solver (no "
        "time step: Cs_f free of time-step error; records every 5 time units)",
    )
    parser.add_argument(
        "--exact-from",
        type=float,
        metavar="T",
        help="with --integrator exact: verlet through the transient to T (0: none), "
        "the exact solver from there to the cap (the scene field exact_from); Cs_f "
        "over the record's last quarter",
    )
    args = parser.parse_args()
    if args.replot:
        replot(args.replot, args.scene)
        return
    if args.exact_from is not None and args.integrator != "exact":
        parser.error("--exact-from: needs --integrator exact")
    ts.init(args.arch)
    setup = figcommon.setup(args.scene, args.quick)
    until = setup.until
    size, reps = setup.scene.size, setup.scene.realizations
    mus = args.mu or setup.figure["mu"]
    rows = []
    for mu in mus:
        scene = setup.scene.replace(mu=mu)
        cap = time_cap(until, mu)
        if args.exact_from is not None:
            rows.append(hybrid_row(mu, scene, args.exact_from, cap, until, args.progress))
            print(rows[-1], flush=True)
            continue
        if args.integrator == "exact":
            scene = scene.replace(integrator="exact", dt=1.0)
        run = ts.simulate(
            scene,
            until_steady=dataclasses.replace(until, t_cap=cap),
            progress=args.progress,
        )
        late = run.late_drift
        steady = run.info["steady"]
        rows.append(
            dict(
                mu=mu,
                steady=steady["reached"],
                cap_hit=steady["cap_hit"],
                t_steady=steady["t_steady"],
                t_final=run.t[-1],
                cs_f=float(run.cs_f.mean()),
                cs_f_std=float(run.cs_f.std()),
                drift_per_decade=late["per_decade"],
                drift_per_decade_se=late["per_decade_se"],
                drifting=late["drifting"],
                cs_end=late["cs"],
                cs_end_se=late["cs_se"],
                energy_change=run.energy_relative_change,
                integrator=args.integrator,
                wall_seconds=round(run.wall_seconds, 1),
            )
        )
        print(rows[-1], flush=True)
    fig = plot(rows, size, reps)
    paper.save(
        fig,
        args.out_dir,
        "fig3_steady_vs_mu",
        {k: np.array([r[k] for r in rows]) for k in ("mu", "cs_f", "cs_f_std", "cap_hit")},
        rows,
        {
            "size": size,
            "realizations": reps,
            "integrator": args.integrator,
            "exact_from": args.exact_from,
            "until_steady": {
                **until.__dict__,
                "t_cap": until.t_cap if math.isfinite(until.t_cap) else CAP_RULE,
            },
        },
    )


if __name__ == "__main__":
    main()
