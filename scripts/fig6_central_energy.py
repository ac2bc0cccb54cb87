"""Fig. 6: E_kem / (n+1)^2 against cluster size n, with eq. 17.

E_kem is the largest kinetic energy of a cluster's central block over an
oscillation: from each steady state, every odd cluster's central block is followed
for ``--window`` time units (several periods) and max V^2/2 taken.  Full mode: 4096
blocks, periodic, 25 realizations, mu = 8, 16, 32 (steady runs cached in runs/cache,
shared with Fig. 7).  The paper's claim: agreement with eq. 17,
E_kem = 1/(8 sin^2(pi/(2(n+1)))), which tends to n^2/(2 pi^2).

    python scripts/fig6_central_energy.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.observe import e_kem_theory
from taichi_slider.render import paper


def main():
    args = figcommon.parser(__doc__).parse_args()
    ts.init(args.arch)
    config = paper.CLUSTER_ENERGY_QUICK if args.quick else paper.CLUSTER_ENERGY_FULL
    mus = [4.0, 8.0] if args.quick else [8, 16, 32]
    samples = paper.cluster_samples(
        config, mus, cache_dir=args.cache, progress=args.progress
    )
    fig, ax = paper.figure(figsize=(6.0, 4.2))
    data, rows = paper.energy_panel(
        ax, samples, "kem", e_kem_theory, power=2, n_min=3, equation="eq17"
    )
    ax.axhline(1 / (2 * np.pi**2), color="k", ls=":", lw=1, label=r"$1/(2\pi^2)$")
    ax.set_xlabel("cluster size $n$ (odd)")
    ax.set_ylabel(r"$E_\mathrm{kem} / (n+1)^2$")
    ax.set_title("central-block energy (Fig. 6)")
    ax.legend(fontsize=8)
    paper.save(fig, args.out_dir, "fig6_central_energy", data, rows, config)


if __name__ == "__main__":
    main()
