"""Helpers the fault and reliability tests share: the command line in a subprocess
(with this tree first on its path), one error line, a tree's bytes, a lock held
by another process, a pid that has ended."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

#: The repository root: the tree a subprocess imports.
ROOT = Path(__file__).resolve().parents[1]

#: A process that takes ``sys.argv[1]``'s OutputLock, says ``held`` and waits.
HOLD_LOCK = (
    "import sys, time; from taichi_slider.io.lock import OutputLock; "
    "lock = OutputLock(sys.argv[1]).acquire(); print('held', flush=True); "
    "time.sleep(60)"
)


def tree_env(**extra: str) -> dict[str, str]:
    """The environment with this tree first on ``PYTHONPATH`` (a subprocess in
    another folder imports the code under test, not an installed copy), with the
    fault-injection settings cleared, then ``extra``."""
    environ = dict(os.environ)
    environ["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT), *filter(None, [environ.get("PYTHONPATH")])]
    )
    environ.pop("TAICHI_SLIDER_FAULT", None)
    environ.pop("TAICHI_SLIDER_FAULT_LOG", None)
    environ.update(extra)
    return environ


def cli(*args: str, cwd=None, **kwargs) -> subprocess.Popen:
    """``taichi-slider ARGS`` started in a subprocess: stdout and stderr piped as
    text, unless ``kwargs`` says where either goes (then as given)."""
    options: dict = {}
    if "stdout" not in kwargs and "stderr" not in kwargs:
        options = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True}
    options.update(kwargs)
    options.setdefault("env", tree_env())
    return subprocess.Popen(
        [sys.executable, "-m", "taichi_slider.cli.main", *args], cwd=cwd, **options
    )


def run_cli(args: list[str], cwd, *, timeout: float = 600, **env: str):
    """``taichi-slider ARGS`` run to its end in a subprocess; its output captured."""
    return subprocess.run(
        [sys.executable, "-m", "taichi_slider.cli.main", *args],
        cwd=cwd,
        env=tree_env(**env),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def one_error_line(err: str, *words: str) -> str:
    """The only line on stderr (a sweep's INFO line aside), an error naming
    ``words``."""
    lines = [
        line
        for line in err.strip().splitlines()
        if line and not (line.startswith("sweep ") and "point(s) into" in line)
    ]
    assert len(lines) == 1, lines
    assert lines[0].startswith("taichi-slider: error:"), lines[0]
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def snapshot(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes (to show nothing was touched)."""
    return {
        str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None
        for p in sorted(Path(folder).rglob("*"))
    }


def write(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    """``text`` written to ``folder / name``."""
    path = Path(folder) / name
    path.write_text(text)
    return path


@contextlib.contextmanager
def lock_held_elsewhere(path: Path) -> Iterator[int]:
    """``path``'s OutputLock held by another process (its pid) while inside."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(path)],
        stdout=subprocess.PIPE,
        text=True,
        env=tree_env(),
    )
    try:
        while (line := proc.stdout.readline()) and line.strip() != "held":
            pass  # (Taichi's banner comes first)
        assert line.strip() == "held"
        yield proc.pid
    finally:
        proc.kill()
        proc.wait()


def dead_pid() -> int:
    """The pid of a process that has ended."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid
