"""What exactness buys in 2D: the steady state with no time step beside Verlet and RK4.

For each ``--mu``, ``--reps`` realizations of Fig. 11's scene (64 x 64 periodic, the
seed of taichi_slider/scenes/fig11.toml) run with velocity Verlet at the figure
level (dt = 0.025) from the random start to ``--t-switch`` (6000 by default: in the
steady state for mu up to 3, docs/REPRODUCTION.md, Fig. 11).  From that one state,
paired by realization, three solvers go on for ``--window`` time units, recording
every time unit:

* ``figure``: velocity Verlet, dt = 0.025 (the figure level, the default);
* ``publication``: RK4, dt = 0.0088 (the publication level in 2D);
* ``exact``: the event-driven exact solver (no time step), as the hybrid
  ``exact_from = t_switch`` runs it after its switch (docs/MODEL.md).

Over the window each gives, per realization, the mean stuck fraction ``Cs_w``, the
stuck fraction at its end, the mean cluster size at its end (Fig. 9's n-bar) and
the energy's relative change.  The table gives, for each pair of solvers, the mean
of the paired differences and its standard error (over realizations), and the
wall time of each.

``--transient`` asks the other question, the bias the MD transient leaves (which the
window above inherits): Fig. 11's ``Cs(T)`` itself, each solver from the same random
start (the realization's seed) to ``--t-end`` (6000: the switch above), recording
every ``--every`` (5) time units.  Per realization: ``Cs`` at T = 10, 100, 1000 and
the end, its mean over the last ``--window`` time units (``cs_late``), the first
time it is halfway from its start to ``cs_late`` (``t_half``: when the transient
rises), n-bar at the end and the energy's change; the table pairs them as above, and
``exactness_2d_transient.png`` in ``--out-dir`` draws the mean ``Cs(T)`` of each
solver and their paired difference (+- 2 standard errors).  The solvers are
``--solvers`` (``figure,exact`` by default; ``publication`` took 3-4 times
``figure``'s wall time in the window's table, docs/LONG_TIME.md).

Resumable: every (mu, realization, solver) piece is written to its own file in
``--out-dir`` when it ends, and a rerun skips the pieces there (a kill loses at most
the piece in progress).  ``--table`` prints the table from what is there.

    python scripts/exactness_2d.py --mu 1 2.5 --reps 16      # 13 min on 2 cores
    python scripts/exactness_2d.py --table                  # the table so far
    python scripts/exactness_2d.py --quick                  # 16 x 16, seconds
    python scripts/exactness_2d.py --transient --mu 1 2.5 --reps 16   # Cs(T), no MD
    python scripts/exactness_2d.py --transient --table      # its table and plot
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import figcommon
import numpy as np

import taichi_slider as ts
from taichi_slider import observe

#: The solvers from the switch on: (integrator, dt) or the exact solver.
SOLVERS = {
    "figure": ("verlet", 0.025),
    "publication": ("rk4", 0.0088),
    "exact": ("exact", None),
}
ROOT = Path(__file__).resolve().parents[1]
PAIRS = (("exact", "figure"), ("exact", "publication"), ("publication", "figure"))
QUANTITIES = ("cs_window", "cs_end", "cluster_size_end", "energy_change")
#: ``--transient``: the times of the table's ``Cs(T)`` (and the end, ``cs_end``).
CHECK_TIMES = (10.0, 100.0, 1000.0)
TRANSIENT_QUANTITIES = (
    *(f"cs_{t:g}" for t in CHECK_TIMES), "cs_end", "cs_late", "t_half",
    "cluster_size_end", "energy_change",
)  # fmt: skip


def base_scene(size: int) -> ts.Scene:
    """Fig. 11's scene (its seed, boundary and size), one realization at a time."""
    scene = figcommon.setup("fig11").scene
    return scene.replace(size=size, dt=0.025, record_interval=1.0, realizations=1)


def piece_path(out: Path, mu: float, rep: int, solver: str, transient=False) -> Path:
    return out / f"{'start-' if transient else ''}mu{mu:g}-r{rep}-{solver}.json"


