"""Sweeps under faults: a damaged sweep.json, lost workers and schedulers, grids too
large to build, unbounded steady-state rules (docs/RELIABILITY.md, "Round 2:
sweeps")."""

import json
import os
import signal
import time
from pathlib import Path

import pytest
from helpers import write

from taichi_slider.cli.main import main
from taichi_slider.io.outputs import MARKER

TINY = """
[scene]
dim = 1
size = 16
dt = 0.05
t_end = 2
realizations = 1
record_interval = 0.5

[sweep]
mu = [2, 8]
"""


def sweep(*args: str) -> int:
    return main(["sweep", *args, "--no-progress"])


def error_line(err: str, *words: str) -> str:
    lines = [
        line
        for line in err.strip().splitlines()
        if line.startswith("taichi-slider:") and "point(s) into" not in line
    ]
    assert len(lines) == 1, err
    assert "Traceback" not in err, err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


# ---------------------------------------------------------------------- sweep.json
DAMAGES = {
    "truncated": lambda text: text[: len(text) // 2],
    "not_json": lambda text: "\x00\x01 not json at all",
    "a_list": lambda text: "[1, 2, 3]\n",
    "points_not_a_list": lambda text: json.dumps({**json.loads(text), "points": 5}),
    "invocations_a_number": lambda text: json.dumps({**json.loads(text), "invocations": 3}),
    "until_steady_a_string": lambda text: json.dumps(
        {**json.loads(text), "until_steady": "yes"}
    ),
    "points_not_the_folders": lambda text: json.dumps(
        {**json.loads(text), "points": json.loads(text)["points"][:1]}
    ),
    "no_points_beside_finished_runs": lambda text: json.dumps(
        {k: v for k, v in json.loads(text).items() if k != "point_scenes"} | {"points": []}
    ),
}


@pytest.fixture(scope="module")
def finished(ts, tmp_path_factory):
    """A finished tiny sweep (copied by each test)."""
    folder = tmp_path_factory.mktemp("finished")
    path = write(folder, TINY)
    assert sweep(str(path), "--out", str(folder / "out")) == 0
    return path, folder / "out"


def damaged_copy(finished, tmp_path, damage: str, marked: bool) -> tuple[Path, Path]:
    import shutil

    path, out = finished
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    record = copy / "sweep.json"
    record.write_text(DAMAGES[damage](record.read_text()))
    if not marked:  # a folder written before the mark
        (copy / MARKER).unlink()
    return path, copy


@pytest.mark.parametrize("marked", [True, False], ids=["marked", "before_the_mark"])
@pytest.mark.parametrize("damage", sorted(DAMAGES))
def test_a_damaged_sweep_json_is_set_aside_and_the_sweep_resumes(
    ts, finished, tmp_path, capsys, damage, marked
):
    path, out = damaged_copy(finished, tmp_path, damage, marked)
    capsys.readouterr()
    assert sweep(str(path), "--out", str(out)) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "sweep.json" in warnings[0], err
    assert "set aside" in warnings[0] and "Traceback" not in err, err
    assert err.count(": skipped") == 2, err  # the finished points resumed, not rerun
    assert len(list(out.glob("sweep.json.damaged-*"))) == 1
    meta = json.loads((out / "sweep.json").read_text())
    assert len(meta["points"]) == 2 and len(meta["invocations"]) == 1
    assert len((out / "results.csv").read_text().splitlines()) == 3
    # Rebuilt: the next rerun warns of nothing.
    assert sweep(str(path), "--out", str(out)) == 0
    assert "warning" not in capsys.readouterr().err


@pytest.mark.parametrize("marked", [True, False], ids=["marked", "before_the_mark"])
def test_overwrite_replaces_a_sweep_with_a_damaged_sweep_json(
    ts, finished, tmp_path, capsys, marked
):
    path, out = damaged_copy(finished, tmp_path, "truncated", marked)
    assert sweep(str(path), "--out", str(out), "--overwrite") == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count(": ran") == 2, err
    assert len(json.loads((out / "sweep.json").read_text())["points"]) == 2
    assert (out / MARKER).is_file()


def test_overwrite_counts_our_set_aside_files_as_ours(ts, finished, tmp_path, capsys):
    """What ``set_aside`` renamed (a damaged ``sweep.json``, point folder or
    checkpoint) is ours: ``--overwrite`` replaces a sweep holding them.  A file of
    the user's that only looks like one (a name we never set aside, another stamp)
    is still named, and the folder left alone."""
    import shutil

    from taichi_slider.io.outputs import foreign_entries, set_aside

    path, out = finished
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    (copy / "checkpoints").mkdir(exist_ok=True)
    (copy / "checkpoints" / "k.npz").write_bytes(b"PK damaged")
    for damaged in (copy / "sweep.json", copy / "checkpoints" / "k.npz"):
        set_aside(damaged, "damaged", warn=lambda message: None)
    (copy / "sweep.json").write_text((out / "sweep.json").read_text())
    point = sorted((copy / "points").iterdir())[0]
    shutil.copytree(point, copy / "points" / "spare")
    set_aside(copy / "points" / "spare", "damaged", warn=lambda message: None)
    assert foreign_entries(copy, "sweep") == []
    capsys.readouterr()
    assert sweep(str(path), "--out", str(copy), "--overwrite") == 0
    assert "Traceback" not in capsys.readouterr().err
    assert not list(copy.rglob("*.damaged-*"))
    for name in ("notes.damaged-20260101T000000000000", "sweep.json.damaged-today"):
        (copy / name).write_text("mine")
        assert foreign_entries(copy, "sweep") == [name]
        assert sweep(str(path), "--out", str(copy), "--overwrite") == 2
        error_line(capsys.readouterr().err, "did not write", name)
        (copy / name).unlink()


def test_a_users_folder_with_a_broken_sweep_json_is_still_refused(ts, in_tmp, capsys):
    path = write(in_tmp, TINY)
    mine = in_tmp / "mine"
    (mine / "points").mkdir(parents=True)
    (mine / "sweep.json").write_text("{ broken")
    (mine / "notes.txt").write_text("mine")
    for extra in ([], ["--overwrite"]):
        assert sweep(str(path), "--out", str(mine), *extra) == 2
        error_line(capsys.readouterr().err, "not a sweep directory")
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt", "points", "sweep.json"]


# ---------------------------------------------------------------------- sizes
def test_a_grid_of_a_million_points_is_refused_before_it_is_built(in_tmp, capsys):
    axis = ", ".join(str(i) for i in range(1000))
    path = write(
        in_tmp, f"[scene]\nsize = 16\nt_end = 2\n[sweep]\nseed = [{axis}]\nmu = [{axis}]\n"
    )
    started = time.perf_counter()
    assert sweep(str(path), "--dry-run") == 2
    assert time.perf_counter() - started < 5
    error_line(capsys.readouterr().err, "1000000 points", "more than 100000")


def test_a_large_allowed_grid_says_so_while_it_is_built(in_tmp, caplog):
    import logging

    from taichi_slider.sweep import MANY_POINTS, Sweep

    axis = ", ".join(str(i) for i in range(100))
    mus = ", ".join(str(1 + i / 10) for i in range(MANY_POINTS // 100))
    path = write(
        in_tmp, f"[scene]\nsize = 16\nt_end = 2\n[sweep]\nseed = [{axis}]\nmu = [{mus}]\n"
    )
    with caplog.at_level(logging.INFO, logger="taichi_slider.sweep"):
        assert len(Sweep.from_toml(path).points) == MANY_POINTS
    assert f"building and checking {MANY_POINTS} points" in caplog.text


@pytest.mark.parametrize(
    "steady,words",
    [
        ("window = 1e9", ["[sweep.steady] t_cap", "required"]),
        ("window = 1e9\nt_cap = 100", ["window = 1e+09", "longer than t_cap = 100"]),
        ("window = 10\nt_cap = 1e15", ["t_cap = 1e+15", "steps", "shorter t_cap"]),
    ],
    ids=["no_cap", "window_beyond_cap", "cap_beyond_the_steps"],
)
def test_the_steady_state_rules_need_a_finite_cap(in_tmp, capsys, steady, words):
    path = write(in_tmp, TINY + f"\n[sweep.steady]\n{steady}\n")
    assert sweep(str(path), "--dry-run") == 2
    error_line(capsys.readouterr().err, *words)


def test_a_seed_axis_beyond_32_bits_is_refused_in_one_line(in_tmp, capsys):
    path = write(in_tmp, "[scene]\nsize = 16\nt_end = 2\n[sweep]\nseed = [1, 2147483648]\n")
    assert sweep(str(path), "--dry-run") == 2
    error_line(capsys.readouterr().err, "point 1", "seed = 2147483648", "32-bit")


# ---------------------------------------------------------------------- lost workers
class FakeClient:
    """A Dask client whose scheduler is gone once the points are submitted."""

    def __init__(self, error):
        self.error = error

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def map(self, work, tasks, **kwargs):
        return list(tasks)

    def cancel(self, futures):
        raise OSError("the scheduler is gone")  # cancelling may fail too


def scheduler_errors():
    from distributed.client import FutureCancelledError
    from distributed.comm.core import CommClosedError

    return [
        FutureCancelledError("taichi-slider-p000", "scheduler-connection-lost"),
        CommClosedError("in <TCP (closed)>: Stream is closed"),
    ]


@pytest.mark.parametrize("which", [0, 1], ids=["future_cancelled", "comm_closed"])
def test_a_lost_dask_scheduler_is_one_line_and_the_rerun_resumes(
    ts, in_tmp, capsys, monkeypatch, which
):
    pytest.importorskip("distributed")
    import dask.distributed

    from taichi_slider.sweep import execute as sweep_module

    error = scheduler_errors()[which]

    class Gone:
        def result(self):
            raise error

    monkeypatch.setattr(sweep_module, "_connect", lambda *a: FakeClient(error))
    monkeypatch.setattr(dask.distributed, "as_completed", lambda fs: iter([Gone()]))
    path = write(in_tmp, TINY)
    assert sweep(str(path), "--out", "out", "--scheduler", "tcp://127.0.0.1:1") == 4
    line = error_line(capsys.readouterr().err, "Dask scheduler", type(error).__name__)
    assert "the same command resumes" in line and "finished points" in line
    monkeypatch.undo()  # the fakes gone; undo also left in_tmp: back to it
    monkeypatch.chdir(in_tmp)
    assert sweep(str(path), "--out", "out") == 0
    assert (in_tmp / "out" / "results.csv").is_file()  # the first run's sweep, resumed


def kill_myself(task):
    """A point whose worker is killed (as the out-of-memory killer does)."""
    os.kill(os.getpid(), signal.SIGKILL)


@pytest.mark.slow
def test_a_pool_worker_killed_by_sigkill_is_named_in_one_line(ts):
    from taichi_slider.run.workers import WorkersLost, run_on_pool

    with pytest.raises(WorkersLost, match="a worker process of the pool") as caught:
        run_on_pool(kill_myself, [1, 2, 3], 2, "cpu", lambda result: None)
    assert "the other workers were stopped" in str(caught.value)


def pool_worker(pid: int) -> bool:
    """Whether ``pid`` is a spawned pool worker (not the resource tracker)."""
    try:
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


@pytest.mark.slow
def test_a_pooled_sweep_whose_worker_is_killed_exits_in_one_line_and_resumes(ts, tmp_path):
    from test_faults import LONG_SWEEP, alive, children, cli, wait_for

    path = write(tmp_path, LONG_SWEEP)
    out = tmp_path / "out"
    args = ("sweep", str(path), "--out", str(out), "--no-progress")
    proc = cli(*args, "--workers", "2", start_new_session=True)
    wait_for(
        lambda: len(list((out / "checkpoints").glob("*.npz"))) >= 1,
        180,
        "a checkpoint of a pooled sweep",
    )
    workers = [p for p in children(proc.pid) if alive(p) and pool_worker(p)]
    assert workers
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 4, err
    line = error_line(err, "worker process of the pool", "the same command resumes")
    assert str(out) in line
    wait_for(lambda: not any(alive(p) for p in workers), 15, "the workers to end")
    assert list((out / "checkpoints").glob("*.npz"))  # kept, to resume from


@pytest.mark.parametrize(
    "table,words",
    [
        ("steddy", "unknown table [sweep.steddy] (did you mean [sweep.steady]?)"),
        ("plots", "unknown table [sweep.plots]: a sweep file has the tables"),
    ],
)
def test_a_misspelt_sweep_table_is_named_as_a_table(in_tmp, capsys, table, words):
    """``[sweep.steddy]`` was reported as an unknown field 'steddy' (did you mean
    seed?): it is a table, and the table meant is named."""
    path = write(in_tmp, TINY + f"\n[sweep.{table}]\nwindow = 1\n")
    assert sweep(str(path), "--dry-run") == 2
    error_line(capsys.readouterr().err, words)


def test_a_file_where_a_resumed_sweep_keeps_its_points_is_named(in_tmp, capsys):
    """A sweep folder of ours whose ``points`` is a file (``points: File exists``)
    or a link: one line naming it and what belongs there, before any work."""
    from taichi_slider.io.outputs import write_marker

    path = write(in_tmp, TINY)
    for what in ("file", "link"):
        out = in_tmp / f"sw-{what}"
        out.mkdir()
        write_marker(out, "sweep")
        if what == "file":
            (out / "points").write_text("mine")
        else:
            (out / "points").symlink_to(in_tmp)
        assert sweep(str(path), "--out", str(out)) == 2
        error_line(capsys.readouterr().err, "points is a", "keeps its points")
