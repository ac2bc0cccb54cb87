"""Speed against accuracy: every integrator, dtype and time step, measured.

For each integrator (verlet, rk4), dtype (f64, f32) and a ladder of ``dt`` it measures

1. **random start** (1D, 4096 blocks, periodic, mu = 2, T = 2000, 8 realizations, the
   same seeds for every setting): stepping wall time, the relative energy change
   ``max_r |E(T)/E(0) - 1|``, the steady stuck fraction ``Cs_f`` (mean of ``Cs`` over
   the last quarter of the run) and the transient length (first time the 20-unit
   running mean of ``Cs`` is within 0.02 of ``Cs_f``), each as a paired difference
   against the finest setting (rk4, f64, smallest dt) with its standard error over the
   realizations: a difference is *significant* only beyond three standard errors
   (with some 25 comparisons, two would flag one or two by chance);
2. **exact mode** (1D fixed chain of 16 with the 8-block cluster mode of docs/MODEL.md):
   phase and amplitude error of the mode after T = 10^4;
3. the **exact** (semianalytical) integrator on the random start, one realization:
   its energy change and cost (it is the reference the others are measured against).

It prints the tables (markdown, for docs/BENCHMARKS.md), writes the raw numbers to
``--json`` and the error-against-cost plot (Pareto front) to
``out/accuracy_pareto.png`` (``--plot media/accuracy_pareto.png`` refreshes the committed one), and derives recommended settings per use:

* quick look: the cheapest setting with energy change < 1e-2 whose ``Cs_f`` is not
  significantly different from the finest;
* figure: the cheapest with energy change < 1e-3 and neither ``Cs_f`` nor the
  transient length significantly different;
* publication: the cheapest with energy change < 1e-6.

Timings within 10% of the cheapest count as equal; among those, f64 (the more
precise) is preferred, then the larger dt.

    python bench/accuracy.py                 # everything (20-25 minutes here)
    python bench/accuracy.py --quick         # 512 blocks, T = 200, 2 realizations
    python bench/accuracy.py --skip-exact    # without part 3 (the slow one)
    python bench/accuracy.py --from-json bench/results/accuracy.json   # re-derive

Times are the engine's stepping seconds (compilation excluded; the exact solver has
none), on whatever machine runs this: compare ratios, not absolute figures.
"""

import argparse
import json
import math
import platform
import sys
import warnings
from pathlib import Path

import numpy as np
from common import Stopwatch, machine

import taichi_slider as ts
from taichi_slider.observe.steady import transient_length
from taichi_slider.run.simulate import AccuracyWarning

LADDER = (0.4, 0.2, 0.1, 0.05, 0.025, 0.0125)
SETTINGS = [(integ, dtype) for integ in ("verlet", "rk4") for dtype in ("f64", "f32")]
REFERENCE = ("rk4", "f64", min(LADDER))
SIGNIFICANT = 3.0  # standard errors
TIE = 1.10  # timings within 10% are equal


