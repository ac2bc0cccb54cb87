"""Huge lattices against the memory-bandwidth limit, same run.

One lattice of 1D 2^20 or 2D 1024 x 1024 blocks, 4 realizations, periodic, mu = 2,
dt = 0.05, from the random start, velocity Verlet and RK4, f64 and f32.  Each
stepping strategy of the engine is timed in interleaved rounds
(``common.interleaved``): ``bands`` (the CPU default for huge lattices: the lattice
cut into one band per thread, all realizations in the lanes of one group) and the
strategies it replaced, ``ensemble`` (one group of realizations per thread: 2 lanes)
and ``lattice`` (a launch per pass).  The machine's limit is measured in the same
run, before and after the rounds: the bandwidth of a copy far larger than the caches
(numpy's, a Taichi kernel's, numba's parallel loop's) or of a kernel updating such an
array in place (Taichi, numba), the largest (read + write counted; numba's
parallel copy was the largest on the development machine), divided by the
bytes a block-update must move at least when the state streams through memory once
per step: x, v, force and flag, each read and written, 64 bytes in f64, 32 in f32
(``bench/throughput.py``'s definition).  The table gives the median and the spread
(min - max) over the rounds of the rate (M block-updates/s) and of its fraction of
that limit.

A lattice whose state fits in the last-level cache is not bound by the memory: on a
machine with a large L3 (480 MiB on the Intel development machine) the 2^20
lattices are such, and they run faster than that limit.  So each scene is also given
against a copy of its own size (the engine's per-block fields, x, v, force, flag and
shift, copied from one half of that many bytes to the other), measured after its
rounds: the limit of a state in whatever cache holds it (the best of the copies and
in-place updates at that size; on the quick scenes' small copies a launch's overhead
weighs, so their fraction of it reads high).

``--giant`` also runs 1D 2^24 and 2D 4096 x 4096 (4 realizations, f64, Verlet and
RK4, the default stepping; their state is larger than the caches) once each and
reports their speed, its fraction of the memory's limit and the process's peak
memory.

    python bench/huge.py                       # everything, about 10 minutes here
    python bench/huge.py --quick               # 2^16 blocks, one round, seconds
    python bench/huge.py --giant --json bench/results/huge.json

Run it on a quiet machine: on a shared one the ratios between strategies hold
better than the fractions.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import taichi as ti
from common import Stopwatch, interleaved, machine_info
from throughput import copy_bandwidth

import taichi_slider as ts
from taichi_slider.solvers.taichi.engine import Engine

SCENES = {
    "1D 2^20 x 4": dict(dim=1, size=1 << 20),
    "2D 1024x1024 x 4": dict(dim=2, size=1024),
}
QUICK = {"1D 2^16 x 4": dict(dim=1, size=1 << 16), "2D 256x256 x 4": dict(dim=2, size=256)}
GIANT = {
    "1D 2^24 x 4": dict(dim=1, size=1 << 24),
    "2D 4096x4096 x 4": dict(dim=2, size=4096),
}
STRATEGIES = ("bands", "ensemble", "lattice")
BYTES_PER_UPDATE = {"f64": 64, "f32": 32}


def scene_of(lattice: dict, dtype: str, integrator: str) -> ts.Scene:
    return ts.Scene(
        bc="periodic",
        mu=2.0,
        dt=0.05,
        realizations=4,
        seed=0,
        dtype=dtype,
        integrator=integrator,
        **lattice,
    )


def rate_of(engine: Engine, steps: int) -> float:
    """Block-updates per second of ``steps`` steps of ``engine``."""
    with Stopwatch() as watch:
        engine.advance(steps)
    return steps * engine.scene.n_blocks * engine.scene.realizations / watch.seconds


def limit_rate(bandwidth: dict[str, float], dtype: str) -> float:
    """The bandwidth limit in block-updates/s (the faster of the two copies)."""
    return max(bandwidth.values()) / BYTES_PER_UPDATE[dtype]


def measure_scene(name, lattice, dtype, integrator, args, bandwidth):
    scene = scene_of(lattice, dtype, integrator)
    engines = {}
    for stepping in STRATEGIES:
        engine = Engine(scene, stepping=stepping)
        engine.compile()
        engine.advance(1)
        engines[stepping] = engine
    # Steps per timing: about args.seconds at a guessed 200 M updates/s.
    updates = scene.n_blocks * scene.realizations
    steps = max(2, int(args.seconds * 2e8 / updates))
    rates = interleaved(
        {s: (lambda e=e: rate_of(e, steps)) for s, e in engines.items()}, args.rounds
    )
    limit = limit_rate(bandwidth, dtype)
    same_size = max(copy_bandwidth(n=state_bytes(engines["bands"]) // 16).values())
    same_limit = same_size / BYTES_PER_UPDATE[dtype]
    rows = []
    for stepping, values in rates.items():
        engine = engines[stepping]
        rows.append(
            dict(
                scene=name,
                dtype=dtype,
                integrator=integrator,
                stepping=stepping,
                lanes=engine.lanes,
                bands=engine.n_bands,
                steps=steps,
                rates=values,
                median=statistics.median(values),
                fraction=statistics.median(values) / limit,
                fraction_min=min(values) / limit,
                fraction_max=max(values) / limit,
                same_size_copy=same_size,
                fraction_same_size=statistics.median(values) / same_limit,
            )
        )
    del engines
    return rows


def state_bytes(engine: Engine) -> int:
    """Bytes of the engine's per-block fields of the state: x, v, force, flag, shift."""
    per_block = 4 * (4 if engine.scene.dtype == "f32" else 8) + 1
    return engine.scene.n_blocks * engine.groups * engine.lanes * per_block


