"""Checkpoints of a running simulation: written atomically, checked before use.

A checkpoint is one ``.npz``: the engine's state (``engine_*``: what
:meth:`Engine.checkpoint` returns, or the state and clock of a solver without it),
the record so far (``record_*``) and a JSON ``meta`` entry (scene, bookkeeping).  A
file that does not load, belongs to another scene, or whose clock, step count and
record lengths disagree is never trusted: :meth:`Checkpointer.load` sets it aside
(renamed ``<name>.damaged-<stamp>``, one warning line) and the run starts afresh.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..io.outputs import remove_path, remove_stale_temporaries, set_aside
from ..model.scene import Scene

#: The lists a run records, in checkpoint order.
RECORD_NAMES = ("times", "energy", "stuck", "turnover", "work", "dissipated")
META_KEYS = {
    "scene": dict,
    "next_check": int,
    "stepping_seconds": float,
    "wall_seconds": float,
}


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: the reason, in words."""


class Checkpointer:
    """Writes and reads the checkpoint file ``path`` of one run of ``scene``.

    Parameters
    ----------
    path : path
        The ``.npz`` file.
    scene : Scene
        The scene being run; a checkpoint of another scene is set aside.
    warn : callable, optional
        Called with the one-line message when a file is set aside (default:
        :func:`warnings.warn` with :class:`~taichi_slider.io.outputs.DamagedFileWarning`).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        scene: Scene,
        warn: Callable[[str], None] | None = None,
    ):
        self.path = Path(path)
        self.scene = scene
        self.warn = warn

    # ------------------------------------------------------------------ writing
    def write(self, engine: Any, record: dict[str, Any]) -> None:
        """Engine state and the record so far, in one ``.npz``, atomically: a
        temporary file is written and renamed; interrupted, it is removed."""
        arrays = {f"engine_{k}": v for k, v in engine_arrays(engine).items()}
        for name in RECORD_NAMES:
            arrays[f"record_{name}"] = np.array(record[name])
        meta = {
            "scene": self.scene.to_dict(),
            "next_check": int(record["next_check"]),
            "stepping_seconds": float(record["stepping_seconds"]),
            "wall_seconds": float(record["wall_seconds"]),
            "version": _version(),
        }
        arrays["meta"] = np.array(json.dumps(meta))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.parent / f".{self.path.name}.tmp-{os.getpid()}.npz"
        try:
            np.savez(tmp, **arrays)  # type: ignore[arg-type]
            os.replace(tmp, self.path)
        except BaseException:
            remove_path(tmp)
            raise

    # ------------------------------------------------------------------ reading
    def load(self, engine: Any, limit_steps: int | None) -> dict[str, Any] | None:
        """Restore ``engine`` from the checkpoint and return the record so far, or
        None when there is no usable checkpoint (none, or one set aside).

        ``limit_steps`` is the most steps the run may take (None: no cap); a
        checkpoint past it is inconsistent.
        """
        remove_stale_temporaries(self.path.parent, self.path.name)
        if not self.path.exists():
            return None
        try:
            data, record, meta = self._read()
            self._check(data, record, meta, limit_steps)
            restore_engine(engine, data)
        except CheckpointError as exc:
            set_aside(self.path, f"unusable checkpoint ({exc})", self.warn)
            return None
        record.update(
            next_check=int(meta["next_check"]),
            stepping_seconds=float(meta["stepping_seconds"]),
            wall_seconds=float(meta["wall_seconds"]),
        )
        return record

    def _read(self) -> tuple[dict, dict, dict]:
        try:
            with np.load(self.path, allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                engine = {
                    k[len("engine_") :]: data[k]
                    for k in data.files
                    if k.startswith("engine_")
                }
                record = {
                    k[len("record_") :]: list(data[k])
                    for k in data.files
                    if k.startswith("record_")
                }
        except Exception as exc:  # BadZipFile, EOFError, KeyError, OSError, JSON, ...
            raise CheckpointError(
                f"does not load: {type(exc).__name__}: {' '.join(str(exc).split())}"
            ) from None
        return engine, record, meta

    def _check(
        self, engine: dict, record: dict, meta: Any, limit_steps: int | None
    ) -> None:
        """Raise :class:`CheckpointError` unless the file is this scene's and its
        clock, steps and record agree with each other."""
        scene = self.scene
        if not isinstance(meta, dict):
            raise CheckpointError("no metadata")
        for key, kind in META_KEYS.items():
            value = meta.get(key)
            if (
                value is None
                or (kind is not dict and not isinstance(value, (int, float)))
                or (kind is dict and not isinstance(value, dict))
            ):
                raise CheckpointError(f"metadata {key!r} missing or of the wrong type")
        if not scene.same_as(meta["scene"]):
            raise CheckpointError("it belongs to another scene")
        missing = [n for n in RECORD_NAMES if n not in record] + [
            n for n in ("steps_done", "time", "x", "v") if n not in engine
        ]
        if missing:
            raise CheckpointError(f"entries missing: {', '.join(missing)}")
        steps = engine["steps_done"]
        if steps.shape != () or not np.issubdtype(steps.dtype, np.integer) or steps < 0:
            raise CheckpointError(f"steps_done = {steps!r} is not a count")
        steps = int(steps)
        clock = float(engine["time"])
        if not abs(clock - steps * scene.dt) <= 1e-9 * max(1.0, abs(clock)):
            raise CheckpointError(
                f"its clock T = {clock!r} disagrees with steps_done = "
                f"{steps} x dt = {scene.dt:g}"
            )
        if limit_steps is not None and steps > limit_steps:
            raise CheckpointError(
                f"steps_done = {steps} is past the run's end ({limit_steps} steps)"
            )
        self._check_record(record, steps)
        if engine["x"].shape != scene.shape or engine["v"].shape != scene.shape:
            raise CheckpointError(
                f"state of shape {engine['x'].shape}, expected {scene.shape}"
            )

    def _check_record(self, record: dict, steps: int) -> None:
        scene = self.scene
        times = np.asarray(record["times"], dtype=float)
        n = len(times)
        if n == 0 or times[0] != 0 or np.any(np.diff(times) <= 0):
            raise CheckpointError("the recorded times do not start at 0 and increase")
        if times[-1] != steps * scene.dt:
            raise CheckpointError(
                f"the last recorded time {times[-1]!r} is not the "
                f"clock's {steps} x dt = {steps * scene.dt!r}"
            )
        lengths = {
            "energy": n,
            "stuck": n,
            "work": n if scene.has_plate or scene.has_friction else 0,
            "dissipated": n if scene.has_plate or scene.has_friction else 0,
        }
        for name, expected in lengths.items():
            if len(record[name]) != expected:
                raise CheckpointError(
                    f"record {name!r} has {len(record[name])} samples, expected {expected}"
                )
        if len(record["turnover"]) not in (0, n):
            raise CheckpointError(
                f"record 'turnover' has {len(record['turnover'])} "
                f"samples, expected 0 or {n}"
            )
        for name in ("energy", "stuck"):
            values = np.asarray(record[name], dtype=float)
            if values.shape != (n, scene.realizations) or not np.all(np.isfinite(values)):
                raise CheckpointError(
                    f"record {name!r} is not {n} x {scene.realizations} finite numbers"
                )

    def remove(self) -> None:
        """Remove the checkpoint (once the run it belongs to is saved)."""
        self.path.unlink(missing_ok=True)


def engine_arrays(engine: Any) -> dict[str, np.ndarray]:
    """What a checkpoint keeps of ``engine``: its :meth:`Solver.checkpoint`."""
    return engine.checkpoint()


def restore_engine(engine: Any, data: dict[str, np.ndarray]) -> None:
    """The inverse of :func:`engine_arrays`; :class:`CheckpointError` if it does not fit."""
    try:
        engine.restore(data)
    except (KeyError, ValueError, TypeError) as exc:
        raise CheckpointError(f"does not fit the engine: {exc}") from None


def _version() -> str:
    from .._version import __version__

    return __version__


__all__ = ["CheckpointError", "Checkpointer", "engine_arrays", "restore_engine"]
