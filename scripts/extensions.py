"""Beyond the paper: driver plate and dynamic friction (docs/EXTENSIONS.md).

Three sweeps on the 1D chain of taichi_slider/scenes/extensions.toml (4096 blocks,
periodic, mu = 2, verlet dt = 0.05):

* stationary plate, ``k_plate`` in 0 .. 1: stuck fraction Cs(T), its late value
  Cs_f (last quarter) and the mean cluster size of the final state;
* moving plate, ``k_plate = 0.1``, ``v_plate`` in 0 .. 0.1: cluster lifetimes
  (:class:`taichi_slider.observe.ClusterLifetimes`, flags sampled every 0.5 over
  the second half of the run, half the realizations),
  Cs(T) and the energy E(T)/E(0) that the plate's work feeds;
* dynamic friction, ``f_dynamic`` in 0 .. 0.3: Cs(T) and the energy decay E(T)/E(0).

Every run's energy balance ``E - E0 - W + D`` is reported relative to E(0).
Writes ``extensions.png`` (+ .csv, .json, .npz) into ``--out-dir``.

    python scripts/extensions.py            # about 10 minutes on 2 cores
    python scripts/extensions.py --quick    # seconds: small lattice, short runs
"""

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider.observe import (
    ClusterLifetimes,
    cluster_sizes,
    mean_cluster_size,
)
from taichi_slider.render import paper


def run_scene(scene, progress, tracker=None, track_from=0.0):
    def observe(engine):
        if engine.time >= track_from:
            tracker.update(engine.time, engine.get_slipping())

    return ts.simulate(
        scene, progress=progress, on_record=observe if tracker is not None else None
    )


def main(argv=None):
    args = figcommon.parser(__doc__, scene="extensions").parse_args(argv)
    setup = figcommon.setup(args.scene, args.quick)
    ts.init(args.arch)
    base = setup.scene
    size, t_end, reps = base.size, base.t_end, base.realizations
    ks, vs, fs = (setup.figure[k] for k in ("k_plate", "v_plate", "f_dynamic"))
    fig, axes = paper.figure(2, 3, figsize=(15, 8))
    data, rows = {}, []

    def row(kind, value, run, **extra):
        cs = run.cs_f
        r = dict(
            sweep=kind,
            value=value,
            cs_f=round(float(cs.mean()), 4),
            cs_f_std=round(float(cs.std()), 4),
            energy_final_over_initial=round(
                float((run.energy[:, -1] / run.energy[:, 0]).mean()), 4
            ),
            balance_error=float(f"{run.energy_balance_error:.2e}"),
            wall_seconds=round(run.wall_seconds, 1),
            **extra,
        )
        rows.append(r)
        print(r, flush=True)
        return r

    # (a, b) stationary plate
    summary = []
    for k in ks:
        run = run_scene(base.replace(k_plate=k), args.progress)
        mean_size = mean_cluster_size(cluster_sizes(run.state.slipping, base.bc))
        r = row("k_plate", k, run, mean_cluster_size=round(mean_size, 2))
        summary.append((k, r["cs_f"], r["cs_f_std"], mean_size))
        axes[0, 0].plot(run.t, run.stuck_fraction.mean(axis=0), label=f"k = {k:g}")
        data[f"k{k:g}_t"], data[f"k{k:g}_cs"] = run.t, run.stuck_fraction
    axes[0, 0].set(xlabel="T", ylabel="stuck fraction Cs", title="stationary plate")
    axes[0, 0].legend(fontsize=7)
    k_arr = np.array(summary)
    ax = axes[0, 1]
    ax.errorbar(
        np.maximum(k_arr[:, 0], 1e-3), k_arr[:, 1], k_arr[:, 2], fmt="o-", label="Cs_f"
    )
    ax.set(
        xscale="log",
        xlabel="k_plate (0 drawn at 1e-3)",
        ylabel="Cs_f",
        title="late stuck fraction and mean cluster size",
    )
    twin = ax.twinx()
    twin.plot(np.maximum(k_arr[:, 0], 1e-3), k_arr[:, 3], "s--", color="C1")
    twin.set_ylabel("mean cluster size (blocks)", color="C1")

    # (c, d) moving plate
    # Lifetimes are followed over the second half of the run, past the transient.
    moving = base.replace(**setup.figure["moving"], realizations=max(1, reps // 2))
    life = []
    for v in vs:
        tracker = ClusterLifetimes(base.bc)
        run = run_scene(moving.replace(v_plate=v), args.progress, tracker, t_end / 2)
        lifetimes, ages = tracker.lifetimes(), tracker.ages()
        mean_life = float(lifetimes.mean()) if lifetimes.size else float("nan")
        row(
            "v_plate",
            v,
            run,
            clusters_ended=int(lifetimes.size),
            lifetime_mean=round(mean_life, 2),
            lifetime_median=round(float(np.median(lifetimes)), 2)
            if lifetimes.size
            else None,
            still_alive=int(ages.size),
            alive_age_mean=round(float(ages.mean()), 1) if ages.size else None,
        )
        life.append((v, mean_life))
        axes[1, 0].plot(
            run.t, (run.energy / run.energy[:, :1]).mean(axis=0), label=f"v = {v:g}"
        )
        data[f"v{v:g}_t"], data[f"v{v:g}_energy"] = run.t, run.energy
        data[f"v{v:g}_lifetimes"] = lifetimes
    life = np.array(life)
    ax = axes[0, 2]
    ax.plot(np.maximum(life[:, 0], 1e-4), life[:, 1], "o-")
    ax.set(
        xscale="log",
        yscale="log",
        xlabel="v_plate (0 drawn at 1e-4)",
        ylabel="mean cluster lifetime (T)",
        title=f"moving plate, k = {moving.k_plate:g}: cluster lifetimes, 2nd half",
    )
    axes[1, 0].set(
        xlabel="T",
        ylabel="E(T) / E(0)",
        yscale="log",
        title="moving plate: energy fed by the plate's work",
    )
    axes[1, 0].legend(fontsize=7)

    # (e, f) dynamic friction
    for f in fs:
        run = run_scene(base.replace(f_dynamic=f), args.progress)
        e = (run.energy / run.energy[:, :1]).mean(axis=0)
        half = np.flatnonzero(e <= 0.5)
        row("f_dynamic", f, run, t_half_energy=float(run.t[half[0]]) if half.size else None)
        axes[1, 1].plot(run.t, run.stuck_fraction.mean(axis=0), label=f"f = {f:g}")
        axes[1, 2].plot(run.t, e, label=f"f = {f:g}")
        data[f"f{f:g}_t"], data[f"f{f:g}_cs"] = run.t, run.stuck_fraction
        data[f"f{f:g}_energy"] = run.energy
    axes[1, 1].set(xlabel="T", ylabel="stuck fraction Cs", title="dynamic friction")
    axes[1, 1].legend(fontsize=7)
    axes[1, 2].set(
        xlabel="T",
        ylabel="E(T) / E(0)",
        yscale="log",
        title="dynamic friction: energy decay",
    )
    axes[1, 2].legend(fontsize=7)
    fig.suptitle(
        f"{base.dim}D {size} {base.bc}, μ = {base.mu:g}, {base.integrator} "
        f"dt = {base.dt:g}, {reps} realizations"
    )
    fig.tight_layout()
    paper.save(
        fig,
        args.out_dir,
        "extensions",
        data,
        rows,
        meta=dict(scene=base.to_dict(), k_plate=ks, v_plate=vs, f_dynamic=fs),
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