def random_start(args, integrator, dtype, dt):
    scene = ts.Scene(
        dim=1,
        size=args.size,
        bc="periodic",
        mu=2.0,
        dt=dt,
        t_end=args.t_end,
        realizations=args.realizations if integrator != "exact" else 1,
        seed=0,
        integrator=integrator,
        dtype=dtype,
        record_interval=max(dt, 2.0) if integrator != "exact" else 2.0,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        run = ts.simulate(scene)
    t = run.t
    cs_f = run.cs_f
    trans = np.array([transient_length(t, s, c) for s, c in zip(run.stuck_fraction, cs_f)])
    return {
        "integrator": integrator,
        "dtype": dtype,
        "dt": dt,
        "seconds": run.stepping_seconds,
        "compile_seconds": run.info.get("compile_seconds"),
        "energy_change": run.energy_relative_change,
        "energy_excursion": run.energy_relative_excursion,
        "stuck_final": cs_f.tolist(),
        "transient": trans.tolist(),
        "events": run.info.get("events"),
    }


def mode_errors(args, integrator, dtype, ladder):
    """Phase and amplitude error of the exact 8-block mode after ``args.mode_t``."""
    scene = ts.Scene(
        dim=1,
        size=16,
        bc="fixed",
        initial="mode",
        mode_size=8,
        dt=ladder[0],
        t_end=args.mode_t,
        integrator=integrator,
        dtype=dtype,
    )
    omega = ts.mode_frequency(scene)
    shape = np.asarray(ts.mode_shape(scene), dtype=np.float64).reshape(-1)
    norm = float(shape @ shape)
    state = ts.initial_state(scene)
    engine = ts.run.make_engine(scene, state=state)
    out = []
    for dt in ladder:
        engine.set_state(state, dt=dt)
        steps = int(round(args.mode_t / dt))
        # Advance in chunks short enough for the phase error to grow by < pi in one,
        # so that the accumulated phase error is followed (unwrapped) past 2 pi.
        chunk = max(1, int(round(2.0 / dt)))
        error, done, seconds = 0.0, 0, 0.0
        while done < steps:
            n = min(chunk, steps - done)
            with Stopwatch() as watch:
                engine.advance(n)
            seconds += watch.seconds
            done += n
            final = engine.get_state()
            q = float(final.x[0] @ shape) / norm  # modal amplitude, from 1
            p = float(final.v[0] @ shape) / norm
            wrapped = math.atan2(-p / omega, q) - omega * done * dt
            error += (wrapped - error + math.pi) % (2 * math.pi) - math.pi
        out.append(
            {
                "integrator": integrator,
                "dtype": dtype,
                "dt": dt,
                "t": done * dt,
                "phase_error": error,
                "amplitude_error": math.hypot(q, p / omega) - 1.0,
                "seconds": seconds,
                "stuck_blocks": int((~final.slipping).sum()),
            }
        )
    return out


def paired(rows, key, reference):
    """Mean paired difference against ``reference`` and its standard error."""
    base = np.array(reference[key])
    for row in rows:
        d = np.array(row[key]) - base[: len(row[key])]
        d = d[np.isfinite(d)]
        row[key + "_diff"] = float(d.mean()) if d.size else math.nan
        row[key + "_se"] = (
            float(d.std(ddof=1) / math.sqrt(d.size)) if d.size > 1 else math.nan
        )
        row[key + "_significant"] = bool(
            d.size > 1 and abs(d.mean()) > SIGNIFICANT * row[key + "_se"]
        )


def recommend(rows):
    candidates = [r for r in rows if r["integrator"] != "exact"]
    rules = {
        "quick look": lambda r: (
            r["energy_change"] < 1e-2 and not r["stuck_final_significant"]
        ),
        "figure": lambda r: (
            r["energy_change"] < 1e-3
            and not r["stuck_final_significant"]
            and not r["transient_significant"]
        ),
        "publication": lambda r: r["energy_change"] < 1e-6,
    }
    out = {}
    for use, ok in rules.items():
        good = (
            [r for r in rows if ok(r)]
            if use == "publication"
            else [r for r in candidates if ok(r)]
        )
        if not good:
            out[use] = None
            continue
        cheapest = min(r["seconds"] for r in good)
        tied = [r for r in good if r["seconds"] <= TIE * cheapest]
        out[use] = min(tied, key=lambda r: (r["dtype"] != "f64", -r["dt"], r["seconds"]))
    return out


def pareto(rows, key):
    """Rows not dominated in (seconds, key)."""
    front = []
    for r in sorted(rows, key=lambda r: (r["seconds"], r[key])):
        if not front or r[key] < front[-1][key]:
            front.append(r)
    return front


#: Line styles of the plot: one colour per integrator; f64 filled circles on solid
#: lines, f32 open squares on dashed lines, drawn above, so that where the two
#: coincide (verlet) both stay visible.
STYLES = {
    ("verlet", "f64"): dict(color="C0", marker="o", ls="-", ms=4, zorder=3),
    ("verlet", "f32"): dict(color="C0", marker="s", ls="--", ms=8, mfc="none", zorder=4),
    ("rk4", "f64"): dict(color="C3", marker="o", ls="-", ms=4, zorder=3),
    ("rk4", "f32"): dict(color="C3", marker="s", ls="--", ms=8, mfc="none", zorder=4),
}
#: Where the dt labels go, per integrator: offset in points and alignment.  The
#: ladders fall to the right, so below-left and above-right of a point are clear;
#: verlet's go below-left, rk4's above-right (its f32 points sit right of it, level).
LABEL_PLACES = {
    "verlet": dict(xytext=(-6, -6), ha="right", va="top"),
    "rk4": dict(xytext=(5, 6), ha="left", va="bottom"),
}


def plot(rows, modes, path):
    from matplotlib.figure import Figure

    from taichi_slider.render.ticks import log_axis

    fig = Figure(figsize=(12, 4.8))
    axes = fig.subplots(1, 2)
    ax = axes[0]
    for (integ, dtype), style in STYLES.items():
        sel = [r for r in rows if r["integrator"] == integ and r["dtype"] == dtype]
        ax.plot(
            [r["seconds"] for r in sel],
            [max(r["energy_change"], 1e-16) for r in sel],
            label=f"{integ} {dtype}",
            **style,
        )
        if dtype == "f64":  # one label per dt: the f32 point of a dt sits beside it
            for r in sel:
                ax.annotate(
                    f"{r['dt']:g}",
                    (r["seconds"], max(r["energy_change"], 1e-16)),
                    fontsize=8,
                    color=style["color"],
                    textcoords="offset points",
                    bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.5),
                    zorder=5,
                    **LABEL_PLACES[integ],
                )
    exact = [r for r in rows if r["integrator"] == "exact"]
    for r in exact:
        ax.plot(
            [r["seconds"]],
            [max(r["energy_change"], 1e-16)],
            "k*",
            ms=10,
            label="exact (1 realization)",
        )
    front = pareto(rows, "energy_change")
    ax.plot(
        [r["seconds"] for r in front],
        [max(r["energy_change"], 1e-16) for r in front],
        "-",
        color="0.6",
        lw=6,
        alpha=0.35,
        zorder=0,
        label="Pareto front",
    )
    ax.axhline(1e-6, color="0.4", ls=":", lw=1)
    ax.set(
        xlabel="stepping wall time (s)",
        ylabel="relative energy change |E(T)/E(0) − 1|",
        title=f"random start, 1D {rows[0]['size']} periodic, μ = 2, T = {rows[0]['t_end']:g}"
        "\n(numbers: dt)",
    )
    log_axis(ax, "x")
    log_axis(ax, "y")
    ax.legend(fontsize=8)
    ax = axes[1]
    for (integ, dtype), style in STYLES.items():
        sel = [m for m in modes if m["integrator"] == integ and m["dtype"] == dtype]
        ax.plot(
            [m["dt"] for m in sel],
            [max(abs(m["phase_error"]), 1e-16) for m in sel],
            label=f"{integ} {dtype} phase",
            **style,
        )
        ax.plot(
            [m["dt"] for m in sel],
            [max(abs(m["amplitude_error"]), 1e-16) for m in sel],
            **dict(style, ls=":", alpha=0.6, ms=style["ms"] * 0.75),
            label=f"{integ} {dtype} amplitude",
        )
    ax.set(
        xlabel="time step dt",
        ylabel=f"|error| after T = {modes[0]['t']:g}",
        title="exact 8-block cluster mode (phase in rad)",
    )
    dts = sorted({m["dt"] for m in modes if m["integrator"] != "exact"})
    log_axis(ax, "x", ticks=dts)
    log_axis(ax, "y")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, metadata={"Software": "bench/accuracy.py"})


