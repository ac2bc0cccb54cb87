"""bench/numba_baseline.py's engine leaves the caller's state alone."""

import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_slider import Scene
from taichi_slider.model.initial import initial_state

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))


@pytest.mark.parametrize("dtype", ["f64", "f32"])
def test_numba_baseline_does_not_write_into_the_callers_state(dtype):
    from numba_baseline import NumbaEngine

    scene = Scene(dim=1, size=64, mu=2.0, dt=0.05, realizations=2, seed=1, dtype=dtype)
    state = initial_state(scene)
    before = state.copy()
    engine = NumbaEngine(scene, state)
    engine.step(50)
    assert not np.array_equal(engine.x, before.x)  # it did move
    np.testing.assert_array_equal(state.x, before.x)
    np.testing.assert_array_equal(state.v, before.v)
