"""Fig. 8: distribution of cluster sizes f(n) in the steady state, 1D.

Full mode: 4096 blocks, periodic, 25 realizations, mu = 0.5, 1, 2, 4, each run until
steady (window 2000, tolerance 0.01, cap T = 10^5; runs are cached in runs/cache and
shared with Fig. 9).  Both readings of f(n) are written: the number of clusters of
size n and the number of blocks they hold (n times that), per realization.  The
paper's claim: a well-defined size holds most slipping blocks and grows with mu.
The scene: taichi_slider/scenes/fig8.toml.

    python scripts/fig8_cluster_sizes.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.observe import mean_cluster_size, size_distribution
from taichi_slider.render import paper


def main():
    args = figcommon.parser(__doc__, scene="fig8").parse_args()
    setup = figcommon.setup(args.scene, args.quick)
    ts.init(args.arch)
    config = figcommon.chain_config(setup, with_mu=True)
    fig, (top, bottom) = paper.figure(2, 1, figsize=(6.4, 6.4), sharex=True)
    data, rows = {}, []
    for mu, sizes, run in paper.steady_sizes(
        config, cache_dir=args.cache, progress=args.progress
    ):
        n, clusters, blocks = size_distribution(sizes)
        top.plot(n, blocks, label=f"μ = {mu:g}")
        bottom.plot(n, clusters, label=f"μ = {mu:g}")
        data[f"n_mu{mu:g}"], data[f"clusters_mu{mu:g}"], data[f"blocks_mu{mu:g}"] = (
            n,
            clusters,
            blocks,
        )
        rows.append(
            dict(
                mu=mu,
                steady=run.info["steady"]["reached"],
                mean_size=mean_cluster_size(sizes),
                mode_size_by_blocks=int(n[np.argmax(blocks)]),
                mode_size_by_clusters=int(n[np.argmax(clusters)]),
                t_final=float(run.t[-1]),
            )
        )
        print(rows[-1], flush=True)
    top.set_ylabel("blocks in clusters of size $n$")
    bottom.set_ylabel("clusters of size $n$")
    bottom.set_xlabel("cluster size $n$ (blocks)")
    top.set_title(
        f"1D, {config['size']} blocks, {config['realizations']} realizations "
        "(Fig. 8), per realization"
    )
    top.legend()
    paper.save(fig, args.out_dir, "fig8_cluster_sizes", data, rows, config)


if __name__ == "__main__":
    main()