def solver_scene(scene: ts.Scene, solver: str, t_end: float) -> ts.Scene:
    """``scene`` run by ``solver`` (:data:`SOLVERS`) to ``t_end``."""
    integrator, dt = SOLVERS[solver]
    changes: dict = dict(t_end=t_end, integrator=integrator)
    if dt is not None:
        changes["dt"] = dt
    return scene.replace(**changes)


def write_json(path: Path, data: dict) -> None:
    """Atomically: a piece is there whole or not at all."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def switch_state(scene: ts.Scene, t_switch: float, progress: bool) -> ts.State:
    """Verlet at the figure level from the random start to the switch."""
    return ts.simulate(scene.replace(t_end=t_switch), state=None, progress=progress).state


def run_piece(scene: ts.Scene, solver: str, state: ts.State, window: float,
              t_switch: float, progress: bool) -> dict:  # fmt: skip
    """One solver over the window from the switch's state; the window's numbers."""
    integrator, dt = SOLVERS[solver]
    piece = solver_scene(scene, solver, window)
    began = time.perf_counter()
    run = ts.simulate(piece, state=state, progress=progress and solver)
    seconds = time.perf_counter() - began
    cs = run.stuck_fraction[0]
    sizes = observe.cluster_sizes(run.state.slipping, piece.bc)
    return dict(
        solver=solver,
        integrator=integrator,
        dt=dt,
        t_switch=t_switch,
        window=window,
        cs_window=float(np.mean(cs[1:])),
        cs_end=float(cs[-1]),
        cluster_size_end=float(observe.mean_cluster_size(sizes)),
        energy_change=float(run.energy_relative_change),
        seconds=seconds,
        version=ts.__version__,
    )


def run_transient(scene: ts.Scene, solver: str, args) -> dict:
    """One solver from the random start to ``--t-end``: its ``Cs(T)`` and the
    transient table's numbers."""
    piece = solver_scene(scene, solver, args.t_end).replace(record_interval=args.every)
    began = time.perf_counter()
    run = ts.simulate(piece, progress=args.progress and solver)
    seconds = time.perf_counter() - began
    times = np.asarray(run.t, dtype=float)
    cs = np.asarray(run.stuck_fraction[0], dtype=float)
    late = times > args.t_end - args.window
    sizes = observe.cluster_sizes(run.state.slipping, piece.bc)
    return dict(
        solver=solver,
        integrator=piece.integrator,
        dt=SOLVERS[solver][1],
        t_end=args.t_end,
        window=args.window,
        every=args.every,
        # NaN past the run's end (JSON's NaN, which json reads back)
        **{f"cs_{t:g}": float(np.interp(t, times, cs, right=np.nan)) for t in CHECK_TIMES},
        cs_end=float(cs[-1]),
        cs_late=float(cs[late].mean()),
        cluster_size_end=float(observe.mean_cluster_size(sizes)),
        energy_change=float(run.energy_relative_change),
        events=run.info.get("events", {}),
        seconds=seconds,
        version=ts.__version__,
        times=times.tolist(),
        cs=cs.tolist(),
    )


def check_piece(path: Path, args) -> None:
    """Refuse to resume into a piece made with other settings (it would be mixed
    into the table)."""
    piece = json.loads(path.read_text())
    ours = dict(t_end=args.t_end, window=args.window, every=args.every, size=args.size)
    theirs = {k: piece.get(k) for k in ours}
    if theirs != ours:
        raise SystemExit(
            f"{path} was made with {theirs}, not {ours}: give another --out-dir "
            "(or remove that piece to redo it)"
        )


