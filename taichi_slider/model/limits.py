"""Sizes bounded before anything is allocated: the memory a scene (and a picture of
it) will take, against the memory the machine has.

A run holds, per block of each realization (``s`` the state's bytes per number: 4
for ``f32``, 8 for ``f64``):

- the engine's fields: ``x``, ``v``, ``force`` and the stick shift (``4 s``), the
  stick/slip flag (1 byte), and with a plate or friction the work and dissipation
  fields (``2 s``); the realizations padded to whole SIMD groups (at most 8);
- the host's arrays while the engine is built and read back: the start state in
  float64 (``x``, ``v``: 16 bytes, the flags: 1), three float64 temporaries of its
  forces (24), and the final state in the state's type (``2 s + 1``);

the exact solver holds :data:`EXACT_BYTES_PER_BLOCK` instead of the fields (its
state, neighbour tables, modes and event heap, all float64 or int64), the hybrid
(``exact_from``) both.  The record
adds, per sample and realization, six float64 series (time, energy, stuck fraction,
turnover, work, dissipation) with Python's overhead of one array per sample, twice
(the lists and the arrays of the finished run); the samples are
``T / record_interval + 1``, ``T`` the run's length: ``t_end``, or ``t_cap`` for a
run until steady (which records on past ``t_end``).  So::

    bytes = R' N ((4 + 2 flows) s + 1 + 41 + 2 s + 1)
            + 2 (T / record_interval + 1) * 6 * (8 R + 112)

with ``R'`` the padded ensemble and ``N`` the blocks of one realization.  A picture
adds its images (:func:`picture_bytes`).

The estimate is compared with the memory available now (``MemAvailable`` of
``/proc/meminfo``; no bound where it cannot be read).  Over it, :func:`check_memory`
refuses in one line giving both and naming the override: the environment variable
``TAICHI_SLIDER_MEMORY_LIMIT``, ``off`` (no bound) or a size in bytes (``64G``,
``512M``, ``2.5e9``).

Taichi-free: importing it starts nothing.
"""

from __future__ import annotations

import math
import os
from typing import Any

from .scene import Scene

#: The environment variable that sets the bound: ``off``, or a size (``64G``).
MEMORY_LIMIT_ENV = "TAICHI_SLIDER_MEMORY_LIMIT"
#: Bytes per block of the exact solver (about twenty float64 or int64 numbers).
EXACT_BYTES_PER_BLOCK = 160
#: Realizations of one SIMD group at most (the Taichi engine pads to whole groups).
MAX_LANES = 8
#: Host bytes per block: the float64 start state and flags (17), three float64
#: force temporaries (24).
HOST_BYTES_PER_BLOCK = 41
#: Python's overhead of one recorded sample's array (a numpy object header).
SAMPLE_OVERHEAD = 112
#: Recorded series per sample and realization.
SERIES = 6
#: Slowest animation: a frame every 10 s (GIF delays are 1/100 s, at most 655 s).
MIN_FPS = 0.1
#: Longest animation, in frames (11 minutes at 15 frames per second).
MAX_FRAMES = 10_000
#: Widest picture side, in pixels (Pillow, matplotlib and the players cope).
MAX_SIDE = 32_768
#: Pixels beside a captioned picture (axes, titles, key), each way.
CAPTION_PIXELS = 256

_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


class MemoryLimitError(ValueError):
    """A scene or picture that needs more memory than the machine has."""


def state_bytes(scene: Scene) -> int:
    """Bytes of one number of the state: 4 (``f32``) or 8 (``f64``)."""
    return 4 if scene.dtype == "f32" else 8


def run_length(scene: Scene, until: Any = None) -> float:
    """How long a run of ``scene`` may go: ``t_end``, or for a run until steady
    (``until``, an :class:`~taichi_slider.run.record.UntilSteady`) its ``t_cap``
    where that is later (it runs on past ``t_end`` until steady or the cap)."""
    cap = getattr(until, "t_cap", None) if until is not None else None
    if cap is None or not math.isfinite(cap):
        return scene.t_end
    return max(scene.t_end, float(cap))


def samples(scene: Scene, until: Any = None) -> int:
    """Recorded samples of a run to :func:`run_length` (at most)."""
    return int(run_length(scene, until) / scene.record_interval) + 1


