"""CPU against GPU where a GPU backend is present (skipped with a reason elsewhere).

On a machine without a GPU, Debian's mesa-vulkan-drivers (installed by .ci/run)
gives a software Vulkan device (lavapipe), on which the GPU code paths compile and
run: every boundary and integrator and each option of the model (the driver plate,
dynamic friction, the paper's rules as printed, the uniform random start), 1D and
2D, odd sizes, for each GPU strategy (``tiles`` as ``auto`` picks it, a whole
lattice per work group; ``tiles`` cut small, so that halos and seams are crossed
at every launch; ``lattice``), each against the numpy oracle in the same dtype:
in f32 within 2e-4 after 200 steps, in f64 within 1e-10 (both measured at 0:
the same operations in the same order).

Taichi runs one backend per process, so the GPU side runs in a subprocess that
compares the engine on the GPU with the numpy oracle and prints the differences.
"""

import functools
import json
import os
import subprocess
import sys
import textwrap

import pytest

from taichi_slider.solvers.taichi import tiles

PROBE = (
    "import taichi as ti; ti.init(arch=ti.gpu, log_level=ti.ERROR); "
    "print(ti.lang.impl.current_cfg().arch.name)"
)

COMPARE = textwrap.dedent("""
    import json, sys
    import numpy as np
    import taichi_slider as ts
    from taichi_slider.solvers.reference import ReferenceEngine
    from taichi_slider.solvers.taichi import tiles
    arch = ts.init(sys.argv[2])  # by name: "gpu" skips a software Vulkan device
    out = {"arch": arch, "cases": []}
    # Every boundary and integrator, then each option of the model on its own
    # (the driver plate, dynamic friction, the paper's rules as printed).
    plain = [dict(bc=bc, integrator=integrator)
             for bc in ("periodic", "fixed", "free") for integrator in ("verlet", "rk4")]
    options = [dict(k_plate=0.2, v_plate=0.05), dict(f_dynamic=0.3),
               dict(stick_rule="naive"), dict(threshold="signed"),
               dict(random_distribution="uniform"),
               dict(k_plate=0.2, v_plate=0.05, f_dynamic=0.3, integrator="rk4")]
    # Tiles cut small: 100 blocks (1D), 12 x 12 (2D), halos included.
    small = {1: 100, 2: 144}
    strategy = sys.argv[3]
    for dim, size in ((1, 131), (2, 13)):
        for extra in plain + options:
            kw = dict(dict(bc="periodic", integrator="verlet"), **extra)
            scene = ts.Scene(dim=dim, size=size, mu=2.0, dt=0.05, t_end=10,
                             realizations=3, seed=5, dtype=sys.argv[1], **kw)
            ref = ReferenceEngine(scene)
            if strategy == "tiles cut small":
                cut = tiles.cell_bytes(scene) * small[dim]
                engine = ts.Engine(scene, stepping="tiles", shared_bytes=cut)
            else:
                engine = ts.Engine(scene, stepping=strategy)
            for steps in (1, 2, 197):  # odd and even numbers of launches
                ref.step(steps)
                engine.advance(steps)
            s = engine.get_state()
            geometry = engine.tiles
            case = " ".join(f"{k}={v}" for k, v in kw.items())
            out["cases"].append({
                "case": f"{dim}D {case}", "stepping": engine.stepping,
                "tiles": None if geometry is None else geometry.n_tiles,
                "steps": None if geometry is None else geometry.steps,
                "dx": float(np.abs(s.x - ref.x).max()),
                "dv": float(np.abs(s.v - ref.v).max()),
                "flags": int((s.slipping != ref.slipping).sum())})
    print(json.dumps(out))
""")


@functools.lru_cache(maxsize=1)
def gpu_arch():
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    lines = proc.stdout.strip().splitlines()
    arch = lines[-1] if proc.returncode == 0 and lines else None
    return None if arch in (None, "x64", "arm64") else arch


@pytest.mark.parametrize("strategy", ["auto", "tiles cut small", "lattice"])
@pytest.mark.parametrize("dtype, tol", [("f32", 2e-4), ("f64", 1e-10)])
def test_gpu_matches_numpy_oracle(dtype, tol, strategy):
    arch = gpu_arch()
    if arch is None:
        pytest.skip(
            "no GPU backend (CUDA or Vulkan) in this machine: Taichi fell back to the CPU"
        )
    proc = subprocess.run(
        [sys.executable, "-c", COMPARE, dtype, arch, strategy],
        capture_output=True,
        text=True,
    )
    if dtype == "f64" and proc.returncode != 0 and "f64" in proc.stderr:
        pytest.skip(f"{arch} has no f64 support")
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for case in result["cases"]:
        assert case["flags"] == 0, case
        assert case["dx"] < tol and case["dv"] < tol, case
    layouts = {(c["stepping"], c["tiles"], c["steps"]) for c in result["cases"]}
    if strategy == "auto":  # a whole lattice a work group, every step in one launch
        assert layouts == {("tiles", 1, tiles.MAX_STEPS_PER_LAUNCH)}
    elif strategy == "lattice":
        assert layouts == {("lattice", None, None)}
    else:  # seams in every case, and launches of several steps in some
        assert all(s == "tiles" and n > 1 for s, n, _ in layouts)
        assert max(steps for _, _, steps in layouts) > 1


