"""The engine on a GPU: block-updates/s per GPU strategy and scene, the fraction of
the device's memory bandwidth, and the CPU engine beside it.

Taichi runs one backend per process, so each side runs in its own subprocess:

* the device (``--arch``, default ``cuda``; ``vulkan`` takes any Vulkan device,
  a software one included): for each scene and each GPU strategy, the engine's
  best block-updates/s, and the copy bandwidth of a Taichi kernel on the same device
  in the same process (64 MiB per array, beyond any L2; read + write counted), so that
  ``of bandwidth = rate x bytes per update / copy bandwidth`` (64 bytes per f64
  Verlet update, 32 in f32: x, v, force and flag read and written once per step);
* the CPU: the engine with its default stepping, the same scenes.

Scenes: 1D 4096 x 25 and 2D 64x64 x 25 (what users run), 1D 2^24 x 1 and
2D 4096x4096 x 1 (huge; ``--quick`` leaves them out). Periodic, mu = 2, dt = 0.1,
Verlet, from the random start; compilation excluded; the best of ``--repeats``
timings of about ``--seconds`` each.  docs/GPU.md has the predictions these
numbers are to be set beside.

    python bench/gpu.py                         # on CUDA, every scene
    python bench/gpu.py --arch vulkan --quick   # any Vulkan device, small scenes
    python bench/gpu.py --shared-kib 200        # tiles planned for 200 KiB too
    python bench/gpu.py --json out/bench/gpu.json

The ``tiles`` strategy moves less than a streamed step (its tiles stay on chip for
several steps), so its ``of bandwidth`` may pass 1.
"""

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine_info

SCENES = {
    "1D 4096 x 25": dict(dim=1, size=4096, realizations=25),
    "2D 64x64 x 25": dict(dim=2, size=64, realizations=25),
    "1D 2^24 x 1": dict(dim=1, size=1 << 24, realizations=1),
    "2D 4096x4096 x 1": dict(dim=2, size=4096, realizations=1),
}
SMALL = ("1D 4096 x 25", "2D 64x64 x 25")
#: The engine's strategies that run on a GPU backend.
GPU_STRATEGIES = ("tiles", "lattice")


def device_copy_bandwidth(repeats: int, n: int = 1 << 23) -> float:
    """Bytes/s of a Taichi copy kernel on the running device (read + write counted;
    64 MiB per array by default, beyond any L2 cache)."""
    import taichi as ti

    src, dst = ti.ndarray(ti.f64, n), ti.ndarray(ti.f64, n)

    @ti.kernel
    def fill(a: ti.types.ndarray()):
        for i in a:
            a[i] = 1.0

    @ti.kernel
    def copy(a: ti.types.ndarray(), b: ti.types.ndarray()):
        for i in a:
            b[i] = a[i]

    fill(src)
    copy(src, dst)
    ti.sync()
    best = 0.0
    for _ in range(max(repeats, 3)):
        start = time.perf_counter()
        for _ in range(10):
            copy(src, dst)
        ti.sync()
        best = max(best, 10 * 2 * 8 * n / (time.perf_counter() - start))
    return best


def side(job: dict) -> dict:
    """One backend's numbers (run in its own process: one Taichi backend each)."""
    from throughput import best_rate

    import taichi_slider as ts

    arch = ts.init(job["arch"])
    out: dict = {"arch": arch, "rows": []}
    if arch != "cpu":
        out["copy"] = device_copy_bandwidth(job["repeats"])
    for name, kw in job["scenes"].items():
        scene = ts.Scene(
            bc="periodic", mu=2.0, dt=0.1, integrator="verlet", dtype=job["dtype"],
            t_end=1000.0, seed=1, **kw,
        )  # fmt: skip
        for stepping in job["steppings"]:
            label, shared = stepping, None
            if stepping.startswith("tiles@"):  # tiles planned for this much memory
                shared = int(stepping.split("@")[1]) * 1024
                stepping = "tiles"
            try:
                engine = ts.Engine(scene, stepping=stepping, shared_bytes=shared)
            except ValueError as error:  # a tile does not fit: said in the table
                out["rows"].append({"scene": name, "stepping": label, "rate": None,
                                    "why": str(error)})  # fmt: skip
                continue
            engine.compile()
            updates = scene.n_blocks * scene.realizations
            rate = best_rate(engine.advance, updates, job["seconds"], job["repeats"])
            if engine.tiles is not None:
                g = engine.tiles
                label = f"{label} ({g.ext}^{scene.dim}, {g.steps} steps a launch)"
            out["rows"].append({"scene": name, "stepping": label, "rate": rate})
            del engine
    return out


def run_side(arch: str, steppings: tuple[str, ...], args, scenes: dict) -> dict:
    """One backend's numbers, from a subprocess."""
    job = {
        "arch": arch,
        "steppings": list(steppings),
        "scenes": scenes,
        "dtype": args.dtype,
        "seconds": args.seconds,
        "repeats": args.repeats,
    }
    proc = subprocess.run(
        [sys.executable, __file__, "--side", json.dumps(job)],
        capture_output=True,
        text=True,
    )
    if proc.returncode:
        raise SystemExit(f"the {arch} side failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", default="cuda", choices=("cuda", "vulkan", "gpu"))
    parser.add_argument("--dtype", default="f64", choices=("f64", "f32"))
    parser.add_argument("--quick", action="store_true", help="the small scenes only")
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--shared-kib",
        type=int,
        help="also time tiles planned for this much shared memory a work group",
    )
    parser.add_argument("--json", type=Path)
    parser.add_argument("--side", help=argparse.SUPPRESS)  # one backend's process
    args = parser.parse_args(argv)
    if args.side:
        print(json.dumps(side(json.loads(args.side))))
        return 0
    scenes = {k: v for k, v in SCENES.items() if not args.quick or k in SMALL}
    steppings = GPU_STRATEGIES
    if args.shared_kib:
        steppings += (f"tiles@{args.shared_kib}",)
    device = run_side(args.arch, steppings, args, scenes)
    if device["arch"] == "cpu":
        raise SystemExit(f"arch {args.arch!r}: no such device here (Taichi ran on the CPU)")
    cpu = run_side("cpu", ("auto",), args, scenes)
    per_update = 64 if args.dtype == "f64" else 32
    limit = device["copy"] / per_update
    cpu_rate = {row["scene"]: row for row in cpu["rows"]}
    print(f"# {machine_info()['machine']}; device: {device['arch']}; {args.dtype} verlet")
    print(f"# device copy bandwidth {device['copy'] / 1e9:.1f} GB/s (read + write)\n")
    print(
        "| scene | stepping | device M/s | of bandwidth | CPU stepping | CPU M/s | device / CPU |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for row in device["rows"]:
        other = cpu_rate[row["scene"]]
        if row["rate"] is None:
            print(f"| {row['scene']} | {row['stepping']} | - | - | {row['why']} | | |")
            continue
        print(
            f"| {row['scene']} | {row['stepping']} | {row['rate'] / 1e6:.0f} | "
            f"{row['rate'] / limit:.2f} | {other['stepping']} | {other['rate'] / 1e6:.0f} | "
            f"{row['rate'] / other['rate']:.3g} |"
        )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"device": device, "cpu": cpu}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
