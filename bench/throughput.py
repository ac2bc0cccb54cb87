"""Block-updates per second: the Taichi engine against numpy and numba, same run.

For each scene (1D 4096 x 25, 2D 64x64 x 25, 1D 2^20 x 4, 2D 1024x1024 x 4; periodic,
mu = 2, dt = 0.1, from the random start), dtype and integrator it times

- the Taichi engine (``taichi_slider.Engine``, its default stepping for the backend),
- the package's numpy implementation (``taichi_slider.ReferenceEngine``),
- a plain hand-written numba kernel (``bench/numba_baseline.py``),

and prints a table with the ratios against numpy and numba, and the fraction of the
machine's memory-bandwidth limit, measured in the same run with a STREAM-like copy:
``limit = copy bandwidth / bytes per block-update``, where a block-update reads and
writes the engine's state once (x, v, force, flag: 2 x 4 x 8 bytes in f64, half in
f32).  Small lattices live in cache and may exceed that limit.

    python bench/throughput.py                # everything (about 5 minutes here)
    python bench/throughput.py --quick        # small scenes, verlet, one repeat
    python bench/throughput.py --arch gpu     # the engine on a GPU (numba/numpy on CPU)
    python bench/throughput.py --json out.json

Each figure is the best of ``--repeats`` timings of about ``--seconds`` seconds, with
compilation excluded.  Needs ``pip install numba`` for the numba column.

``--tuned`` compares the engine with a tuned same-rules numba kernel instead
(``bench/numba_tuned.py``: bit for bit the oracle's numbers): 1D 4096 x 25 and 2D
64x64 x 25, periodic, mu = 2, velocity Verlet dt = 0.05, f64 and f32, from the random
start and from a steady state (the state at T = 3000 of a run from the random start,
computed once with the Taichi engine and cached under ``--cache``, default
``out/bench/``).  Each of ``--rounds`` rounds times the Taichi engine (its default
stepping), the tuned kernel and the plain numba kernel in turn (``common.
interleaved``), each from the same start for the same number of steps (about
``--seconds`` of the engine's); the table gives per scene the median and the spread
(min - max) over the rounds of the ratio engine / tuned of block-updates per second
(> 1: the engine is faster), and the median M block-updates/s of each.

    python bench/throughput.py --tuned --rounds 5 --json out/bench/tuned.json
    python bench/throughput.py --tuned --quick   # small scenes, 1 round: a smoke test

Ratios on a loaded machine are only rough.
"""

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Stopwatch, interleaved, machine_info

import taichi_slider as ts
from taichi_slider.solvers.reference import ReferenceEngine

SCENES = {
    "1D 4096 x 25": dict(dim=1, size=4096, realizations=25),
    "2D 64x64 x 25": dict(dim=2, size=64, realizations=25),
    "1D 2^20 x 4": dict(dim=1, size=1 << 20, realizations=4),
    "2D 1024x1024 x 4": dict(dim=2, size=1024, realizations=4),
}
SMALL = ("1D 4096 x 25", "2D 64x64 x 25")


def best_rate(step, updates_per_step, seconds, repeats):
    """Best block-updates/s of ``step(n)`` over ``repeats`` timings of ~``seconds``."""
    with Stopwatch() as watch:
        step(1)
    one = max(watch.seconds, 1e-6)
    n = max(1, int(seconds / one))
    best = 0.0
    for _ in range(repeats):
        with Stopwatch() as watch:
            step(n)
        best = max(best, n * updates_per_step / watch.seconds)
    return best


def best_bandwidth(run, nbytes, repeats):
    """The best of ``repeats`` timings of ``run()``, as ``nbytes`` per second."""
    best = 0.0
    for _ in range(repeats):
        with Stopwatch() as watch:
            run()
        best = max(best, nbytes / watch.seconds)
    return best


