"""Figs. 6 and 7: the energies of steady clusters against their size n, with theory.

Fig. 6 (``--scene fig6``, the default): E_kem / (n+1)^2 with eq. 17.  E_kem is the
largest kinetic energy of a cluster's central block over an oscillation: from each
steady state, every odd cluster's central block is followed for ``window`` time
units (several periods) and max V^2/2 taken.  Full mode: 4096 blocks, periodic, 25
realizations, mu = 8, 16, 32.  The paper's claim: agreement with eq. 17,
E_kem = 1/(8 sin^2(pi/(2(n+1)))), which tends to n^2/(2 pi^2).

Fig. 7 (``--scene fig7``): E_cl / (n+1)^3 with eq. 19.  E_cl is a cluster's energy
in the steady state: its blocks' energies plus the stuck neighbours' halves of its
edge springs (taichi_slider.observe.cluster_energies).  Full mode: mu = 4, 8, 16, 32.
The paper's claim: agreement with eq. 19, E_cl = (n+1)/(16 sin^2(pi/(2(n+1)))),
which tends to n^3/(4 pi^2).

The scenes are taichi_slider/scenes/fig6.toml and fig7.toml, one scene: the steady
runs are cached in runs/cache and shared.

    python scripts/fig6_central_energy.py [--scene fig7] [--quick] [--out-dir media]
"""

import sys
from collections.abc import Callable
from dataclasses import dataclass

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.observe import e_cl_theory, e_kem_theory
from taichi_slider.render import paper


@dataclass(frozen=True)
class Panel:
    """How one energy is drawn: ``theory(n)``, the power of ``n + 1`` it is divided
    by, the smallest size shown, the equation's key in the data, the large-n limit
    of the scaled energy and the axes' labels."""

    theory: Callable
    power: int
    n_min: int
    equation: str
    limit: float
    limit_label: str
    xlabel: str
    ylabel: str
    title: str


#: The panels by ``[figure] energy``: the central block's (Fig. 6), the cluster's
#: (Fig. 7).
PANELS = {
    "kem": Panel(
        e_kem_theory,
        2,
        3,
        "eq17",
        1 / (2 * np.pi**2),
        r"$1/(2\pi^2)$",
        "cluster size $n$ (odd)",
        r"$E_\mathrm{kem} / (n+1)^2$",
        "central-block energy (Fig. 6)",
    ),
    "cl": Panel(
        e_cl_theory,
        3,
        2,
        "eq19",
        1 / (4 * np.pi**2),
        r"$1/(4\pi^2)$",
        "cluster size $n$",
        r"$E_\mathrm{cl} / (n+1)^3$",
        "cluster energy (Fig. 7)",
    ),
}


def main(argv=None):
    args = figcommon.parser(__doc__, scene="fig6").parse_args(argv)
    setup = figcommon.setup(args.scene, args.quick)
    energy = setup.figure["energy"]
    panel = PANELS[energy]
    ts.init(args.arch)
    config = figcommon.chain_config(setup)
    samples = paper.cluster_samples(
        config,
        setup.figure["mu"],
        window=setup.figure["window"],
        cache_dir=args.cache,
        progress=args.progress,
    )
    fig, ax = paper.figure(figsize=(6.0, 4.2))
    data, rows = paper.energy_panel(
        ax,
        samples,
        energy,
        panel.theory,
        power=panel.power,
        n_min=panel.n_min,
        equation=panel.equation,
    )
    ax.axhline(panel.limit, color="k", ls=":", lw=1, label=panel.limit_label)
    ax.set_xlabel(panel.xlabel)
    ax.set_ylabel(panel.ylabel)
    ax.set_title(panel.title)
    ax.legend(fontsize=8)
    paper.save(fig, args.out_dir, setup.figure["output"], data, rows, config)


if __name__ == "__main__":
    main(sys.argv[1:])
