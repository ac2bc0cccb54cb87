"""Fig. 4: steady-state energy E_i and velocity V_i along a chain, mu = 1 and 8.

Full mode: 256 blocks, periodic, one realization per mu, run until steady (window
2000, tolerance 0.02; cap T = 10^5), then E_i (MODEL.md's block energy) and V_i at
that moment.  The paper's claim: standing waves, adjacent blocks 180 degrees out of
phase, peak energy growing with cluster size.  The scene:
taichi_slider/scenes/fig4.toml.

    python scripts/fig4_profiles.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.model.lattice import block_energy
from taichi_slider.observe import label_lattice
from taichi_slider.render import paper


def main():
    args = figcommon.parser(__doc__, scene="fig4").parse_args()
    setup = figcommon.setup(args.scene, args.quick)
    ts.init(args.arch)
    mus, until = setup.figure["mu"], setup.until
    fig, axes = paper.figure(2, len(mus), figsize=(10, 5.2), sharex=True)
    data, rows = {}, []
    for col, mu in enumerate(mus):
        scene = setup.scene.replace(mu=mu)
        run = paper.steady_run(scene, until, args.cache, progress=args.progress)
        x, v, slipping = run.state.x, run.state.v, run.state.slipping
        energy = block_energy(x, v, scene.bc, scene.dim)[0]
        labels, k = label_lattice(slipping[0], scene.bc)
        # Adjacent slipping blocks of a cluster move in antiphase (V_i V_i+1 < 0).
        pairs = (labels[:-1] > 0) & (labels[:-1] == labels[1:]) & (v[0, :-1] != 0)
        antiphase = (
            float(np.mean(v[0, :-1][pairs] * v[0, 1:][pairs] < 0))
            if pairs.any()
            else float("nan")
        )
        axes[0, col].bar(np.arange(scene.size), energy, width=1.0)
        axes[1, col].bar(np.arange(scene.size), v[0], width=1.0, color="C1")
        axes[0, col].set_title(
            f"μ = {mu:g}, T = {run.t[-1]:g}"
            + ("" if run.info["steady"]["reached"] else " (not steady)")
        )
        data[f"energy_mu{mu:g}"], data[f"v_mu{mu:g}"] = energy, v[0]
        rows.append(
            dict(
                mu=mu,
                clusters=k,
                peak_energy=float(energy.max()),
                adjacent_antiphase_fraction=antiphase,
                steady=run.info["steady"]["reached"],
                t=float(run.t[-1]),
            )
        )
        print(rows[-1], flush=True)
    axes[0, 0].set_ylabel(r"block energy $E_i$ ($f_s^2/k$)")
    axes[1, 0].set_ylabel(r"velocity $V_i$ ($f_s/\sqrt{km}$)")
    for ax in axes[1]:
        ax.set_xlabel("block $i$")
    paper.save(
        fig, args.out_dir, "fig4_profiles", data, rows, {"until_steady": until.__dict__}
    )


if __name__ == "__main__":
    main()
