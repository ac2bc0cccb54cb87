"""Outputs of ours, one lock, one write-then-rename helper (docs/RELIABILITY.md,
"Round 2").

Each test is one case of that section: it fails on the code before the change.
Where a check must come before any work, ``simulate`` is replaced by a function that
fails the test if it is called.
"""

import contextlib
import json
import os
import signal
import stat
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import cli, dead_pid, lock_held_elsewhere, one_error_line, snapshot

from taichi_slider.cli.main import main
from taichi_slider.io import outputs
from taichi_slider.io.lock import OutputLock
from taichi_slider.io.outputs import (
    MARKER,
    OutputError,
    OutputLocked,
    check_output,
    is_run_dir,
    is_sweep_dir,
)
from taichi_slider.run.simulate import Run

TINY = ["--size", "16", "--t-end", "2", "--dt", "0.05", "--realizations", "1"]
RUN = ["run", *TINY, "--record-interval", "1", "--no-progress"]
CHECK_DT = ["check-dt", *TINY, "--no-progress"]

SCENE = """size = 16
t_end = 2
dt = 0.05
[render]
output = "{output}"
columns = 4
"""

SWEEP = """
[scene]
dim = 1
size = 16
dt = 0.05
t_end = 2
realizations = 1
record_interval = 1.0

[sweep]
mu = [2, 8]
"""


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if anything is simulated (the check must come first)."""
    import taichi_slider.run.simulate as simulate_module

    def simulate(*args, **kwargs):
        raise AssertionError("simulated before the output path was checked")

    monkeypatch.setattr(simulate_module, "simulate", simulate)


@pytest.fixture(scope="module")
def saved_run(ts, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "run"
    assert main(RUN + ["--out", str(out)]) == 0
    return out


def copy_run(saved: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(saved, to)
    return to


# ---------------------------------------------------------------------- ours
def test_every_output_folder_and_file_carries_our_mark(ts, in_tmp, saved_run):
    mark = json.loads((saved_run / MARKER).read_text())
    assert mark["written_by"] == "taichi-slider" and mark["kind"] == "run"
    (in_tmp / "s.toml").write_text(SCENE.format(output="p.png"))
    assert main(["render", "s.toml", "--out", "p.png", "--no-progress"]) == 0
    from PIL import Image

    with Image.open(in_tmp / "p.png") as image:
        chunk = json.loads(image.info["taichi-slider"])
    assert chunk["written_by"] == "taichi-slider" and chunk["kind"] == "picture"


def test_is_sweep_dir_wants_our_mark_not_a_points_folder(tmp_path):
    mine = tmp_path / "mine"
    (mine / "points").mkdir(parents=True)
    (mine / "points" / "data.csv").write_text("1,2\n")
    (mine / "cs_f.png").write_bytes(b"my plot")
    assert not is_sweep_dir(mine)


def test_a_run_written_before_the_mark_is_recognised_only_by_its_full_contents(
    ts, tmp_path, saved_run
):
    old = copy_run(saved_run, tmp_path / "old")
    (old / MARKER).unlink()
    assert is_run_dir(old)  # every file what a run writes
    (old / "series.npz").write_bytes(b"not a zip")
    assert not is_run_dir(old)  # a summary.json naming a scene is not enough
    with pytest.raises(OutputError, match="not a run directory"):
        check_output(old, overwrite=True, kind="run")


@pytest.mark.parametrize("what", ["notes", "symlink", "fifo", "device"])
def test_check_dt_overwrite_replaces_only_its_own_json(ts, in_tmp, capsys, what):
    target = in_tmp / "result.json"
    if what == "notes":
        target.write_text('{"my": "notes"}\n')
    elif what == "symlink":
        (in_tmp / "real.json").write_text("mine\n")
        target.symlink_to(in_tmp / "real.json")
    elif what == "fifo":
        os.mkfifo(target)
    else:
        try:
            os.mknod(target, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
        except (PermissionError, OSError):
            pytest.skip("cannot make a device node here")
    before = os.lstat(target)
    assert main(CHECK_DT + ["--json", str(target), "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "result.json")
    after = os.lstat(target)
    assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)
    if what == "notes":
        assert target.read_text() == '{"my": "notes"}\n'


def test_check_dt_overwrite_replaces_its_own_tagged_json(ts, in_tmp, capsys):
    target = in_tmp / "r.json"
    assert main(CHECK_DT + ["--json", str(target)]) in (0, 1)
    data = json.loads(target.read_text())
    assert data["written_by"] == "taichi-slider" and data["kind"] == "check-dt"
    capsys.readouterr()
    assert main(CHECK_DT + ["--json", str(target)]) == 2
    one_error_line(capsys.readouterr().err, "exists", "--overwrite")
    assert check_output(target, overwrite=True, kind="check-dt") == target


@pytest.mark.parametrize("overwrite", [False, True])
def test_a_users_folder_with_a_points_folder_is_not_a_sweep(ts, in_tmp, capsys, overwrite):
    (in_tmp / "sweep.toml").write_text(SWEEP)
    mine = in_tmp / "mine"
    (mine / "points").mkdir(parents=True)
    (mine / "points" / "data.csv").write_text("1,2\n")
    (mine / "cs_f.png").write_bytes(b"my plot")
    before = snapshot(mine)
    extra = ["--overwrite"] if overwrite else []
    assert main(["sweep", "sweep.toml", "--out", "mine", "--no-progress", *extra]) == 2
    one_error_line(capsys.readouterr().err, "mine", "not a sweep directory")
    assert snapshot(mine) == before


def test_overwrite_never_deletes_what_we_did_not_write_in_a_sweep(ts, in_tmp, capsys):
    (in_tmp / "sweep.toml").write_text(SWEEP)
    args = ["sweep", "sweep.toml", "--out", "out", "--no-progress"]
    assert main(args) == 0
    out = in_tmp / "out"
    (out / ".git").mkdir()
    (out / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (out / ".notes").write_text("my notes\n")
    (out / "points" / "extra.txt").write_text("mine\n")
    capsys.readouterr()
    (in_tmp / "other.toml").write_text(SWEEP.replace("t_end = 2", "t_end = 3"))
    before = snapshot(out)
    assert (
        main(["sweep", "other.toml", "--out", "out", "--no-progress", "--overwrite"]) == 2
    )
    line = one_error_line(capsys.readouterr().err, "did not write")
    for name in (".git", ".notes", "points/extra.txt"):
        assert name in line
    assert snapshot(out) == before


def test_overwrite_never_deletes_what_we_did_not_write_in_a_run(
    ts, in_tmp, saved_run, capsys
):
    run = copy_run(saved_run, in_tmp / "r")
    (run / ".notes").write_text("my notes\n")
    before = snapshot(run)
    assert main(RUN + ["--out", "r", "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "did not write", ".notes")
    assert snapshot(run) == before


# ---------------------------------------------------------------------- the lock
def test_release_keeps_the_lock_file_so_a_third_writer_is_refused(tmp_path):
    import fcntl

    first = OutputLock(tmp_path / "x").acquire()
    fd = os.open(first.path, os.O_RDWR)  # a second writer, about to lock
    first.release()
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # the second holds it now
        with pytest.raises(OutputLocked):
            OutputLock(tmp_path / "x").acquire()  # a third must be refused
    finally:
        os.close(fd)
    assert first.path.exists()


@pytest.mark.slow
def test_a_second_writer_of_one_path_is_refused_for_render_and_run(ts, in_tmp, capsys):
    (in_tmp / "s.toml").write_text(SCENE.format(output="p.png"))
    render = ["render", "s.toml", "--out", "p.png", "--no-progress"]
    with lock_held_elsewhere(in_tmp / "p.png") as pid:
        assert main(render) == 2
        one_error_line(capsys.readouterr().err, "p.png", f"pid {pid}")
        assert main(RUN + ["--out", "p.png"]) == 2  # run and render share the lock
        one_error_line(capsys.readouterr().err, f"pid {pid}")
    assert not (in_tmp / "p.png").exists()
    with lock_held_elsewhere(in_tmp / "r") as pid:
        assert main(RUN + ["--out", "r"]) == 2
        one_error_line(capsys.readouterr().err, f"pid {pid}")
    assert main(render) == 0  # the holders are gone: nothing blocks


# ---------------------------------------------------------------------- kills
def test_an_old_run_left_aside_by_a_kill_is_restored_not_deleted(
    ts, in_tmp, saved_run, capsys
):
    run = copy_run(saved_run, in_tmp / "r")
    old = snapshot(run)
    aside = in_tmp / f".r.old-{dead_pid()}"
    run.rename(aside)  # killed between the two renames of run --overwrite
    assert main(RUN + ["--out", "r"]) == 2
    one_error_line(capsys.readouterr().err, "exists", "--overwrite")
    assert snapshot(run) == old and not aside.exists()
    assert main(RUN + ["--out", "r", "--overwrite", "--seed", "3"]) == 0
    assert Run.load(run).scene.seed == 3
    assert sorted(p.name for p in in_tmp.iterdir()) == [".r.lock", "r"]


def test_temporaries_of_killed_writers_are_removed_by_the_next_writer(ts, in_tmp):
    pid = dead_pid()
    (in_tmp / "s.toml").write_text(SCENE.format(output="a.png"))
    left = [
        in_tmp / f".a.tmp-{pid}.png",  # as renders named them before
        in_tmp / f".a.png.tmp-{pid}.png",
    ]
    for path in left:
        path.write_bytes(b"half a picture")
    stale_run = in_tmp / ".c.tmp-1"  # pid 1 is alive, but not writing c: we hold c's lock
    stale_run.mkdir()
    (stale_run / "summary.json").write_text("{")
    assert main(["render", "s.toml", "--out", "a.png", "--no-progress"]) == 0
    assert main(RUN + ["--out", "c"]) == 0
    assert sorted(p.name for p in in_tmp.iterdir()) == [
        ".a.png.lock",
        ".c.lock",
        "a.png",
        "c",
        "s.toml",
    ]


def test_temporaries_of_a_killed_sweep_are_removed_by_its_rerun(ts, in_tmp):
    (in_tmp / "sweep.toml").write_text(SWEEP)
    args = ["sweep", "sweep.toml", "--out", "out", "--no-progress"]
    assert main(args) == 0
    pid = dead_pid()
    out = in_tmp / "out"
    left = [out / f".results.csv.tmp-{pid}", out / f".results.nc.tmp-{pid}.nc"]
    left.append(out / f".cs_f.png.tmp-{pid}.png")
    for path in left:
        path.write_text("half")
    assert main(args) == 0
    assert not [p for p in out.rglob(".*") if ".tmp-" in p.name]


# ---------------------------------------------------------------------- paths
def test_an_empty_out_is_refused_not_the_default(ts, in_tmp, no_simulation, capsys):
    assert main(RUN + ["--out", ""]) == 2
    one_error_line(capsys.readouterr().err, "--out", "empty")
    assert not list(in_tmp.iterdir())


def test_bad_output_paths_are_refused_before_any_work(ts, in_tmp, no_simulation, capsys):
    (in_tmp / "loop").symlink_to("loop")
    os.mkfifo(in_tmp / "fifo")
    cases = [
        (RUN + ["--out", "x" * 240], "at most"),
        (RUN + ["--out", "sub/../r"], "sub"),
        (RUN + ["--out", "loop/r"], "loop"),
        (RUN + ["--out", "fifo"], "FIFO"),
        (RUN + ["--out", "fifo/r"], "FIFO"),
        (CHECK_DT + ["--json", "sub/../c.json"], "sub"),
    ]
    for argv, word in cases:
        assert main(argv) == 2, argv
        one_error_line(capsys.readouterr().err, word)
    (in_tmp / "s.toml").write_text(SCENE.format(output="p.png"))
    assert main(["render", "s.toml", "--out-dir", "loop", "--no-progress"]) == 2
    one_error_line(capsys.readouterr().err, "loop")
    assert sorted(p.name for p in in_tmp.iterdir()) == ["fifo", "loop", "s.toml"]


@contextlib.contextmanager
def read_only_folder(path: Path):
    """A folder this process cannot write in: chmod for a user, a read-only tmpfs
    for root (skipped where it cannot be mounted)."""
    path.mkdir()
    if os.geteuid() != 0:
        path.chmod(0o555)
        try:
            yield path
        finally:
            path.chmod(0o755)
        return
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(path)],
        capture_output=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_a_read_only_output_folder_is_refused_before_any_work(
    ts, in_tmp, no_simulation, capsys
):
    with read_only_folder(in_tmp / "ro") as folder:
        assert main(RUN + ["--out", str(folder / "r")]) == 2
        one_error_line(capsys.readouterr().err, "ro", "cannot write")


def test_a_full_disk_names_the_path(ts, in_tmp, monkeypatch, capsys):
    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")  # no file named, as zipfile does

    monkeypatch.setattr(np, "savez_compressed", disk_full)
    assert main(RUN + ["--out", "r"]) == 2
    line = one_error_line(capsys.readouterr().err, "No space left on device")
    assert "r:" in line or "r " in line, line
    assert sorted(p.name for p in in_tmp.iterdir()) == [".r.lock"]


# ---------------------------------------------------------------------- exits
@pytest.mark.slow
def test_a_saved_run_whose_stdout_pipe_closed_exits_0(ts, tmp_path):
    read, write = os.pipe()
    os.close(read)  # `| true`: the reader is gone before the line is printed
    proc = cli(*RUN, "--out", str(tmp_path / "r"), stdout=write, stderr=subprocess.PIPE)
    os.close(write)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert b"Traceback" not in err and is_run_dir(tmp_path / "r")


@pytest.mark.slow
def test_sighup_is_one_line_like_sigterm(ts, tmp_path):
    proc = cli(
        "run",
        "--size",
        "256",
        "--t-end",
        "100000",
        "--dt",
        "0.05",
        "--no-progress",
        "--out",
        str(tmp_path / "r"),
        "--checkpoint-every",
        "200",
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 180
    while not (tmp_path / "r.checkpoint.npz").exists():
        assert time.time() < deadline and proc.poll() is None, "no checkpoint"
        time.sleep(0.05)
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 129, err
    lines = [line for line in err.splitlines() if line.startswith("taichi-slider:")]
    assert len(lines) == 1 and "interrupted (SIGHUP)" in lines[0], err
    assert not [p for p in tmp_path.rglob(".*") if ".tmp-" in p.name]


# ---------------------------------------------------------------------- animations
ANIMATION = "dim = 2\nsize = 8\nt_end = 2\ndt = 0.05\n"
RENDER = ["render", "a.toml", "--frames", "3", "--no-progress"]


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_an_animation_of_ours_is_recognised_without_its_sidecar(ts, in_tmp, suffix):
    """A kill between the animation's rename and its sidecar's leaves the animation
    alone: it carries our tag itself (a GIF comment, an MP4 ``free`` box), still
    decodes to every frame, and ``--overwrite`` replaces it; one of the user's does
    not carry it."""
    import imageio.v2 as imageio

    from taichi_slider.io.pictures import is_our_picture

    (in_tmp / "a.toml").write_text(ANIMATION)
    out = f"a{suffix}"
    assert main([*RENDER, "--out", out]) == 0
    (in_tmp / f"{out}.json").unlink()
    assert is_our_picture(in_tmp / out)
    assert len(imageio.mimread(in_tmp / out)) == 3
    assert main([*RENDER, "--out", out, "--overwrite"]) == 0
    assert (in_tmp / f"{out}.json").is_file()
    frames = [np.full((8, 8, 3), 40 * i, np.uint8) for i in range(3)]
    imageio.mimsave(in_tmp / f"mine{suffix}", frames)  # the user's: no tag
    assert not is_our_picture(in_tmp / f"mine{suffix}")


def test_a_sidecar_of_ours_whose_animation_is_gone_is_replaced(ts, in_tmp, capsys):
    """What is left of ours (a sidecar whose GIF was deleted) does not block the
    next render; a sidecar name holding the user's file, link or folder does, with
    and without ``--overwrite``, before any work, and is left untouched."""
    (in_tmp / "a.toml").write_text(ANIMATION)
    assert main([*RENDER, "--out", "a.gif"]) == 0
    (in_tmp / "a.gif").unlink()
    assert main([*RENDER, "--out", "a.gif"]) == 0
    assert outputs.is_tagged(json.loads((in_tmp / "a.gif.json").read_text()), "picture")
    (in_tmp / "b.gif.json").write_text('{"my": "notes"}\n')
    (in_tmp / "c.gif.json").symlink_to(in_tmp / "a.gif.json")
    (in_tmp / "d.gif.json").mkdir()
    for name, words in (("b", "not an animation's sidecar"), ("c", "symbolic link")):
        for extra in ([], ["--overwrite"]):
            assert main([*RENDER, "--out", f"{name}.gif", *extra]) == 2
            one_error_line(capsys.readouterr().err, f"{name}.gif.json", words)
    assert main([*RENDER, "--out", "d.gif"]) == 2
    one_error_line(capsys.readouterr().err, "d.gif.json", "a folder")
    assert (in_tmp / "b.gif.json").read_text() == '{"my": "notes"}\n'
    assert not (in_tmp / "b.gif").exists() and not (in_tmp / "d.gif").exists()
    # Our GIF with a sidecar of the user's beside it: --overwrite leaves both.
    assert main([*RENDER, "--out", "e.gif"]) == 0
    (in_tmp / "e.gif.json").write_text("mine\n")
    gif = (in_tmp / "e.gif").read_bytes()
    assert main([*RENDER, "--out", "e.gif", "--overwrite"]) == 2
    one_error_line(capsys.readouterr().err, "e.gif.json")
    assert (in_tmp / "e.gif").read_bytes() == gif
    assert (in_tmp / "e.gif.json").read_text() == "mine\n"
