"""Faults and hostile inputs: a user's data is never lost (docs/RELIABILITY.md).

Each test is one case of docs/RELIABILITY.md's catalogue: it failed on the code
before the fix.  Where the tests run as root and may mount, disk-full and read-only
file systems are real (small tmpfs mounts); elsewhere the error is injected.
"""

import contextlib
import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import cli, lock_held_elsewhere, one_error_line, snapshot, write

from taichi_slider.cli.main import main
from taichi_slider.io.lock import OutputLock
from taichi_slider.io.outputs import OutputError, is_run_dir
from taichi_slider.model.scene import Scene
from taichi_slider.run.simulate import Run
from taichi_slider.sweep import Sweep, SweepError, run_sweep

RUN = [
    "run",
    "--size",
    "32",
    "--t-end",
    "5",
    "--dt",
    "0.05",
    "--realizations",
    "2",
    "--record-interval",
    "1",
    "--no-progress",
]

SWEEP = """
[scene]
dim = 1
size = 64
dt = 0.05
t_end = 40
realizations = 2
record_interval = 1.0

[sweep]
mu = [2, 8]
checkpoint_interval = 10
"""

# Four points long enough (seconds each) to be interrupted while workers run them.
LONG_SWEEP = """
[scene]
dim = 1
size = 256
dt = 0.05
t_end = 8000
realizations = 4
record_interval = 5.0

[sweep]
seed = [1, 2, 3, 4]
checkpoint_interval = 200
"""


def temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if ".tmp-" in p.name or ".old-" in p.name]


@pytest.fixture(scope="module")
def saved_run(ts, tmp_path_factory):
    """A real run directory (written by the CLI)."""
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(RUN + ["--out", str(out)]) == 0
    return out