def fmt_diff(row, key, digits):
    d, se = row[key + "_diff"], row[key + "_se"]
    if not np.isfinite(d):
        return "-"
    star = " *" if row[key + "_significant"] else ""
    return f"{d:+.{digits}f} ± {se:.{digits}f}{star}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--skip-exact", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument(
        "--plot",
        type=Path,
        default=Path("out/accuracy_pareto.png"),
        help="where the plot goes (media/accuracy_pareto.png to refresh the committed one)",
    )
    parser.add_argument(
        "--from-json",
        type=Path,
        default=None,
        help="re-derive tables, recommendations and plot from a saved run",
    )
    args = parser.parse_args(argv)
    args.size, args.t_end, args.realizations, args.mode_t = (
        (512, 200.0, 2, 1000.0) if args.quick else (4096, 2000.0, 8, 1.0e4)
    )
    if args.from_json:
        saved = json.loads(args.from_json.read_text())
        rows, modes = saved["random_start"], saved["mode"]
        args.size, args.t_end = rows[0]["size"], rows[0]["t_end"]
        args.realizations = len(rows[0]["stuck_final"])
        args.mode_t = modes[0]["t"]
        args.machine = saved.get("machine")
    else:
        rows, modes = measure(args)
    return report(args, rows, modes)


