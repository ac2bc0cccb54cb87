"""The fault-injection harness: every write and rename of a command, killed or failed.

Each command (``run``, ``render`` to a PNG and to a GIF, ``sweep`` of two points, and
``run --overwrite`` over an older run) is run once with ``TAICHI_SLIDER_FAULT=count``
to list its fault points (taichi_slider/io/faults.py, ``fault_point``), which also
gives the uninterrupted result.  Then, for each point k, in a fresh folder holding a
user's ``notes.txt``: the command with ``kill:k`` must die by SIGKILL, and with
``enospc:k`` exit 2 in one line naming a path, the old output (if any) intact; the
rerun (``--overwrite`` where the rules want it) must succeed and equal the
uninterrupted result, the user's files unchanged, no temporary left.

The faulted commands run in subprocesses side by side (:data:`WORKERS` at once,
each point in its own folder); the reruns run here, one at a time, as each faulted
command ends (Taichi, xarray and matplotlib started once).  Points that
differ only in numbers (pids, the sweep's point keys, the
n-th checkpoint) are one point: the first of each is tried, and the last point of the
command; ENOSPC is tried at the renames (``write`` and ``rename`` fail through the
same clean-up).  ``TAICHI_SLIDER_FAULT_EVERY=1`` tries every point, both faults.
docs/RELIABILITY.md, "Round 2: the fault-injection harness", lists what it found.
"""

from __future__ import annotations

import csv
import os
import re
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli, snapshot

from taichi_slider.cli.main import main
from taichi_slider.io.outputs import foreign_entries, is_run_dir
from taichi_slider.io.pictures import is_our_picture

#: Points tried at once (each a subprocess in its own folder).
WORKERS = (os.cpu_count() or 1) + 1
EVERY = os.environ.get("TAICHI_SLIDER_FAULT_EVERY") == "1"
NOTES = b"my notes, not taichi-slider's\n"
TEMPORARY = re.compile(r"^\..+\.(tmp|old)-\d+")

RUN_FLAGS = "--size 16 --t-end 2 --dt 0.05 --realizations 2 --record-interval 0.5"
SCENE_1D = "size = 16\nt_end = 2\ndt = 0.05\n"
SCENE_2D = "dim = 2\nsize = 8\nt_end = 2\ndt = 0.05\n"
SWEEP = """[scene]
dim = 1
size = 16
dt = 0.05
t_end = 2
realizations = 1
record_interval = 0.5

[sweep]
mu = [2, 8]
checkpoint_interval = 1
"""


@dataclass
class Case:
    """A command, the files it starts from, and how its output is compared."""

    name: str
    args: list[str]
    output: str
    kind: str  # run, picture, sweep
    files: dict[str, str] = field(default_factory=dict)
    old: list[str] | None = None  # a command whose output is there before
    sidecar: bool = False


CASES = [
    Case(
        "run",
        ["run", *RUN_FLAGS.split(), "--checkpoint-every", "1", "--out", "r"],
        "r",
        "run",
    ),
    Case(
        "png",
        ["render", "s.toml", "--out", "p.png"],
        "p.png",
        "picture",
        {"s.toml": SCENE_1D},
    ),
    Case(
        "gif",
        ["render", "a.toml", "--out", "a.gif", "--frames", "3"],
        "a.gif",
        "picture",
        {"a.toml": SCENE_2D},
        sidecar=True,
    ),
    Case("sweep", ["sweep", "sw.toml", "--out", "sw"], "sw", "sweep", {"sw.toml": SWEEP}),
    Case(
        "run-overwrite",
        ["run", *RUN_FLAGS.split(), "--seed", "2", "--out", "r", "--overwrite"],
        "r",
        "run",
        old=["run", *RUN_FLAGS.split(), "--seed", "1", "--out", "r"],
    ),
]


def command(args: list[str], cwd: Path, fault: str | None, log: Path | None = None):
    """The command in a subprocess, with ``TAICHI_SLIDER_FAULT=fault``."""
    settings = {"TAICHI_SLIDER_FAULT": fault} if fault else {}
    if log is not None:
        settings["TAICHI_SLIDER_FAULT_LOG"] = str(log)
    return run_cli([*args, "--no-progress"], cwd, **settings)


def rerun(args: list[str], cwd: Path, monkeypatch) -> None:
    """The command again, without a fault, here (Taichi, xarray and matplotlib are
    started once): it must succeed."""
    with monkeypatch.context() as m:
        m.chdir(cwd)
        assert main([*args, "--no-progress"]) == 0, args