def copy_bandwidth(repeats=5, n=1 << 26):
    """Bytes/s of a copy of ``n`` f64 (read + write counted): numpy and a Taichi
    kernel, and a Taichi kernel updating one array in place (a copy's writes also
    read their lines first, which an in-place update does not; a step updates its
    state in place).  The default, 512 MiB per array, is far larger than the caches:
    the memory's bandwidth."""
    import taichi as ti

    a = np.ones(n)
    b = np.empty_like(a)
    found = {
        "numpy_copy": best_bandwidth(
            lambda a=a, b=b: np.copyto(b, a), 2 * a.nbytes, repeats
        )
    }
    del a, b
    # Its own SNode tree, destroyed at the end: the memory goes back.
    builder = ti.FieldsBuilder()
    src = ti.field(ti.f64)
    dst = ti.field(ti.f64)
    builder.dense(ti.i, n).place(src, dst)
    tree = builder.finalize()

    @ti.kernel
    def fill():
        for i in src:
            src[i] = 1.0

    @ti.kernel
    def copy():
        for i in src:
            dst[i] = src[i]

    @ti.kernel
    def update():  # in place, as a step updates its state: no write-allocate reads
        for i in src:
            src[i] = src[i] * 0.5

    fill()
    copy()
    ti.sync()
    for name, kernel in (("taichi_copy", copy), ("taichi_update", update)):
        found[name] = best_bandwidth(lambda k=kernel: (k(), ti.sync()), 2 * 8 * n, repeats)
    tree.destroy()
    return found | numba_bandwidth(repeats, n)


_STREAM_KERNELS: list = []


def _numba_stream_kernels():
    """numba's parallel copy and in-place update (compiled once), or None."""
    if not _STREAM_KERNELS:
        try:
            import numba
        except ImportError:
            return None

        @numba.njit(parallel=True)
        def copy(a, b):
            for i in numba.prange(a.size):
                b[i] = a[i]

        @numba.njit(parallel=True)
        def update(a):
            for i in numba.prange(a.size):
                a[i] = a[i] * 0.5

        _STREAM_KERNELS.extend((copy, update))
    return tuple(_STREAM_KERNELS)


def numba_bandwidth(repeats, n):
    """Bytes/s of numba's parallel (every thread) copy and in-place update of ``n``
    f64, read + write counted; {} without numba.  On the development machine these
    are the fastest: numpy's copy runs on one thread, and Taichi's loops over a
    field reach less."""
    kernels = _numba_stream_kernels()
    if kernels is None:
        return {}
    copy, update = kernels
    a = np.ones(n)
    b = np.empty_like(a)
    copy(a, b)
    update(a)
    return {
        "numba_copy": best_bandwidth(lambda: copy(a, b), 2 * a.nbytes, repeats),
        "numba_update": best_bandwidth(lambda: update(a), 2 * a.nbytes, repeats),
    }


TUNED_SCENES = {
    "1D 4096 x 25": dict(dim=1, size=4096, realizations=25),
    "2D 64x64 x 25": dict(dim=2, size=64, realizations=25),
}
TUNED_QUICK = {
    "1D 512 x 9": dict(dim=1, size=512, realizations=9),
    "2D 16x16 x 9": dict(dim=2, size=16, realizations=9),
}
STEADY_T, QUICK_STEADY_T = 3000.0, 100.0


def tuned_scene(name, dtype, quick):
    lattice = (TUNED_QUICK if quick else TUNED_SCENES)[name]
    return ts.Scene(
        bc="periodic", mu=2.0, dt=0.05, seed=1, dtype=dtype, integrator="verlet", **lattice
    )


def steady_state(scene, engine, t_steady, cache):
    """The state at ``t_steady`` of a run from the random start (the Taichi
    ``engine`` of ``scene``, its default stepping), cached in ``cache`` as an .npz."""
    from taichi_slider.model.initial import State

    name = (
        f"steady_{scene.dim}d_{scene.size}_r{scene.realizations}_{scene.dtype}"
        f"_mu{scene.mu:g}_dt{scene.dt:g}_seed{scene.seed}_T{t_steady:g}.npz"
    )
    path = Path(cache) / name
    if path.exists():
        data = np.load(path)
        return State(data["x"], data["v"], data["slipping"])
    engine.set_state(ts.initial_state(scene))
    steps = int(round(t_steady / scene.dt))
    chunk = 5000
    for done in range(0, steps, chunk):
        engine.advance(min(chunk, steps - done))
    state = engine.get_state()
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, x=state.x, v=state.v, slipping=state.slipping)
    return state


def tuned_measures(scene, state, engine, n):
    """The three timings of one round, in block-updates/s: each from ``state`` for
    ``n`` steps (the set-up, a new kernel object or the engine's ``set_state``, is not
    timed)."""
    from numba_baseline import NumbaEngine
    from numba_tuned import TunedNumbaEngine

    per_step = scene.realizations * scene.n_blocks

    def timed(advance):
        with Stopwatch() as watch:
            advance(n)
        return n * per_step / watch.seconds

    def time_engine():
        engine.set_state(state)
        return timed(engine.advance)

    def time_tuned():
        kernel = TunedNumbaEngine(scene, state)
        return timed(kernel.step)

    def time_plain():
        kernel = NumbaEngine(scene, state)
        return timed(kernel.step)

    return {"engine": time_engine, "tuned": time_tuned, "plain": time_plain}


