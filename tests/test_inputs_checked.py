"""Every loaded file is checked in full, sizes are bounded before anything is
allocated, and the environment's caches fall back (docs/RELIABILITY.md, round 2).

Each test is one case of that catalogue and failed on the code before it: damaged
checkpoints were resumed (NaN, a flag of 9, float32 where float64 belongs, zeroed
forces), user files blocked or failed with tracebacks, sizes ended in memory errors,
and a read-only home crashed Taichi at exit.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, tree_env

from taichi_slider.cli.main import main
from taichi_slider.model.scene import Scene


@pytest.fixture
def in_tmp_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("TAICHI_SLIDER_MEMORY_LIMIT", raising=False)
    return tmp_path


# ---------------------------------------------------------------- checkpoints
def small_checkpoint(tmp_path: Path, **fields) -> tuple[Scene, Path]:
    """A real checkpoint of a tiny run stopped at T = 1 of 2."""
    from taichi_slider.run.simulate import simulate

    scene = Scene(size=16, t_end=2, dt=0.05, realizations=2, record_interval=0.5, **fields)
    path = tmp_path / "ck.npz"

    class Stop(Exception):
        pass

    def stop(engine):
        if engine.time >= 1.2:
            raise Stop

    with pytest.raises(Stop):
        simulate(scene, checkpoint=path, checkpoint_every=0.5, on_record=stop)
    assert path.exists()
    return scene, path


def rewrite(path: Path, change) -> None:
    """Apply ``change(arrays, meta)`` to a checkpoint's entries and write it back."""
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    change(arrays, meta)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)


def nan_in_x(a, m):
    a["engine_x"][0, 3] = np.nan


def flag_of_nine(a, m):
    a["engine_flag"][1, 5] = 9


def x_as_float32(a, m):
    a["engine_x"] = a["engine_x"].astype(np.float32)


def forces_zeroed(a, m):
    a["engine_force"][:] = 0


def wrong_shape(a, m):
    a["engine_v"] = a["engine_v"][:, :8]


def x_scaled(a, m):
    # Forces scaled with it: only the recorded energy tells.
    a["engine_x"] = a["engine_x"] * 1.5
    a["engine_force"] = a["engine_force"] * 1.5


def entry_added(a, m):
    a["engine_extra"] = np.zeros(3)


def digest_missing(a, m):
    m.pop("initial_digest")


@pytest.mark.parametrize(
    "change,reason",
    [
        (nan_in_x, "entry 'x' holds NaN"),
        (flag_of_nine, "entry 'flag' holds 9, where only 0, 1, 2 belong"),
        (x_as_float32, "entry 'x' is float32 .*expected float64"),
        (forces_zeroed, "stored forces are off"),
        (wrong_shape, r"entry 'v' is float64 of shape \(2, 8\)"),
        (x_scaled, "last recorded energy .* is not the energy of the stored state"),
        (entry_added, "not the engine's: extra"),
        (digest_missing, "initial_digest"),
    ],
    ids=lambda c: getattr(c, "__name__", None),
)
def test_a_damaged_checkpoint_is_set_aside_and_the_run_restarts(
    ts, tmp_path, change, reason
):
    from taichi_slider.run.simulate import simulate

    scene, path = small_checkpoint(tmp_path)
    rewrite(path, change)
    with pytest.warns(UserWarning, match=f"unusable checkpoint.*{reason}") as caught:
        run = simulate(scene, checkpoint=path, checkpoint_every=0.5)
    assert len([w for w in caught if "unusable" in str(w.message)]) == 1
    assert run.info["resumed_from_checkpoint"] is False
    assert list(tmp_path.glob("ck.npz.damaged-*"))
    assert np.array_equal(run.energy, simulate(scene).energy)


def test_an_intact_checkpoint_still_resumes_bit_for_bit(ts, tmp_path):
    from taichi_slider.run.simulate import simulate

    for fields in ({}, {"dtype": "f32"}, {"k_plate": 0.5, "v_plate": 0.1}):
        folder = tmp_path / str(len(list(tmp_path.iterdir())))
        folder.mkdir()
        scene, path = small_checkpoint(folder, **fields)
        run = simulate(scene, checkpoint=path, checkpoint_every=0.5)
        assert run.info["resumed_from_checkpoint"] is True, fields
        assert np.array_equal(run.energy, simulate(scene).energy)


