"""Labelled data: the short repr of a Run, Run.to_xarray, and the sweep's
results.nc with its dtypes, units and descriptions."""

import json
import sys

import numpy as np
import pytest

from taichi_slider.run.labelled import COLUMN_ATTRS, sweep_dataset

xr = pytest.importorskip("xarray")


@pytest.fixture(scope="module")
def chain(ts):
    return ts.simulate(ts.Scene(size=16, t_end=6, realizations=3, bc="fixed", mu=3.0))


@pytest.fixture(scope="module")
def array(ts):
    scene = ts.Scene(dim=2, size=6, t_end=3, realizations=2, k_plate=0.1, f_dynamic=0.1)
    return ts.simulate(scene)


def test_repr_is_one_short_line_with_scene_shape_cs_and_energy(chain):
    text = repr(chain)
    assert len(text) < 300 and "\n" not in text, text
    final = chain.stuck_fraction[:, -1].mean()
    for part in ("1D fixed N=16", "μ=3", "R=3", "nT=7", f"{final:.4f}", "energy change"):
        assert part in text, (part, text)


def test_to_xarray_labels_the_series_and_the_final_state(chain):
    data = chain.to_xarray()
    assert data.sizes == {"realization": 3, "time": 7, "block": 16}
    np.testing.assert_array_equal(data.time, chain.t)
    np.testing.assert_array_equal(data.stuck_fraction, chain.stuck_fraction)
    np.testing.assert_array_equal(data.energy, chain.energy)
    np.testing.assert_array_equal(data.displacement, chain.state.x)
    assert data.slipping.dtype == bool and data.slipping.dims == ("realization", "block")
    for name in ("time", "stuck_fraction", "energy", "displacement", "velocity", "cs_f"):
        assert data[name].attrs["units"] and data[name].attrs["description"], name
    assert data.time.attrs["units"] == "sqrt(m/k)"
    summary = json.loads(data.attrs["summary"])
    assert summary["scene"] == chain.scene.to_dict() == json.loads(data.attrs["scene"])
    assert summary["cs_f_mean"] == pytest.approx(data.attrs["cs_f_mean"])
    assert "work" not in data and "dissipated" not in data


def test_to_xarray_of_an_array_with_flows_survives_netcdf(array, tmp_path):
    data = array.to_xarray()
    assert data.stuck_fraction.dims == ("realization", "time")
    assert data.velocity.dims == ("realization", "row", "column")
    assert {"work", "dissipated"} <= set(data.data_vars)
    data.to_netcdf(tmp_path / "run.nc", engine="scipy")
    with xr.open_dataset(tmp_path / "run.nc", engine="scipy") as back:
        assert back.slipping.dtype == bool
        np.testing.assert_array_equal(back.slipping, array.state.slipping)
        assert json.loads(back.attrs["summary"])["scene"]["dim"] == 2


def test_to_xarray_without_xarray_says_so_in_one_line(chain, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError) as info:
        chain.to_xarray()
    message = str(info.value)
    assert "\n" not in message and "pip install xarray" in message


ROWS = [
    dict(
        mu=mu,
        bc=bc,
        key=f"p{i:03d}",
        realizations=2,
        cs_f_mean=0.5,
        cs_f_std=0.01,
        mean_cluster_size=3.0,
        transient_length=float("nan"),
        steady_reached=i == 1,
        energy_change=1e-4,
        wall_seconds=0.5,
    )
    for i, (mu, bc) in enumerate(
        [(8, "periodic"), (8, "fixed"), (2, "periodic"), (2, "fixed")]
    )
]


def test_sweep_dataset_keeps_dtypes_grid_order_and_units():
    grid = sweep_dataset(ROWS, ["mu", "bc"], {"mu": [8, 2], "bc": ["periodic", "fixed"]})
    assert grid.cs_f_mean.dims == ("mu", "bc")
    assert list(grid.mu.values) == [8, 2]  # the sweep file's order, not sorted
    assert grid.steady_reached.dtype == bool and grid.realizations.dtype.kind == "i"
    assert bool(grid.steady_reached.sel(mu=8, bc="fixed")) is True
    assert grid.key.sel(mu=2, bc="fixed").item() == "p003"
    assert set(grid.data_vars) == set(ROWS[0]) - {"mu", "bc"}
    for name in grid.data_vars:
        assert grid[name].attrs == COLUMN_ATTRS[name], name
    assert grid.mu.attrs["units"] == "f_s^2/k" and "units" not in grid.bc.attrs
    listed = sweep_dataset(ROWS, ["mu", "bc"])
    assert listed.sizes == {"point": 4} and str(listed.point[0].item()) == "p000"
    assert listed.mu.dims == ("point",)


def test_results_nc_of_a_sweep_has_dtypes_units_and_descriptions(ts, tmp_path):
    from taichi_slider.sweep import Sweep, run_sweep

    sweep = Sweep.from_dict(
        {
            "scene": {"size": 16, "t_end": 4, "realizations": 2},
            "sweep": {"mu": [2, 4]},
        },
        source="tiny",
    )
    run_sweep(sweep, tmp_path / "out")
    with xr.open_dataset(tmp_path / "out" / "results.nc") as data:
        assert data.steady_reached.dtype == bool
        assert data.realizations.dtype.kind == "i"
        assert list(data.realizations.values) == [2, 2]
        assert data.cs_f_mean.attrs["long_name"] == "Cs_f"
        assert data.transient_length.attrs["units"] == "sqrt(m/k)"
        assert data.mu.attrs["description"].startswith("energy per block")
        assert data.attrs["source"] == "tiny"


def test_every_table_column_has_its_attributes():
    from taichi_slider.sweep import COLUMNS_BY_VERSION

    every = {name for columns in COLUMNS_BY_VERSION.values() for name in columns}
    assert set(COLUMN_ATTRS) == {"key", *every}


def test_the_scene_fields_attributes_come_from_the_field_table():
    from taichi_slider.model.fields import FIELDS
    from taichi_slider.run.labelled import SCENE_ATTRS

    assert list(SCENE_ATTRS) == list(FIELDS)
    assert SCENE_ATTRS["mu"] == {
        "units": "f_s^2/k",
        "long_name": "μ",
        "description": FIELDS["mu"].help,
    }
    assert "units" not in SCENE_ATTRS["bc"] and SCENE_ATTRS["dt"]["units"] == "sqrt(m/k)"
