"""Write tests/data/golden_plain.json: bit-level fingerprints of the plain engine.

Run once on the engine *before* a change that must leave plain scenes untouched
(the driver plate and dynamic friction options); tests/test_extensions.py compares
the engine's results with these fingerprints bit for bit.

    python tests/golden_plain.py

The record is of the plain engine on one CPU model (``cpu`` in the file): the
guard compares the sha256 of x, v and the flags there, and elsewhere the numbers to
rounding.  Changes of the line sweep that change no formula can still move the f32
RK4 case: with fast-math, LLVM may round a reassociated sum differently in
differently shaped code (1 ulp in one block of a step, which the chaotic dynamics
grow to ~2.5e-5 of ``x_sum`` by step 400); such a change re-records the file and
says why in its commit.
"""

import hashlib
import json
import platform
from pathlib import Path

import numpy as np

CASES = [
    dict(dim=1, size=64, bc="periodic", integrator="verlet", dtype="f64"),
    dict(dim=1, size=64, bc="fixed", integrator="rk4", dtype="f64"),
    dict(dim=2, size=12, bc="free", integrator="verlet", dtype="f32"),
    dict(dim=2, size=12, bc="periodic", integrator="rk4", dtype="f32"),
]
STEPS = 400


def fingerprint(case):
    import taichi_slider as ts

    scene = ts.Scene(mu=2.0, dt=0.05, t_end=STEPS * 0.05, realizations=3, seed=5, **case)
    engine = ts.Engine(scene)
    engine.advance(STEPS)
    state = engine.get_state()
    digest = hashlib.sha256()
    for a in (state.x, state.v, state.slipping.astype(np.uint8)):
        digest.update(np.ascontiguousarray(a).tobytes())
    energy, _ = engine.measure()
    return {
        "case": case,
        "steps": STEPS,
        "sha256": digest.hexdigest(),
        "energy": energy.tolist(),
        "x_sum": float(np.sum(state.x, dtype=np.float64)),
    }


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    import taichi_slider as ts

    ts.init("cpu")
    out = {
        "cpu": cpu_model(),
        "machine": platform.machine(),
        "cases": [fingerprint(c) for c in CASES],
    }
    path = Path(__file__).parent / "data" / "golden_plain.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")
