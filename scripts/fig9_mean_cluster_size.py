"""Fig. 9: mean cluster size n-bar against mu, with a fitted power law.

Full mode: the steady runs of Fig. 8 (4096 blocks, 25 realizations; cached in
runs/cache) for mu = 0.5, 1, 2, 4, and 8, 16 as well.  The mean is over clusters
(number-weighted); the block-weighted mean is written beside it.  The scene:
taichi_slider/scenes/fig8.toml (``fig9_mu``).  The paper's claim:
n-bar ~ mu^0.53, theory (eq. 23) mu^0.5.

    python scripts/fig9_mean_cluster_size.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.render import paper
from taichi_slider.render.ticks import log_axis


def main():
    args = figcommon.parser(__doc__, scene="fig8").parse_args()
    setup = figcommon.setup(args.scene, args.quick)
    ts.init(args.arch)
    config = figcommon.chain_config(setup, with_mu=True)
    mus = setup.figure["fig9_mu"]
    rows = []
    for mu, sizes, run in paper.steady_sizes(
        config, mus, cache_dir=args.cache, progress=args.progress
    ):
        flat = np.concatenate(sizes)
        rows.append(
            dict(
                mu=mu,
                steady=run.info["steady"]["reached"],
                mean_size=float(flat.mean()),
                mean_size_by_blocks=float((flat**2).sum() / flat.sum()),
                clusters=int(flat.size),
            )
        )
        print(rows[-1], flush=True)
    mu = np.array([r["mu"] for r in rows], float)
    nbar = np.array([r["mean_size"] for r in rows])
    nbar_b = np.array([r["mean_size_by_blocks"] for r in rows])
    slope, intercept = np.polyfit(np.log(mu), np.log(nbar), 1)
    slope_b, intercept_b = np.polyfit(np.log(mu), np.log(nbar_b), 1)
    fig, ax = paper.figure(figsize=(5.6, 4.2))
    grid = np.geomspace(mu.min(), mu.max(), 50)
    ax.loglog(mu, nbar, "o", label=f"mean over clusters: slope {slope:.2f}")
    ax.loglog(grid, np.exp(intercept) * grid**slope, "C0-", lw=1)
    ax.loglog(mu, nbar_b, "s", label=f"block-weighted: slope {slope_b:.2f}")
    ax.loglog(grid, np.exp(intercept_b) * grid**slope_b, "C1-", lw=1)
    ax.loglog(
        grid,
        np.exp(intercept) * mu.min() ** slope * (grid / mu.min()) ** 0.5,
        "k--",
        lw=1,
        label="slope 0.5 (eq. 23)",
    )
    log_axis(ax, "x")
    log_axis(ax, "y")
    ax.set_xlabel("energy per block μ (eq. 10)")
    ax.set_ylabel(r"mean cluster size $\bar{n}$ (blocks)")
    ax.set_title("1D steady state (Fig. 9); paper: slope 0.53")
    ax.legend(fontsize=8)
    print(f"fitted slope {slope:.3f} (clusters), {slope_b:.3f} (block-weighted)")
    paper.save(
        fig,
        args.out_dir,
        "fig9_mean_cluster_size",
        dict(
            mu=mu,
            mean_size=nbar,
            mean_size_by_blocks=nbar_b,
            slope=slope,
            slope_by_blocks=slope_b,
        ),
        rows,
        dict(config, slope=slope, slope_by_blocks=slope_b),
    )


if __name__ == "__main__":
    main()
