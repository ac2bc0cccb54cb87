"""Fig. 7: E_cl / (n+1)^3 against cluster size n, with eq. 19.

E_cl is a cluster's energy in the steady state: its blocks' energies plus the stuck
neighbours' halves of its edge springs (taichi_slider.observe.cluster_energies).
Full mode: 4096 blocks, periodic, 25 realizations, mu = 4, 8, 16, 32 (steady runs
cached in runs/cache, shared with Fig. 6).  The paper's claim: agreement with eq. 19,
E_cl = (n+1)/(16 sin^2(pi/(2(n+1)))), which tends to n^3/(4 pi^2).

    python scripts/fig7_cluster_energy.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.observe import e_cl_theory
from taichi_slider.render import paper


def main():
    args = figcommon.parser(__doc__).parse_args()
    ts.init(args.arch)
    config = paper.CLUSTER_ENERGY_QUICK if args.quick else paper.CLUSTER_ENERGY_FULL
    mus = [4.0, 8.0] if args.quick else [4, 8, 16, 32]
    samples = paper.cluster_samples(
        config, mus, window=0.05, cache_dir=args.cache, progress=args.progress
    )
    fig, ax = paper.figure(figsize=(6.0, 4.2))
    data, rows = paper.energy_panel(
        ax, samples, "cl", e_cl_theory, power=3, n_min=2, equation="eq19"
    )
    ax.axhline(1 / (4 * np.pi**2), color="k", ls=":", lw=1, label=r"$1/(4\pi^2)$")
    ax.set_xlabel("cluster size $n$")
    ax.set_ylabel(r"$E_\mathrm{cl} / (n+1)^3$")
    ax.set_title("cluster energy (Fig. 7)")
    ax.legend(fontsize=8)
    paper.save(fig, args.out_dir, "fig7_cluster_energy", data, rows, config)


if __name__ == "__main__":
    main()
