"""Figs. 2 and 11: stuck fraction Cs(T) for several mu, averaged over realizations.

Fig. 2 (``--scene fig2``, the default): a 1D chain of 4096 blocks, periodic, 25
realizations, mu = 0.5, 1, 2, 4, 8, 16, each run until its stuck fraction is steady
(window 2000, tolerance 0.01; cap T = 10^5).  The paper's claim: the transient grows
with mu; late Cs depends weakly on mu.

Fig. 11 (``--scene fig11``): a 64 x 64 array, periodic, 8 realizations, mu = 0.4,
0.8, 1, 1.5, 2, 3, 4, each run until steady (window 2000, tolerance 0.01; cap
T = 5 x 10^4).  The paper's claim: Cs settles near 0.76 over a wide range of mu.

The scenes are taichi_slider/scenes/fig2.toml and fig11.toml; another scene file of
their form draws its own figure, written under its [figure] output name.

    python scripts/fig2_transient.py [--scene fig11] [--quick] [--out-dir media]
"""

import sys

import figcommon

import taichi_slider as ts
from taichi_slider.render import paper
from taichi_slider.render.ticks import log_axis


def title(scene: ts.Scene, figure: str) -> str:
    """The plot's title: the lattice, the ensemble and the paper's figure."""
    n, reps = scene.size, scene.realizations
    lattice = f"1D, {n} blocks" if scene.dim == 1 else f"2D, {n}×{n}"
    return f"{lattice}, {reps} realizations ({figure})"


def main(argv=None):
    args = figcommon.parser(__doc__, scene="fig2").parse_args(argv)
    setup = figcommon.setup(args.scene, args.quick)
    name = setup.figure.get("output", setup.source.stem)
    ts.init(args.arch)
    fig, ax = paper.figure(figsize=(6.4, 4.2))
    scenes = [setup.scene.replace(mu=mu) for mu in setup.figure["mu"]]
    data, rows = paper.transient_curves(ax, scenes, setup.until, args.progress)
    paper_cs = setup.figure.get("paper_stuck_fraction")
    if paper_cs is not None:
        ax.axhline(paper_cs, color="k", ls="--", lw=1, label=f"paper: about {paper_cs:g}")
    log_axis(ax, "x")
    ax.set_xlabel(r"time $T$ (units of $\sqrt{m/k}$)")
    ax.set_ylabel("stuck fraction $C_s$")
    ax.set_title(title(setup.scene, setup.figure.get("title", name)))
    # One more entry with the paper's line: a smaller legend.
    ax.legend(**({} if paper_cs is None else {"fontsize": 8}))
    paper.save(
        fig,
        args.out_dir,
        name,
        data,
        rows,
        {"scene": scenes[-1].to_dict(), "until_steady": setup.until.__dict__},
    )


if __name__ == "__main__":
    main(sys.argv[1:])
