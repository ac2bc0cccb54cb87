"""Explicit Taichi initialisation: nothing happens at import time.

Taichi keeps compiled kernels in an offline cache folder (``ti.init``'s
``offline_cache_file_path``; by default ``~/.cache/taichi/ticache``, or
``TI_OFFLINE_CACHE_FILE_PATH``).  Where that folder cannot be created and written
(a read-only home or cache, common in containers and clusters, or a home that does
not exist), Taichi writes the run's output and then crashes at exit.  :func:`init`
checks the folder first and, where it is unusable, starts Taichi without the cache
and says so in one warning line (once per process): kernels are then compiled
afresh in each process, and nothing is created under a missing home.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import taichi as ti

from .devices import only_software_vulkan

ARCHS = ("cpu", "gpu", "cuda", "vulkan")

_state: dict[str, Any] = {"arch": None, "options": None, "warned": False}
#: Taichi's environment variable for the cache folder (any ``ti.init`` option ``x``
#: may be given as ``TI_X``).
CACHE_ENV = "TI_OFFLINE_CACHE_FILE_PATH"


class CacheFolderWarning(RuntimeWarning):
    """Taichi's kernel cache folder cannot be written: compiling without it."""


class SoftwareGPUWarning(RuntimeWarning):
    """``arch="gpu"`` found only a software Vulkan device: running on the CPU."""


def cache_folder(kwargs: dict[str, Any] | None = None) -> tuple[Path, bool]:
    """The folder Taichi would keep its offline cache in, and whether it is the
    default one under the home folder: the ``offline_cache_file_path`` option, else
    ``TI_OFFLINE_CACHE_FILE_PATH``, else Taichi's default."""
    given = (kwargs or {}).get("offline_cache_file_path") or os.environ.get(CACHE_ENV)
    if given:
        return Path(given), False
    from taichi.lang import impl

    return Path(impl.default_cfg().offline_cache_file_path), True


def cache_problem(folder: Path, under_home: bool) -> str | None:
    """Why Taichi could not keep its cache in ``folder``, or None: a default folder
    whose home does not exist (nothing is created there), or a folder that cannot
    be created or written (tried: a temporary file is made and removed)."""
    if under_home:
        home = Path(os.path.expanduser("~"))
        if not home.is_dir():
            return f"the home folder {home} does not exist"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder) as handle:
            handle.write(b"0")
    except OSError as exc:
        where = exc.filename or folder
        return f"{where}: {exc.strerror or exc}"
    return None


def spare_cache_folder() -> str:
    """Where Taichi may create the cache folder it makes even with the cache off:
    ``<temporary folder>/taichi-slider-ticache-<uid>``, one per user (Taichi makes
    it again at exit, so it is left, empty)."""
    return os.path.join(tempfile.gettempdir(), f"taichi-slider-ticache-{os.getuid()}")


def _usable_cache(offline_cache: bool, kwargs: dict[str, Any]) -> bool:
    """``offline_cache``, unless the cache folder is unusable (one warning, once).

    Taichi creates its cache folder, and its version check a file beside it, even
    without the cache, and crashes at exit where it cannot: for an unusable folder
    Taichi is pointed at :func:`spare_cache_folder` (nothing is read from it, the
    cache being off), and the version check is skipped (``TI_SKIP_VERSION_CHECK``),
    so that nothing is written under the home.
    """
    folder, under_home = cache_folder(kwargs)
    problem = cache_problem(folder, under_home)
    if problem is None:
        return offline_cache
    os.environ.setdefault("TI_SKIP_VERSION_CHECK", "ON")
    kwargs["offline_cache_file_path"] = spare_cache_folder()
    wanted = offline_cache and os.environ.get("TI_OFFLINE_CACHE", "") != "0"
    if wanted and not _state["warned"]:
        _state["warned"] = True
        warnings.warn(
            f"Taichi's kernel cache {folder} cannot be written ({problem}): "
            f"compiling without it (set {CACHE_ENV} to a writable folder to keep "
            f"compiled kernels)",
            CacheFolderWarning,
            stacklevel=3,
        )
    return False


