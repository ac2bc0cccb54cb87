"""Step an engine and the numpy oracle side by side (shared by the oracle tests)."""

import numpy as np


def step_with_oracle(engine, ref, rounds: int, steps: int, atol: float) -> int:
    """Advance both ``rounds`` times by ``steps``, comparing flags exactly and
    ``x``, ``v`` to ``atol`` after each; returns the number of flag changes seen."""
    flips = 0
    before = ref.slipping.copy()
    for _ in range(rounds):
        engine.advance(steps)
        ref.step(steps)
        state = engine.get_state()
        np.testing.assert_array_equal(state.slipping, ref.slipping)
        np.testing.assert_allclose(state.x, ref.x, rtol=0, atol=atol)
        np.testing.assert_allclose(state.v, ref.v, rtol=0, atol=atol)
        flips += np.count_nonzero(ref.slipping != before)
        before = ref.slipping.copy()
    return flips
