"""Scene validation and loading (no Taichi needed)."""

import math

import pytest

from taichi_slider.model.scene import Scene, stability_limit


def test_defaults_are_valid_and_frozen():
    scene = Scene()
    assert scene.shape == (1, 4096)
    with pytest.raises(Exception):
        scene.mu = 3.0  # frozen


def test_derived_quantities():
    scene = Scene(dim=2, size=8, realizations=3, dt=0.1, t_end=10, record_interval=0.5)
    assert scene.shape == (3, 8, 8)
    assert scene.n_blocks == 64
    assert scene.n_steps == 100
    assert scene.record_steps == 5
    assert Scene(dim=1, size=5, bc="fixed").n_springs == 6
    assert Scene(dim=1, size=5, bc="free").n_springs == 4
    assert Scene(dim=2, size=4, bc="periodic").n_springs == 32


@pytest.mark.parametrize(
    "integrator, dim, limit",
    [
        ("verlet", 1, 1.0),
        ("verlet", 2, 1 / math.sqrt(2)),
        ("rk4", 1, math.sqrt(2)),
        ("rk4", 2, 1.0),
    ],
)
def test_stability_limits(integrator, dim, limit):
    assert stability_limit(integrator, dim) == pytest.approx(limit)
    Scene(dim=dim, integrator=integrator, dt=0.99 * limit, t_end=10)  # just inside
    for dt in (limit, 1.01 * limit):  # at and beyond
        with pytest.raises(ValueError, match=r"Scene\.dt .*stability limit"):
            Scene(dim=dim, integrator=integrator, dt=dt, t_end=10)


@pytest.mark.parametrize(
    "changes, field, hint",
    [
        ({"mu": 0}, "mu", "> 0"),
        ({"mu": -1.5}, "mu", "> 0"),
        ({"mu": float("nan")}, "mu", "finite"),
        ({"size": 0}, "size", ">= 1"),
        ({"dim": 3}, "dim", "1 .*or 2"),
        ({"bc": "open"}, "bc", "periodic, fixed, free"),
        ({"dt": 0}, "dt", "0 < dt"),
        ({"dt": -0.1}, "dt", "0 < dt"),
        ({"t_end": 0.01, "dt": 0.05}, "t_end", ">= dt"),
        ({"realizations": 0}, "realizations", ">= 1"),
        ({"seed": -1}, "seed", "0 <= seed < 2147483648"),
        ({"seed": 2**31}, "seed", "0 <= seed < 2147483648"),
        ({"integrator": "euler"}, "integrator", "verlet, rk4"),
        ({"dtype": "f16"}, "dtype", "f32, f64"),
        ({"size": 2.5}, "size", "integer"),
        ({"realizations": True}, "realizations", "integer"),
        ({"record_interval": 0}, "record_interval", "> 0"),
        ({"initial": "sine"}, "initial", "random, mode, file"),
        ({"initial": "mode"}, "mode_size", ">= 1"),
        ({"initial": "mode", "mode_size": 10, "size": 11}, "mode_size", ">= 12"),
        (
            {"initial": "mode", "mode_size": 4, "size": 8, "mode_index": 5},
            "mode_index",
            "1 .. ",
        ),
        ({"mode_size": 4}, "mode_size", "only used"),
        ({"initial": "file"}, "initial_file", ".npz"),
        ({"size": 1, "bc": "periodic"}, "size", "no spring"),
        ({"size": 1, "bc": "free"}, "size", "no spring"),
    ],
)
def test_bad_values_name_the_field(changes, field, hint):
    with pytest.raises(ValueError, match=rf"Scene\.{field} = .*{hint}"):
        Scene(**changes)


def test_single_block_with_fixed_edges_is_valid():
    assert Scene(size=1, bc="fixed").n_springs == 2


def test_mode_fits_fixed_lattice_exactly():
    Scene(initial="mode", mode_size=8, size=8, bc="fixed")


def test_toml_roundtrip(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text('dim = 2\nsize = 16\nbc = "fixed"\nmu = 2.5\nt_end = 100\n')
    scene = Scene.from_toml(path)
    assert (scene.dim, scene.size, scene.bc, scene.mu, scene.t_end) == (
        2,
        16,
        "fixed",
        2.5,
        100.0,
    )
    assert Scene.from_dict(scene.to_dict()) == scene


def test_toml_scene_table_and_relative_initial_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[scene]\nsize = 8\ninitial = "file"\ninitial_file = "x.npy"\n')
    scene = Scene.from_toml(path)
    assert scene.initial_file == str(tmp_path / "x.npy")


def test_toml_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("size = = 3\n")
    with pytest.raises(ValueError, match="malformed TOML"):
        Scene.from_toml(bad)
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("size = 8\nsmu = 2\n")
    with pytest.raises(ValueError, match="unknown scene field.*smu"):
        Scene.from_toml(unknown)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text('mu = "two"\n')
    with pytest.raises(ValueError, match=r"wrong\.toml: Scene\.mu"):
        Scene.from_toml(wrong)
    with pytest.raises(FileNotFoundError):
        Scene.from_toml(tmp_path / "missing.toml")
