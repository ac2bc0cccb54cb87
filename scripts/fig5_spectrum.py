"""Fig. 5: power spectrum of an inner block's velocity in steady clusters of 22 and 32.

Full mode: 4096 blocks, periodic, 25 realizations, mu = 8, run until steady (cached
in runs/cache, shared with Figs. 6 and 7 when the criterion matches); the steady
clusters whose sizes are nearest 22 and 32 are followed for 32768 samples 0.1 apart (resolution 0.0019),
and the velocity spectrum of their second block is compared with the lines
omega_l = 2 sin(l pi / (2(n+1))).  The paper's claim: peaks at the omega_l, the
highest (l = n) dominant by an order of magnitude or more.  The scene:
taichi_slider/scenes/fig5.toml.

    python scripts/fig5_spectrum.py [--quick] [--out-dir media]
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.observe import label_lattice, mode_frequencies, velocity_spectrum
from taichi_slider.render import paper


def main():
    args = figcommon.parser(__doc__, scene="fig5").parse_args()
    setup = figcommon.setup(args.scene, args.quick)
    ts.init(args.arch)
    scene, until = setup.scene, setup.until
    size, reps, mu = scene.size, scene.realizations, scene.mu
    wanted, samples = setup.figure["cluster_sizes"], setup.figure["samples"]
    run = paper.steady_run(scene, until, args.cache, progress=args.progress)
    clusters = []  # (size, realization, second block)
    for r in range(reps):
        labels, _ = label_lattice(run.state.slipping[r], scene.bc)
        for lab in range(1, labels.max() + 1):
            idx = np.flatnonzero(labels == lab)
            if idx[0] == 0 and idx[-1] == size - 1:
                continue  # keep it simple: skip runs through the seam
            clusters.append((idx.size, r, int(idx[1]) if idx.size > 1 else int(idx[0])))
    chosen = [min(clusters, key=lambda c: abs(c[0] - n)) for n in wanted]
    engine = ts.make_engine(scene, state=run.state)
    every = setup.figure["sample_steps"]  # steps between samples
    series = np.empty((samples, len(chosen)))
    for s in range(samples):
        engine.advance(every)
        v = engine.get_state().v
        series[s] = [v[r, k] for _, r, k in chosen]
    fig, axes = paper.figure(1, len(chosen), figsize=(10, 3.8))
    data, rows = {}, []
    for ax, (n, r, k), column in zip(axes, chosen, series.T):
        omega, power = velocity_spectrum(column, every * scene.dt)
        lines = mode_frequencies(n)
        ax.semilogy(omega, power, lw=0.8)
        for w in lines:
            ax.axvline(w, color="0.8", lw=0.5, zorder=0)
        ax.set_xlim(0, 2.2)
        ax.set_ylim(power.max() * 1e-8, power.max() * 10)
        ax.set_title(f"cluster of {n} (μ = {mu:g})")
        ax.set_xlabel(r"frequency $\omega$ (units of $\sqrt{k/m}$)")
        top = power[np.argmin(np.abs(omega - lines[-1]))]
        others = [power[np.argmin(np.abs(omega - w))] for w in lines[:-1]]
        rows.append(
            dict(
                n=n,
                realization=r,
                block=k,
                peak_omega=float(omega[np.argmax(power)]),
                omega_n=float(lines[-1]),
                highest_over_next=float(top / max(others)) if others else None,
            )
        )
        data[f"omega_n{n}"], data[f"power_n{n}"] = omega, power
        print(rows[-1], flush=True)
    axes[0].set_ylabel("power spectral density of $V$")
    paper.save(
        fig,
        args.out_dir,
        "fig5_spectrum",
        data,
        rows,
        {"scene": scene.to_dict(), "until_steady": until.__dict__},
    )


if __name__ == "__main__":
    main()
