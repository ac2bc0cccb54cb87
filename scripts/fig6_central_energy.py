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
from taichi_slider.observe import (
    cluster_centres,
    cluster_energies,
    e_kem_theory,
    label_lattice,
)

FULL = dict(
    size=4096, realizations=25, until=dict(window=2000, tolerance=0.01, t_cap=1.5e5)
)
QUICK = dict(size=512, realizations=4, until=dict(window=300, tolerance=0.03, t_cap=3000))


def cluster_samples(args, config, mus, window=12.0):
    """Per mu: arrays (n, E_kem) of odd clusters' central blocks and (n, E_cl) of all
    clusters, from the steady state; plus whether the run was steady."""
    until = ts.UntilSteady(**config["until"])
    out = {}
    for mu in mus:
        scene = ts.Scene(
            dim=1,
            size=config["size"],
            bc="periodic",
            mu=mu,
            dt=0.05,
            t_end=1000,
            realizations=config["realizations"],
            seed=6,
            record_interval=5,
        )
        run = figcommon.steady_run(scene, until, args.cache, progress=args.progress)
        state = run.state
        ecl = cluster_energies(state.x, state.v, state.slipping, "periodic", 1)
        n_cl, e_cl, centres = [], [], []
        for r in range(scene.realizations):
            labels, _ = label_lattice(state.slipping[r], "periodic")
            sizes = np.bincount(labels)[1:]
            for lab, energy in ecl[r].items():
                n_cl.append(sizes[lab - 1])
                e_cl.append(energy)
            for lab, (k,) in cluster_centres(labels).items():
                centres.append((r, k, sizes[lab - 1]))
        engine = ts.Engine(scene, state=state)
        rs = np.array([c[0] for c in centres], int)
        ks = np.array([c[1] for c in centres], int)
        peak = np.zeros(len(centres))
        for _ in range(int(window / scene.dt)):
            engine.advance(1)
            v = engine.get_state().v[rs, ks]
            peak = np.maximum(peak, 0.5 * v * v)
        out[mu] = dict(
            n_kem=np.array([c[2] for c in centres]),
            e_kem=peak,
            n_cl=np.array(n_cl),
            e_cl=np.array(e_cl),
            steady=run.info["steady"]["reached"],
        )
    return out


def energy_panel(ax, samples, key, theory, power, n_min, equation):
    """Plot E_key / (n+1)^power against n for each mu, and the theory curve; return
    the arrays and one row per mu with the median ratio to the theory."""
    data, rows = {}, []
    for mu, s in samples.items():
        n, e = s[f"n_{key}"], s[f"e_{key}"]
        keep = n >= n_min
        ax.plot(
            n[keep],
            e[keep] / (n[keep] + 1) ** power,
            ".",
            ms=4,
            label=f"mu = {mu:g}" + ("" if s["steady"] else " (not steady)"),
        )
        data[f"n_mu{mu:g}"], data[f"e_{key}_mu{mu:g}"] = n, e
        ratio = e[keep] / theory(n[keep])
        rows.append(
            {
                "mu": mu,
                "clusters": int(keep.sum()),
                "steady": s["steady"],
                f"median_ratio_to_{equation}": float(np.median(ratio))
                if keep.any()
                else None,
            }
        )
        print(rows[-1], flush=True)
    grid = np.arange(n_min, max(int(s[f"n_{key}"].max()) for s in samples.values()) + 1)
    ax.plot(
        grid, theory(grid) / (grid + 1) ** power, "k-", lw=1, label=f"eq. {equation[2:]}"
    )
    return data, rows


def main():
    args = figcommon.parser(__doc__).parse_args()
    ts.init(args.arch)
    config = QUICK if args.quick else FULL
    mus = [4.0, 8.0] if args.quick else [8, 16, 32]
    samples = cluster_samples(args, config, mus)
    plt = figcommon.pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    data, rows = energy_panel(
        ax, samples, "kem", e_kem_theory, power=2, n_min=3, equation="eq17"
    )
    ax.axhline(1 / (2 * np.pi**2), color="k", ls=":", lw=1, label="1/(2 pi^2)")
    ax.set_xlabel("cluster size n (odd)")
    ax.set_ylabel("E_kem / (n+1)^2")
    ax.set_title("central-block energy (Fig. 6)")
    ax.legend(fontsize=8)
    figcommon.save(fig, args.out_dir, "fig6_central_energy", data, rows, config)


if __name__ == "__main__":
    main()