def measure(args):
    ts.init("cpu")
    rows, modes = [], []
    for integ, dtype in SETTINGS:
        for dt in LADDER:
            row = random_start(args, integ, dtype, dt)
            row.update(size=args.size, t_end=args.t_end)
            rows.append(row)
            print(
                f"{integ:6s} {dtype} dt={dt:<7g} {row['seconds']:8.2f} s  "
                f"dE={row['energy_change']:.2e}  Cs_f={np.mean(row['stuck_final']):.4f}",
                flush=True,
            )
        modes += mode_errors(args, integ, dtype, LADDER)
    modes += mode_errors(args, "exact", "f64", (1.0,))
    if not args.skip_exact:
        row = random_start(args, "exact", "f64", 1.0)
        row.update(size=args.size, t_end=args.t_end)
        rows.append(row)
        print(
            f"exact  f64 {row['seconds']:8.2f} s  dE={row['energy_change']:.2e}  "
            f"events={row['events']}",
            flush=True,
        )
    return rows, modes


def report(args, rows, modes):
    reference = next(r for r in rows if (r["integrator"], r["dtype"], r["dt"]) == REFERENCE)
    paired(rows, "stuck_final", reference)
    paired(rows, "transient", reference)
    best = recommend(rows)

    print(
        f"\n### Random start: 1D {args.size} periodic, mu = 2, T = {args.t_end:g}, "
        f"{args.realizations} realizations (exact: 1)\n"
    )
    print(
        "| integrator | dtype | dt | stepping s | energy change | Cs_f - ref | "
        "transient - ref |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        dt = "-" if r["integrator"] == "exact" else f"{r['dt']:g}"
        print(
            f"| {r['integrator']} | {r['dtype']} | {dt} | {r['seconds']:.2f} | "
            f"{r['energy_change']:.2e} | {fmt_diff(r, 'stuck_final', 4)} | "
            f"{fmt_diff(r, 'transient', 1)} |"
        )
    print(
        f"\nref = {REFERENCE[0]} {REFERENCE[1]} dt = {REFERENCE[2]:g}: Cs_f = "
        f"{np.mean(reference['stuck_final']):.4f}, transient "
        f"{np.nanmean(reference['transient']):.0f}; * = beyond {SIGNIFICANT:g} standard errors"
    )
    print(f"\n### Exact 8-block mode (1D fixed, 16 blocks), T = {args.mode_t:g}\n")
    print("| integrator | dtype | dt | phase error (rad) | amplitude error | wall s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for m in modes:
        print(
            f"| {m['integrator']} | {m['dtype']} | {m['dt']:g} | {m['phase_error']:+.2e} | "
            f"{m['amplitude_error']:+.2e} | {m['seconds']:.2f} |"
        )
    print("\n### Recommended\n")
    for use, r in best.items():
        if r is None:
            print(f"- {use}: none of the settings qualifies")
        else:
            dt = "" if r["integrator"] == "exact" else f", dt = {r['dt']:g}"
            print(
                f"- {use}: {r['integrator']} {r['dtype']}{dt} ({r['seconds']:.1f} s, "
                f"energy change {r['energy_change']:.1e})"
            )
    plot(rows, modes, args.plot)
    print(f"\nplot: {args.plot}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                {
                    "machine": getattr(args, "machine", None) or machine(),
                    "python": platform.python_version(),
                    "quick": args.quick,
                    "random_start": rows,
                    "mode": modes,
                    "recommended": {
                        k: (
                            None
                            if v is None
                            else {
                                "integrator": v["integrator"],
                                "dtype": v["dtype"],
                                "dt": v["dt"],
                            }
                        )
                        for k, v in best.items()
                    },
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