def engine_bytes(scene: Scene) -> int:
    """Bytes of the solver's own arrays for ``scene`` (the Taichi engine's fields,
    on the device where it runs on a GPU; the exact solver's state)."""
    if scene.integrator == "exact":
        return scene.realizations * scene.n_blocks * EXACT_BYTES_PER_BLOCK
    flows = 2 if scene.has_plate or scene.has_friction else 0
    per_block = (4 + flows) * state_bytes(scene) + 1
    realizations = -(-scene.realizations // MAX_LANES) * MAX_LANES
    fields = realizations * scene.n_blocks * per_block
    if scene.exact_from is not None:  # the hybrid holds both solvers
        fields += scene.realizations * scene.n_blocks * EXACT_BYTES_PER_BLOCK
    return fields


def scene_bytes(scene: Scene, until: Any = None) -> int:
    """Bytes a run of ``scene`` (until steady: ``until``) holds at its peak (the
    module's formula)."""
    host = HOST_BYTES_PER_BLOCK + 2 * state_bytes(scene) + 1
    fields = engine_bytes(scene) + scene.realizations * scene.n_blocks * host
    record = 2 * samples(scene, until) * SERIES * (8 * scene.realizations + SAMPLE_OVERHEAD)
    return fields + record


def picture_side(scene: Scene, spec: Any) -> int:
    """Pixels of the picture's longer side of lattice: size x scale."""
    scale = spec.scale or (4 if scene.dim == 2 else 1)
    return scene.size * scale


def picture_bytes(scene: Scene, spec: Any, kind: str) -> int:
    """Bytes of the images a picture of ``scene`` holds (RGBA, 4 bytes a pixel).

    An animation to GIF holds every frame (Pillow encodes them together), one to
    MP4 a frame at a time; panels hold each panel and the figure; a space-time
    diagram is ``columns`` wide and the lattice high.
    """
    side = picture_side(scene, spec) + CAPTION_PIXELS
    if kind == "animation":
        output = str(getattr(spec, "output", "") or "")
        held = spec.frames if not output.endswith(".mp4") else 2
        return held * side * side * 4
    if kind == "spacetime":
        return 2 * (spec.columns + CAPTION_PIXELS) * side * 4
    panels = len(spec.mu or spec.times or [0] * 6)
    return 2 * panels * side * side * 4


def check_picture(scene: Scene, spec: Any, kind: str) -> None:
    """``ValueError`` in one line unless the picture's rate, length and size are
    within bounds (:data:`MIN_FPS`, :data:`MAX_FRAMES`, :data:`MAX_SIDE`), then
    :func:`check_memory` of the run and the picture together."""
    if kind == "animation":
        if not spec.fps >= MIN_FPS:
            raise ValueError(
                f"RenderSpec.fps = {spec.fps!r}: must be >= {MIN_FPS:g} (a frame "
                f"every {1 / MIN_FPS:g} s at the slowest)"
            )
        if spec.frames > MAX_FRAMES:
            raise ValueError(
                f"RenderSpec.frames = {spec.frames!r}: at most {MAX_FRAMES} "
                f"({MAX_FRAMES / 15 / 60:.0f} minutes at 15 frames per second)"
            )
    side = picture_side(scene, spec)
    if side > MAX_SIDE:
        raise ValueError(
            f"RenderSpec.scale = {spec.scale!r}: a picture {side} pixels wide "
            f"(size {scene.size} x scale): at most {MAX_SIDE}"
        )
    check_memory(
        scene_bytes(scene) + picture_bytes(scene, spec, kind),
        f"this picture ({describe_size(scene)}, {kind})",
    )


def describe_size(scene: Scene) -> str:
    """``2D 100000x100000, 1 realization``: what the memory goes to."""
    size = str(scene.size) if scene.dim == 1 else f"{scene.size}x{scene.size}"
    count = scene.realizations
    return f"{scene.dim}D {size}, {count} realization{'' if count == 1 else 's'}"


def available_bytes() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes, or None where it cannot be
    read (not Linux)."""
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def parse_size(text: str) -> int:
    """``64G``, ``512M``, ``2.5e9``, ``1024``: a number of bytes (``ValueError``
    otherwise)."""
    word = text.strip().upper().removesuffix("B").removesuffix("I")
    unit = word[-1:] if word[-1:] in _UNITS and word[-1:] else ""
    number = float(word[: len(word) - len(unit)]) if word else math.nan
    if not (math.isfinite(number) and number > 0):
        raise ValueError(text)
    return int(number * _UNITS[unit])


def memory_limit() -> tuple[int | None, str]:
    """The bound in bytes (None: none) and where it comes from, in words."""
    text = os.environ.get(MEMORY_LIMIT_ENV, "").strip()
    if text.lower() == "off":
        return None, f"{MEMORY_LIMIT_ENV}=off"
    if text:
        try:
            return parse_size(text), f"{MEMORY_LIMIT_ENV}={text}"
        except ValueError:
            raise ValueError(
                f"{MEMORY_LIMIT_ENV}={text!r}: must be 'off' or a size such as "
                f"64G, 512M or 2.5e9 (bytes)"
            ) from None
    return available_bytes(), "available (MemAvailable)"


def check_memory(needed: int, what: str) -> None:
    """Raise :class:`MemoryLimitError` in one line where ``needed`` bytes exceed the
    bound (:func:`memory_limit`): the estimate, the bound and the override."""
    limit, source = memory_limit()
    if limit is not None and needed > limit:
        raise MemoryLimitError(
            f"{what} needs about {gib(needed)} of memory, more than the {gib(limit)} "
            f"{source}; make it smaller (size, realizations, t_end / record_interval"
            f"{', scale, frames' if 'picture' in what else ''}), or set "
            f"{MEMORY_LIMIT_ENV}=off (or a size) to try anyway"
        )


def check_scene(scene: Scene, copies: int = 1, until: Any = None) -> None:
    """:func:`check_memory` of ``copies`` runs of ``scene`` at once (a sweep's
    workers), each until steady where ``until`` is given (recorded to ``t_cap``)."""
    what = f"a run of {describe_size(scene)}"
    if copies > 1:
        what = f"{copies} runs at once of {describe_size(scene)}"
    if until is not None and run_length(scene, until) > scene.t_end:
        what += f" to t_cap = {run_length(scene, until):g}"
    check_memory(copies * scene_bytes(scene, until), what)


def gib(n: float) -> str:
    """Bytes in words: ``1.5 GiB``, ``300 MiB``, ``2980 GiB``."""
    value, unit = (n / 2**30, "GiB") if n >= 2**30 else (n / 2**20, "MiB")
    return f"{value:.0f} {unit}" if value >= 100 else f"{value:.3g} {unit}"


__all__ = [
    "MAX_FRAMES",
    "MAX_SIDE",
    "MEMORY_LIMIT_ENV",
    "MIN_FPS",
    "MemoryLimitError",
    "available_bytes",
    "check_memory",
    "check_picture",
    "check_scene",
    "describe_size",
    "engine_bytes",
    "gib",
    "memory_limit",
    "parse_size",
    "picture_bytes",
    "run_length",
    "scene_bytes",
]
