"""Fig. 3: steady stuck fraction Cs_f against mu (mean and std over realizations).

Full mode: 4096 blocks, periodic, 25 realizations, mu = 2 .. 32, each run until its
stuck fraction is steady (window 2000, tolerance 0.01) with a cap at T = 1.5 x 10^5;
the table says which runs hit the cap.  The paper's claim: Cs_f falls only from 0.58
to 0.48 over 2 < mu < 32.

    python scripts/fig3_steady_vs_mu.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider import paper


def main():
    args = figcommon.parser(__doc__).parse_args()
    ts.init(args.arch)
    if args.quick:
        size, reps, mus, until = (
            256,
            4,
            [2.0, 4.0, 8.0],
            ts.UntilSteady(window=300, tolerance=0.03, t_cap=3000),
        )
    else:
        size, reps, mus, until = (
            4096,
            25,
            [2, 3, 4, 6, 8, 12, 16, 24, 32],
            ts.UntilSteady(window=2000, tolerance=0.01, t_cap=1.5e5),
        )
    rows = []
    for mu in mus:
        scene = ts.Scene(
            dim=1,
            size=size,
            bc="periodic",
            mu=mu,
            dt=0.05,
            t_end=1000,
            realizations=reps,
            seed=2,
            record_interval=5,
        )
        run = ts.simulate(scene, until_steady=until, progress=args.progress)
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
                energy_change=run.energy_relative_change,
                wall_seconds=round(run.wall_seconds, 1),
            )
        )
        print(rows[-1], flush=True)
    mu = np.array([r["mu"] for r in rows], float)
    cs = np.array([r["cs_f"] for r in rows], float)
    err = np.array([r["cs_f_std"] for r in rows], float)
    capped = np.array([r["cap_hit"] for r in rows])
    fig, ax = paper.figure(figsize=(6.0, 4.0))
    ax.errorbar(
        mu[~capped],
        cs[~capped],
        yerr=err[~capped],
        fmt="o",
        capsize=3,
        label="steady (this work)",
    )
    if capped.any():
        ax.errorbar(
            mu[capped],
            cs[capped],
            yerr=err[capped],
            fmt="x",
            capsize=3,
            label="hit the time cap (not steady)",
        )
    ax.plot([2, 32], [0.58, 0.48], "k--", lw=1, label="paper: 0.58 to 0.48 (its endpoints)")
    ax.set_xscale("log")
    ax.set_xlabel("mu")
    ax.set_ylabel("steady stuck fraction Cs_f")
    ax.set_title(f"1D, {size} blocks, {reps} realizations (Fig. 3)")
    ax.legend()
    paper.save(
        fig,
        args.out_dir,
        "fig3_steady_vs_mu",
        dict(mu=mu, cs_f=cs, cs_f_std=err, cap_hit=capped),
        rows,
        {"size": size, "realizations": reps, "until_steady": until.__dict__},
    )


if __name__ == "__main__":
    main()
