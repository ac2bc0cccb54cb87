"""The Taichi engine against the numpy oracle, exact solutions and invariants."""

import math

import numpy as np
import pytest
from oracle import step_with_oracle

from taichi_slider import Scene, State
from taichi_slider.model.initial import mode_frequency, mode_shape
from taichi_slider.model.lattice import BOUNDARY, force, total_energy
from taichi_slider.solvers.reference import ReferenceEngine

BOUNDARIES = list(BOUNDARY)
INTEGRATORS = ["verlet", "rk4"]
STRATEGIES = ["ensemble", "bands", "lattice"]


def small_scene(dim, bc, integrator, dtype="f64", **kw):
    # Big enough for the single-sweep order (14 lines for RK4: 1D tiles of 2 blocks).
    size = 28 if dim == 1 else 14
    return Scene(
        dim=dim,
        size=size,
        bc=bc,
        mu=2.0,
        dt=0.05,
        t_end=15,
        realizations=2,
        seed=3,
        integrator=integrator,
        dtype=dtype,
        **kw,
    )


# ---------------------------------------------------------------- oracle agreement
# Every stepping path: the single sweep with vector lanes (the CPU default; 4 lanes
# for 2 realizations, so padding lanes too), pass after pass with lanes, and the
# lattice-parallel strategy (the GPU default).
PATHS = {
    "sweep": dict(stepping="ensemble", lanes=4),
    "passes": dict(stepping="ensemble", lanes=2, pipeline=False),
    "lattice": dict(stepping="lattice"),
}


@pytest.mark.parametrize("path", list(PATHS))
@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("bc", BOUNDARIES)
@pytest.mark.parametrize("dim", [1, 2])
def test_engine_matches_numpy_oracle_step_for_step(ts, dim, bc, integrator, path):
    scene = small_scene(dim, bc, integrator)
    engine = ts.Engine(scene, **PATHS[path])
    assert engine.boundary is BOUNDARY[bc]  # what the kernels compile in
    assert engine.pipelined == (path == "sweep")
    assert engine.lanes == PATHS[path].get("lanes", 1)
    ref = ReferenceEngine(scene)
    changed = step_with_oracle(engine, ref, rounds=6, steps=50, atol=1e-11)  # 300 steps
    energy, stuck = engine.measure()
    np.testing.assert_allclose(energy, ref.energy(), rtol=1e-12)
    np.testing.assert_allclose(stuck, 1 - ref.slipping.reshape(2, -1).mean(1))
    assert changed > 0, "the run exercised no stick or slip event"


@pytest.mark.parametrize("path", ["sweep", "lattice"])
@pytest.mark.parametrize("dim", [1, 2])
def test_periodic_lattice_of_a_power_of_two_matches_the_oracle(ts, dim, path):
    # Its wrap is an AND of the index (integrators.neighbour), not compare-and-select.
    scene = small_scene(dim, "periodic", "verlet").replace(size=32 if dim == 1 else 16)
    engine = ts.Engine(scene, **PATHS[path])
    ref = ReferenceEngine(scene)
    assert step_with_oracle(engine, ref, rounds=4, steps=50, atol=1e-11) > 0


def banded_scene(dim, bc, integrator, dtype="f64", **kw):
    """Big enough for 3 bands of at least 2 k + 2 lines (k passes: 6 for RK4), and
    no more (a 1D line is a tile of LINE_BLOCKS blocks)."""
    from taichi_slider.solvers.taichi.engine import LINE_BLOCKS

    lines = 3 * (2 * (6 if integrator == "rk4" else 3) + 2)
    return small_scene(dim, bc, integrator, dtype, **kw).replace(
        size=LINE_BLOCKS * lines if dim == 1 else lines, realizations=3
    )