def test_a_checkpoint_carries_our_tag_and_one_written_before_it_still_resumes(ts, tmp_path):
    """A checkpoint's metadata carries ``written_by``/``kind`` like every output of
    ours.  One written before the tag (no ``written_by``) is judged by the full check
    and resumed bit for bit; one whose tag is another program's is set aside."""
    import warnings

    from taichi_slider.io.outputs import is_tagged
    from taichi_slider.run.simulate import simulate

    scene, path = small_checkpoint(tmp_path)
    with np.load(path) as data:
        assert is_tagged(json.loads(str(data["meta"])), "checkpoint")
    reference = simulate(scene).energy
    rewrite(path, lambda a, m: [m.pop("written_by"), m.pop("kind")])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning: nothing set aside
        run = simulate(scene, checkpoint=path, checkpoint_every=0.5)
    assert run.info["resumed_from_checkpoint"] is True
    assert np.array_equal(run.energy, reference)
    (tmp_path / "other").mkdir()
    scene, path = small_checkpoint(tmp_path / "other")
    rewrite(path, lambda a, m: m.update(written_by="another-program"))
    with pytest.warns(UserWarning, match="not a checkpoint of taichi-slider's"):
        run = simulate(scene, checkpoint=path, checkpoint_every=0.5)
    assert run.info["resumed_from_checkpoint"] is False
    assert np.array_equal(run.energy, reference)


def test_a_checkpoint_of_another_initial_file_is_set_aside(ts, tmp_path):
    from taichi_slider.run.simulate import simulate

    start = tmp_path / "x.npy"
    np.save(start, np.random.default_rng(1).standard_normal(16))
    scene, path = small_checkpoint(tmp_path, initial="file", initial_file=str(start))
    np.save(start, np.random.default_rng(2).standard_normal(16))
    with pytest.warns(UserWarning, match="another initial file"):
        run = simulate(scene, checkpoint=path, checkpoint_every=0.5)
    assert run.info["resumed_from_checkpoint"] is False
    assert np.array_equal(run.energy, simulate(scene).energy)


def test_a_finished_run_with_a_damaged_state_is_named(ts, tmp_path):
    from taichi_slider.run.checkpoint import finished_run_problem
    from taichi_slider.run.result import Run
    from taichi_slider.run.simulate import simulate

    run = simulate(Scene(size=16, t_end=2, dt=0.05, realizations=2))
    run.save(tmp_path / "r")
    assert finished_run_problem(Run.load(tmp_path / "r")) is None
    state = tmp_path / "r" / "state.npz"
    with np.load(state) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["x"] = arrays["x"] * 2
    np.savez(state, **arrays)
    assert "is not the energy of the stored state" in finished_run_problem(
        Run.load(tmp_path / "r")
    )
    arrays["x"][0, 0] = np.nan
    np.savez(state, **arrays)
    assert "final 'x' holds NaN" in finished_run_problem(Run.load(tmp_path / "r"))


# ---------------------------------------------------------------- initial files
def file_scene(path) -> Scene:
    return Scene(size=16, t_end=2, dt=0.05, initial="file", initial_file=path)


def deep_list(depth: int) -> list:
    a: list = [0.0]
    for _ in range(depth):
        a = [a]
    return a


@pytest.mark.parametrize(
    "write,reason",
    [
        (
            lambda p: np.save(p, np.zeros(16, dtype=[("a", "f8"), ("b", "i4")])),
            "dtype .*a plain array of real numbers belongs",
        ),
        (
            lambda p: np.save(p, np.array([object()] * 16), allow_pickle=True),
            "cannot read: .*allow_pickle",
        ),
        (lambda p: np.save(p, np.zeros(16, dtype=complex)), "dtype complex128"),
        (lambda p: np.save(p, np.zeros((3, 16))), r"shape \(3, 16\)"),
        (lambda p: np.save(p, np.full(16, np.nan)), "holds NaN"),
        (lambda p: np.save(p, np.array(["a"] * 16)), "dtype <U1"),
        (lambda p: p.write_bytes(b"\x93NUMPY garbage"), "cannot read"),
    ],
)
def test_a_damaged_initial_file_is_refused_in_one_line(tmp_path, write, reason):
    path = tmp_path / "x.npy"
    write(path)
    with pytest.raises(ValueError, match=reason) as caught:
        from taichi_slider.model.initial import initial_state

        initial_state(file_scene(str(path)))
    assert "\n" not in str(caught.value)
    assert path.exists()  # the user's file is never set aside