def tuned_rows(args):
    """The --tuned comparison: rows of per-round rates and the engine / tuned ratios."""
    from numba_baseline import NumbaEngine
    from numba_tuned import TunedNumbaEngine

    from taichi_slider.solvers.registry import make_engine

    table = TUNED_QUICK if args.quick else TUNED_SCENES
    names = args.scenes.split(",") if args.scenes else list(table)
    t_steady = QUICK_STEADY_T if args.quick else STEADY_T
    rows = []
    for name in names:
        for dtype in args.dtypes.split(","):
            scene = tuned_scene(name, dtype, args.quick)
            # One engine per scene (a new one would compile its kernels anew).
            engine = make_engine(scene, state=ts.initial_state(scene))
            engine.compile()
            starts = {"random": ts.initial_state(scene)}
            starts["steady"] = steady_state(scene, engine, t_steady, args.cache)
            TunedNumbaEngine(scene, starts["random"]).compile()
            NumbaEngine(scene, starts["random"]).step(1)  # compile its kernel
            for start, state in starts.items():
                engine.set_state(state)
                # Steps per timing: about --seconds of the engine's, the same for all.
                with Stopwatch() as watch:
                    engine.advance(10)
                n = max(10, int(args.seconds / max(watch.seconds, 1e-9) * 10))

                rates = interleaved(tuned_measures(scene, state, engine, n), args.rounds)
                ratios = [e / t for e, t in zip(rates["engine"], rates["tuned"])]
                plain = [e / p for e, p in zip(rates["engine"], rates["plain"])]
                row = dict(
                    scene=name,
                    dtype=dtype,
                    start=start,
                    steps=n,
                    stepping=f"{engine.stepping}, {engine.lanes} lanes",
                    rates=rates,
                    ratio_median=statistics.median(ratios),
                    ratio_min=min(ratios),
                    ratio_max=max(ratios),
                    engine_vs_plain_median=statistics.median(plain),
                    **{f"{k}_median": statistics.median(v) for k, v in rates.items()},
                )
                rows.append(row)
                print(
                    f"| {name} | {dtype} | {start} | {row['stepping']} | "
                    f"{row['ratio_median']:.2f} | {row['ratio_min']:.2f} - "
                    f"{row['ratio_max']:.2f} | {row['engine_median'] / 1e6:.0f} | "
                    f"{row['tuned_median'] / 1e6:.0f} | {row['plain_median'] / 1e6:.0f} | "
                    f"{row['engine_vs_plain_median']:.2f} |",
                    flush=True,
                )
            del engine
    return rows


