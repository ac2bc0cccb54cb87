"""How the exact wing compiles (numba; optional: ``pip install taichi-slider[exact]``).

Why numba and not Taichi: a search is a small, variable-size job (one cluster's
modes, a few rows) launched ~1e4-1e5 times per realization, with a root finder
inside; an ``@njit`` function takes the numpy arrays as they are, with a call
overhead of about a microsecond, while a Taichi kernel needs fields or ndarrays of
fixed type per launch and costs tens of microseconds per launch from Python.

Compiled functions are cached on disk (numba's ``cache=True``).  numba checks a
cached function against its own source file only, so a loop cached apart from the
search it calls (or the constants it reads) would run stale code: here every
compiled function of the wing is checked against all of :data:`COMPILED_MODULES`.
"""

from __future__ import annotations

import os
import warnings
from importlib import import_module
from pathlib import Path
from typing import Any

try:
    _numba: Any = import_module("numba")
    List: Any = import_module("numba.typed").List
except ImportError:  # pragma: no cover - numba is optional
    _numba = None
    List = None

AVAILABLE = _numba is not None
#: numba's own (underscored) option for reference counting, where it has one.
_NRT_OPTION = AVAILABLE and hasattr(
    import_module("numba.core.cpu").CPUTargetOptions, "_nrt"
)
_COUNTED: dict[str, Any] = {"_nrt": True} if _NRT_OPTION else {}

#: The wing's modules whose code or constants compiled functions use: a change in
#: any of them invalidates every cached function of the wing.
COMPILED_MODULES = (
    "correction",
    "events",
    "heap",
    "jit",
    "loop",
    "modes",
    "refine",
    "search",
    "secular",
    "series",
    "taylor",
    "state",
)
_HERE = Path(__file__).resolve().parent


def _source_stamp() -> tuple:
    stamp = []
    for name in COMPILED_MODULES:
        st = os.stat(_HERE / f"{name}.py")
        stamp.append((name, st.st_mtime, st.st_size))
    return tuple(stamp)


def _wing_cache_class():
    """numba's function cache, with the source stamp of the whole wing."""
    caching = import_module("numba.core.caching")

    class WingStamp:
        def get_source_stamp(self):
            return _source_stamp()

    bases = (
        caching.UserProvidedCacheLocator,
        caching.InTreeCacheLocator,
        caching.UserWideCacheLocator,
    )
    locators = [type(f"Wing{b.__name__}", (WingStamp, b), {}) for b in bases]
    impl = type(
        "WingCacheImpl", (caching.CompileResultCacheImpl,), {"_locator_classes": locators}
    )
    return type("WingFunctionCache", (caching.FunctionCache,), {"_impl_class": impl})


_WING_CACHE: Any = _wing_cache_class() if AVAILABLE else None


class NoCacheWarning(UserWarning):
    """numba found no folder to keep the exact solver's compiled code in."""


_WARNED: list[str] = []


def _wing_cache(py_func) -> Any:
    """numba's cache for ``py_func`` (:data:`_WING_CACHE`), or None where no folder
    can hold it (numba tries ``NUMBA_CACHE_DIR``, ``__pycache__`` beside the source
    and the user's cache folder; a read-only site-packages and home leave none):
    the code is then compiled afresh in every process, with one warning."""
    try:
        return _WING_CACHE(py_func)
    except RuntimeError as exc:  # numba: "cannot cache function ...: no locator"
        if not _WARNED:
            _WARNED.append(str(exc))
            warnings.warn(
                "numba finds no writable folder for the exact solver's compiled "
                "code, so it is compiled afresh in every process (a minute or "
                "two); set NUMBA_CACHE_DIR to a writable folder to keep it",
                NoCacheWarning,
                stacklevel=3,
            )
        return None


def _compiled(func, **options):
    if _numba is None:
        return func
    dispatcher = _numba.njit(nogil=True, **options)(func)
    cache = _wing_cache(dispatcher.py_func)
    if cache is not None:
        dispatcher._cache = cache
    return dispatcher


def jit(func):
    """Compile ``func`` (nogil: realizations run in threads at once,
    ``FastExactEngine.advance``); ``func`` itself without numba.  Reference
    counting is asked for explicitly: numba otherwise inherits the first caller's
    setting, and a loop compiled without it (:func:`jit_fast_bare`) that reaches a
    function first would compile it, and its allocations, without it too."""
    return _compiled(func, **_COUNTED)


def jit_inline(func):
    """:func:`jit`, inlined into its callers by numba (a helper of a long kernel:
    no call at run time, a longer cold compile)."""
    return _compiled(func, inline="always")


def jit_bare(func):
    """:func:`jit` without reference counting, for small helpers that take the
    loop's state and allocate nothing: with it, every call increfs and decrefs each
    of the state's arrays (atomic operations; a third of the transient's time,
    ``bench/exact_profile.py``).  ``_nrt`` is numba's own (underscored) option; a
    numba without it gets plain :func:`jit`, slower and the same."""
    if _numba is None:
        return func
    if not _NRT_OPTION:
        return jit(func)  # pragma: no cover - numba 0.68 has it
    return _compiled(func, _nrt=False)


def jit_fast(func):
    """:func:`jit` with reassociation and contraction allowed (SIMD sums on the
    samples; rounding of a sample moves by ~1e-16, the refinements are not
    affected)."""
    return _compiled(func, fastmath={"reassoc", "contract"}, **_COUNTED)


def jit_fast_bare(func):
    """:func:`jit_fast` without reference counting (:func:`jit_bare`), for loops
    over arrays allocated by their caller: the helpers inlined into it count no
    arrays either."""
    if _numba is None:
        return func
    if not _NRT_OPTION:
        return jit_fast(func)  # pragma: no cover - numba 0.68 has it
    return _compiled(func, fastmath={"reassoc", "contract"}, _nrt=False)


def jit_fast_inline(func):
    """:func:`jit_fast`, inlined into its callers (helpers of the searches)."""
    return _compiled(func, fastmath={"reassoc", "contract"}, inline="always")