def test_an_initial_npz_with_bad_flags_or_unknown_arrays_is_refused(tmp_path):
    from taichi_slider.model.initial import initial_state

    path = tmp_path / "s.npz"
    np.savez(path, x=np.zeros(16), slipping=np.full(16, 9))
    with pytest.raises(ValueError, match="'slipping' holds values other than 0 and 1"):
        initial_state(file_scene(str(path)))
    np.savez(path, x=np.zeros(16), slip=np.ones(16, bool))
    with pytest.raises(ValueError, match="'slip' are not x, v or slipping"):
        initial_state(file_scene(str(path)))


def test_arrays_nested_thousands_deep_are_refused_naming_the_array():
    from taichi_slider.model.initial import state_from_arrays

    scene = Scene(size=16, t_end=2, dt=0.05)
    with pytest.raises(ValueError, match="array: 'x' is not an array of numbers"):
        state_from_arrays(scene, deep_list(5000))
    with pytest.raises(ValueError, match="'v' is an array of dtype object"):
        state_from_arrays(scene, np.zeros(16), [None] * 16)


def test_a_fifo_as_initial_file_is_refused_without_opening_it(tmp_path):
    fifo = tmp_path / "pipe.npy"
    os.mkfifo(fifo)
    code = (
        "import sys; from taichi_slider.model.initial import initial_state; "
        "from taichi_slider.model.scene import Scene\n"
        "try:\n"
        "    initial_state(Scene(size=16, t_end=2, dt=0.05, initial='file', "
        "initial_file=sys.argv[1]))\n"
        "except ValueError as e:\n"
        "    print(e)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(fifo)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
        env=tree_env(),
    )
    assert "not a regular file" in done.stdout, done.stderr


def test_a_pathlib_initial_file_runs_and_saves(ts, tmp_path):
    from taichi_slider.run.simulate import simulate

    start = tmp_path / "x.npy"
    np.save(start, np.random.default_rng(1).standard_normal(16))
    scene = file_scene(start)
    assert scene.initial_file == str(start)
    run = simulate(scene)
    run.save(tmp_path / "r")
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["scene"][
        "initial_file"
    ] == str(start)


# ---------------------------------------------------------------- limits
def cli(capsys, *argv) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--dim", "2", "--size", "100000"],
        ["run", "--size", "16", "--realizations", "1000000000"],
        ["run", "--size", "16", "--t-end", "1e9", "--record-interval", "0.025"],
    ],
    ids=["size", "realizations", "samples"],
)
def test_a_scene_beyond_the_memory_is_refused_before_anything_is_allocated(
    capsys, in_tmp_folder, argv
):
    code, err = cli(capsys, *argv, "--dry-run")
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "needs about" in err and "available (MemAvailable)" in err
    assert "TAICHI_SLIDER_MEMORY_LIMIT=off" in err


def test_a_sweep_whose_points_do_not_fit_at_once_is_refused(capsys, in_tmp_folder):
    (in_tmp_folder / "s.toml").write_text(
        "[scene]\ndim = 2\nsize = 20000\nt_end = 2\n\n[sweep]\nmu = [2, 3]\n"
    )
    code, err = cli(capsys, "sweep", "s.toml", "--workers", "2", "--dry-run")
    assert code == 2 and "2 runs at once of 2D 20000x20000" in err, err


def test_the_memory_bound_can_be_set_or_turned_off(capsys, in_tmp_folder, monkeypatch):
    argv = ["run", "--size", "4096", "--realizations", "64", "--dry-run"]
    monkeypatch.setenv("TAICHI_SLIDER_MEMORY_LIMIT", "1M")
    code, err = cli(capsys, *argv)
    assert code == 2 and "more than the 1 MiB TAICHI_SLIDER_MEMORY_LIMIT=1M" in err
    monkeypatch.setenv("TAICHI_SLIDER_MEMORY_LIMIT", "off")
    assert cli(capsys, *argv)[0] == 0
    monkeypatch.setenv("TAICHI_SLIDER_MEMORY_LIMIT", "lots")
    code, err = cli(capsys, *argv)
    assert code == 2 and "TAICHI_SLIDER_MEMORY_LIMIT='lots': must be 'off' or a size" in err