def tuned_main(args, arch):
    import numba
    import taichi as ti

    threads = ti.lang.impl.current_cfg().cpu_max_num_threads
    info = machine_info(
        arch=arch,
        taichi_threads=threads,
        numba=numba.__version__,
        numba_threads=numba.get_num_threads(),
    )
    print(f"# {info}")
    print(
        f"# periodic, mu = 2, verlet dt = 0.05; steady: T = "
        f"{QUICK_STEADY_T if args.quick else STEADY_T:g} from the random start; "
        f"{args.rounds} interleaved rounds; ratio = engine / tuned (> 1: engine faster)"
    )
    print(
        "| scene | dtype | start | engine stepping | engine / tuned (median) | spread "
        "| engine M/s | tuned M/s | plain numba M/s | engine / plain |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = tuned_rows(args)
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"info": info, "mode": "tuned", "rows": rows}, indent=2))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="small scenes, verlet only, one repeat"
    )
    parser.add_argument("--arch", default="cpu", choices=("cpu", "gpu", "cuda", "vulkan"))
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scenes", default=None, help="comma-separated scene names")
    parser.add_argument("--no-numba", action="store_true")
    parser.add_argument("--json", help="also write the rows to this file")
    parser.add_argument(
        "--tuned",
        action="store_true",
        help="the engine against the tuned same-rules numba kernel (numba_tuned.py)",
    )
    parser.add_argument("--rounds", type=int, default=3, help="--tuned: rounds")
    parser.add_argument("--dtypes", default="f64,f32", help="--tuned: comma-separated")
    parser.add_argument(
        "--cache", default="out/bench", help="--tuned: folder of the steady states"
    )
    parser.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU threads of Taichi and numba (default: all); --threads 1 takes the "
        "balance of groups over threads out of --tuned's ratios",
    )
    args = parser.parse_args(argv)
    if args.threads is not None and args.threads < 1:
        parser.error(f"--threads {args.threads}: must be at least 1")
    if args.tuned and args.quick:
        args.rounds, args.seconds = 1, 0.2
    elif args.quick:
        args.repeats, args.seconds = 1, 0.5
    threads = {} if args.threads is None else {"cpu_max_num_threads": args.threads}
    arch = ts.init(args.arch, **threads)
    if args.threads is not None:
        try:
            import numba

            numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
        except ImportError:
            pass
    if args.tuned:
        tuned_main(args, arch)
        return
    try:
        import numba
        from numba_baseline import NumbaEngine

        numba_version = numba.__version__
    except ImportError:
        NumbaEngine, numba_version = None, None
    if args.no_numba:
        NumbaEngine = None

    import taichi as ti

    threads = ti.lang.impl.current_cfg().cpu_max_num_threads
    info = machine_info(arch=arch, taichi_threads=threads, numba=numba_version)
    bandwidth = copy_bandwidth()
    limit_bytes = max(bandwidth.values())
    print(f"# {info}")
    print(
        f"# copy bandwidth: numpy {bandwidth['numpy_copy'] / 1e9:.1f} GB/s, "
        f"taichi {bandwidth['taichi_copy'] / 1e9:.1f} GB/s, in-place update "
        f"{bandwidth['taichi_update'] / 1e9:.1f} GB/s, numba (parallel) "
        f"{bandwidth.get('numba_copy', 0) / 1e9:.1f} and "
        f"{bandwidth.get('numba_update', 0) / 1e9:.1f} GB/s (read + write)"
    )
    print(
        "| scene | dtype | integrator | stepping | Taichi M/s | numpy M/s | numba M/s "
        "| x numpy | x numba | of bandwidth limit |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    names = args.scenes.split(",") if args.scenes else list(SMALL if args.quick else SCENES)
    rows = []
    for name in names:
        for dtype in ("f64", "f32"):
            for integrator in ("verlet",) if args.quick else ("verlet", "rk4"):
                scene = ts.Scene(
                    bc="periodic",
                    mu=2.0,
                    dt=0.1,
                    t_end=1000,
                    seed=1,
                    dtype=dtype,
                    integrator=integrator,
                    **SCENES[name],
                )
                state = ts.initial_state(scene)
                per_step = scene.realizations * scene.n_blocks
                engine = ts.Engine(scene, state=state)
                engine.compile()
                taichi_rate = best_rate(
                    engine.advance, per_step, args.seconds, args.repeats
                )
                stepping = f"{engine.stepping}, {engine.lanes} lanes"
                del engine
                ref = ReferenceEngine(scene, state)
                numpy_rate = best_rate(
                    ref.step, per_step, args.seconds / 2, min(2, args.repeats)
                )
                del ref
                numba_rate = float("nan")
                if NumbaEngine is not None:
                    nb = NumbaEngine(scene, state)
                    nb.step(1)  # compile
                    numba_rate = best_rate(nb.step, per_step, args.seconds, args.repeats)
                    del nb
                bytes_per_update = 2 * 4 * (8 if dtype == "f64" else 4)
                fraction = taichi_rate * bytes_per_update / limit_bytes
                row = dict(
                    scene=name,
                    dtype=dtype,
                    integrator=integrator,
                    stepping=stepping,
                    taichi=taichi_rate,
                    numpy=numpy_rate,
                    numba=numba_rate,
                    vs_numpy=taichi_rate / numpy_rate,
                    vs_numba=taichi_rate / numba_rate,
                    bandwidth_fraction=fraction,
                )
                rows.append(row)
                print(
                    f"| {name} | {dtype} | {integrator} | {stepping} | "
                    f"{taichi_rate / 1e6:.0f} | {numpy_rate / 1e6:.0f} | "
                    f"{numba_rate / 1e6:.0f} | {row['vs_numpy']:.1f} | "
                    f"{row['vs_numba']:.2f} | {fraction:.2f} |",
                    flush=True,
                )
    if args.json:
        Path(args.json).write_text(
            json.dumps({"info": info, "bandwidth": bandwidth, "rows": rows}, indent=2)
        )


if __name__ == "__main__":
    main()
