"""README.md says only what is true of the code: its Python blocks run (as doctests,
their printed output compared), its ``taichi-slider`` command lines are accepted by
the command line's own parser, its install and build lines name extras and commands
that exist, and every file it links to is in the tree.

Each check is also shown to fail on a line that is wrong (``test_..._refuses_...``),
so that a check that could never fail does not pass for one that holds.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from taichi_slider.cli.parser import build_parser
from taichi_slider.model.files import tomllib  # tomli before Python 3.11

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SCENES = ROOT / "taichi_slider" / "scenes"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)


def blocks(text: str, *languages: str) -> list[str]:
    return [body for lang, body in FENCE.findall(text) if lang in languages]


def shell_lines(text: str) -> list[str]:
    """The command lines of the bash/console blocks: continuations joined, comments
    and ``$`` prompts dropped, ``a && b`` split into its commands."""
    found = []
    for block in blocks(text, "bash", "console", "sh"):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.strip().removeprefix("$ ")
            if not line or line.startswith("#"):
                continue
            for part in re.split(r"\s*(?:&&|;|\|\|)\s*", line):
                part = part.split(" #", 1)[0].strip()
                if part:
                    found.append(part)
    return found


def cli_problem(argv: list[str]) -> str | None:
    """Why ``taichi-slider ARGV`` is not a command line the package accepts, or
    None: its parser refuses it, or a scene it names is neither a shipped scene nor
    a file in the tree.  Parsed only, nothing runs."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit:  # argparse's way of refusing (or of --help)
        return None if exit.code == 0 else "the parser refuses it"
    named = getattr(args, "scenes", None) or getattr(args, "scene", None) or []
    for name in [named] if isinstance(named, str) else named:
        if name.endswith(".toml"):
            if not (ROOT / name).is_file():
                return f"{name}: not in the tree"
        elif not (SCENES / f"{name}.toml").is_file():
            return f"{name}: not a shipped scene"
    for arg in argv:  # a file the command reads (a sweep file) is in the tree
        if arg.endswith(".toml") and not (ROOT / arg).is_file():
            return f"{arg}: not in the tree"
    return None


def extras() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return set(project["optional-dependencies"])


def pip_problem(argv: list[str]) -> str | None:
    """Why a ``pip install`` line names an extra that pyproject.toml lacks, or None."""
    for arg in argv:
        match = re.fullmatch(r"\.\[([\w,-]+)\]", arg)
        if match:
            missing = set(match.group(1).split(",")) - extras()
            if missing:
                return f"no extra {sorted(missing)} in pyproject.toml"
    return None


def test_the_readme_has_python_and_command_lines():
    text = README.read_text()
    assert blocks(text, "python"), "README.md has no Python block"
    assert sum(line.startswith("taichi-slider ") for line in shell_lines(text)) >= 5


@pytest.mark.parametrize(
    "line",
    [line for line in shell_lines(README.read_text()) if line.startswith("taichi-slider")],
)
def test_a_readme_command_line_parses(line):
    problem = cli_problem(shlex.split(line)[1:])
    assert problem is None, f"README.md: `{line}`: {problem}"


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "--size", "64", "--no-such-flag", "1"],
        ["render", "no_such_scene"],
        ["sweep", "docs/howto/no_such_sweep.toml", "--out", "runs/x"],
        ["frobnicate"],
    ],
)
def test_the_command_line_check_refuses_a_wrong_line(argv):
    assert cli_problem(argv) is not None


def test_the_readme_installs_extras_that_exist():
    pips = [shlex.split(line) for line in shell_lines(README.read_text())]
    pips = [argv for argv in pips if argv[:2] == ["pip", "install"]]
    assert pips, "README.md installs nothing"
    for argv in pips:
        problem = pip_problem(argv)
        assert problem is None, f"README.md: {shlex.join(argv)}: {problem}"
    assert pip_problem(["pip", "install", ".[all,nonesuch]"]) is not None


def test_the_readme_runs_the_tests_and_builds_the_site_as_ci_does():
    lines = shell_lines(README.read_text())
    ci = (ROOT / ".ci" / "run").read_text()
    (pytest_line,) = [line for line in lines if line.startswith("python -m pytest")]
    # -n needs pytest-xdist, which the test extra must bring.
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    test_extra = project["optional-dependencies"]["test"]
    if " -n " in f" {pytest_line} ":
        assert any(dep.startswith("pytest-xdist") for dep in test_extra)
    (sphinx_line,) = [line for line in lines if line.startswith("python -m sphinx")]
    # The same build as .ci/run's docs stage (which adds -q) and docs/README.md's.
    assert sphinx_line.replace("python -m sphinx", "python3 -m sphinx -q") in ci
    assert sphinx_line in (ROOT / "docs" / "README.md").read_text()


def test_the_readme_links_to_files_that_exist():
    text = README.read_text()
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    local = [t.split("#", 1)[0] for t in targets if "://" not in t]
    assert local, "README.md links to nothing"
    missing = [t for t in local if not (ROOT / t).exists()]
    assert not missing, f"README.md links to {missing}: not in the tree"


def test_the_readme_links_every_page_of_the_site():
    """A visitor reaches every page of the site's table of contents from README."""
    text = README.read_text()
    index = (ROOT / "docs" / "index.md").read_text()
    toctree = re.search(r"```\{toctree\}\n(.*?)```", index, re.S)
    assert toctree
    pages = [line for line in toctree.group(1).splitlines() if line and ":" not in line]
    for page in pages:
        assert f"docs/{page}.md" in text, f"README.md does not link docs/{page}.md"


# The Python blocks: a doctest (``>>>``) compares what it prints; a plain block runs
# as a script.  Each runs in a fresh process in the test's folder (what it writes
# stays out of the tree), with this tree's package and a backend that draws nowhere.
RUNNER = """
import doctest, sys
code = sys.stdin.read()
if ">>>" in code:
    test = doctest.DocTestParser().get_doctest(code, {}, "README", "README.md", 0)
    runner = doctest.DocTestRunner(
        optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    runner.run(test)
    sys.exit(1 if runner.failures else 0)
exec(compile(code, "README.md", "exec"), {"__name__": "__main__"})
"""


def run_block(code: str, folder: Path) -> subprocess.CompletedProcess:
    home = str(ROOT)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, (home, os.environ.get("PYTHONPATH")))),
        "MPLBACKEND": "Agg",
    }
    return subprocess.run(
        [sys.executable, "-c", RUNNER],
        input=code,
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.mark.parametrize(
    "code",
    [
        ">>> 1 + 1\n3\n",  # a doctest whose output is wrong
        "raise ValueError('a block that raises')\n",
    ],
)
def test_the_python_check_refuses_a_wrong_block(code, tmp_path):
    assert run_block(code, tmp_path).returncode != 0


@pytest.mark.slow  # a few seconds each, Taichi's compilation in a fresh process
@pytest.mark.parametrize("index", range(len(blocks(README.read_text(), "python"))))
def test_a_readme_python_block_runs(index, tmp_path):
    code = blocks(README.read_text(), "python")[index]
    done = run_block(code, tmp_path)
    assert done.returncode == 0, (
        f"README.md, Python block {index}:\n{done.stdout[-3000:]}{done.stderr[-3000:]}"
    )
