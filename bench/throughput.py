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
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import Stopwatch, machine_info

import taichi_slider as ts
from taichi_slider.reference import ReferenceEngine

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


def copy_bandwidth(repeats=5):
    """Bytes/s of a large copy (read + write counted): numpy and a Taichi kernel."""
    import taichi as ti

    n = 1 << 26  # 512 MiB per f64 array
    a = np.ones(n)
    b = np.empty_like(a)
    numpy_best = 0.0
    for _ in range(repeats):
        with Stopwatch() as watch:
            np.copyto(b, a)
        numpy_best = max(numpy_best, 2 * a.nbytes / watch.seconds)
    del a, b
    src = ti.field(ti.f64, n)
    dst = ti.field(ti.f64, n)

    @ti.kernel
    def fill():
        for i in src:
            src[i] = 1.0

    @ti.kernel
    def copy():
        for i in src:
            dst[i] = src[i]

    fill()
    copy()
    ti.sync()
    taichi_best = 0.0
    for _ in range(repeats):
        with Stopwatch() as watch:
            copy()
            ti.sync()
        taichi_best = max(taichi_best, 2 * 8 * n / watch.seconds)
    return {"numpy_copy": numpy_best, "taichi_copy": taichi_best}


def main():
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
    args = parser.parse_args()
    if args.quick:
        args.repeats, args.seconds = 1, 0.5
    arch = ts.init(args.arch)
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
        f"taichi {bandwidth['taichi_copy'] / 1e9:.1f} GB/s (read + write)"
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
