"""bench/numba_tuned.py: the tuned numba kernel equals the numpy oracle bit for bit,
leaves the caller's state alone, and refuses the rules it lacks."""

import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_slider import Scene
from taichi_slider.model.initial import initial_state
from taichi_slider.solvers.reference import ReferenceEngine

pytest.importorskip("numba")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

#: Lattices with partial tiles (1D: 100 = 3 x 32 + 4) and a partial group (9
#: realizations = 7 + 2 in 7-lane groups, the second padded with stuck lanes).
SIZES = {1: 100, 2: 12}


def scene_of(dim, dtype, **kw):
    return Scene(
        dim=dim, size=SIZES[dim], mu=2.0, dt=0.05, realizations=9, seed=3, dtype=dtype, **kw
    )


def start_of(scene, start):
    """The random start, or the oracle's state after 3000 steps (T = 150) from it."""
    state = initial_state(scene)
    if start == "steady":
        ref = ReferenceEngine(scene, state)
        ref.step(3000)
        state = ref.state
    return state


def assert_same(engine, ref):
    """Equal flags, and x, v and stored force equal bit for bit (signs of zero too)."""
    np.testing.assert_array_equal(engine.slipping, ref.slipping)
    for got, want in ((engine.x, ref.x), (engine.v, ref.v), (engine.f, ref.f)):
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
        bits = np.uint32 if got.dtype == np.float32 else np.uint64
        np.testing.assert_array_equal(got.view(bits), want.view(bits))


@pytest.mark.parametrize("start", ["random", "steady"])
@pytest.mark.parametrize("dtype", ["f64", "f32"])
@pytest.mark.parametrize("dim", [1, 2])
def test_tuned_kernel_equals_the_oracle_bit_for_bit(dim, dtype, start):
    from numba_tuned import TunedNumbaEngine

    scene = scene_of(dim, dtype)
    state = start_of(scene, start)
    engine = TunedNumbaEngine(scene, state)
    ref = ReferenceEngine(scene, state)
    assert_same(engine, ref)  # the same start, the same stored force
    sticks = slips = 0
    for _ in range(4):
        engine.step(100)
        for _ in range(100):
            before = ref.slipping.copy()
            ref.step(1)
            sticks += np.count_nonzero(before & ~ref.slipping)
            slips += np.count_nonzero(~before & ref.slipping)
        assert_same(engine, ref)
    # The rare paths ran: turning points, shifts and force corrections, and starts.
    assert sticks > 20 and slips > 20, (sticks, slips)


@pytest.mark.parametrize("lanes, tile", [(4, 7), (8, 100), (1, 1)])
def test_tuned_kernel_other_layouts(lanes, tile):
    """Other group and tile sizes (a whole-lattice tile, one-block tiles, one lane)
    give the same numbers."""
    from numba_tuned import TunedNumbaEngine

    scene = scene_of(1, "f64")
    engine = TunedNumbaEngine(scene, initial_state(scene), lanes=lanes, tile=tile)
    ref = ReferenceEngine(scene)
    engine.step(150)
    ref.step(150)
    assert_same(engine, ref)


@pytest.mark.parametrize("dim", [1, 2])
def test_tuned_kernel_leaves_the_callers_state_alone(dim):
    from numba_tuned import TunedNumbaEngine

    scene = scene_of(dim, "f32")
    state = initial_state(scene)
    before = state.copy()
    engine = TunedNumbaEngine(scene, state)
    engine.compile()  # on a copy of its own: the state is unchanged
    np.testing.assert_array_equal(engine.x, before.x.astype(np.float32))
    engine.step(50)
    assert engine.steps_done == 50
    assert not np.array_equal(engine.x, before.x)  # it did move
    for name in ("x", "v", "slipping"):
        np.testing.assert_array_equal(getattr(state, name), getattr(before, name))
    got = engine.get_state()
    np.testing.assert_array_equal(got.x, engine.x)
    assert got.x.shape == scene.shape and got.slipping.dtype == bool


def test_tuned_kernel_compiles_float32_throughout():
    """f32 scenes compile an all-float32 signature (no float64 promotion)."""
    import numba_tuned

    scene = scene_of(1, "f32")
    numba_tuned.TunedNumbaEngine(scene, initial_state(scene)).step(1)
    signatures = [str(s) for s in numba_tuned.verlet_1d.signatures]
    f32 = [s for s in signatures if "float32" in s]
    assert f32 and all("float64" not in s for s in f32), signatures


@pytest.mark.parametrize(
    "change",
    [
        dict(bc="fixed"),
        dict(integrator="rk4"),
        dict(k_plate=0.1),
        dict(f_dynamic=0.1),
        dict(stick_rule="naive"),
        dict(threshold="signed"),
    ],
)
def test_tuned_kernel_refuses_other_rules(change):
    from numba_tuned import TunedNumbaEngine

    scene = scene_of(1, "f64", **change)
    with pytest.raises(ValueError, match="tuned numba kernel does not implement"):
        TunedNumbaEngine(scene, initial_state(scene))


def run_bench(script, *args):
    """Run ``bench/<script>`` with ``args`` in a new process; its completed process
    (a failure shows its stderr's end)."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, str(root / "bench" / script), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def test_throughput_tuned_quick(tmp_path):
    """bench/throughput.py --tuned --quick runs (one small scene here) and writes its
    rows: the engine, the tuned and the plain kernel from both starts."""
    import json

    out = tmp_path / "tuned.json"
    proc = run_bench(
        "throughput.py",
        "--tuned",
        "--quick",
        "--scenes",
        "1D 512 x 9",
        "--dtypes",
        "f64",
        "--cache",
        str(tmp_path / "cache"),
        "--json",
        str(out),
    )
    assert "| 1D 512 x 9 | f64 | steady |" in proc.stdout
    rows = json.loads(out.read_text())["rows"]
    assert [r["start"] for r in rows] == ["random", "steady"]
    for r in rows:
        assert r["ratio_min"] <= r["ratio_median"] <= r["ratio_max"]
        assert all(len(r["rates"][k]) == 1 for k in ("engine", "tuned", "plain"))
    assert list((tmp_path / "cache").glob("steady_1d_512_r9_f64_*.npz"))


@pytest.mark.slow
def test_huge_quick(tmp_path):
    """bench/huge.py --quick runs and writes its rows: every stepping strategy per
    scene, the bandwidths it divides by (numba's parallel ones included), and each
    scene's same-size copy."""
    import json

    out = tmp_path / "huge.json"
    run_bench(
        "huge.py",
        "--quick",
        "--dtypes",
        "f64",
        "--integrators",
        "verlet",
        "--json",
        str(out),
    )
    data = json.loads(out.read_text())
    assert {"numpy_copy", "taichi_copy", "taichi_update", "numba_copy"} <= set(
        data["bandwidth"]["used"]
    )
    limit = max(data["bandwidth"]["used"].values()) / 64
    rows = data["rows"]
    assert {r["stepping"] for r in rows} == {"bands", "ensemble", "lattice"}
    for r in rows:
        assert r["fraction"] == pytest.approx(r["median"] / limit)
        assert r["same_size_copy"] > 0 and r["fraction_same_size"] > 0
