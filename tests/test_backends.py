"""CPU against GPU where a GPU backend is present (skipped with a reason elsewhere).

On a machine without a GPU, Debian's mesa-vulkan-drivers (installed by .ci/run)
gives a software Vulkan device (lavapipe), on which the GPU code paths compile and
run: every boundary and integrator and each option of the model (the driver plate,
dynamic friction, the paper's rules as printed, the uniform random start), 1D and
2D, in f32 (within 2e-4 of the float64 oracle after 200 steps) and f64 (1e-10).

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

PROBE = (
    "import taichi as ti; ti.init(arch=ti.gpu, log_level=ti.ERROR); "
    "print(ti.lang.impl.current_cfg().arch.name)"
)

COMPARE = textwrap.dedent("""
    import json, sys
    import numpy as np
    import taichi_slider as ts
    from taichi_slider.solvers.reference import ReferenceEngine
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
    for dim, size in ((1, 64), (2, 12)):
        for extra in plain + options:
            kw = dict(dict(bc="periodic", integrator="verlet"), **extra)
            scene = ts.Scene(dim=dim, size=size, mu=2.0, dt=0.05, t_end=10,
                             realizations=3, seed=5, dtype=sys.argv[1], **kw)
            engine = ts.Engine(scene)
            ref = ReferenceEngine(scene)
            engine.advance(200)
            ref.step(200)
            s = engine.get_state()
            case = " ".join(f"{k}={v}" for k, v in kw.items())
            out["cases"].append({
                "case": f"{dim}D {case}", "stepping": engine.stepping,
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


@pytest.mark.parametrize("dtype, tol", [("f32", 2e-4), ("f64", 1e-10)])
def test_gpu_matches_numpy_oracle(dtype, tol):
    arch = gpu_arch()
    if arch is None:
        pytest.skip(
            "no GPU backend (CUDA or Vulkan) in this machine: Taichi fell back to the CPU"
        )
    proc = subprocess.run(
        [sys.executable, "-c", COMPARE, dtype, arch], capture_output=True, text=True
    )
    if dtype == "f64" and proc.returncode != 0 and "f64" in proc.stderr:
        pytest.skip(f"{arch} has no f64 support")
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    for case in result["cases"]:
        assert case["stepping"] == "lattice"
        assert case["flags"] == 0, case
        assert case["dx"] < tol and case["dv"] < tol, case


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