SOFTWARE_FALLBACK = textwrap.dedent("""
    import json, warnings
    import taichi_slider as ts
    from taichi_slider.solvers.taichi.runtime import SoftwareGPUWarning
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        arch = ts.init("gpu")
    said = [str(w.message) for w in seen if w.category is SoftwareGPUWarning]
    print(json.dumps({"gpu": arch, "said": said, "vulkan": ts.init("vulkan")}))
""")


def test_gpu_on_a_software_vulkan_device_runs_on_the_cpu_and_says_so():
    from taichi_slider.solvers.taichi.devices import only_software_vulkan

    device = only_software_vulkan()
    if device is None:
        pytest.skip("this machine has no Vulkan device, or a hardware one")
    proc = subprocess.run(
        [sys.executable, "-c", SOFTWARE_FALLBACK], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["gpu"] == "cpu"
    assert len(result["said"]) == 1 and device.name in result["said"][0]
    assert result["vulkan"] == "vulkan"  # asked for by name, the device is used


@pytest.mark.parametrize(
    "name, kind, software",
    [
        ("llvmpipe (LLVM 15.0.6, 256 bits)", "cpu", True),
        ("SwiftShader Device (Subzero)", "cpu", True),
        ("SwiftShader Device (LLVM 10.0.0)", "other", True),
        ("NVIDIA H100 80GB HBM3", "discrete", False),
        ("Intel(R) UHD Graphics 620 (KBL GT2)", "integrated", False),
    ],
)
def test_software_vulkan_devices_are_told_from_hardware_ones(name, kind, software):
    from taichi_slider.solvers.taichi.devices import VulkanDevice

    assert VulkanDevice(name, kind).software is software


def test_a_scene_larger_than_the_device_memory_is_refused_in_one_line(tmp_path):
    from taichi_slider.solvers.taichi.devices import vulkan_memory

    total = vulkan_memory()
    if total is None or gpu_arch() != "vulkan":
        pytest.skip("no Vulkan device whose memory the loader reports")
    size = 1 << 24
    realizations = -(-total // (size * 33)) + 1  # 33 bytes of fields a block (f64)
    env = dict(os.environ, TAICHI_SLIDER_MEMORY_LIMIT="1T")  # the CPU's bound out
    command = [sys.executable, "-m", "taichi_slider", "run", "--arch", "vulkan"]
    proc = subprocess.run(
        command + ["--size", str(size), "--realizations", str(realizations), "--t-end",
                   "1", "--out", str(tmp_path / "run")],
        capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "of vulkan device memory, more than the device's" in lines[-1]
    assert not (tmp_path / "run").exists()


PAINT_ON_DEVICE = textwrap.dedent("""
    import json, sys
    import numpy as np
    import taichi_slider as ts
    from taichi_slider.render.frames import Renderer
    from taichi_slider.solvers.taichi import tiles
    ts.init(sys.argv[1])
    out = []
    for dim, size in ((2, 13), (1, 131)):
        scene = ts.Scene(dim=dim, size=size, mu=2.0, dt=0.05, t_end=10,
                         realizations=2, seed=3, dtype="f64")
        cut = tiles.cell_bytes(scene) * (144 if dim == 2 else 100)
        engine = ts.Engine(scene, stepping="tiles", shared_bytes=cut)
        engine.advance(7)
        state, time = engine.get_state(), engine.time

        def refused(*args, **kwargs):
            raise AssertionError("the state was copied to the host")

        engine.get_state = engine.get_slipping = engine.get_force = refused
        renderer = Renderer(engine, realization=1, scale=2, columns=5)
        image = renderer.snapshot() if dim == 2 else renderer.spacetime(8)
        # The same pictures from the same states, loaded into a lattice engine.
        check = ts.Engine(scene, stepping="lattice")
        check.set_state(state, time)
        same = Renderer(check, realization=1, scale=2, columns=5)
        expected = same.snapshot() if dim == 2 else same.spacetime(8)
        out.append({"dim": dim, "fields": renderer.fields() is engine,
                    "tiles": engine.tiles.n_tiles,
                    "differ": int((image != expected).any(axis=-1).sum()),
                    "pixels": int(image.shape[0] * image.shape[1])})
    print(json.dumps(out))
""")


def test_pictures_are_painted_from_the_device_fields_of_the_tiles_strategy():
    """render and the viewers paint from the engine's fields on the device: only the
    picture comes to the host, never the state (here: copying it fails)."""
    arch = gpu_arch()
    if arch is None:
        pytest.skip("no GPU backend (CUDA or Vulkan) in this machine")
    proc = subprocess.run(
        [sys.executable, "-c", PAINT_ON_DEVICE, arch], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    for case in json.loads(proc.stdout.strip().splitlines()[-1]):
        assert case["fields"] and case["tiles"] > 1, case
        assert case["differ"] == 0 and case["pixels"] > 0, case
