"""The numpy oracle on its own: lattice quantities and the stick/slip rule."""

import numpy as np
import pytest

from taichi_slider import Scene
from taichi_slider.model.initial import initial_state, random_state
from taichi_slider.model.lattice import block_energy, force, spring_energy, total_energy
from taichi_slider.solvers.reference import ReferenceEngine, hermite, stick_slip

X4 = np.array([[1.0, 2.0, 3.0, 4.0]])
# Hand-computed forces F_i = sum_j (X_j - X_i) on the chain X = 1, 2, 3, 4.
F4 = {
    "periodic": [4.0, 0.0, 0.0, -4.0],
    "fixed": [0.0, 0.0, 0.0, -5.0],
    "free": [1.0, 0.0, 0.0, -1.0],
}
# Spring energies: periodic (1,1,1,9)/2; fixed adds walls 1 and 16; free (1,1,1)/2.
E4 = {"periodic": 6.0, "fixed": 1.5 + 8.5, "free": 1.5}


@pytest.mark.parametrize("bc", ["periodic", "fixed", "free"])
def test_force_and_energy_by_hand(bc):
    np.testing.assert_array_equal(force(X4, bc, 1)[0], F4[bc])
    assert spring_energy(X4, bc, 1)[0] == pytest.approx(E4[bc])
    e = block_energy(X4, np.zeros_like(X4), bc, 1)
    assert e.sum() == pytest.approx(E4[bc])


def test_2d_force_by_hand():
    x = np.zeros((1, 3, 3))
    x[0, 1, 1] = 1.0
    f = force(x, "fixed", 2)[0]
    assert f[1, 1] == -4.0
    assert f[0, 1] == f[2, 1] == f[1, 0] == f[1, 2] == 1.0
    assert f[0, 0] == 0.0
    assert spring_energy(x, "fixed", 2)[0] == pytest.approx(2.0)


def test_random_state_has_energy_mu_per_block():
    scene = Scene(dim=2, size=8, mu=2.5, realizations=3, seed=4)
    state = random_state(scene)
    np.testing.assert_allclose(spring_energy(state.x, "periodic", 2), 64 * 2.5)
    np.testing.assert_array_equal(state.v, 0)
    np.testing.assert_array_equal(state.slipping, np.abs(force(state.x, "periodic", 2)) > 1)


def test_random_start_options_uniform_and_signed_threshold():
    base = Scene(dim=1, size=512, mu=2.0, realizations=2, seed=4)
    uniform = random_state(base.replace(random_distribution="uniform"))
    np.testing.assert_allclose(spring_energy(uniform.x, "periodic", 1), 512 * 2.0)
    # Uniform on [-1, 1] scaled: bounded, unlike the Gaussian of the same energy.
    assert np.abs(uniform.x).max() < np.abs(random_state(base).x).max()
    signed = random_state(base.replace(threshold="signed"))
    f = force(signed.x, "periodic", 1)
    np.testing.assert_array_equal(signed.slipping, f > 1)
    assert (signed.slipping < (np.abs(f) > 1)).any()  # F < -1 stays stuck


def test_realizations_do_not_depend_on_ensemble_size():
    small = random_state(Scene(size=32, realizations=2, seed=7))
    large = random_state(Scene(size=32, realizations=5, seed=7))
    np.testing.assert_array_equal(small.x, large.x[:2])
    assert not np.allclose(large.x[0], large.x[1])


def test_hermite_is_exact_for_cubics():
    # x(t) = t^3 - t on [0, 1]: endpoints and slopes fix the cubic.
    s = np.linspace(0, 1, 7)
    x = hermite(s, 0.0, -1.0, 0.0, 2.0, 1.0)
    np.testing.assert_allclose(x, s**3 - s, atol=1e-15)


