"""The package's shape holds: layers without import circles, modules and functions
short enough to read (docs/ARCHITECTURE.md, "The house").

Read from the source as text (``ast``), so nothing is imported or compiled.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "taichi_slider"
MAX_MODULE_LINES = 900
MAX_FUNCTION_LINES = 80
#: Compiled kernels (Taichi's ``ti.kernel``/``ti.func``, numba's jit) may be longer:
#: a compiler inlines helpers, but a kernel's loop nest is read as one.
MAX_KERNEL_LINES = 150
COMPILED = ("ti.kernel", "ti.func", "jit")
#: What the redesign has not yet cut to size: each entry must still be too long (so
#: that the list only shrinks), and nothing else may be.
STILL_TOO_LONG = {}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _type_checking_lines(tree: ast.Module) -> set[int]:
    """Lines inside ``if TYPE_CHECKING:`` blocks (imports for annotations only)."""
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``name`` imports, anywhere in it (function-level
    imports included), except under ``TYPE_CHECKING``."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_lines(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source in known:
                found.add(source)
            found.update(f"{source}.{a.name}" for a in node.names)
    return (found & known) - {name}


def import_graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_import_graph_finds_a_planted_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert circles(graph) == [["a", "b", "c"]]


def test_the_package_has_no_import_circle():
    assert circles(import_graph()) == []


def test_the_model_imports_no_solver_and_solvers_no_front_door():
    graph = import_graph()
    lower = {
        "taichi_slider.model": ("taichi_slider.solvers", "taichi_slider.run"),
        "taichi_slider.solvers": (
            "taichi_slider.run",
            "taichi_slider.render",
            "taichi_slider.cli",
            "taichi_slider.sweep",
        ),
        "taichi_slider.solvers.protocol": ("taichi_slider.solvers.",),
    }
    wrong = [
        (name, target)
        for name, targets in graph.items()
        for layer, banned in lower.items()
        if name == layer or name.startswith(layer + ".")
        for target in targets
        if target.startswith(banned)
    ]
    assert wrong == []


@pytest.mark.parametrize("name", sorted(modules()))
def test_no_module_is_longer_than_it_can_be_read(name):
    lines = modules()[name].read_text().count("\n")
    if "(module)" in STILL_TOO_LONG.get(name, []):
        assert lines > MAX_MODULE_LINES, f"{name} is short now: strike it from the list"
    else:
        assert lines <= MAX_MODULE_LINES, f"{name}: {lines} lines"


def long_functions(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            decorators = " ".join(ast.unparse(d) for d in node.decorator_list)
            limit = (
                MAX_KERNEL_LINES
                if any(c in decorators for c in COMPILED)
                else MAX_FUNCTION_LINES
            )
            if length > limit:
                found.append(f"{node.name}: {length} lines (at most {limit})")
    return found


@pytest.mark.parametrize("name", sorted(modules()))
def test_no_function_is_longer_than_it_can_be_read(name):
    found = [entry.split(":")[0] for entry in long_functions(modules()[name])]
    expected = [f for f in STILL_TOO_LONG.get(name, []) if f != "(module)"]
    assert sorted(found) == sorted(expected), long_functions(modules()[name])