def compute_transient(args, out: Path) -> None:
    """``--transient``: every missing (mu, realization, solver) piece."""
    ts.init(args.arch)
    for mu in args.mu:
        scene = base_scene(args.size).replace(mu=mu)
        for rep in range(args.reps):
            for solver in args.solvers:
                path = piece_path(out, mu, rep, solver, transient=True)
                if path.exists():
                    check_piece(path, args)
                    continue
                data = run_transient(scene.replace(seed=scene.seed + rep), solver, args)
                data.update(mu=mu, rep=rep, seed=scene.seed + rep, size=args.size)
                write_json(path, data)
                print(
                    f"mu = {mu:g} r{rep} {solver:11s} Cs(1000) {data['cs_1000']:.4f} "
                    f"Cs_late {data['cs_late']:.4f} dE {data['energy_change']:+.1e} "
                    f"{data['seconds']:.0f} s",
                    flush=True,
                )


def half_time(times: list[float], cs: list[float], cs_late: float) -> float:
    """The first recorded time at which ``Cs`` is halfway from its start to
    ``cs_late`` (the transient's rise, Fig. 11); NaN if it never gets there."""
    c = np.asarray(cs)
    half = 0.5 * (c[0] + cs_late)
    up = np.flatnonzero(c >= half if cs_late >= c[0] else c <= half)
    return float(np.asarray(times)[up[0]]) if up.size else float("nan")


def transient_pieces(out: Path) -> dict[float, dict[tuple[int, str], dict]]:
    """The ``--transient`` pieces there, per mu: ``(rep, solver)`` to the piece
    (with its ``t_half``, :func:`half_time`), its ``Cs(T)`` on the grid of
    multiples of ``every`` (a step that does not divide ``every`` records at the
    nearest steps: RK4's 0.0088 at 4.9984, 9.9968, ...; interpolated)."""
    by_mu: dict[float, dict[tuple[int, str], dict]] = {}
    for path in sorted(out.glob("start-mu*-r*-*.json")):
        piece = json.loads(path.read_text())
        piece["t_half"] = half_time(piece["times"], piece["cs"], piece["cs_late"])
        grid = np.arange(0.0, piece["t_end"] + 0.5 * piece["every"], piece["every"])
        piece["cs"] = np.interp(grid, piece["times"], piece["cs"])
        piece["times"] = grid
        by_mu.setdefault(piece["mu"], {})[(piece["rep"], piece["solver"])] = piece
    return by_mu


def paired(by: dict, a: str, b: str, key: str, reps: list[int]) -> tuple[float, float]:
    """Mean and standard error over ``reps`` of ``a``'s ``key`` minus ``b``'s."""
    d = np.array([np.asarray(by[(r, a)][key]) - np.asarray(by[(r, b)][key]) for r in reps])
    se = d.std(axis=0, ddof=1) / np.sqrt(len(d)) if len(d) > 1 else np.nan * d[0]
    return d.mean(axis=0), se


def transient_table(out: Path) -> str:
    """``--transient``'s paired differences so far, per mu (realizations with both
    solvers of a pair done), each solver's means and wall time; the plot of the
    mean ``Cs(T)`` and of the paired difference ``exact - figure``."""
    lines = []
    by_mu = transient_pieces(out)
    for mu, by in sorted(by_mu.items()):
        solvers = [s for s in SOLVERS if any(k[1] == s for k in by)]
        reps_of = {s: sorted(r for r, t in by if t == s) for s in solvers}
        some = next(iter(by.values()))
        lines.append(
            f"mu = {mu:g}: {some['size']} x {some['size']}, from the random start to "
            f"T = {some['t_end']:g}, late window {some['window']:g}"
        )
        for s in solvers:
            reps = reps_of[s]
            means = {
                q: np.mean([by[(r, s)][q] for r in reps]) for q in TRANSIENT_QUANTITIES
            }
            sec = np.mean([by[(r, s)]["seconds"] for r in reps])
            cells = ", ".join(f"{q} {v:.5g}" for q, v in means.items())
            lines.append(f"  {s:11s} ({len(reps)}): {cells}; {sec:.1f} s a realization")
        for a, b in PAIRS:
            reps = sorted(set(reps_of.get(a, [])) & set(reps_of.get(b, [])))
            if not reps:
                continue
            cells = []
            for q in TRANSIENT_QUANTITIES:
                mean, se = paired(by, a, b, q, reps)
                cells.append(f"{q} {mean:+.2e} +- {se:.1e}")
            lines.append(f"  {a} - {b} ({len(reps)}): " + ", ".join(cells))
    if by_mu:
        transient_plot(out, by_mu)
    return "\n".join(lines) if lines else "no finished realization yet"