def test_stick_slip_rules():
    slipping = np.array([True, True, True, False, False])
    x0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    v0 = np.array([0.1, 0.1, 0.0, 0.0, 0.0])
    x1 = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    v1 = np.array([-0.1, -0.1, 0.1, 0.0, 0.0])
    f0 = np.array([-0.5, -2.0, -0.5, 0.5, 1.5])
    f1 = np.array([-0.5, -2.0, -0.5, 0.9, 1.5])
    v, slip, shift = stick_slip(x0, v0, x1, v1, f0, f1, slipping, 0.1)
    # 0: turns with |F| < 1 -> sticks; 1: turns with |F| >= 1 -> slips on;
    # 2: starts from rest (v0 = 0) -> no stick; 3: stuck, |F| < 1 stays; 4: |F| > 1 slips.
    np.testing.assert_array_equal(slip, [False, True, True, False, True])
    np.testing.assert_array_equal(v, [0.0, -0.1, 0.1, 0.0, 0.0])
    # Turning point at s = 1/2: x(1/2) = dt/8 (v0 - v1) = 0.0025.
    assert shift[0] == pytest.approx(0.1 / 8 * 0.2)
    np.testing.assert_array_equal(shift[1:], 0)


def test_reference_conserves_energy_roughly():
    scene = Scene(size=64, mu=2.0, dt=0.05, t_end=50, realizations=2, seed=1)
    ref = ReferenceEngine(scene)
    e0 = ref.energy()
    ref.step(1000)
    assert np.max(np.abs(ref.energy() / e0 - 1)) < 5e-3
    assert np.all(ref.v[~ref.slipping] == 0)


def test_initial_state_from_file_validates(tmp_path):
    scene = Scene(size=4, bc="fixed", initial="file", initial_file=str(tmp_path / "s.npz"))
    np.savez(
        tmp_path / "s.npz",
        x=np.array([0.0, 2.0, 0.0, 0.0]),
        v=np.array([0.0, 0.0, 0.0, 1.0]),
        slipping=np.array([0, 1, 0, 0], bool),
    )
    with pytest.raises(ValueError, match="stuck blocks .* v = 0"):
        initial_state(scene)
    np.savez(tmp_path / "s.npz", x=np.zeros(5))
    with pytest.raises(ValueError, match="shape"):
        initial_state(scene)
    np.savez(tmp_path / "s.npz", x=np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="NaN"):
        initial_state(scene)
    np.save(tmp_path / "x.npy", np.array([0.0, 2.0, 0.0, 0.0]))
    state = initial_state(scene.replace(initial_file=str(tmp_path / "x.npy")))
    np.testing.assert_array_equal(state.slipping[0], [True, True, True, False])
    missing = scene.replace(initial_file=str(tmp_path / "none.npz"))
    with pytest.raises(ValueError, match="no such file"):
        initial_state(missing)


def test_total_energy_matches_block_sum():
    scene = Scene(dim=2, size=6, bc="free", realizations=2)
    s = initial_state(scene)
    v = np.random.default_rng(0).standard_normal(s.x.shape)
    e = block_energy(s.x, v, "free", 2).reshape(2, -1).sum(1)
    np.testing.assert_allclose(total_energy(s.x, v, "free", 2), e)


def test_turning_point_rule_leaks_far_less_than_naive():
    # RK4 at dt = 0.05 through 600 time units of transient: the naive rule (V = 0 at
    # the step's end, the paper's MD) loses ~1.3e-3 of the energy, the turning-point
    # rule ~1.4e-4 (its rest is RK4's own error).
    scene = Scene(
        size=128, mu=2.0, dt=0.05, t_end=600, realizations=3, seed=11, integrator="rk4"
    )
    changes = {}
    for rule in ("turning-point", "naive"):
        ref = ReferenceEngine(scene, stick_rule=rule)
        e0 = ref.energy()
        ref.step(scene.n_steps)
        changes[rule] = np.max(np.abs(ref.energy() / e0 - 1))
    assert changes["turning-point"] < changes["naive"] / 5, changes
    with pytest.raises(ValueError, match="stick_rule"):
        ReferenceEngine(scene, stick_rule="late")
