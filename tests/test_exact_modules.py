"""The exact wing's compiled modules are all checked by the compiled cache: a change
in any module whose code or constants compiled functions use must invalidate every
cached function of the wing (numba alone checks only a function's own file)."""

import ast
from pathlib import Path

from taichi_slider.solvers.exact import jit as exact_jit

WING = Path(exact_jit.__file__).resolve().parent


def wing_imports(name: str) -> set[str]:
    """The wing's modules that module ``name`` imports (relative imports)."""
    tree = ast.parse((WING / f"{name}.py").read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                found.add(node.module)
            else:
                found.update(a.name for a in node.names)
    return found & {p.stem for p in WING.glob("*.py")}


def compiles(name: str) -> bool:
    """Whether module ``name`` takes one of the compiling decorators of ``jit``."""
    tree = ast.parse((WING / f"{name}.py").read_text())
    return any(
        isinstance(node, ast.ImportFrom)
        and node.level == 1
        and node.module == "jit"
        and any(a.name.startswith("jit") for a in node.names)
        for node in ast.walk(tree)
    )


def test_every_module_with_compiled_code_is_in_the_cache_stamp():
    compiled = {p.stem for p in WING.glob("*.py") if compiles(p.stem)}
    assert compiled >= {"loop", "search", "refine", "heap", "modes"}
    assert compiled <= set(exact_jit.COMPILED_MODULES)


def test_what_compiled_modules_import_is_in_the_cache_stamp_too():
    listed = set(exact_jit.COMPILED_MODULES)
    for name in listed:
        assert wing_imports(name) <= listed, name


def test_the_stamp_names_every_compiled_module():
    stamp = exact_jit._source_stamp()
    assert [entry[0] for entry in stamp] == list(exact_jit.COMPILED_MODULES)


def test_where_no_folder_can_hold_the_cache_the_wing_compiles_uncached_with_one_warning(
    monkeypatch,
):
    import pytest

    if not exact_jit.AVAILABLE:
        pytest.skip("numba is not installed")

    def no_locator(py_func):  # what numba raises with no writable folder
        raise RuntimeError(f"cannot cache function {py_func.__name__!r}: no locator")

    monkeypatch.setattr(exact_jit, "_WING_CACHE", no_locator)
    monkeypatch.setattr(exact_jit, "_WARNED", [])

    def add_one(x):
        return x + 1

    def twice(x):
        return 2 * x

    with pytest.warns(exact_jit.NoCacheWarning, match="NUMBA_CACHE_DIR") as caught:
        compiled = [exact_jit.jit(add_one), exact_jit.jit_fast_bare(twice)]
    assert len(caught) == 1  # once per process, not per function
    assert compiled[0](1) == 2 and compiled[1](3.0) == 6.0
    assert all(type(d._cache).__name__ == "NullCache" for d in compiled)
