"""Packaging: one version, extras that compose, no unused dependency,
py.typed, and the scene files in the wheel, usable by name once installed."""

import ast
import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import taichi_slider

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
PACKAGE = ROOT / "taichi_slider"


def name_of(requirement: str) -> str:
    return re.split(r"[\[<>=!~; ]", requirement, maxsplit=1)[0].lower()


def test_one_version():
    assert "version" not in PROJECT and "version" in PROJECT["dynamic"]
    dynamic = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert dynamic["dynamic"]["version"] == {"attr": "taichi_slider._version.__version__"}
    cff = (ROOT / "CITATION.cff").read_text()
    assert f"\nversion: {taichi_slider.__version__}\n" in cff
    assert (
        f"taichi-slider {taichi_slider.__version__}"
        in subprocess.run(
            [sys.executable, "-m", "taichi_slider", "--version"],
            capture_output=True,
            text=True,
        ).stdout
    )


def test_extras_compose_and_repeat_no_core_dependency():
    extras = PROJECT["optional-dependencies"]
    assert extras["all"] == ["taichi-slider[cli,render,analysis,sweep,exact,web]"]
    assert "taichi-slider[all]" in extras["test"]
    assert {"pytest", "nbclient", "nbformat", "ipykernel"} <= {
        name_of(r) for r in extras["test"]
    }
    core = {name_of(r) for r in PROJECT["dependencies"]}
    in_all = {
        name_of(r)
        for extra in ("cli", "render", "analysis", "sweep", "exact", "web")
        for r in extras[extra]
    }
    for extra, requirements in extras.items():
        for name in map(name_of, requirements):
            if name == "taichi-slider":
                continue
            assert name not in core, f"{name}: core and in [{extra}]"
            if extra in ("test", "dev"):
                assert name not in in_all, f"{name}: in [{extra}] and in [all]"


def imported_modules() -> set[str]:
    names = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names


def test_no_dependency_the_package_does_not_import():
    imports = imported_modules()
    assert "pandas" not in imports
    every = PROJECT["dependencies"] + [
        r for rs in PROJECT["optional-dependencies"].values() for r in rs
    ]
    assert "pandas" not in {name_of(r) for r in every}
    # scipy is core because the core imports it (exact integrator, observables).
    assert "scipy" in imports and "scipy" in {name_of(r) for r in PROJECT["dependencies"]}


def test_metadata_names_urls_classifiers_and_types():
    assert PROJECT["urls"] and any("Typing :: Typed" == c for c in PROJECT["classifiers"])
    assert (PACKAGE / "py.typed").is_file()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert data["packages"]["find"]["include"] == ["taichi_slider*"]
    assert data["package-data"]["taichi_slider.scenes"] == ["*.toml"]
    # The live page (taichi_slider/live) ships its HTML and script.
    assert data["package-data"]["taichi_slider.live"] == ["*.html", "*.js"]
    # Every folder of the package is a package the finder ships (no namespace gaps).
    folders = {p.parent for p in PACKAGE.rglob("*.py")}
    assert all((folder / "__init__.py").is_file() for folder in folders)


@pytest.mark.slow  # builds the wheel (about 5 s) and renders from the installed copy
def test_the_wheel_ships_the_scenes_and_renders_one_by_name(tmp_path):
    wheels = tmp_path / "wheels"
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", wheels],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert built.returncode == 0, built.stderr[-3000:]
    (wheel,) = wheels.glob("taichi_slider-*.whl")
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "-t", site, wheel],
        check=True,
        capture_output=True,
    )
    assert (site / "taichi_slider" / "scenes" / "patches.toml").is_file()
    assert (site / "taichi_slider" / "live" / "page.html").is_file()
    assert (site / "taichi_slider" / "live" / "page.js").is_file()
    assert (site / "taichi_slider" / "py.typed").is_file()
    # The installed copy alone: no site processing (an editable install's finder
    # would take precedence), the interpreter's site-packages for the dependencies.
    path = f"{site}{os.pathsep}{sysconfig.get_paths()['purelib']}"
    env = {**os.environ, "PYTHONPATH": path}
    python = [sys.executable, "-S"]
    work = tmp_path / "work"
    work.mkdir()
    probe = subprocess.run(
        [*python, "-c", "import taichi_slider; print(taichi_slider.__file__)"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert probe.stdout.startswith(str(site)), probe.stdout + probe.stderr[-2000:]
    done = subprocess.run(
        [*python, "-m", "taichi_slider", "render", "fig1a", "--size", "8"]
        + ["--t-end", "2", "--columns", "3", "--no-progress", "-q"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    (picture,) = (work / "out").glob("*.png")
    assert picture.stat().st_size > 0