def side_by_side(fault, then, items) -> None:
    """``fault(item)`` for every item, :data:`WORKERS` at once (each a subprocess),
    and ``then(fault's result)`` here in this thread, in order, as each is ready;
    the first failure is raised."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(WORKERS) as pool:
        for future in [pool.submit(fault, item) for item in items]:
            then(future.result())


def prepare(case: Case, folder: Path, old: Path | None) -> None:
    folder.mkdir()
    (folder / "notes.txt").write_bytes(NOTES)
    for name, text in case.files.items():
        (folder / name).write_text(text)
    if old is not None:
        shutil.copytree(old, folder / case.output, symlinks=True)


# ---------------------------------------------------------------------- results
def result(case: Case, path: Path):
    """What must be equal between an interrupted-then-rerun and a plain command."""
    if case.kind == "run":
        assert is_run_dir(path) and not foreign_entries(path, "run"), path
        return {
            f"{name}:{key}": array
            for name in ("series.npz", "state.npz")
            for key, array in np.load(path / name).items()
        }
    if case.kind == "picture":
        from PIL import Image, ImageSequence

        with Image.open(path) as image:
            frames = [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(image)]
        assert is_our_picture(path), path
        return {f"frame {i}": f for i, f in enumerate(frames)}
    with open(path / "results.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in rows:
        row.pop("wall_seconds")
    return {"rows": np.array([sorted(r.items()) for r in rows], dtype=object)}


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if a[k].dtype != object else (a[k] == b[k]).all()
        for k in a
    )


def temporaries(folder: Path) -> list[str]:
    return sorted(
        str(p.relative_to(folder)) for p in folder.rglob(".*") if TEMPORARY.match(p.name)
    )


def check_clean(case: Case, folder: Path) -> None:
    """The user's files unchanged, nothing left but the output, its lock (and for a
    GIF its sidecar), no temporary anywhere."""
    assert (folder / "notes.txt").read_bytes() == NOTES
    for name, text in case.files.items():
        assert (folder / name).read_text() == text
    expected = {"notes.txt", case.output, f".{case.output}.lock", *case.files}
    if case.sidecar:
        expected |= {f"{case.output}.json", f".{case.output}.json.lock"}
    if case.sidecar:
        assert (folder / f"{case.output}.json").is_file()
    left = {p.name for p in folder.iterdir()} - expected
    assert not left, left
    assert not temporaries(folder), temporaries(folder)


# ---------------------------------------------------------------------- points
def fault_points(case: Case, folder: Path) -> list[tuple[int, str, str]]:
    log = folder.parent / f"{folder.name}.points"
    done = command(case.args, folder, "count", log)
    assert done.returncode == 0, done.stderr
    points = []
    for line in log.read_text().splitlines():
        number, what, path = line.split("\t")
        points.append((int(number), what, path))
    assert [p[0] for p in points] == list(range(1, len(points) + 1))
    return points


def sample(points: list[tuple[int, str, str]], whats: set[str]) -> list[int]:
    """The first point of each kind (its path with every number as #), and the last."""
    if EVERY:
        return [k for k, what, _ in points if what in whats]
    seen: set[tuple[str, str]] = set()
    chosen = []
    for k, what, path in points:
        kind = (what, re.sub(r"\d+", "#", path))
        if what in whats and kind not in seen:
            seen.add(kind)
            chosen.append(k)
    last = points[-1]
    if last[1] in whats and last[0] not in chosen:
        chosen.append(last[0])
    return chosen


@pytest.fixture(scope="module")
def made(ts, tmp_path_factory):
    """For each case: its fault points, its uninterrupted result, its old output."""
    base = tmp_path_factory.mktemp("faults")
    olds = {}
    for case in CASES:
        olds[case.name] = None
        if case.old is not None:
            old = olds[case.name] = base / f"{case.name}-old" / case.output
            old.parent.mkdir()
            assert main([*case.old, "--out", str(old), "--no-progress"]) == 0
    found = {}

    def count(case: Case) -> None:
        folder = base / f"{case.name}-plain"
        prepare(case, folder, olds[case.name])
        points = fault_points(case, folder)
        check_clean(case, folder)
        found[case.name] = (points, result(case, folder / case.output), olds[case.name])

    side_by_side(count, lambda done: None, CASES)
    return found


# ---------------------------------------------------------------------- quick tests
def test_the_hook_is_inert_when_unset_and_counting_counts(ts, tmp_path):
    """Unset, ``fault_point`` does nothing (the setting is read once, at import);
    ``count`` lists the points of a command in the log, or counts them on stderr."""
    from taichi_slider.io import faults

    assert "TAICHI_SLIDER_FAULT" not in os.environ and faults._FAULT is None
    faults.fault_point("rename", tmp_path / "x")
    assert faults._FAULTS_SEEN == 0
    with pytest.raises(ValueError, match="TAICHI_SLIDER_FAULT='kill'"):
        faults._fault_setting("kill")
    assert faults._fault_setting("enospc:3") == ("enospc", 3)

    (tmp_path / "s.toml").write_text(SCENE_1D)
    done = command(["render", "s.toml", "--out", "p.png"], tmp_path, "count")
    assert done.returncode == 0, done.stderr
    assert "taichi-slider: fault points: 3" in done.stderr
    log = tmp_path / "points"
    done = command(["render", "s.toml", "--out", "e.png"], tmp_path, "enospc:2", log)
    assert done.returncode == 2
    assert done.stderr.strip() == "taichi-slider: error: e.png: No space left on device"
    lines = log.read_text().splitlines()
    assert len(lines) == 2 and lines[1] == "2\trename\te.png", lines
    assert re.fullmatch(r"1\twrite\t\.e\.png\.tmp-\d+\.png", lines[0]), lines
    assert not (tmp_path / "e.png").exists() and not temporaries(tmp_path)


def test_a_folder_holding_only_a_dead_writers_temporary_counts_as_empty(tmp_path):
    """A kill while a new sweep folder's mark was written leaves only its temporary:
    the rerun may write there; a live writer's temporary still makes it not ours."""
    from taichi_slider.io.outputs import OutputError, check_output

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
    ).stdout.strip()
    out = tmp_path / "sw"
    out.mkdir()
    (out / f"..taichi-slider.tmp-{dead}").write_text("{")
    assert check_output(out, overwrite=False, kind="sweep") == out
    (out / f"..taichi-slider.tmp-{os.getppid()}").write_text("{")
    with pytest.raises(OutputError, match="not a sweep directory"):
        check_output(out, overwrite=False, kind="sweep")


