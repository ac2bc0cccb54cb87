"""The engine at the extremes: tiny and huge mu, the smallest lattices, each boundary."""

import numpy as np
import pytest

from taichi_slider import Scene, simulate
from taichi_slider.reference import ReferenceEngine


def test_tiny_mu_nothing_ever_slips(ts):
    scene = Scene(size=64, mu=1e-4, t_end=50, realizations=2, seed=1)
    engine = ts.Engine(scene)
    before = engine.get_state()
    assert not before.slipping.any()
    engine.advance(1000)
    after = engine.get_state()
    np.testing.assert_array_equal(after.x, before.x)
    np.testing.assert_array_equal(after.v, 0)
    assert not after.slipping.any()


def test_huge_mu_stays_finite_and_conserves_energy(ts):
    scene = Scene(dim=2, size=16, mu=1e4, t_end=20, realizations=2, seed=2)
    run = simulate(scene)
    assert np.all(np.isfinite(run.state.x))
    assert run.stuck_fraction[:, -1].max() < 0.05  # almost everything slips
    assert run.energy_relative_change < 1e-2


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
@pytest.mark.parametrize("size", [1, 2, 3])
def test_smallest_lattices_match_the_oracle(ts, bc, size):
    if size == 1 and bc != "fixed":
        with pytest.raises(ValueError, match="no spring"):
            Scene(size=size, bc=bc)
        return
    scene = Scene(size=size, bc=bc, mu=3.0, t_end=10, realizations=3, seed=4)
    engine = ts.Engine(scene)
    ref = ReferenceEngine(scene)
    engine.advance(200)
    ref.step(200)
    state = engine.get_state()
    np.testing.assert_array_equal(state.slipping, ref.slipping)
    np.testing.assert_allclose(state.x, ref.x, atol=1e-11)
    np.testing.assert_allclose(engine.measure()[0], ref.energy(), rtol=1e-12)
