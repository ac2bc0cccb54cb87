"""The ``tiles`` strategy's geometry (no device needed): how lattices are cut into
tiles that fit a work group's shared memory, and how an advance becomes launches.
The numbers of the strategy itself are checked on a Vulkan device against the numpy
oracle (``tests/test_backends.py``)."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import taichi_slider as ts
from taichi_slider.solvers.taichi import passes, tiles
from taichi_slider.solvers.taichi.engine import choose_strategy

KIB = 1024


def scene_of(**kw):
    base = dict(bc="periodic", mu=2.0, dt=0.1, integrator="verlet", t_end=10)
    return ts.Scene(**dict(base, **kw))


def plan(scene, shared, **kw):
    return tiles.plan_tiles(scene, len(passes.PASSES[scene.integrator]), shared, **kw)


@settings(max_examples=200, deadline=None)
@given(
    dim=st.sampled_from([1, 2]),
    size=st.integers(3, 5000),
    integrator=st.sampled_from(["verlet", "rk4"]),
    dtype=st.sampled_from(["f32", "f64"]),
    bc=st.sampled_from(["periodic", "fixed", "free"]),
    friction=st.booleans(),
    shared=st.sampled_from([2 * KIB, 4 * KIB, 16 * KIB, 32 * KIB, 48 * KIB]),
)
def test_a_plan_covers_the_lattice_within_the_shared_memory(
    dim, size, integrator, dtype, bc, friction, shared
):
    if dim == 2:
        size = size % 300 + 3
    extra = dict(f_dynamic=0.2) if friction else {}
    scene = scene_of(dim=dim, size=size, integrator=integrator, dtype=dtype, bc=bc,
                     **extra)  # fmt: skip
    geometry = plan(scene, shared, min_own_share=0)
    if geometry is None:  # not one block of its own fits, at one step a launch
        reach = len(passes.PASSES[integrator]) - 1
        room = shared // tiles.cell_bytes(scene)
        side = room if dim == 1 else int(room**0.5)
        assert scene.n_blocks > room and min(side, size) - 2 * reach < 1
        return
    assert geometry.cells * tiles.cell_bytes(scene) <= shared
    assert geometry.steps >= 1
    if geometry.whole:
        assert (geometry.ext, geometry.own, geometry.halo) == (size, size, 0)
        assert geometry.n_tiles == 1
        return
    reach = len(passes.PASSES[integrator]) - 1
    assert geometry.halo == geometry.steps * reach  # the cone of the steps a launch
    assert geometry.own + 2 * geometry.halo == geometry.ext
    assert geometry.ext <= size  # a periodic tile holds each block once
    assert (geometry.tiles_per_axis - 1) * geometry.own < size
    assert geometry.tiles_per_axis * geometry.own >= size
    if geometry.steps > 1:  # more steps a launch only while half the tile is its own
        assert geometry.own_share >= tiles.MIN_OWN_SHARE
    blocks = scene.n_blocks * scene.realizations
    if geometry.own_share < tiles.TARGET_OWN_SHARE and geometry.steps > 1:
        assert (geometry.steps - 1) * blocks < tiles.LAUNCH_UPDATES


def test_the_users_scenes_are_cut_as_docs_gpu_says():
    """docs/GPU.md's table for an H100 (48 KiB of static shared memory a block)."""
    one_d = plan(scene_of(dim=1, size=4096, realizations=25), 48 * KIB)
    assert (one_d.ext, one_d.own, one_d.halo, one_d.steps) == (1365, 1229, 68, 34)
    assert one_d.n_tiles == 4
    # 2D: 10^5 blocks a step; a second step a launch, to carry more work a launch
    two_d = plan(scene_of(dim=2, size=64, realizations=25), 48 * KIB)
    assert (two_d.ext, two_d.own, two_d.halo, two_d.steps) == (36, 28, 4, 2)
    assert two_d.n_tiles == 9
    huge = plan(scene_of(dim=2, size=4096), 48 * KIB)
    assert (huge.ext, huge.own, huge.halo, huge.steps) == (36, 32, 2, 1)
    # RK4 in 2D f64: one step's halo of 5 leaves a 36 x 36 tile less than half its own
    assert plan(scene_of(dim=2, size=64, integrator="rk4"), 48 * KIB) is None


@pytest.mark.parametrize(
    "kw, arch, expected",
    [
        (dict(dim=1, size=4096, realizations=25), "cuda", "tiles"),
        (dict(dim=2, size=64, realizations=25), "vulkan", "tiles"),
        (dict(dim=2, size=4096), "cuda", "tiles"),
        (dict(dim=2, size=64, integrator="rk4"), "cuda", "lattice"),
        (dict(dim=1, size=4096, realizations=25), "cpu", "ensemble"),
    ],
)
def test_auto_takes_tiles_on_a_gpu_where_they_fit(monkeypatch, kw, arch, expected):
    from taichi_slider.solvers.taichi import engine

    monkeypatch.setattr(engine, "shared_memory", lambda arch: 48 * KIB)
    assert choose_strategy(scene_of(**kw), arch) == expected


@given(n_steps=st.integers(0, 500), steps=st.integers(1, 40), whole=st.booleans())
def test_an_advance_is_launches_of_at_most_the_plans_steps(n_steps, steps, whole):
    geometry = tiles.TileGeometry(1, 100, True, 50, 42, 4 * steps, steps, 3, whole, 256)
    launches = tiles.launches_of(n_steps, geometry)
    assert sum(launches) == n_steps
    assert all(1 <= n <= steps for n in launches)
    assert max(launches, default=0) - min(launches, default=0) <= 1
    if not whole:  # the state ends in the engine's own buffer, unless it cannot
        assert len(launches) % 2 == 0 or len(launches) == n_steps


def test_tiles_on_the_cpu_are_refused_in_one_line():
    scene = scene_of(dim=1, size=64)
    with pytest.raises(ValueError, match="needs a GPU backend"):
        ts.Engine(scene, stepping="tiles")


@pytest.mark.parametrize("extra", [{}, {"f_dynamic": 0.2}])
@pytest.mark.parametrize("dtype", ["f32", "f64"])
def test_the_second_copy_is_counted_at_the_fields_bytes(extra, dtype):
    """The device-memory check counts the tiles strategy's second copy of the state
    at the bytes the engine's fields take (the flag is an i8 there, an i32 in a
    tile)."""
    from taichi_slider.solvers.taichi.engine import _BYTES

    scene = scene_of(dim=1, size=16, dtype=dtype, **extra)
    engine = ts.Engine(scene)
    fields = sum(_BYTES[getattr(engine, n).dtype] for n in tiles.state_names(scene))
    assert tiles.state_bytes(scene) == fields
    assert tiles.cell_bytes(scene) > tiles.state_bytes(scene)