def test_the_python_api_refuses_before_allocating(monkeypatch):
    from taichi_slider.model.limits import MemoryLimitError
    from taichi_slider.solvers.registry import make_engine

    monkeypatch.setenv("TAICHI_SLIDER_MEMORY_LIMIT", "64G")
    with pytest.raises(MemoryLimitError, match="2D 100000x100000.*more than the 64 GiB"):
        make_engine(Scene(dim=2, size=100_000))


def test_a_run_until_steady_is_bounded_by_its_cap_not_its_end(
    ts, capsys, in_tmp_folder, monkeypatch
):
    """A point run until steady records on to ``t_cap``: its memory is estimated to
    ``t_cap`` (here 4e8 samples, hundreds of GiB), not to ``t_end`` (80 samples), by
    the sweep before any point runs and by ``simulate`` before the engine is built."""
    from taichi_slider.model.limits import MemoryLimitError, run_length, scene_bytes
    from taichi_slider.run.record import UntilSteady
    from taichi_slider.run.simulate import simulate

    (in_tmp_folder / "s.toml").write_text(
        "[scene]\nsize = 16\nt_end = 2\nrecord_interval = 0.025\n\n"
        "[sweep]\nmu = [2, 3]\n\n[sweep.steady]\nwindow = 1\nt_cap = 1e7\n"
    )
    code, err = cli(capsys, "sweep", "s.toml", "--dry-run")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "a run of 1D 16, 1 realization to t_cap = 1e+07 needs about" in err, err
    scene = Scene(size=16, t_end=2, record_interval=0.025)
    until = UntilSteady(window=1, t_cap=1e7)
    assert run_length(scene, until) == 1e7 and run_length(scene) == 2
    assert scene_bytes(scene, until) > 1000 * scene_bytes(scene)
    monkeypatch.setenv("TAICHI_SLIDER_MEMORY_LIMIT", "1G")
    with pytest.raises(MemoryLimitError, match="to t_cap = 1e"):
        simulate(scene, until_steady=until)
    # A cap before t_end does not shorten the run: t_end bounds it.
    assert run_length(scene, UntilSteady(window=1, t_cap=1)) == 2


def test_the_estimate_follows_its_formula():
    from taichi_slider.model.limits import parse_size, scene_bytes

    scene = Scene(size=1024, realizations=8, t_end=10, record_interval=1)
    fields = 8 * 1024 * (4 * 8 + 1)
    host = 8 * 1024 * (41 + 2 * 8 + 1)
    record = 2 * 11 * 6 * (8 * 8 + 112)
    assert scene_bytes(scene) == fields + host + record
    f32 = scene_bytes(scene.replace(dtype="f32"))
    assert f32 < scene_bytes(scene)
    assert parse_size("64G") == 64 * 2**30 and parse_size("2.5e9") == 2_500_000_000
    assert parse_size("512MiB") == 512 * 2**20


@pytest.mark.parametrize(
    "flags,message",
    [
        (["--fps", "1e-6"], "--fps 1e-06: must be >= 0.1"),
        (["--frames", "100000"], "--frames 100000: at most 10000"),
        (["--scale", "100000"], "--scale 100000: a picture 6400000 pixels wide"),
        (["--scale", "500"], "this picture .* needs about .* GiB"),
    ],
)
def test_render_rates_lengths_and_sizes_are_bounded(capsys, in_tmp_folder, flags, message):
    code, err = cli(capsys, "render", "patches", "--out", "a.gif", *flags, "--dry-run")
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1
    assert __import__("re").search(message, err), err


def test_a_long_run_is_blamed_on_t_end_and_a_tiny_step_on_dt():
    with pytest.raises(ValueError, match=r"Scene\.t_end = 1e\+300: .*shorter t_end"):
        Scene(t_end=1e300)
    with pytest.raises(ValueError, match=r"Scene\.dt = 1e-300: .*larger dt"):
        Scene(dt=1e-300)


def test_a_seed_beyond_32_bits_is_refused_where_fields_are_checked():
    Scene(seed=2**31 - 1)
    with pytest.raises(ValueError, match=r"Scene\.seed = 2147483648: .*< 2147483648"):
        Scene(seed=2**31)


