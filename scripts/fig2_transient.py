"""Fig. 2: stuck fraction Cs(T) of a 1D chain for six mu, averaged over realizations.

Full mode: 4096 blocks, periodic, 25 realizations, mu = 0.5, 1, 2, 4, 8, 16, each
run until its stuck fraction is steady (window 2000, tolerance 0.01; cap T = 10^5).
The paper's claim: the transient grows with mu; late Cs depends weakly on mu.

    python scripts/fig2_transient.py [--quick] [--out-dir media]
"""

import figcommon

import taichi_slider as ts
from taichi_slider.render import paper
from taichi_slider.render.ticks import log_axis


def main():
    args = figcommon.parser(__doc__).parse_args()
    ts.init(args.arch)
    if args.quick:
        size, reps, mus, t_end, until = (
            256,
            4,
            [1.0, 2.0, 4.0],
            200,
            ts.UntilSteady(window=300, tolerance=0.03, t_cap=2000),
        )
    else:
        size, reps, mus, t_end, until = (
            4096,
            25,
            [0.5, 1, 2, 4, 8, 16],
            2000,
            ts.UntilSteady(window=2000, tolerance=0.01, t_cap=1e5),
        )
    fig, ax = paper.figure(figsize=(6.4, 4.2))
    scenes = [
        ts.Scene(
            dim=1,
            size=size,
            bc="periodic",
            mu=mu,
            dt=0.05,
            t_end=t_end,
            realizations=reps,
            seed=1,
            record_interval=5,
        )
        for mu in mus
    ]
    data, rows = paper.transient_curves(ax, scenes, until, args.progress)
    scene = scenes[-1]
    log_axis(ax, "x")
    ax.set_xlabel(r"time $T$ (units of $\sqrt{m/k}$)")
    ax.set_ylabel("stuck fraction $C_s$")
    ax.set_title(f"1D, {size} blocks, {reps} realizations (Fig. 2)")
    ax.legend()
    paper.save(
        fig,
        args.out_dir,
        "fig2_transient",
        data,
        rows,
        {"scene": scene.to_dict(), "until_steady": until.__dict__},
    )


if __name__ == "__main__":
    main()
