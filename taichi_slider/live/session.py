"""A live simulation and its controls, without any web code.

:class:`LiveSession` owns one running scene: it advances it a frame at a time, paints
it with the package's paint kernel (:mod:`taichi_slider.render.paint`) at block
resolution, keeps the ``Cs(T)`` curve and the numbers a viewer shows, and applies
the controls as plain messages (dicts, as JSON decodes them; :meth:`apply`).  The
browser server (:mod:`.server`) and the notebook widget (:mod:`.widget`) wrap it.

Controls (``{"type": ...}``; a bad message raises :class:`CommandError`, one line):

``pause``, ``resume``; ``step`` (one frame's steps, paused or not);
``reset`` (optional ``seed``, default the next one; optional ``mu``);
``mu`` (``value``: restart at this ``mu``, same seed); ``speed`` (``value``: time
steps per frame, 1 .. 500); ``mode`` (``value``: ``state``, ``velocity``,
``energy``); ``save`` (the current picture as a PNG in ``frames_dir``).

Frames are :class:`Frame` objects: the whole picture, or (1D) the newest columns of
the scrolling space-time diagram, whose columns are a ring (``start`` names the
oldest one).
"""

from __future__ import annotations

import math
import struct
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import numpy as np

from ..model.scene import Scene
from ..render.frames import Renderer, describe
from ..render.paint import MODES
from ..render.viewer import refuse_exact

#: Ranges of the sliders (those of the GGUI viewer).
MU_RANGE = (0.1, 32.0)
SPEED_RANGE = (1, 500)
#: Points of the ``Cs(T)`` curve kept (older ones are thinned, every other dropped).
HISTORY_POINTS = 2000
#: A binary frame's header: kind (0 whole picture, 1 columns), first column, width,
#: height, oldest column of the ring; little-endian uint32 each, then RGB bytes.
HEADER = struct.Struct("<5I")
#: The grey of 1D columns not painted yet.
UNPAINTED = 150
WHOLE, COLUMNS = 0, 1


class CommandError(ValueError):
    """A control message that cannot be applied: one line, sent back to its sender."""


@dataclass(frozen=True)
class Frame:
    """RGB pixels at block resolution: rows are blocks (2D: lattice rows; 1D: blocks
    of the space-time diagram), ``x`` the first column they fill."""

    kind: int
    x: int
    start: int
    pixels: np.ndarray  # (height, width, 3) uint8

    def to_bytes(self) -> bytes:
        height, width = self.pixels.shape[:2]
        head = HEADER.pack(self.kind, self.x, width, height, self.start)
        return head + np.ascontiguousarray(self.pixels, dtype=np.uint8).tobytes()

    @staticmethod
    def from_bytes(data: bytes) -> Frame:
        kind, x, width, height, start = HEADER.unpack_from(data)
        pixels = np.frombuffer(data, np.uint8, offset=HEADER.size)
        return Frame(kind, x, start, pixels.reshape(height, width, 3))


