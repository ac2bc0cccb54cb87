"""Explicit Taichi initialisation: nothing happens at import time."""

from __future__ import annotations

import contextlib
import io
from typing import Any

import taichi as ti

ARCHS = ("cpu", "gpu", "cuda", "vulkan")

_state: dict[str, Any] = {"arch": None, "options": None}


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
        CPU where there is none (Taichi's rule).
    fast_math : bool
        Taichi's fast-math (on by default). Off gives results closer to numpy's.
    debug : bool
        Taichi's debug mode (bounds checks; slow).
    offline_cache : bool
        Keep compiled kernels on disk between processes.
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
    with contextlib.redirect_stdout(io.StringIO()):  # "[Taichi] Starting on arch=..."
        ti.init(
            arch=getattr(ti, arch),
            fast_math=fast_math,
            debug=debug,
            offline_cache=offline_cache,
            log_level=kwargs.pop("log_level", ti.WARN),
            **kwargs,
        )
    _state["arch"] = current_arch()
    _state["options"] = options
    return _state["arch"]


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


def current_arch() -> str:
    """Name of the running backend, ``"cpu"`` for any CPU."""
    arch = ti.cfg.arch
    if arch in (ti.x64, ti.arm64):
        return "cpu"
    return arch.name if hasattr(arch, "name") else str(arch)