@pytest.mark.parametrize(
    "integrator", ["verlet", pytest.param("rk4", marks=pytest.mark.slow)]
)
@pytest.mark.parametrize("bc", BOUNDARIES)
@pytest.mark.parametrize("dim", [1, 2])
def test_bands_match_numpy_oracle_step_for_step(ts, dim, bc, integrator):
    """One lattice cut into 3 bands (uneven: the cuts are not a multiple of anything),
    their seams finished by the second launch: the oracle's numbers, and on a
    periodic lattice the single sweep's bit for bit (elsewhere the two launches are
    compiled apart, and fast math may round differently at the cuts)."""
    scene = banded_scene(dim, bc, integrator)
    engine = ts.Engine(scene, stepping="bands", bands=3)
    assert (engine.n_bands, engine.lanes, engine.pipelined) == (3, 4, True)
    ref = ReferenceEngine(scene)
    changed = step_with_oracle(engine, ref, rounds=4, steps=50, atol=1e-11)
    assert changed > 0, "the run exercised no stick or slip event"
    energy, _ = engine.measure()
    np.testing.assert_allclose(energy, ref.energy(), rtol=1e-12)
    if engine.boundary.wraps:
        sweep = ts.Engine(scene, stepping="ensemble", lanes=4)
        sweep.advance(200)
        np.testing.assert_array_equal(engine.get_state().x, sweep.get_state().x)
        np.testing.assert_array_equal(engine.get_force(), sweep.get_force())


def test_bands_compile_leaves_the_state_and_huge_lattices_pick_them(ts):
    from taichi_slider.solvers.taichi.engine import BANDS_FROM, choose_strategy

    scene = banded_scene(1, "periodic", "verlet")
    engine = ts.Engine(scene, stepping="bands")
    before = engine.checkpoint()
    engine.compile()
    after = engine.checkpoint()
    for name in before:
        np.testing.assert_array_equal(before[name], after[name])
    assert choose_strategy(Scene(size=4096, realizations=1), "cpu") == "ensemble"
    huge = Scene(dim=2, size=1 + int(BANDS_FROM**0.5), realizations=4)
    assert choose_strategy(huge, "cpu") == "bands"
    # On a GPU: tiles where a tile fits in a work group's shared memory (Vulkan's
    # guaranteed 16 KiB where the device cannot say), lattice where none does
    assert choose_strategy(huge, "gpu") == "tiles"
    assert choose_strategy(huge.replace(integrator="rk4"), "gpu") == "lattice"
    with pytest.raises(ValueError, match="bands = 4"):
        ts.Engine(scene, stepping="bands", bands=4)
    with pytest.raises(ValueError, match="bands = 2"):
        ts.Engine(scene, stepping="ensemble", bands=2)
    with pytest.raises(ValueError, match="at least 8 lines"):
        ts.Engine(Scene(size=6, realizations=2, t_end=1), stepping="bands")


@pytest.mark.parametrize(
    "rules",
    [
        dict(stick_rule="naive"),
        dict(threshold="signed"),
        dict(stick_rule="naive", threshold="signed"),
    ],
    ids=["naive", "signed", "naive-signed"],
)
@pytest.mark.parametrize("path", ["sweep", "lattice"])
@pytest.mark.parametrize("dim", [1, 2])
def test_paper_rule_options_match_the_oracle(ts, dim, path, rules):
    """The rules offered to measure against the paper (Scene.stick_rule, threshold)
    follow the numpy oracle's step for step, and do change the run."""
    scene = small_scene(dim, "periodic", "verlet", **rules)
    engine = ts.Engine(scene, **PATHS[path])
    ref = ReferenceEngine(scene)
    changed = step_with_oracle(engine, ref, rounds=6, steps=50, atol=1e-11)
    assert changed > 0
    plain = ts.Engine(small_scene(dim, "periodic", "verlet"), **PATHS[path])
    plain.advance(300)
    assert not np.array_equal(plain.get_state().slipping, engine.get_state().slipping)


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("dim", [1, 2])
def test_engine_matches_oracle_in_f32(ts, dim, integrator):
    scene = small_scene(dim, "periodic", integrator, dtype="f32")
    engine = ts.Engine(scene)
    ref = ReferenceEngine(scene)
    engine.advance(200)
    ref.step(200)
    state = engine.get_state()
    assert state.x.dtype == np.float32
    np.testing.assert_array_equal(state.slipping, ref.slipping)
    np.testing.assert_allclose(state.x, ref.x, rtol=0, atol=2e-4)
    np.testing.assert_allclose(state.v, ref.v, rtol=0, atol=2e-4)


