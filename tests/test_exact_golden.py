"""The fast exact solver's events on fixed small scenes are those recorded in
``tests/data/golden_exact_events.json``: the same events in the same order, times to
1e-12, the same counts.  A refactoring of the exact wing must reproduce them exactly
(regenerate only for a change of behaviour argued in its own commit:
``PYTHONPATH=. python tests/test_exact_golden.py``)."""

import json
from pathlib import Path

import pytest

from taichi_slider import Scene
from taichi_slider.solvers.exact import search as exact_search
from taichi_slider.solvers.exact.engine import FastExactEngine

GOLDEN = Path(__file__).parent / "data" / "golden_exact_events.json"
#: Event times agree to this (absolute, nondimensional time).
TIME_TOL = 1e-12
#: One 1D chain of 64 blocks per edge condition, to T = 200: the compiled loop and,
#: to T = 60, the numpy searches.
CASES = {
    f"{bc}-{variant}": (bc, compiled, t_end)
    for bc in ("periodic", "fixed", "free")
    for variant, compiled, t_end in (("compiled", True, 200), ("numpy", False, 60))
}


def run(bc: str, compiled: bool, t_end: int):
    """``(event log, event counts)`` of the case's scene from its initial state."""
    scene = Scene(
        integrator="exact", dim=1, size=64, bc=bc, mu=2.0, dt=1.0, t_end=t_end, seed=11
    )
    engine = FastExactEngine(scene, log_events=True, compiled=compiled)
    engine.advance(t_end)
    return engine.event_log(0), engine.event_counts


def record() -> None:
    data = {}
    for name, case in CASES.items():
        log, counts = run(*case)
        data[name] = {"events": [list(e) for e in log], "counts": counts}
    GOLDEN.write_text(json.dumps(data, indent=0) + "\n")


@pytest.mark.parametrize("name", list(CASES))
def test_the_events_and_counts_are_the_recorded_ones(name):
    bc, compiled, t_end = CASES[name]
    if compiled and not exact_search.AVAILABLE:
        pytest.skip("needs numba")
    golden = json.loads(GOLDEN.read_text())[name]
    log, counts = run(bc, compiled, t_end)
    assert len(log) == len(golden["events"]) > 100
    for (t, kind, block), (t_gold, kind_gold, block_gold) in zip(log, golden["events"]):
        assert (kind, block) == (kind_gold, block_gold)
        assert abs(t - t_gold) <= TIME_TOL
    expected = golden["counts"]
    if compiled:
        assert counts == expected
        return
    # The numpy searches' candidate filters sit on numpy's own rounding, which its
    # versions' SIMD loops move (numpy 2.5 against 2.4: 584 refinements, not 587):
    # the same events, a few refinements more or fewer.
    assert {k: v for k, v in counts.items() if k != "refinements"} == {
        k: v for k, v in expected.items() if k != "refinements"
    }
    assert abs(counts["refinements"] - expected["refinements"]) <= max(
        2, 0.01 * expected["refinements"]
    )


if __name__ == "__main__":
    record()