class LiveSession:
    """One scene running for live viewers.

    Parameters
    ----------
    scene : Scene
        A time-stepping scene (the exact solver is refused, as by the GGUI viewer).
    steps_per_frame : int
        Time steps advanced between frames (the speed control changes it).
    mode : {"state", "velocity", "energy"}
    columns : int
        Width of the scrolling 1D space-time diagram, in samples.
    scale : int, optional
        Pixels per block of saved frames (default 8 in 2D, 1 in 1D).
    frames_dir : path
        Where ``save`` writes (under the output rules of :mod:`taichi_slider.io`).
    clock : callable
        Wall time in seconds (tests give their own).
    """

    def __init__(
        self,
        scene: Scene,
        steps_per_frame: int = 20,
        mode: str = "state",
        columns: int = 800,
        scale: int | None = None,
        frames_dir: str | Path = "out/frames",
        clock: Callable[[], float] = time.perf_counter,
    ):
        refuse_exact(scene)
        self.steps_per_frame = _in_range("speed", steps_per_frame, *SPEED_RANGE, int)
        if mode not in MODES:
            raise ValueError(f"colour mode {mode!r}: allowed: {', '.join(MODES)}")
        if columns < 1:
            raise ValueError(f"columns = {columns}: must be >= 1")
        self.mode, self.columns = mode, columns
        self.scale = scale or (8 if scene.dim == 2 else 1)
        self.frames_dir = Path(frames_dir)
        self.clock = clock
        self.paused = False
        self.saved: list[Path] = []
        self.run = 0
        self._start(scene)

    # ------------------------------------------------------------------ state
    def _start(self, scene: Scene) -> None:
        from ..solvers.registry import make_engine

        self.scene = scene
        self.engine = make_engine(scene)
        # 1D paints one column at a time into a ring of ``columns`` kept here.
        width = 1 if scene.dim == 1 else self.columns
        self.renderer = Renderer(self.engine, scale=1, mode=self.mode, columns=width)
        self._fresh()

    def _restart(self, scene: Scene) -> None:
        """Start ``scene`` over.  Where only ``seed`` and ``mu`` change (the initial
        state's, not the kernels' parameters), the engine and painter are kept and
        loaded with the new initial state: no kernel is compiled again."""
        from ..solvers.protocol import start_state

        old = self.scene
        if scene.replace(seed=old.seed, mu=old.mu) != old:
            self._start(scene)
            return
        self.scene = self.engine.scene = self.renderer.scene = scene
        self.engine.set_state(start_state(scene, None), 0.0)
        self.renderer.vmax = float(self.renderer.default_vmax(self.mode, scene.mu))
        self._fresh()

    def _fresh(self) -> None:
        """The records of a new run: ring, ``Cs(T)``, rates, the first picture."""
        scene = self.scene
        self.run += 1  # viewers start a new Cs(T) curve when it changes
        # Columns not painted yet are grey: neither stuck nor slipping.
        self.ring = np.full((scene.size, self.columns, 3), UNPAINTED, np.uint8)
        self.column, self.filled = 0, 0
        self.e0 = self.engine.measure()[0]
        self.history: list[tuple[float, float]] = []
        self._stride, self._skipped = 1, 0
        self._rate: deque[tuple[float, int]] = deque()
        self._stuck = self._measure()
        self._paint()

    def _paint(self) -> Frame:
        """Paint the present state; the frame to send (1D: the new column)."""
        r = self.renderer
        if self.scene.dim == 2:
            return Frame(WHOLE, 0, 0, r.snapshot())
        r.painter.paint_column(
            r.fields(), r.realization, 0, 1, r.mode_index, r.vmax, int(r.slipping_white)
        )
        x = self.column
        self.ring[:, x] = r.painter.to_numpy()[:, 0]
        self.column = (x + 1) % self.columns
        self.filled = min(self.filled + 1, self.columns)
        return Frame(COLUMNS, x, self.start, self.ring[:, x : x + 1])

    @property
    def start(self) -> int:
        """The oldest column of the 1D ring (0 until it is full)."""
        return self.column if self.filled == self.columns else 0

    def image(self) -> np.ndarray:
        """The picture at block resolution, (H, W, 3) uint8: the 2D lattice, or the 1D
        ring of columns (oldest at :attr:`start`)."""
        if self.scene.dim == 2:
            return self.renderer.painter.to_numpy()
        return self.ring

    def frame(self) -> Frame:
        """The whole present picture (what a new viewer gets first)."""
        return Frame(WHOLE, 0, self.start, self.image())

    def advance(self, n: int | None = None) -> Frame:
        """Advance ``n`` steps (default one frame's), repaint; the frame to send."""
        self.engine.advance(self.steps_per_frame if n is None else n)
        self._stuck = self._measure()
        self._rate.append((self.clock(), self.engine.steps_done))
        return self._paint()

    def _measure(self) -> float:
        """Check the state, record a point of ``Cs(T)``; the stuck fraction now."""
        energy, stuck = self.engine.measure()
        self.engine.check_finite(energy)
        self._energy = energy
        value = float(stuck[0])
        self._skipped += 1
        if self._skipped >= self._stride:
            self._skipped = 0
            self.history.append((float(self.engine.time), value))
            if len(self.history) > HISTORY_POINTS:
                self.history = self.history[::2]
                self._stride *= 2
        return value

    # ------------------------------------------------------------------ numbers
    def energy_change(self) -> float:
        """The shown realization's energy balance now, ``|E - E(0) - W + D| / E(0)``
        (:func:`taichi_slider.run.metrics.energy_change_max_per_realization` over
        the record ``0, now``)."""
        from ..run.metrics import energy_change_max_per_realization

        work, lost = self.engine.energy_flows()
        zeros = np.zeros_like(work)
        record = SimpleNamespace(
            energy=np.stack([self.e0, self._energy], axis=1),
            work=np.stack([zeros, work], axis=1),
            dissipated=np.stack([zeros, lost], axis=1),
        )
        return float(energy_change_max_per_realization(cast(Any, record))[0])

    def steps_per_second(self, window: float = 2.0) -> float:
        """Time steps per wall-clock second over the last ``window`` seconds."""
        now = self.clock()
        while self._rate and self._rate[0][0] < now - window:
            self._rate.popleft()
        if len(self._rate) < 2:
            return 0.0
        (t0, s0), (t1, s1) = self._rate[0], self._rate[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 else 0.0

    def status(self) -> dict[str, Any]:
        """The numbers and the controls' state, JSON-ready."""
        rate = self.steps_per_second()
        energy_change = self.energy_change()
        return {
            "type": "status",
            "scene": describe(self.scene, what="scene"),
            "dim": self.scene.dim,
            "steps": self.engine.steps_done,
            "time": float(self.engine.time),
            "stuck_fraction": self._stuck,
            "energy_change": energy_change if math.isfinite(energy_change) else None,
            "steps_per_s": rate,
            "block_updates_per_s": rate * self.scene.n_blocks * self.scene.realizations,
            "paused": self.paused,
            "mu": self.scene.mu,
            "seed": self.scene.seed,
            "speed": self.steps_per_frame,
            "mode": self.mode,
            "run": self.run,
            "point": self.history[-1] if self.history else None,
        }

    # ------------------------------------------------------------------ controls
    def apply(self, message: Mapping[str, Any]) -> tuple[Frame | None, dict | None]:
        """Apply one control message.  Returns the frame every viewer needs now (or
        None) and the reply for the sender alone (or None)."""
        if not isinstance(message, Mapping) or not isinstance(message.get("type"), str):
            raise CommandError('a command is a JSON object with a "type" (a string)')
        kind = message["type"]
        handler = self._HANDLERS.get(kind)
        if handler is None:
            raise CommandError(
                f"unknown command {kind!r}; allowed: {', '.join(self._HANDLERS)}"
            )
        return handler(self, message)

    def _pause(self, message):
        self.paused = True
        return None, None

    def _resume(self, message):
        self.paused = False
        return None, None

    def _step(self, message):
        return self.advance(), None

    def _reset(self, message):
        seed = message.get("seed", self.scene.seed + 1)
        seed = _in_range("seed", seed, 0, 2**31 - 1, int)
        mu = _in_range("mu", message.get("mu", self.scene.mu), *MU_RANGE, float)
        return self.reset(seed=seed, mu=mu), None

    def _mu(self, message):
        return self.reset(mu=_in_range("mu", message.get("value"), *MU_RANGE, float)), None

    def _speed(self, message):
        self.steps_per_frame = _in_range("speed", message.get("value"), *SPEED_RANGE, int)
        return None, None

    def _mode(self, message):
        mode = message.get("value")
        if mode not in MODES:
            raise CommandError(f"mode {mode!r}: allowed: {', '.join(MODES)}")
        self.set_mode(mode)
        return self.frame(), None

    def _save(self, message):
        from ..io.outputs import OutputError

        try:
            path = self.save_frame()
        except (OutputError, OSError) as exc:
            raise CommandError(f"save frame: {' '.join(str(exc).split())}") from None
        return None, {"type": "saved", "path": str(path)}

    _HANDLERS: dict[str, Callable] = {
        "pause": _pause,
        "resume": _resume,
        "step": _step,
        "reset": _reset,
        "mu": _mu,
        "speed": _speed,
        "mode": _mode,
        "save": _save,
    }

    def reset(self, seed: int | None = None, mu: float | None = None) -> Frame:
        """Restart from a new initial state (new seed and/or mu); the new picture."""
        changes: dict[str, Any] = {}
        if seed is not None:
            changes["seed"] = seed
        if mu is not None:
            changes["mu"] = mu
        try:
            scene = self.scene.replace(**changes)
        except ValueError as exc:
            raise CommandError(" ".join(str(exc).split())) from None
        self._restart(scene)
        return self.frame()

    def set_mode(self, mode: str) -> None:
        """Change the colour mode and repaint (1D: the newest column; older columns
        keep their colours, as in the GGUI viewer's scrolling diagram)."""
        r = self.renderer
        r.mode, r.mode_index = mode, r.painter.mode_index(mode)
        r.vmax = float(r.default_vmax(mode, self.scene.mu))
        self.mode = mode
        if self.scene.dim == 2:
            self._paint()

    def save_frame(self) -> Path:
        """The present picture, ``scale`` pixels per block, as a PNG in ``frames_dir``
        (refused where a file is there already: the output rules)."""
        from ..io.outputs import check_output
        from ..render.writer import write_png

        path = self.frames_dir / (
            f"frame-{self.scene.dim}d-mu{self.scene.mu:g}-T{self.engine.time:08.1f}.png"
        )
        check_output(path, overwrite=False, kind="picture")
        image = self.image()
        if self.scene.dim == 1 and self.filled == self.columns:
            image = np.roll(image, -self.start, axis=1)  # oldest column first
        image = np.repeat(image, self.scale, axis=0)
        if self.scene.dim == 2:
            image = np.repeat(image, self.scale, axis=1)
        meta = {"scene": self.scene.to_dict(), "time": self.engine.time}
        path = write_png(path, image, meta)
        self.saved.append(path)
        return path


def _in_range(name: str, value: Any, lo: float, hi: float, kind: type) -> Any:
    """``value`` as ``kind`` if it is a number in ``[lo, hi]`` (an int for ``int``);
    else :class:`CommandError` naming ``name`` and the range."""
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind is int and number and float(value).is_integer():
        value = int(value)
    ok = number and math.isfinite(value) and lo <= value <= hi
    if not ok or (kind is int and not isinstance(value, int)):
        what = "an integer" if kind is int else "a number"
        raise CommandError(f"{name} = {value!r}: must be {what} in {lo:g} .. {hi:g}")
    return kind(value)