def test_strategies_are_bitwise_equal(ts):
    scene = small_scene(2, "periodic", "verlet")
    a = ts.Engine(scene, stepping="ensemble")
    b = ts.Engine(scene, stepping="lattice")
    a.advance(300)
    b.advance(300)
    sa, sb = a.get_state(), b.get_state()
    np.testing.assert_array_equal(sa.x, sb.x)
    np.testing.assert_array_equal(sa.v, sb.v)
    np.testing.assert_array_equal(sa.slipping, sb.slipping)


# ---------------------------------------------------------------- exact normal modes
MODE_CASES = [
    (1, "periodic", 2, 6),
    (1, "fixed", 5, 5),
    (1, "free", 8, 12),
    (2, "periodic", 4, 8),
]


def mode_error(engine, scene, t_end, check_every):
    """Phase-space error at T = t_end of the exact mode X0 cos(w T), relative to its
    amplitude: max over blocks of |(X - X0 cos wT) + i (V + w X0 sin wT)/w| / max|X0|
    (phase and amplitude errors together).  Flags are checked on the way."""
    x0 = mode_shape(scene)
    omega = mode_frequency(scene)
    if scene.dim == 1:
        start = (scene.size - scene.mode_size) // 2
        cluster = np.zeros(scene.lattice_shape, bool)
        cluster[start : start + scene.mode_size] = True
    else:
        start = (scene.size - scene.mode_size) // 2
        cluster = np.zeros(scene.lattice_shape, bool)
        cluster[start : start + scene.mode_size, start : start + scene.mode_size] = True
    n = int(round(t_end / engine.dt))
    done = 0
    while done < n:
        k = min(check_every, n - done)
        engine.advance(k)
        done += k
        state = engine.get_state()
        assert np.all(state.slipping[:, cluster]), "a cluster block stuck"
        assert not np.any(state.slipping[:, ~cluster]), "a stuck neighbour slipped"
    t = done * engine.dt
    state = engine.get_state()
    dx = state.x - x0 * math.cos(omega * t)
    dv = state.v + omega * x0 * math.sin(omega * t)
    return np.max(np.hypot(dx, dv / omega)) / np.max(np.abs(x0))


@pytest.mark.parametrize("integrator, order", [("verlet", 2), ("rk4", 4)])
@pytest.mark.parametrize("dim, bc, n, size", MODE_CASES)
def test_exact_mode_phase_and_amplitude_converge_at_order(
    ts, dim, bc, n, size, integrator, order
):
    scene = Scene(
        dim=dim,
        size=size,
        bc=bc,
        initial="mode",
        mode_size=n,
        dt=0.1,
        t_end=60,
        integrator=integrator,
    )
    engine = ts.Engine(scene)
    initial = engine.get_state()
    errors = []
    for dt in (0.1, 0.05):
        engine.set_state(initial, dt=dt)
        errors.append(mode_error(engine, scene, 60.0, check_every=100))
    # Verlet's phase error ~ dt^2 w^3 T / 24, RK4's ~ dt^4 w^5 T / 120.
    bound = {"verlet": 0.15, "rk4": 0.01}[integrator]
    assert errors[1] < bound
    ratio = errors[0] / errors[1]
    assert ratio > 0.75 * 2**order, f"errors {errors}: ratio {ratio:.2f}"