def init(
    arch: str = "cpu",
    *,
    fast_math: bool = True,
    debug: bool = False,
    offline_cache: bool = True,
    **kwargs,
) -> str:
    """Initialise Taichi for taichi_slider.

    Parameters
    ----------
    arch : {"cpu", "gpu", "cuda", "vulkan"}
        Backend. ``"gpu"`` takes the best GPU backend present and falls back to the
        CPU where there is none (Taichi's rule), or where the only one is a
        software Vulkan device (lavapipe, llvmpipe, SwiftShader: one
        :class:`SoftwareGPUWarning`); ``"vulkan"`` uses whatever Vulkan device
        there is.
    fast_math : bool
        Taichi's fast-math (on by default). Off gives results closer to numpy's.
    debug : bool
        Taichi's debug mode (bounds checks; slow).
    offline_cache : bool
        Keep compiled kernels on disk between processes; turned off (one
        :class:`CacheFolderWarning`) where the cache folder cannot be written.
    **kwargs
        Passed on to ``ti.init``.

    Returns
    -------
    str
        The backend actually running: ``"cpu"``, ``"cuda"``, ``"vulkan"``, ...

    Calling ``init`` again with the same arguments does nothing; with other
    arguments it re-initialises Taichi, and engines made before become invalid.
    """
    if arch not in ARCHS:
        raise ValueError(f"arch = {arch!r}: allowed: {', '.join(ARCHS)}")
    options = (arch, fast_math, debug, offline_cache, tuple(sorted(kwargs.items())))
    if _state["options"] == options:
        return _state["arch"]
    settings = dict(
        fast_math=fast_math,
        debug=debug,
        offline_cache=_usable_cache(offline_cache, kwargs),
        log_level=kwargs.pop("log_level", ti.WARN),
        **kwargs,
    )
    _start(arch, settings)
    if arch == "gpu" and current_arch() == "vulkan":
        software = only_software_vulkan()
        if software is not None:
            warnings.warn(
                f"arch 'gpu': the only Vulkan device is {software.name!r}, a software "
                f"one that runs on the CPU many times slower than Taichi's CPU "
                f"backend: running on the CPU (ask for arch 'vulkan' to use it)",
                SoftwareGPUWarning,
                stacklevel=2,
            )
            ti.reset()
            _start("cpu", settings)
    _state["arch"] = current_arch()
    _state["options"] = options
    return _state["arch"]


def _start(arch: str, settings: dict[str, Any]) -> None:
    with contextlib.redirect_stdout(io.StringIO()):  # "[Taichi] Starting on arch=..."
        ti.init(arch=getattr(ti, arch), **settings)


def is_initialized() -> bool:
    """Whether :func:`init` has run in this process."""
    return _state["arch"] is not None


def ensure_initialized(arch: str | None = None) -> str:
    """Initialise on ``arch`` (default cpu) unless already initialised; return the arch.

    Raises ``RuntimeError`` when Taichi is already running on another arch than the
    one asked for (a process has one Taichi runtime).
    """
    if not is_initialized():
        return init(arch or "cpu")
    running = _state["arch"]
    if arch is not None and not _matches(arch, running):
        raise RuntimeError(
            f"Taichi already runs on {running!r}; cannot switch to "
            f"{arch!r} in this process (call taichi_slider.init again "
            f"to re-initialise)"
        )
    return running


def _matches(asked: str, running: str) -> bool:
    if asked == "gpu":
        return True
    return asked == running


def padding_after(nbytes: int) -> Any:
    """On a GPU, a field of bytes that nothing reads, to be made right after a field
    of ``nbytes`` bytes so that the next field starts on 8 bytes; None on a CPU or
    where ``nbytes`` is a multiple of 8.  Keep it as long as the field before it.

    Taichi 1.7's Vulkan backend misplaces a field after one whose size is not a
    multiple of 8 bytes: on lavapipe, with a (1, 301) i32 field after four (1, 301)
    f64 ones, its last element is the first f64 field's first one; with the i32
    field first, the f64 field after it starts 4 bytes early, on top of that
    element (docs/GPU.md; ``tests/test_backends.py`` runs odd sizes)."""
    spare = -nbytes % 8
    if current_arch() == "cpu" or not spare:
        return None
    return ti.field(ti.i8, spare)


def current_arch() -> str:
    """Name of the running backend, ``"cpu"`` for any CPU."""
    arch = ti.cfg.arch
    if arch in (ti.x64, ti.arm64):
        return "cpu"
    return arch.name if hasattr(arch, "name") else str(arch)