def giant_rows(args, bandwidth):
    rows = []
    for name, lattice in GIANT.items():
        for integrator in args.integrators.split(","):
            rows.append(giant_row(name, lattice, integrator, args, bandwidth))
    return rows


def giant_row(name, lattice, integrator, args, bandwidth):
    """One giant lattice (f64): set-up time, speed, fraction of the memory's limit."""
    scene = scene_of(lattice, "f64", integrator)
    with Stopwatch() as setup:
        engine = Engine(scene)
        engine.compile()
    engine.advance(1)
    rate = rate_of(engine, args.giant_steps)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20  # GiB (KiB in)
    row = dict(
        scene=name,
        integrator=integrator,
        stepping=engine.stepping,
        lanes=engine.lanes,
        bands=engine.n_bands,
        setup_seconds=setup.seconds,
        steps=args.giant_steps,
        rate=rate,
        fraction=rate / limit_rate(bandwidth, "f64"),
        peak_rss_gib=peak,
    )
    print(
        f"{name} {integrator}: {engine.stepping}, {engine.lanes} lanes, "
        f"{engine.n_bands} bands: {rate / 1e6:.0f} M/s over {args.giant_steps} steps "
        f"({row['fraction']:.2f} of the memory's limit); set-up {setup.seconds:.1f} s; "
        f"peak memory of the process {peak:.1f} GiB",
        flush=True,
    )
    del engine
    return row


def print_table(rows, bandwidth):
    print(
        f"\ncopy bandwidth (read + write): numpy {bandwidth['numpy_copy'] / 1e9:.1f} GB/s, "
        f"Taichi {bandwidth['taichi_copy'] / 1e9:.1f} GB/s, numba (parallel) "
        f"{bandwidth.get('numba_copy', 0) / 1e9:.1f} GB/s; in-place update: Taichi "
        f"{bandwidth['taichi_update'] / 1e9:.1f} GB/s, numba "
        f"{bandwidth.get('numba_update', 0) / 1e9:.1f} GB/s (median of before and after)\n"
    )
    print(
        "| scene | dtype | integrator | stepping | M/s, median (spread) "
        "| of the memory's limit | same-size copy GB/s | of its limit |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        layout = f"{r['stepping']}, {r['lanes']} lanes" + (
            f", {r['bands']} bands" if r["stepping"] == "bands" else ""
        )
        print(
            f"| {r['scene']} | {r['dtype']} | {r['integrator']} | {layout} | "
            f"{r['median'] / 1e6:.0f} ({min(r['rates']) / 1e6:.0f}-"
            f"{max(r['rates']) / 1e6:.0f}) | {r['fraction']:.2f} "
            f"({r['fraction_min']:.2f}-{r['fraction_max']:.2f}) | "
            f"{r['same_size_copy'] / 1e9:.1f} | {r['fraction_same_size']:.2f} |"
        )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=__doc__)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=0.5, help="per timing")
    parser.add_argument("--dtypes", default="f64,f32")
    parser.add_argument("--integrators", default="verlet,rk4")
    parser.add_argument("--giant", action="store_true", help="also 1D 2^24, 2D 4096^2")
    parser.add_argument("--giant-steps", type=int, default=20)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    if args.quick:
        args.rounds, args.seconds = 1, 0.05
    ts.init("cpu")
    before = copy_bandwidth()
    rows = []
    for name, lattice in (QUICK if args.quick else SCENES).items():
        for integrator in args.integrators.split(","):
            for dtype in args.dtypes.split(","):
                rows += measure_scene(name, lattice, dtype, integrator, args, before)
                print(
                    f"{name} {dtype} {integrator}: "
                    + ", ".join(
                        f"{r['stepping']} {r['median'] / 1e6:.0f} M/s" for r in rows[-3:]
                    ),
                    flush=True,
                )
    after = copy_bandwidth()
    bandwidth = {k: statistics.median([before[k], after[k]]) for k in before}
    limit = {d: limit_rate(bandwidth, d) for d in BYTES_PER_UPDATE}
    for r in rows:  # fractions of the limit of the whole run
        lim = limit[r["dtype"]]
        r["fraction"] = r["median"] / lim
        r["fraction_min"], r["fraction_max"] = min(r["rates"]) / lim, max(r["rates"]) / lim
    print_table(rows, bandwidth)
    giant = giant_rows(args, bandwidth) if args.giant else []
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(
                dict(
                    machine=machine_info(threads=ti.cfg.cpu_max_num_threads),
                    bandwidth=dict(before=before, after=after, used=bandwidth),
                    rows=rows,
                    giant=giant,
                ),
                indent=1,
            )
        )


if __name__ == "__main__":
    main()