def transient_plot(out: Path, by_mu: dict) -> Path:
    """The mean ``Cs(T)`` of each solver per mu (top) and the paired differences
    ``exact - figure`` and ``publication - figure`` with +- 2 standard errors
    (bottom), on log T as Fig. 11."""
    from taichi_slider.render import paper
    from taichi_slider.render.ticks import log_axis

    fig, (top, bottom) = paper.figure(2, 1, figsize=(6.4, 6.4), sharex=True)
    colours = dict(zip(sorted(by_mu), ("C0", "C1", "C2", "C3", "C4", "C5")))
    data, rows = {}, []
    for mu, by in sorted(by_mu.items()):
        for s, ls in (("figure", "--"), ("publication", ":"), ("exact", "-")):
            reps = sorted(r for r, t in by if t == s)
            if not reps:
                continue
            t = np.asarray(by[(reps[0], s)]["times"])
            mean = np.mean([by[(r, s)]["cs"] for r in reps], axis=0)
            top.plot(t, mean, ls, color=colours[mu], lw=1.2,
                     label=f"mu = {mu:g}, {s} ({len(reps)})")  # fmt: skip
            data[f"mu{mu:g}_{s}_times"], data[f"mu{mu:g}_{s}_cs"] = t, mean
        for a, ls in (("exact", "-"), ("publication", ":")):
            reps = sorted(r for r, t in by if t == a and (r, "figure") in by)
            if len(reps) < 2:
                continue
            t = np.asarray(by[(reps[0], a)]["times"])
            mean, se = paired(by, a, "figure", "cs", reps)
            bottom.plot(t, mean, ls, color=colours[mu], lw=1,
                        label=f"mu = {mu:g}, {a} ({len(reps)})")  # fmt: skip
            bottom.fill_between(t, mean - 2 * se, mean + 2 * se, color=colours[mu],
                                alpha=0.25 if a == "exact" else 0.12, lw=0)  # fmt: skip
            key = "difference" if a == "exact" else f"{a}_difference"
            data[f"mu{mu:g}_{key}"], data[f"mu{mu:g}_{key}_se"] = mean, se
            rows.append(dict(mu=mu, pair=f"{a} - figure", realizations=len(reps)))
    log_axis(bottom, "x")
    top.set_ylabel("mean stuck fraction $C_s$")
    top.legend(fontsize=7)
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.set_ylabel(r"$C_s$ minus Verlet's (dt 0.025), $\pm 2$ s.e.")
    bottom.set_xlabel(r"time $T$ (units of $\sqrt{m/k}$)")
    bottom.legend(fontsize=7)
    top.set_title("Fig. 11's $C_s(T)$: Verlet (dt 0.025), RK4 (dt 0.0088) and no time step")
    return paper.save(fig, out, "exactness_2d_transient", data, rows, {"pieces": str(out)})


def compute(args, out: Path) -> None:
    ts.init(args.arch)
    for mu in args.mu:
        scene = base_scene(args.size).replace(mu=mu)
        for rep in range(args.reps):
            todo = [s for s in SOLVERS if not piece_path(out, mu, rep, s).exists()]
            if not todo:
                continue
            one = scene.replace(seed=scene.seed + rep)
            state = switch_state(one, args.t_switch, args.progress)
            for solver in todo:
                data = run_piece(one, solver, state, args.window, args.t_switch,
                                 args.progress)  # fmt: skip
                data.update(mu=mu, rep=rep, seed=one.seed, size=args.size)
                write_json(piece_path(out, mu, rep, solver), data)
                print(
                    f"mu = {mu:g} r{rep} {solver:11s} Cs_w {data['cs_window']:.4f} "
                    f"n-bar {data['cluster_size_end']:.1f} dE {data['energy_change']:+.1e} "
                    f"{data['seconds']:.0f} s",
                    flush=True,
                )


