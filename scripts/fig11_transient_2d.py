"""Fig. 11: stuck fraction Cs(T) of a 64 x 64 array for mu = 0.4 .. 4.

Full mode: 64 x 64, periodic, 8 realizations, mu = 0.4, 0.8, 1, 1.5, 2, 3, 4, each
run until steady (window 2000, tolerance 0.01; cap T = 5 x 10^4).  The paper's claim:
Cs settles near 0.76 over a wide range of mu.

    python scripts/fig11_transient_2d.py [--quick] [--out-dir media]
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
            24,
            2,
            [1.0, 2.0],
            200,
            ts.UntilSteady(window=300, tolerance=0.05, t_cap=1500),
        )
    else:
        size, reps, mus, t_end, until = (
            64,
            8,
            [0.4, 0.8, 1, 1.5, 2, 3, 4],
            2000,
            ts.UntilSteady(window=2000, tolerance=0.01, t_cap=5e4),
        )
    fig, ax = paper.figure(figsize=(6.4, 4.2))
    scenes = [
        ts.Scene(
            dim=2,
            size=size,
            bc="periodic",
            mu=mu,
            dt=0.05,
            t_end=t_end,
            realizations=reps,
            seed=3,
            record_interval=5,
        )
        for mu in mus
    ]
    data, rows = paper.transient_curves(ax, scenes, until, args.progress)
    scene = scenes[-1]
    ax.axhline(0.76, color="k", ls="--", lw=1, label="paper: about 0.76")
    log_axis(ax, "x")
    ax.set_xlabel(r"time $T$ (units of $\sqrt{m/k}$)")
    ax.set_ylabel("stuck fraction $C_s$")
    ax.set_title(f"2D, {size}×{size}, {reps} realizations (Fig. 11)")
    ax.legend(fontsize=8)
    paper.save(
        fig,
        args.out_dir,
        "fig11_transient_2d",
        data,
        rows,
        {"scene": scene.to_dict(), "until_steady": until.__dict__},
    )


if __name__ == "__main__":
    main()
