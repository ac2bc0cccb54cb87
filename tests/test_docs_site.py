"""The documentation site (docs/, built by Sphinx in .ci/run's docs stage): its API
reference covers every public name, and the commands its pages give are ones the
command line accepts.

These tests read the site's sources only (no Sphinx needed); the build itself, with
warnings as errors, is .ci/run's.
"""

from __future__ import annotations

import importlib
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from taichi_slider.cli.parser import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
API = sorted((DOCS / "api").glob("*.md"))
# The pages whose commands a reader copies: getting started, the how-to guides, the
# user guide.
GUIDES = sorted((DOCS / "howto").glob("*.md")) + [
    DOCS / "site" / "getting-started.md",
    DOCS / "site" / "guide.md",
]

DIRECTIVE = re.compile(
    r"^\.\. (?:py:)?(?:auto(?:function|class|exception|data|attribute)|currentmodule"
    r"|automodule)::\s+([\w.]+)",
    re.M,
)
# The subpackages with pages of their own (docs/api/sweep.md, observe.md, plot.md).
SUBPACKAGES = ("taichi_slider.sweep", "taichi_slider.observe", "taichi_slider.render.plot")


def documented(module: str = "taichi_slider") -> list[str]:
    """The names the API pages document in ``module``, as written (each page sets
    its module with ``currentmodule`` or ``automodule``, ``taichi_slider`` unless it
    says otherwise)."""
    names = []
    for page in API:
        current = "taichi_slider"
        for match in DIRECTIVE.finditer(page.read_text()):
            kind, name = match.group(0).split("::")[0], match.group(1)
            if kind.endswith(("currentmodule", "automodule")):
                current = name
            elif current == module:
                names.append(name.removeprefix(module + "."))
    return names


@pytest.mark.parametrize("module", ["taichi_slider", *SUBPACKAGES])
def test_the_api_reference_documents_every_public_name_once(module):
    names = documented(module)
    public = set(importlib.import_module(module).__all__)
    missing = sorted(public - set(names))
    assert not missing, f"docs/api/ does not document {module}'s {missing}"
    twice = sorted({n for n in names if n in public and names.count(n) > 1})
    assert not twice, f"docs/api/ documents {module}'s {twice} more than once"


@pytest.mark.parametrize("module", ["taichi_slider", *SUBPACKAGES])
def test_the_api_reference_documents_only_names_that_exist(module):
    assert documented(module), f"docs/api/ documents nothing of {module}"
    for name in documented(module):
        obj = importlib.import_module(module)
        for part in name.split("."):
            assert hasattr(obj, part), f"docs/api/ documents {module}.{name}: not there"
            obj = getattr(obj, part)


def commands(page: Path) -> list[str]:
    """The ``taichi-slider ...`` lines of a page's bash blocks, continuations joined."""
    found = []
    fence = re.compile(r"^```(?:bash|console|sh)\n(.*?)^```", re.M | re.S)
    for block in fence.findall(page.read_text()):
        text = block.replace("\\\n", " ")
        for line in text.splitlines():
            for part in re.split(r"\s*(?:&&|;|\|\|)\s*", line.strip()):
                part = part.split(" #", 1)[0].strip()
                part = re.sub(r"^(?:\w+=\S+\s+)+", "", part)  # VAR=value prefixes
                part = part.removeprefix("PYTHONPATH=. ")
                for prefix in ("python -m taichi_slider ", "taichi-slider "):
                    if part.startswith(prefix):
                        found.append(part[len(prefix) :])
    return found


def test_the_scripts_the_guides_run_are_there():
    for page in GUIDES:
        for script in re.findall(r"python (scripts/\w+\.py)", page.read_text()):
            assert (ROOT / script).is_file(), f"{page.name} runs {script}: not there"


def test_the_guides_give_commands():
    assert GUIDES and all(p.exists() for p in GUIDES), GUIDES
    assert sum(len(commands(p)) for p in GUIDES) >= 5


@pytest.mark.parametrize(
    "page, command",
    [(p.name, c) for p in GUIDES for c in commands(p)] or [("none", "")],
)
def test_a_guides_command_parses(page, command):
    if page == "none":
        pytest.skip("no commands")
    argv = shlex.split(command)
    for arg in argv:  # a file the command reads is in the tree (docs/howto/*.toml)
        if arg.endswith(".toml"):
            assert (ROOT / arg).is_file(), f"{page}: `{command}` reads {arg}: not there"
    try:
        build_parser().parse_args(argv)
    except SystemExit as exit:  # argparse's way of refusing (or --help)
        assert exit.code == 0, f"{page}: `taichi-slider {command}` does not parse"


def python_blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), re.M | re.S)


@pytest.mark.slow  # a few seconds each, Taichi's compilation in a fresh process
@pytest.mark.parametrize(
    "page, index",
    [(p.name, i) for p in GUIDES for i in range(len(python_blocks(p)))],
)
def test_a_guides_python_runs(page, index, tmp_path):
    (path,) = [p for p in GUIDES if p.name == page]
    code = python_blocks(path)[index]
    # In the test's folder (what it writes stays out of the tree), with this tree's
    # package, whatever the folder.
    import taichi_slider as ts

    home = str(Path(ts.__file__).resolve().parents[1])
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, (home, os.environ.get("PYTHONPATH")))),
    }
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, f"{page}, block {index}:\n{done.stderr[-3000:]}"


@pytest.mark.parametrize(
    "path", sorted((DOCS / "howto").glob("*.toml")), ids=lambda p: p.name
)
def test_the_guides_sweep_files_load(path):
    from taichi_slider.sweep import Sweep

    assert Sweep.from_toml(path).points
