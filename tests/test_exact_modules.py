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