def table(out: Path) -> str:
    """The paired differences so far, per mu: mean +- standard error (realizations
    with every solver done), and each solver's mean wall time."""
    pieces = [json.loads(p.read_text()) for p in sorted(out.glob("mu*-r*-*.json"))]
    lines = []
    for mu in sorted({p["mu"] for p in pieces}):
        by = {(p["rep"], p["solver"]): p for p in pieces if p["mu"] == mu}
        reps = sorted({r for r, _ in by if all((r, s) in by for s in SOLVERS)})
        if not reps:
            continue
        first = by[(reps[0], "exact")]
        lines.append(
            f"mu = {mu:g}: {len(reps)} realizations, {first['size']} x {first['size']}, "
            f"switch at T = {first['t_switch']:g}, window {first['window']:g}"
        )
        for s in SOLVERS:
            cs = np.array([by[(r, s)]["cs_window"] for r in reps])
            sec = np.mean([by[(r, s)]["seconds"] for r in reps])
            lines.append(
                f"  {s:11s} Cs_w {cs.mean():.5f} (sd {cs.std(ddof=1):.4f})   "
                f"{sec:.1f} s a realization"
            )
        for a, b in PAIRS:
            cells = []
            for q in QUANTITIES:
                mean, se = paired(by, a, b, q, reps)
                cells.append(f"{q} {mean:+.2e} +- {se:.1e}")
            lines.append(f"  {a} - {b}: " + ", ".join(cells))
    return "\n".join(lines) if lines else "no finished realization yet"


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--mu", type=float, nargs="+", default=[1.0, 2.5])
    p.add_argument("--reps", type=int, default=4)
    p.add_argument("--size", type=int, default=64)
    p.add_argument("--t-switch", type=float, default=6000.0)
    p.add_argument("--window", type=float, default=500.0)
    p.add_argument(
        "--out-dir",
        default=str(ROOT / "runs" / "exactness_2d"),
        help="where the pieces go (default runs/exactness_2d, ignored by git)",
    )
    p.add_argument("--arch", default="cpu")
    p.add_argument(
        "--transient",
        action="store_true",
        help="Cs(T) from the random start to --t-end, each solver (see above)",
    )
    p.add_argument("--t-end", type=float, default=6000.0, help="--transient's end")
    p.add_argument("--every", type=float, default=5.0, help="--transient's record interval")
    p.add_argument(
        "--solvers",
        default="figure,exact",
        help="--transient's solvers, comma-separated: figure, publication, exact",
    )
    p.add_argument("--table", action="store_true", help="print the table and exit")
    p.add_argument("--quick", action="store_true", help="16 x 16, 2 realizations, short")
    p.add_argument("--no-progress", dest="progress", action="store_false")
    args = p.parse_args(argv)
    args.solvers = [s for s in args.solvers.split(",") if s]
    unknown = sorted(set(args.solvers) - set(SOLVERS))
    if unknown or not args.solvers:
        p.error(f"--solvers: some of {', '.join(SOLVERS)}, not {unknown or 'none'}")
    if args.quick:
        args.size, args.reps, args.t_switch, args.window = 16, 2, 100.0, 20.0
        args.t_end, args.every = 200.0, 5.0
        args.mu = args.mu[:1]
        args.out_dir = str(Path(args.out_dir).with_name("exactness_2d_quick"))
    if args.transient and not 0 < args.window <= args.t_end:
        p.error(f"--window must be in (0, --t-end = {args.t_end:g}], not {args.window:g}")
    if args.transient and not 0 < args.every <= args.window:
        p.error(f"--every must be in (0, --window = {args.window:g}], not {args.every:g}")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if args.transient:
        if not args.table:
            compute_transient(args, out)
        print(transient_table(out))
        return
    if not args.table:
        compute(args, out)
    print(table(out))


if __name__ == "__main__":
    main()