# ---------------------------------------------------------------------- --overwrite
def test_overwrite_refuses_the_working_folder_and_touches_nothing(ts, in_tmp, capsys):
    (in_tmp / "notes.txt").write_text("my notes")
    before = snapshot(in_tmp)
    assert main(RUN + ["--out", ".", "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "working folder")
    assert snapshot(in_tmp) == before


def test_overwrite_refuses_a_parent_of_the_working_folder(ts, in_tmp, capsys):
    (in_tmp / "sub").mkdir()
    os.chdir(in_tmp / "sub")
    before = snapshot(in_tmp)
    assert main(RUN + ["--out", "..", "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "parent of the working folder")
    assert snapshot(in_tmp) == before


def test_overwrite_refuses_a_folder_that_never_held_a_run(ts, in_tmp, capsys):
    (in_tmp / "mydata").mkdir()
    (in_tmp / "mydata" / "measurements.csv").write_text("1,2,3\n")
    before = snapshot(in_tmp)
    assert main(RUN + ["--out", "mydata", "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "mydata", "not a run directory")
    assert snapshot(in_tmp) == before


def test_overwrite_refuses_a_file(ts, in_tmp, capsys):
    (in_tmp / "notes.txt").write_text("my notes")
    assert main(RUN + ["--out", "notes.txt", "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "notes.txt", "is a file")
    assert (in_tmp / "notes.txt").read_text() == "my notes"


def test_out_a_symlink_is_refused_and_its_target_kept(ts, in_tmp, saved_run, capsys):
    (in_tmp / "link").symlink_to(saved_run)
    before = snapshot(saved_run)
    for extra in ([], ["--overwrite"]):
        assert main(RUN + ["--out", "link", *extra]) == 2
        one_error_line(capsys.readouterr().err, "symbolic link")
    assert snapshot(saved_run) == before and (in_tmp / "link").is_symlink()


def test_existing_output_refused_before_any_work(ts, in_tmp, saved_run, capsys):
    before = snapshot(saved_run)
    assert main(RUN + ["--out", str(saved_run)]) == 2
    one_error_line(capsys.readouterr().err, "exists", "--overwrite")
    assert snapshot(saved_run) == before


def test_overwrite_replaces_a_run_only_once_the_new_one_is_complete(
    ts, in_tmp, monkeypatch, capsys
):
    out = in_tmp / "run"
    assert main(RUN + ["--out", "run"]) == 0
    old = snapshot(out)

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(args[0]))

    with monkeypatch.context() as patch:
        patch.setattr(np, "savez_compressed", disk_full)
        assert main(RUN + ["--out", "run", "--overwrite", "--seed", "5"]) == 2
    one_error_line(capsys.readouterr().err, "No space left on device")
    assert snapshot(out) == old, "the old run must survive a failed replacement"
    assert not temporaries(in_tmp)
    assert main(RUN + ["--out", "run", "--overwrite", "--seed", "5"]) == 0
    assert is_run_dir(out) and Run.load(out).scene.seed == 5
    # The lock file stays (never unlinked), nothing else beside the run.
    assert sorted(p.name for p in in_tmp.iterdir()) == [".run.lock", "run"]


def test_killed_save_leaves_a_temporary_that_the_next_save_removes(ts, in_tmp):
    stale = in_tmp / ".run.tmp-999999999"  # a pid that does not exist
    stale.mkdir()
    (stale / "summary.json").write_text("{")
    assert main(RUN + ["--out", "run"]) == 0
    assert not stale.exists() and is_run_dir(in_tmp / "run")


# ---------------------------------------------------------------------- OS errors
@contextlib.contextmanager
def tmpfs(path: Path, options: str):
    """A small tmpfs at ``path`` (root only); skips where mounting is not allowed."""
    path.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (the injected-error tests cover it)")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_disk_full_gives_one_line_and_leaves_nothing(ts, tmp_path, capsys):
    with tmpfs(tmp_path / "small", "size=48k") as disk:
        assert (
            main(
                RUN[:1]
                + [
                    "--size",
                    "4096",
                    "--t-end",
                    "20",
                    "--dt",
                    "0.05",
                    "--realizations",
                    "4",
                    "--record-interval",
                    "0.05",
                    "--no-progress",
                    "--out",
                    str(disk / "run"),
                ]
            )
            == 2
        )
        one_error_line(capsys.readouterr().err, "No space left on device")
        assert [p.name for p in disk.iterdir()] == [".run.lock"]  # kept: never unlinked


def test_read_only_file_system_gives_one_line(ts, tmp_path, capsys):
    with tmpfs(tmp_path / "ro", "ro,size=64k") as disk:
        assert main(RUN + ["--out", str(disk / "run")]) == 2
        one_error_line(capsys.readouterr().err, "Read-only file system")


def test_unreadable_scene_file_names_it(ts, in_tmp, monkeypatch, capsys):
    scene = in_tmp / "scene.toml"
    scene.write_text("mu = 2\n")
    real = Path.read_bytes

    def denied(self):
        if self.name == "scene.toml":
            raise PermissionError(13, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", denied)
    assert main(["run", str(scene), "--out", "x", "--no-progress"]) == 2
    one_error_line(capsys.readouterr().err, "scene.toml", "Permission denied")
    assert not (in_tmp / "x").exists()


@pytest.mark.parametrize(
    "flags,words",
    [
        # The flags' values: the errors name the flags.
        (["--dt", "1e-300"], ["--dt 1e-300", "steps"]),
        (["--mu", "1e80", "--dtype", "f32"], ["--mu 1e+80", "float32"]),
    ],
)
def test_odd_values_give_one_line(ts, in_tmp, capsys, flags, words):
    assert (
        main(["run", "--size", "16", "--t-end", "5", "--no-progress", "--out", "x", *flags])
        == 2
    )
    one_error_line(capsys.readouterr().err, *words)
    assert not (in_tmp / "x").exists()


def test_non_utf8_and_empty_scene_files_are_named(ts, in_tmp, capsys):
    (in_tmp / "bad.toml").write_bytes(b"mu = 2\n# \xff\xfe\n")
    assert main(["run", "bad.toml", "--out", "x"]) == 2
    one_error_line(capsys.readouterr().err, "bad.toml", "UTF-8")
    (in_tmp / "empty.toml").write_text("")
    assert main(["run", "empty.toml", "--out", "x"]) == 2
    one_error_line(capsys.readouterr().err, "empty.toml", "empty scene file")
    assert not (in_tmp / "x").exists()


def test_damaged_summary_is_named_when_loading(saved_run, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(saved_run, copy)
    text = (copy / "summary.json").read_text()
    (copy / "summary.json").write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match=r"copy/summary.json: cannot read"):
        Run.load(copy)


def test_summary_is_valid_json_for_a_zero_energy_state(ts, in_tmp):
    np.save(in_tmp / "zero.npy", np.zeros(16))
    (in_tmp / "s.toml").write_text(
        'size = 16\nt_end = 2\ninitial = "file"\ninitial_file = "zero.npy"\n'
    )
    assert main(["run", "s.toml", "--out", "run", "--no-progress"]) == 0

    def no_constants(name):
        raise AssertionError(f"{name} in summary.json")

    summary = json.loads(
        (in_tmp / "run" / "summary.json").read_text(), parse_constant=no_constants
    )
    assert summary["energy_relative_change"] is None
    assert "E(0) = 0" in summary["undefined"]["energy_relative_change"]


# ---------------------------------------------------------------------- render
SCENE_1D = """size = 32
t_end = 5
dt = 0.05
[render]
output = "{output}"
columns = 10
"""


def test_render_never_writes_outside_the_output_folder(ts, in_tmp, capsys):
    for output in ("../../x.png", str(in_tmp / "abs.png")):
        (in_tmp / "s.toml").write_text(SCENE_1D.format(output=output))
        assert main(["render", "s.toml", "--out-dir", "pictures", "--no-progress"]) == 2
        one_error_line(capsys.readouterr().err, "output")
    assert sorted(p.name for p in in_tmp.iterdir()) == ["s.toml"]


def test_render_refuses_existing_files_and_replaces_only_its_own(ts, in_tmp, capsys):
    (in_tmp / "s.toml").write_text(SCENE_1D.format(output="st.png"))
    args = ["render", "s.toml", "--out-dir", "pics", "--no-progress"]
    assert main(args) == 0
    ours = (in_tmp / "pics" / "st.png").read_bytes()
    assert main(args) == 2
    one_error_line(capsys.readouterr().err, "st.png", "exists")
    assert (in_tmp / "pics" / "st.png").read_bytes() == ours
    assert main(args + ["--overwrite"]) == 0
    # A PNG of the user's (no taichi-slider chunk) is never replaced.
    from PIL import Image

    Image.new("RGB", (4, 4)).save(in_tmp / "mine.png")
    mine = (in_tmp / "mine.png").read_bytes()
    assert (
        main(["render", "s.toml", "--out", "mine.png", "--overwrite", "--no-progress"]) == 2
    )
    one_error_line(capsys.readouterr().err, "mine.png", "not a picture written")
    assert (in_tmp / "mine.png").read_bytes() == mine


def test_render_out_a_folder_and_times_beyond_t_end(ts, in_tmp, capsys):
    (in_tmp / "s.toml").write_text(SCENE_1D.format(output="st.png"))
    (in_tmp / "folder.png").mkdir()
    assert main(["render", "s.toml", "--out", "folder.png", "--no-progress"]) == 2
    one_error_line(capsys.readouterr().err, "folder.png", "is a folder")
    (in_tmp / "p.toml").write_text("dim = 2\nsize = 8\nt_end = 5\ndt = 0.05\n")
    assert (
        main(["render", "p.toml", "--out", "p.png", "--times", "1,50", "--no-progress"])
        == 2
    )
    one_error_line(capsys.readouterr().err, "times", "t_end")
    assert not (in_tmp / "p.png").exists()


# ---------------------------------------------------------------------- sweep files
@pytest.mark.parametrize(
    "text,match",
    [
        (SWEEP.replace("mu = [2, 8]", "mu = [2, 2]"), "same scene"),
        (SWEEP.replace("mu = [2, 8]", "points = [{mu = 2}, {mu = 2.0}]"), "same scene"),
        (
            SWEEP.replace("checkpoint_interval = 10", "checkpoint_interval = inf"),
            "checkpoint_interval",
        ),
        (SWEEP + "[sweep.steady]\nwindow = 'long'\n", r"steady.*window"),
        (SWEEP + "[sweep.steady]\nwindow = 50\nt_cap = [1]\n", r"steady.*t_cap"),
        (SWEEP + "[sweep.steady]\nwindow = 50\ntolerance = true\n", r"steady.*tolerance"),
        (
            SWEEP.replace(
                "record_interval = 1.0",
                'record_interval = 1.0\ninitial = "file"\ninitial_file = "missing.npy"',
            ),
            "missing.npy",
        ),
    ],
)
def test_bad_sweep_files_are_refused_before_anything_is_written(
    ts, in_tmp, capsys, text, match
):
    import re

    path = write(in_tmp, text)
    with pytest.raises(SweepError, match=match):
        Sweep.from_toml(path)
    assert main(["sweep", str(path), "--out", "out", "--no-progress"]) == 2
    assert re.search(match, one_error_line(capsys.readouterr().err))
    assert not (in_tmp / "out").exists()


def test_initial_file_is_relative_to_the_sweep_file(ts, tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    np.save(folder / "start.npy", np.linspace(-2, 2, 64))
    path = write(
        folder,
        SWEEP.replace(
            "record_interval = 1.0",
            'record_interval = 1.0\ninitial = "file"\ninitial_file = "start.npy"',
        ),
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sweep = Sweep.from_toml(path)
    assert all(Path(p.scene.initial_file) == folder / "start.npy" for p in sweep.points)


def test_sweep_refuses_a_folder_of_the_users(ts, in_tmp, capsys):
    path = write(in_tmp, SWEEP)
    (in_tmp / "out").mkdir()
    (in_tmp / "out" / "thesis.tex").write_text("\\chapter{}")
    before = snapshot(in_tmp / "out")
    for extra in ([], ["--overwrite"]):
        assert main(["sweep", str(path), "--out", "out", "--no-progress", *extra]) == 2
        one_error_line(capsys.readouterr().err, "out")
    assert snapshot(in_tmp / "out") == before


def test_sweep_refuses_another_sweeps_folder_unless_overwrite(ts, in_tmp, capsys):
    path = write(in_tmp, SWEEP)
    assert main(["sweep", str(path), "--out", "out", "--no-progress"]) == 0
    capsys.readouterr()
    other = write(in_tmp, SWEEP.replace("t_end = 40", "t_end = 30"), "other.toml")
    before = snapshot(in_tmp / "out")
    assert main(["sweep", str(other), "--out", "out", "--no-progress"]) == 2
    one_error_line(capsys.readouterr().err, "another sweep", "--overwrite")
    assert snapshot(in_tmp / "out") == before
    assert main(["sweep", str(other), "--out", "out", "--no-progress", "--overwrite"]) == 0
    assert Run.load(next((in_tmp / "out" / "points").iterdir())).scene.t_end == 30
    names = sorted(p.name for p in in_tmp.iterdir())
    assert names == [".out.lock", "other.toml", "out", "sweep.toml"]


# ---------------------------------------------------------------------- damaged files
def test_truncated_checkpoint_is_set_aside_and_the_point_recovers(ts, tmp_path):
    path = write(tmp_path, SWEEP)
    sweep = Sweep.from_toml(path)
    reference = tmp_path / "reference"
    run_sweep(sweep, reference)
    out = tmp_path / "out"
    run_sweep(sweep, out)
    key = sweep.points[0].key
    # A finished point is un-finished and given a truncated checkpoint.
    (out / "checkpoints").mkdir(exist_ok=True)
    ckpt = out / "checkpoints" / f"{key}.npz"
    ckpt.write_bytes(b"PK\x03\x04" + os.urandom(1000))
    import shutil

    shutil.rmtree(out / "points" / key)
    with pytest.warns(UserWarning, match=r"unusable checkpoint.*set aside"):
        run_sweep(sweep, out)
    assert not ckpt.exists() and list((out / "checkpoints").glob(f"{key}.npz.damaged-*"))
    for name in ("t", "stuck_fraction", "energy"):
        assert np.array_equal(
            getattr(Run.load(out / "points" / key), name),
            getattr(Run.load(reference / "points" / key), name),
        )


def test_truncated_point_file_is_set_aside_and_rerun(ts, tmp_path):
    sweep = Sweep.from_toml(write(tmp_path, SWEEP))
    out = tmp_path / "out"
    run_sweep(sweep, out)
    key = sweep.points[1].key
    state = out / "points" / key / "state.npz"
    good = Run.load(out / "points" / key)
    state.write_bytes(state.read_bytes()[:1000])
    with pytest.warns(UserWarning, match=r"damaged run.*state.npz.*set aside"):
        run_sweep(sweep, out)
    again = Run.load(out / "points" / key)
    assert np.array_equal(again.energy, good.energy)
    assert list((out / "points").glob(f"{key}.damaged-*"))


def make_checkpoint(ts, tmp_path) -> tuple[Scene, Path]:
    """A real checkpoint of a run stopped at T = 20 of 40."""
    from taichi_slider.run.simulate import simulate

    scene = Scene(size=32, t_end=40, dt=0.05, realizations=2, record_interval=1)
    path = tmp_path / "ck.npz"

    class Stop(Exception):
        pass

    def stop(engine):
        if engine.time >= 20.5:
            raise Stop

    with pytest.raises(Stop):
        simulate(scene, checkpoint=path, checkpoint_every=10, on_record=stop)
    assert path.exists()
    return scene, path


def edited(path: Path, **changes) -> None:
    """Rewrite checkpoint entries (``meta`` keys with a ``meta_`` prefix)."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    for key, value in changes.items():
        if key.startswith("meta_"):
            if value is None:
                meta.pop(key[5:])
            else:
                meta[key[5:]] = value
        else:
            arrays[key] = value
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    "change,reason",
    [
        ({"engine_steps_done": np.array(600, dtype=np.int64)}, "clock"),
        (
            {
                "engine_steps_done": np.array(600, dtype=np.int64),
                "engine_time": np.array(30.0),
            },
            "last recorded time",
        ),
        (
            {
                "engine_steps_done": np.array(10**9, dtype=np.int64),
                "engine_time": np.array(10**9 * 0.05),
            },
            "past the run's end",
        ),
        ({"record_energy": np.zeros((3, 2))}, "record 'energy'"),
        ({"meta_next_check": None}, "next_check"),
        ({"meta_scene": {"size": 64}}, "another scene"),
    ],
)
def test_inconsistent_checkpoint_is_set_aside_and_the_run_restarts(
    ts, tmp_path, change, reason
):
    from taichi_slider.run.simulate import simulate

    scene, path = make_checkpoint(ts, tmp_path)
    edited(path, **change)
    with pytest.warns(UserWarning, match=f"unusable checkpoint.*{reason}"):
        run = simulate(scene, checkpoint=path, checkpoint_every=10)
    assert run.info["resumed_from_checkpoint"] is False
    assert run.t[-1] == pytest.approx(40) and len(run.t) == 41
    assert list(tmp_path.glob("ck.npz.damaged-*"))
    fresh = simulate(scene)
    assert np.array_equal(run.energy, fresh.energy)


# ---------------------------------------------------------------------- locks


def test_a_second_run_or_sweep_on_one_output_is_refused_naming_the_holder(
    ts, in_tmp, capsys
):
    with lock_held_elsewhere(in_tmp / "run") as pid:
        assert main(RUN + ["--out", "run"]) == 2
        one_error_line(capsys.readouterr().err, f"pid {pid}")
    assert not (in_tmp / "run").exists()
    path = write(in_tmp, SWEEP)
    with lock_held_elsewhere(in_tmp / "out") as pid:
        assert main(["sweep", str(path), "--out", "out", "--no-progress"]) == 2
        one_error_line(capsys.readouterr().err, f"pid {pid}")
    # The holder died: its lock file does not block (flock went with it).
    assert main(RUN + ["--out", "run"]) == 0


def test_lock_is_exclusive_within_a_process_too(tmp_path):
    with OutputLock(tmp_path / "x"):
        with pytest.raises(OutputError, match=f"pid {os.getpid()}"):
            OutputLock(tmp_path / "x").acquire()
    # Released, the file stays (a lock file is never unlinked) and locks again.
    assert [p.name for p in tmp_path.iterdir()] == [".x.lock"]
    OutputLock(tmp_path / "x").acquire().release()


# ---------------------------------------------------------------------- kills
def children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.time() + timeout
    while not condition():
        if time.time() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def start_pooled_sweep(tmp_path):
    path = write(tmp_path, LONG_SWEEP)
    out = tmp_path / "out"
    proc = cli(
        "sweep",
        str(path),
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-progress",
        start_new_session=True,
    )
    wait_for(
        lambda: len(list((out / "checkpoints").glob("*.npz"))) >= 1,
        180,
        "a checkpoint of a pooled sweep",
    )
    workers = [p for p in children(proc.pid) if alive(p)]
    assert len(workers) >= 2, workers
    return proc, out, workers


@pytest.mark.slow
def test_sigkill_of_a_pooled_sweep_leaves_no_process_behind(ts, tmp_path):
    proc, out, workers = start_pooled_sweep(tmp_path)
    proc.kill()
    proc.communicate()
    wait_for(lambda: not any(alive(p) for p in workers), 15, "the workers to end")


@pytest.mark.slow
@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_and_sigterm_stop_a_pooled_sweep_in_one_line(ts, tmp_path, signum, code):
    proc, out, workers = start_pooled_sweep(tmp_path)
    os.killpg(proc.pid, signum) if signum == signal.SIGINT else proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    lines = [line for line in err.splitlines() if line.startswith("taichi-slider:")]
    assert "Traceback" not in err and len(lines) == 1 and "interrupted" in lines[0], err
    wait_for(lambda: not any(alive(p) for p in workers), 15, "the workers to end")
    assert not temporaries(out)
    assert list((out / "checkpoints").glob("*.npz"))  # kept, to resume from
    OutputLock(out).acquire().release()  # released (the file itself stays)


@pytest.mark.slow
def test_killed_run_resumes_bit_for_bit_with_the_same_command(ts, tmp_path):
    args = [
        "run",
        "--size",
        "256",
        "--t-end",
        "12000",
        "--dt",
        "0.05",
        "--realizations",
        "4",
        "--record-interval",
        "5",
        "--no-progress",
        "--checkpoint-every",
        "400",
    ]
    assert main(args + ["--out", str(tmp_path / "reference")]) == 0
    out = tmp_path / "run"
    proc = cli(*args, "--out", str(out))
    checkpoint = tmp_path / "run.checkpoint.npz"
    wait_for(checkpoint.exists, 180, "the run's first checkpoint")
    proc.kill()
    proc.communicate()
    assert not out.exists()
    done = cli(*args, "--out", str(out))
    _, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    assert "resuming from" in err
    a, b = Run.load(tmp_path / "reference"), Run.load(out)
    assert b.info["resumed_from_checkpoint"] is True
    for name in ("t", "stuck_fraction", "energy"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for name in ("x", "v", "slipping"):
        assert np.array_equal(getattr(a.state, name), getattr(b.state, name)), name
    assert not checkpoint.exists() and not temporaries(tmp_path)


@pytest.mark.slow
def test_sigint_of_a_run_is_one_line_and_leaves_no_temporary(ts, tmp_path):
    proc = cli(
        "run",
        "--size",
        "256",
        "--t-end",
        "100000",
        "--dt",
        "0.05",
        "--realizations",
        "4",
        "--no-progress",
        "--out",
        str(tmp_path / "run"),
        "--checkpoint-every",
        "200",
    )
    wait_for((tmp_path / "run.checkpoint.npz").exists, 180, "a checkpoint")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("taichi-slider: interrupted (SIGINT)")
    assert "resumes it" in err
    assert not temporaries(tmp_path) and not (tmp_path / "run").exists()


# ---------------------------------------------------------------------- Dask
def test_unreachable_scheduler_is_one_line(ts, in_tmp, capsys):
    pytest.importorskip("dask.distributed")
    path = write(in_tmp, SWEEP)
    assert (
        main(
            [
                "sweep",
                str(path),
                "--out",
                "out",
                "--no-progress",
                "--scheduler",
                "tcp://127.0.0.1:9",
            ]
        )
        == 2
    )
    one_error_line(capsys.readouterr().err, "127.0.0.1:9")


@pytest.mark.slow
def test_sweep_on_a_tls_secured_scheduler(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    pytest.importorskip("cryptography")
    from distributed.security import Security

    security = Security.temporary()
    text = (
        SWEEP.replace("dt = 0.05", 'integrator = "exact"\ndt = 0.05')
        .replace("t_end = 40", "t_end = 5")
        .replace("size = 64", "size = 16")
    )
    sweep = Sweep.from_toml(write(tmp_path, text))
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tls://",
        host="127.0.0.1",
        security=security,
        dashboard_address=None,
    ) as cluster:
        assert cluster.scheduler_address.startswith("tls://")
        rows = run_sweep(
            sweep, tmp_path / "out", scheduler=cluster.scheduler_address, security=security
        )
    assert len(rows) == 2 and (tmp_path / "out" / "results.csv").exists()
    with pytest.raises(SweepError, match="tls://"):
        run_sweep(
            sweep, tmp_path / "out2", scheduler="tcp://127.0.0.1:9", security=security
        )


# ---------------------------------------------------------------------- one validator
@pytest.mark.parametrize(
    "make,match",
    [
        (
            lambda: __import__("taichi_slider").render.RenderSpec(times=[float("nan")]),
            r"RenderSpec.times",
        ),
        (
            lambda: __import__("taichi_slider").render.RenderSpec(realization=True),
            r"RenderSpec.realization",
        ),
        (
            lambda: __import__("taichi_slider").render.RenderSpec(fps=float("inf")),
            r"RenderSpec.fps",
        ),
        (
            lambda: __import__("taichi_slider").UntilSteady(window=float("nan")),
            r"UntilSteady.window",
        ),
        (
            lambda: __import__("taichi_slider").UntilSteady(window=5, t_cap=-1),
            r"UntilSteady.t_cap",
        ),
    ],
)
def test_every_config_refuses_odd_numbers_with_one_message_form(make, match):
    with pytest.raises(ValueError, match=match):
        make()
