"""Every Python the package claims (pyproject's classifiers): 3.10 to 3.13.

    nox -s tests                  # the quick suite (-m "not slow", -n auto), each Python
    nox -s tests-3.13 -- -n 1     # one Python; after --: pytest's (-n replaces -n auto)
    nox -s smoke                  # install .[all]; a run, an exact run, a 2D render
    nox -s smoke -p 3.10 3.12 -r  # some Pythons, reusing their virtualenvs (.ci/run)

Interpreters are found on PATH and under pyenv's versions folder ($PYENV_ROOT or
~/.pyenv), even where pyenv puts only one of them (or only its shims) on the PATH.
A Python that is not found is skipped, saying so; the others still run.
Results on the machine they were last run on: docs/PYTHONS.md.
"""

from __future__ import annotations

import glob
import os
import shutil
from pathlib import Path

import nox

PYTHONS = ["3.10", "3.11", "3.12", "3.13"]
ROOT = Path(__file__).resolve().parent

nox.options.sessions = ["tests"]
# Never fetch an interpreter: test the ones the machine has, skip the others.
nox.options.download_python = "never"
# Skipped, not failed, also where CI=1 would make nox fail on a missing one.
nox.options.error_on_missing_interpreters = False


def _pyenv_bins() -> list[str]:
    """Each pyenv Python's bin folder, newest first.

    They go ahead of PATH, so that pythonX.Y is the interpreter itself and not a
    pyenv shim, which fails for a version that is installed but not selected.
    """
    root = os.environ.get("PYENV_ROOT") or os.path.expanduser("~/.pyenv")
    bins = glob.glob(os.path.join(root, "versions", "*", "bin"))

    def key(path: str) -> tuple[int, ...]:
        name = Path(path).parent.name
        parts = [int(p) for p in name.split(".") if p.isdigit()]
        return tuple(parts)

    return sorted(bins, key=key, reverse=True)


_path = os.environ.get("PATH", "").split(os.pathsep)
os.environ["PATH"] = os.pathsep.join([b for b in _pyenv_bins() if b not in _path] + _path)


@nox.session(python=PYTHONS)
def tests(session: nox.Session) -> None:
    """The quick suite, as .ci/run's quick-tests stage runs it (README, Quick start)."""
    # Editable, as in .ci/run: the tests read the tree (scenes, examples, docs).
    # numba caches the exact solver next to its modules, one file per Python version.
    session.install("-e", ".[test]")
    args = list(session.posargs)
    if not any(a.startswith(("-n", "--numprocesses", "-p no:xdist")) for a in args):
        args = ["-n", "auto", *args]
    session.run("python", "-m", "pytest", "-q", "-m", "not slow", *args)


@nox.session(python=PYTHONS)
def smoke(session: nox.Session) -> None:
    """Install .[all] (not editable, no test extra), then a run, an exact run, a render.

    Each runs the console script in out/nox-smoke/<python>/ (ignored by git), so
    that the package comes from the virtualenv, not from the tree.
    """
    session.install(".[all]")
    work = ROOT / "out" / "nox-smoke" / str(session.python)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    session.chdir(work)
    # Where the package comes from, and numba (the exact extra) on this Python: the
    # exact run below says "numpy (events)" with or without it.
    session.run(
        "python",
        "-c",
        "import sys, numba, taichi, taichi_slider as t; "
        "print(sys.version, t.__version__, t.__file__, 'numba', numba.__version__)",
    )
    tiny = ["--arch", "cpu", "--no-progress"]
    # A time-stepped run: a 1D chain, two realizations.
    session.run(
        "taichi-slider", "run", "--dim", "1", "--size", "32", "--mu", "2", "--t-end", "5",
        "--realizations", "2", "--seed", "1", "--dt", "0.1", "--out", "run", *tiny,
    )  # fmt: skip
    # The exact (event-driven) integrator: numba's compiled event loop on this Python.
    session.run(
        "taichi-slider", "run", "--integrator", "exact", "--size", "32", "--t-end", "10",
        "--dt", "0.5", "--out", "exact", *tiny,
    )  # fmt: skip
    # A 2D scene's panels (matplotlib, Pillow): the shipped Fig. 10 scene, made tiny.
    session.run(
        "taichi-slider", "render", "fig10", "--size", "8", "--t-end", "2", "--times",
        "0,1,2", "--out", "panels.png", *tiny,
    )  # fmt: skip
    for name in ("run/summary.json", "exact/summary.json", "panels.png"):
        if not (work / name).is_file():
            session.error(f"{name} was not written")