# ---------------------------------------------------------------- energy
# Max |E(T)/E(0) - 1| over a random-start run through its transient (1D, 128
# blocks, mu = 2, T = 1200, periodic), per integrator, dtype and dt.  Measured on
# this configuration: verlet 8.4e-3 / 1.8e-3, rk4 9.3e-3 / 3.0e-4 (dt 0.1 / 0.05),
# the same within 1e-5 in f32.
ENERGY_BOUNDS = {
    ("verlet", 0.1): 1.5e-2,
    ("verlet", 0.05): 4e-3,
    ("rk4", 0.1): 2e-2,
    ("rk4", 0.05): 1e-3,
}


@pytest.mark.parametrize(
    "integrator, dtype",
    [("verlet", "f64"), ("rk4", "f64"), ("verlet", "f32"), ("rk4", "f32")],
)
def test_energy_change_bounded_and_tightens_with_dt(ts, integrator, dtype):
    scene = Scene(
        size=128,
        mu=2.0,
        dt=0.1,
        t_end=1200,
        realizations=3,
        seed=11,
        integrator=integrator,
        dtype=dtype,
    )
    engine = ts.Engine(scene)
    initial = engine.get_state()
    changes = {}
    for dt in (0.1, 0.05):
        engine.set_state(initial, dt=dt)
        e0, stuck0 = engine.measure()
        worst = 0.0
        for _ in range(24):
            engine.advance(int(round(50 / dt)))
            e, stuck = engine.measure()
            worst = max(worst, float(np.max(np.abs(e / e0 - 1))))
        assert np.all(stuck > 0.4), "the run did not go through its transient"
        changes[dt] = worst
        assert worst < ENERGY_BOUNDS[(integrator, dt)], changes
    assert changes[0.05] < changes[0.1] / 2, changes


# ---------------------------------------------------------------- hand-made states
@pytest.mark.parametrize("bc", BOUNDARIES)
def test_stick_and_slip_rules_on_five_blocks(ts, bc):
    scene = Scene(size=5, bc=bc, realizations=3, dt=0.05, t_end=1)
    x = np.zeros((3, 5))
    slipping = np.zeros((3, 5), bool)
    x[0, 2], slipping[0, 2] = 0.4, True  # turns with |F| = 0.8 < 1: sticks
    x[1, 2], slipping[1, 2] = 0.8, True  # turns with |F| = 1.6: slips on
    x[2] = [1.0, 2.0, 3.0, 4.0, 5.0]  # flags from |F| > 1 (eq. 9)
    slipping[2] = np.abs(force(x[2:], bc, 1)[0]) > 1
    expected_force = {
        "periodic": [5, 0, 0, 0, -5],
        "fixed": [0, 0, 0, 0, -6],
        "free": [1, 0, 0, 0, -1],
    }[bc]
    engine = ts.Engine(scene, state=State(x, np.zeros_like(x), slipping))
    np.testing.assert_array_equal(engine.get_force()[2], expected_force)
    np.testing.assert_array_equal(slipping[2], np.abs(expected_force) > 1)

    e0, _ = engine.measure()
    # The middle block, between stuck neighbours at 0, oscillates as
    # 0.4 cos(sqrt(2) T): its turning point is at T = pi/sqrt(2) = 2.22, X = -0.4.
    engine.advance(60)
    s = engine.get_state()
    assert not s.slipping[0, 2] and s.v[0, 2] == 0
    assert s.x[0, 2] == pytest.approx(-0.4, abs=1e-4)  # stuck at its turning point
    assert not s.slipping[0, [0, 1, 3, 4]].any()  # |F| = 0.4: stay stuck
    np.testing.assert_array_equal(s.x[0, [0, 1, 3, 4]], 0)
    assert s.slipping[1, 2] and s.v[1, 2] != 0  # turned and slips on
    e1, _ = engine.measure()
    assert e1[0] == pytest.approx(e0[0], rel=1e-4)
    # A stuck block with |F| > 1 starts slipping from rest, one step later.
    engine.set_state(State(x, np.zeros_like(x), np.zeros_like(slipping)))
    engine.advance(1)
    s = engine.get_state()
    np.testing.assert_array_equal(s.x[2], x[2])  # nothing moved yet
    np.testing.assert_array_equal(s.slipping[2], np.abs(expected_force) > 1)
    np.testing.assert_array_equal(s.slipping[0], np.zeros(5, bool))  # |F| < 1 stays


# ---------------------------------------------------------------- repeatability
def test_same_seed_same_run_and_realizations_differ(ts):
    scene = Scene(size=32, mu=2.0, realizations=3, seed=5, t_end=10)
    a, b = ts.Engine(scene), ts.Engine(scene)
    a.advance(200)
    b.advance(200)
    sa, sb = a.get_state(), b.get_state()
    np.testing.assert_array_equal(sa.x, sb.x)
    np.testing.assert_array_equal(sa.slipping, sb.slipping)
    assert not np.allclose(sa.x[0], sa.x[1])
    other = ts.Engine(scene.replace(seed=6)).get_state()
    assert not np.allclose(other.x, ts.Engine(scene).get_state().x)


def test_block_energy_sums_to_total(ts):
    scene = small_scene(2, "fixed", "verlet")
    engine = ts.Engine(scene)
    engine.advance(40)
    state = engine.get_state()
    e_blocks = engine.block_energy()
    energy, _ = engine.measure()
    np.testing.assert_allclose(e_blocks.reshape(2, -1).sum(1), energy, rtol=1e-12)
    np.testing.assert_allclose(
        energy, total_energy(state.x, state.v, "fixed", 2), rtol=1e-12
    )


def test_bad_state_and_arguments_are_clear_errors(ts):
    scene = Scene(size=8, realizations=2, t_end=1)
    engine = ts.Engine(scene)
    with pytest.raises(ValueError, match="shape"):
        engine.set_state(State(np.zeros(7), np.zeros(7), np.zeros(7, bool)))
    with pytest.raises(ValueError, match="stuck blocks"):
        engine.set_state(State(np.zeros(8), np.ones(8), np.zeros(8, bool)))
    with pytest.raises(ValueError, match="Scene.dt = 1.0: must satisfy 0 < dt <"):
        engine.set_state(engine.get_state(), dt=1.0)
    with pytest.raises(AttributeError):
        engine.dt = 0.01  # a new step is a restart, never a change under the run
    with pytest.raises(ValueError, match="n_steps"):
        engine.advance(-1)
    with pytest.raises(ValueError, match="stepping"):
        ts.Engine(scene, stepping="fast")


def test_lane_choice_fills_a_vector_and_gives_each_thread_a_group():
    from taichi_slider.solvers.taichi.engine import choose_lanes

    def lanes(R, threads=2, stepping="ensemble", dtype="f64"):
        return choose_lanes(Scene(realizations=R, dtype=dtype), stepping, threads)

    assert lanes(25) == 4 and lanes(25, dtype="f32") == 8  # one 256-bit vector
    assert lanes(4) == 2 and lanes(3) == 2 and lanes(8) == 4 and lanes(8, dtype="f32") == 4
    assert lanes(1) == 1 and lanes(25, stepping="lattice") == 1
    assert lanes(100) == 4 and lanes(25, threads=1) == 4 and lanes(25, threads=16) == 2
    assert lanes(4, stepping="bands") == 4 and lanes(25, stepping="bands") == 4
    assert lanes(3, stepping="bands", dtype="f32") == 4 and lanes(1, stepping="bands") == 1


def test_bad_lanes_are_clear_errors(ts):
    scene = Scene(size=8, realizations=2, t_end=1)
    with pytest.raises(ValueError, match="lanes = 3"):
        ts.Engine(scene, lanes=3)
    with pytest.raises(ValueError, match="lanes = 2"):
        ts.Engine(scene, stepping="lattice", lanes=2)