# ---------------------------------------------------------------- the environment
def run_with_home(tmp_path: Path, home: Path) -> subprocess.CompletedProcess:
    env = tree_env(HOME=str(home))
    for name in ("TI_OFFLINE_CACHE_FILE_PATH", "TI_OFFLINE_CACHE", "XDG_CACHE_HOME"):
        env.pop(name, None)
    return subprocess.run(
        [sys.executable, "-m", "taichi_slider", "run", "--size", "16", "--t-end", "2"]
        + ["--out", str(tmp_path / "r"), "-q"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
        env=env,
    )


def assert_ran_with_one_cache_warning(done: subprocess.CompletedProcess, tmp_path):
    assert done.returncode == 0, done.stderr[-2000:]
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "kernel cache" in lines[0], done.stderr
    assert "compiling without it" in lines[0]
    assert (tmp_path / "r" / "summary.json").is_file()


def test_a_home_that_cannot_hold_the_cache_runs_with_one_warning(tmp_path):
    """HOME below a regular file (mkdir fails with ENOTDIR, even as root): was a
    SIGSEGV (139) at exit after the output was written."""
    (tmp_path / "file").write_text("")
    done = run_with_home(tmp_path, tmp_path / "file" / "home")
    assert_ran_with_one_cache_warning(done, tmp_path)


def test_a_missing_home_is_not_created(tmp_path):
    home = tmp_path / "nonexistent"
    done = run_with_home(tmp_path, home)
    assert_ran_with_one_cache_warning(done, tmp_path)
    assert not home.exists()


@pytest.mark.slow
def test_a_read_only_home_runs_with_one_warning(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    if os.geteuid() == 0:
        mounted = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(home)],
            capture_output=True,
        )
        if mounted.returncode != 0:
            pytest.skip("root without mount: chmod cannot stop root's writes")
    else:
        home.chmod(0o555)
    try:
        done = run_with_home(tmp_path, home)
    finally:
        if os.geteuid() == 0:
            subprocess.run(["umount", str(home)], check=True)
        else:
            home.chmod(0o755)
    assert_ran_with_one_cache_warning(done, tmp_path)


def test_the_cache_check_names_the_reason(tmp_path):
    from taichi_slider.solvers.taichi.runtime import cache_problem

    (tmp_path / "file").write_text("")
    assert "Not a directory" in cache_problem(tmp_path / "file" / "cache", False)
    assert cache_problem(tmp_path / "cache", False) is None
    assert (tmp_path / "cache").is_dir() and not list((tmp_path / "cache").iterdir())


def test_the_test_extra_installs_what_the_tls_test_needs():
    # The installed metadata (every Python: tomllib is 3.11's), as pip read it.
    from importlib.metadata import requires

    from packaging.requirements import Requirement

    test = [
        Requirement(r)
        for r in requires("taichi-slider") or []
        if Requirement(r).marker is not None
        and Requirement(r).marker.evaluate({"extra": "test"})
    ]
    assert "cryptography" in {r.name for r in test}


@pytest.mark.parametrize("what", ["notes", "folder", "symlink"])
def test_a_users_file_where_the_checkpoint_goes_is_refused_not_set_aside(
    ts, in_tmp_folder, capsys, what
):
    """``run --checkpoint-every`` where ``OUT.checkpoint.npz`` holds a file of the
    user's (not a .npz), a folder or a link: one line before any work, exit 2, the
    thing untouched (it was 'resumed from', then renamed .damaged-…)."""
    path = in_tmp_folder / "r.checkpoint.npz"
    (in_tmp_folder / "mine.txt").write_text("mine\n")
    if what == "notes":
        path.write_text("my notes\n")
    elif what == "folder":
        path.mkdir()
    else:
        path.symlink_to(in_tmp_folder / "mine.txt")
    argv = ["run", "--size", "16", "--t-end", "2", "--dt", "0.05", "--no-progress"]
    code, err = cli(capsys, *argv, "--out", "r", "--checkpoint-every", "1")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "r.checkpoint.npz is" in err and "move it away first" in err, err
    assert "resuming" not in err and not (in_tmp_folder / "r").exists()
    assert not list(in_tmp_folder.glob("*.damaged-*"))
    assert (in_tmp_folder / "mine.txt").read_text() == "mine\n"