def test_a_gif_of_ours_is_recognised_without_its_sidecar(tmp_path):
    import imageio.v2 as imageio

    from taichi_slider.io.pictures import is_our_picture, mark_gif

    frames = [np.full((4, 4, 3), 40 * i, np.uint8) for i in range(3)]
    for name in ("ours.gif", "mine.gif"):
        imageio.mimsave(tmp_path / name, frames, format="GIF", duration=100, loop=0)
    mark_gif(tmp_path / "ours.gif")
    assert is_our_picture(tmp_path / "ours.gif")
    assert not is_our_picture(tmp_path / "mine.gif")
    assert len(imageio.mimread(tmp_path / "ours.gif")) == 3


# ---------------------------------------------------------------------- every fault point
@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_killed_at_every_fault_point_the_rerun_equals_a_plain_command(
    case, made, tmp_path, monkeypatch
):
    points, reference, old = made[case.name]
    old_result = result(case, old) if old is not None else None

    def kill_at(k: int) -> tuple[int, str, Path]:
        where = f"kill:{k} ({points[k - 1][1]} {points[k - 1][2]})"
        folder = tmp_path / f"kill-{k}"
        prepare(case, folder, old)
        done = command(case.args, folder, f"kill:{k}")
        assert done.returncode == -signal.SIGKILL, (where, done.stderr)
        return k, where, folder

    def check(killed: tuple[int, str, Path]) -> None:
        k, where, folder = killed
        out = folder / case.output
        exists = out.exists()
        if case.kind != "sweep" and exists:
            # In place, an output is whole: the old one or the new one.
            now = result(case, out)
            assert same(now, reference) or (
                old_result is not None and same(now, old_result)
            ), where
        overwrite = case.kind != "sweep" and exists and "--overwrite" not in case.args
        rerun(case.args + ["--overwrite"] * overwrite, folder, monkeypatch)
        assert same(result(case, out), reference), where
        check_clean(case, folder)

    side_by_side(kill_at, check, sample(points, {"write", "rename", "renamed"}))


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_a_full_disk_at_every_rename_is_one_line_and_the_rerun_succeeds(
    case, made, tmp_path, monkeypatch, capsys
):
    points, reference, old = made[case.name]

    def fill_at(k: int) -> tuple[str, Path, bool]:
        where = f"enospc:{k} ({points[k - 1][1]} {points[k - 1][2]})"
        folder = tmp_path / f"enospc-{k}"
        prepare(case, folder, old)
        before = snapshot(folder / case.output) if old is not None else None
        done = command(case.args, folder, f"enospc:{k}")
        assert done.returncode == 2, (where, done.stderr)
        lines = [
            line
            for line in done.stderr.strip().splitlines()
            if line.startswith("taichi-slider: error:")
        ]
        assert len(lines) == 1, (where, done.stderr)
        assert "No space left on device" in lines[0], (where, lines)
        assert Path(points[k - 1][2]).name in lines[0], (where, lines)
        assert "Traceback" not in done.stderr, where
        assert not temporaries(folder), (where, temporaries(folder))
        out = folder / case.output
        overwrite = False
        if before is not None:
            assert snapshot(out) == before, where
        elif case.kind != "sweep" and out.exists():
            # Only after the last rename of the output itself (a GIF's sidecar
            # failed): the output is whole and ours; the rerun replaces it.
            assert points[k - 1][2] != case.output, where
            assert same(result(case, out), reference), where
            overwrite = True
        return where, folder, overwrite

    def check(filled: tuple[str, Path, bool]) -> None:
        where, folder, overwrite = filled
        rerun(case.args + ["--overwrite"] * overwrite, folder, monkeypatch)
        assert same(result(case, folder / case.output), reference), where
        check_clean(case, folder)

    ks = sample(points, {"rename"} if not EVERY else {"write", "rename"})
    side_by_side(fill_at, check, ks)
    capsys.readouterr()
