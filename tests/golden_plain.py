"""Write tests/data/golden_plain.json: bit-level fingerprints of the plain engine.

Run once on the engine *before* a change that must leave plain scenes untouched
(the driver plate and dynamic friction options); tests/test_extensions.py compares
the engine's results with these fingerprints bit for bit.

    python tests/golden_plain.py

Re-recorded (2026-12-14, Intel Xeon; the first record was made on an AMD EPYC) after
three changes of the line sweep's code (issue 16: shifts written only where a block
sticks, the step's numbers kept in registers, 1D inner lines without the edge
handling).  They change no formula, but with fast-math LLVM may round a
reassociated sum differently in differently shaped code: in the f32 RK4 case one
block's x differed by 1 ulp at step 3 (the old and the new engine each differ from
the numpy oracle by 1 ulp in 26 and 27 blocks there), which the chaotic dynamics grow
to 2.5e-5 of ``x_sum`` by step 400; the f64 RK4 case moved by 3e-15.  The other two
cases kept their sha256 (x, v and the flags) bit for bit; their energies moved by
1-2 ulp (the sum of the energy compiled for this CPU).  The first record is in the
git history (commit 21e282f and before); the guard compares the plain engine with
the options compiled in against the plain engine as it now is, and checks the
sha256 only on the CPU model that recorded it (elsewhere to 1e-6).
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
