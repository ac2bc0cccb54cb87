"""Sweeps: table, dataset and plots; resuming after a kill; Dask; bad sweep files."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taichi_slider.cli.main import main
from taichi_slider.run.simulate import Run
from taichi_slider.sweep import Sweep, SweepError, power_law, run_sweep

SMALL = """
[scene]
dim = 1
size = 64
mu = 2.0
dt = 0.05
t_end = 30
realizations = 2
record_interval = 1.0

[sweep]
mu = [2, 8]
checkpoint_interval = 10
"""

# Long enough (a few seconds of stepping) to be killed after its first checkpoint.
LONG = """
[scene]
dim = 1
size = 256
mu = 2.0
dt = 0.05
t_end = 20000
realizations = 4
record_interval = 5.0

[sweep]
seed = [7]
checkpoint_interval = 1000
"""


def write(tmp_path, text, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def table(out):
    """results.csv without the timing column (wall time differs between runs)."""
    lines = (Path(out) / "results.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h != "wall_seconds"]
    return [[line.split(",")[i] for i in keep] for line in lines]


def same_runs(a, b, keys):
    for key in keys:
        ra, rb = Run.load(Path(a) / "points" / key), Run.load(Path(b) / "points" / key)
        for name in ("t", "stuck_fraction", "energy"):
            assert np.array_equal(getattr(ra, name), getattr(rb, name)), (key, name)
        for name in ("x", "v", "slipping"):
            assert np.array_equal(getattr(ra.state, name), getattr(rb.state, name)), name


def test_small_sweep_writes_table_dataset_plots_and_rerun_skips(ts, tmp_path, capsys):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    for name in ("results.csv", "results.nc", "cs_f.png", "cluster_size.png", "sweep.json"):
        assert (out / name).is_file(), name
    rows = table(out)
    assert rows[0][:3] == ["mu", "key", "realizations"] and len(rows) == 3
    import xarray as xr

    with xr.open_dataset(out / "results.nc") as data:
        assert list(data["mu"].values) == [2, 8]
        assert np.all((data["cs_f_mean"] >= 0) & (data["cs_f_mean"] <= 1))
    before = {p: p.stat().st_mtime_ns for p in (out / "points").rglob("summary.json")}
    capsys.readouterr()
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert err.count("skipped") == 2 and "ran" not in err
    assert {
        p: p.stat().st_mtime_ns for p in (out / "points").rglob("summary.json")
    } == before
    assert not list((out / "checkpoints").glob("*.npz"))


def test_killed_sweep_resumes_to_the_uninterrupted_result(ts, tmp_path):
    path = write(tmp_path, LONG)
    reference = tmp_path / "reference"
    run_sweep(Sweep.from_toml(path), reference)
    out = tmp_path / "killed"
    command = [
        sys.executable,
        "-m",
        "taichi_slider.cli.main",
        "sweep",
        str(path),
        "--out",
        str(out),
        "--no-progress",
    ]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # The checkpoint proper (its temporary file, while it is written, has another name).
    checkpoint = out / "checkpoints" / "p000-seed7.npz"
    deadline = time.time() + 120
    try:
        while not checkpoint.exists() and time.time() < deadline:
            if proc.poll() is not None:
                pytest.fail("the sweep finished before it could be killed")
            time.sleep(0.01)
        assert checkpoint.exists(), "no checkpoint appeared"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (out / "points" / "p000-seed7" / "summary.json").exists()
    # The rerun resumes from the checkpoint and ends bit for bit as the reference.
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 0
    summary = Run.load(out / "points" / "p000-seed7")
    assert summary.info["resumed_from_checkpoint"] is True
    same_runs(reference, out, ["p000-seed7"])
    assert table(reference) == table(out)
    assert not list((out / "checkpoints").iterdir())  # nothing left behind


def test_local_pool_and_dask_cluster_give_the_sequential_table(ts, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    path = write(tmp_path, SMALL)
    sweep = Sweep.from_toml(path)
    run_sweep(sweep, tmp_path / "sequential")
    run_sweep(sweep, tmp_path / "pool", workers=2)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address)
    keys = [p.key for p in sweep.points]
    for other in ("pool", "dask"):
        assert table(tmp_path / "sequential") == table(tmp_path / other)
        same_runs(tmp_path / "sequential", tmp_path / other, keys)


@pytest.mark.parametrize(
    "text,match",
    [
        ("[scene]\nsize = 64\n[sweep]\nmoo = [1, 2]\n", "unknown field 'moo'"),
        ("[scene]\nsize = 64\n[sweep]\nmu = []\n", "empty grid"),
        ("[scene]\nsize = 64\n[sweep]\nmu = 2\n", "must be a list"),
        ("[scene]\nsize = 64\n[sweep]\nmu = ['a', 2]\n", "point 0.*mu"),
        ("[scene]\nsize = 64\n[sweep]\nmu = [2, -1]\n", "point 1.*mu = -1"),
        ("[scene]\nsize = 64\nbogus = 1\n[sweep]\nmu = [2]\n", r"\[scene\] has unknown"),
        ("[scene]\nsize = 64\n", "no \\[sweep\\]"),
        ("[scene]\nsize = 64\n[sweep]\nmu = [2]\n[sweep.steady]\nwindow = -5\n", "window"),
        ("[scene]\nsize = 64\n[sweep]\nmu = [2]\ncheckpoint_interval = 0\n", "checkpoint"),
        ("[scene]\nsize = 64\n[sweep]\nmu = [2]\npoints = [{mu = 3}]\n", "both points"),
    ],
)
def test_bad_sweep_files_fail_before_any_run_with_one_line(tmp_path, capsys, text, match):
    import re

    path = write(tmp_path, text)
    with pytest.raises(SweepError, match=match):
        Sweep.from_toml(path)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("taichi-slider: error:")
    assert re.search(match, err[0])
    assert not out.exists()


def test_point_lists_and_power_law_fit(tmp_path):
    sweep = Sweep.from_dict(
        {"scene": {"size": 32}, "sweep": {"points": [{"mu": 2.0}, {"mu": 4.0, "size": 64}]}}
    )
    assert [p.scene.size for p in sweep.points] == [32, 64]
    assert sweep.names == ["mu", "size"]
    fit = power_law([1, 2, 4, 8], [3, 3 * 2**0.5, 6, 6 * 2**0.5])
    assert fit["exponent"] == pytest.approx(0.5) and fit["prefactor"] == pytest.approx(3)
    assert power_law([1], [2]) is None


def header(out):
    return (Path(out) / "results.csv").read_text().splitlines()[0].split(",")


def test_a_sweep_records_its_metrics_and_names_both_energy_changes(ts, tmp_path):
    """The table's ``energy_change`` was the end-point change |E(T_end)/E(0) - 1|
    (check-dt's was the largest balance over the record): a sweep begun now names
    it ``energy_change_end``, adds the largest balance, ``energy_change_max``, and
    records ``metrics_version`` 2 in sweep.json."""
    from taichi_slider.run import metrics
    from taichi_slider.sweep import COLUMNS_BY_VERSION, METRICS_VERSION

    sweep = Sweep.from_toml(write(tmp_path, SMALL))
    out = tmp_path / "out"
    rows = run_sweep(sweep, out)
    assert json.loads((out / "sweep.json").read_text())["metrics_version"] == 2
    assert METRICS_VERSION == 2
    assert header(out) == ["mu", "key", *COLUMNS_BY_VERSION[2]]
    assert "energy_change" not in header(out)
    for point, row in zip(sweep.points, rows):
        run = Run.load(out / "points" / point.key)
        assert row["energy_change_end"] == metrics.energy_change_end(run)
        assert row["energy_change_max"] == metrics.energy_change_max(run)
        # Without plate or friction the largest balance bounds the end point.
        assert 0 < row["energy_change_end"] <= row["energy_change_max"]
        assert row["mean_cluster_size"] == metrics.mean_cluster_size_pooled(run)


def test_an_old_sweep_folder_resumes_with_the_old_definitions_and_columns(ts, tmp_path):
    """A folder begun before sweep.json recorded a metrics version (its sweep.json
    written by hand here in the old form) resumes with version 1: the same
    results.csv columns as before, ``energy_change`` the end-point change."""
    import xarray as xr

    from taichi_slider.sweep import COLUMNS_BY_VERSION

    sweep = Sweep.from_toml(write(tmp_path, SMALL))
    new = tmp_path / "new"
    new_rows = run_sweep(sweep, new)
    old = tmp_path / "old"
    (old / "points").mkdir(parents=True)
    # Point 0 finished under the old version; point 1 still to run.
    shutil.copytree(
        new / "points" / sweep.points[0].key, old / "points" / sweep.points[0].key
    )
    meta = json.loads((new / "sweep.json").read_text())
    old_form = {k: meta[k] for k in OLD_SWEEP_JSON_KEYS}
    (old / "sweep.json").write_text(json.dumps(old_form, indent=2) + "\n")
    rows = run_sweep(sweep, old)
    assert header(old) == ["mu", "key", *COLUMNS_BY_VERSION[1]]
    assert "energy_change_end" not in header(old)
    for row, new_row in zip(rows, new_rows):
        assert row["energy_change"] == new_row["energy_change_end"]
        assert row["cs_f_mean"] == new_row["cs_f_mean"]
    assert json.loads((old / "sweep.json").read_text())["metrics_version"] == 1
    with xr.open_dataset(old / "results.nc") as data:
        assert "energy_change" in data and "energy_change_max" not in data
    # Run again: every point skipped, the table as it was.
    before = table(old)
    run_sweep(sweep, old)
    assert table(old) == before and header(old)[-2] == "energy_change"


#: The keys of sweep.json before it recorded the metrics version.
OLD_SWEEP_JSON_KEYS = (
    "source",
    "base",
    "axes",
    "points",
    "point_scenes",
    "until_steady",
    "checkpoint_interval",
    "invocations",
)


def test_a_folder_of_an_unknown_metrics_version_is_refused_in_one_line(tmp_path):
    from taichi_slider.io.outputs import OutputError

    sweep = Sweep.from_toml(write(tmp_path, SMALL))
    out = tmp_path / "out"
    out.mkdir()
    points = [p.values for p in sweep.points]
    (out / "sweep.json").write_text(json.dumps({"points": points, "metrics_version": 99}))
    with pytest.raises(OutputError, match=r"metrics_version = 99 is not one"):
        run_sweep(sweep, out)
    assert not (out / "results.csv").exists()
