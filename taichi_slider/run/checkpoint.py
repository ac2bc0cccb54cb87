"""Checkpoints of a running simulation: written atomically, checked before use.

A checkpoint is one ``.npz``: the engine's state (``engine_*``: what
:meth:`Engine.checkpoint` returns, or the state and clock of a solver without it),
the record so far (``record_*``) and a JSON ``meta`` entry (our tag, ``"written_by":
"taichi-slider", "kind": "checkpoint"``; scene, the digest of its initial file,
bookkeeping).  A checkpoint written before the tag is judged by the same full
check, and resumed when it passes.  Before use a checkpoint passes :func:`check_checkpoint`
in full: its entries have the very keys, shapes and dtypes of the engine's own
:meth:`Solver.checkpoint`, every float is finite, every flag is one the engine
writes, the stored forces are those of the stored displacements, the last recorded
energy is that of the stored state, and the scene and its initial file are the
run's.  A file that fails is never trusted: :meth:`Checkpointer.load` sets it aside
(renamed ``<name>.damaged-<stamp>``, one warning line) and the run starts afresh.
A finished run read back (a sweep's point) passes :func:`finished_run_problem`.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..io.outputs import (
    OutputError,
    describe_mode,
    is_tagged,
    remove_stale_temporaries,
    set_aside,
    tag,
    writing,
)
from ..model.lattice import applied_force, scene_energy
from ..model.scene import Scene

#: The lists a run records, in checkpoint order.
RECORD_NAMES = ("times", "energy", "stuck", "turnover", "work", "dissipated")
META_KEYS = {
    "scene": dict,
    "next_check": int,
    "stepping_seconds": float,
    "wall_seconds": float,
}
#: Entries an engine writes that an earlier version's checkpoint may lack.
OPTIONAL_ENTRIES = frozenset({"t0"})
#: How far the stored forces may be from those recomputed from the stored
#: displacements, relative to the largest force (at least 1).  The engines update
#: forces incrementally: they drift from the recomputed ones by rounding only (a few
#: ulps per step), far inside these bounds; a damaged file (forces zeroed, a
#: displacement edited) is off by the forces themselves, of order 1.
FORCE_TOLERANCE = {np.dtype(np.float32): 1e-2, np.dtype(np.float64): 1e-6}
#: How far the last recorded energy may be from that of the stored state, relative
#: to the energy (at least 1): both are the same f64 sum, in another order.
ENERGY_TOLERANCE = 1e-6


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: the reason, in words."""


#: How every ``.npz`` (a zip archive) begins.
ZIP_MAGIC = b"PK\x03\x04"


def check_checkpoint_path(path: str | os.PathLike) -> None:
    """Refuse (:class:`~taichi_slider.io.outputs.OutputError`, one line) a checkpoint
    path that holds something other than a checkpoint file: a folder, a link, a
    FIFO, or a file that is not a zip archive (every checkpoint, of this version or
    an earlier one, is one).  Such a thing is the user's: it is never set aside.  A
    zip archive is taken for a checkpoint and checked in full when loaded (set aside
    if damaged)."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except OSError:
        return
    if not stat.S_ISREG(st.st_mode):
        what = describe_mode(st.st_mode)
    else:
        try:
            with open(path, "rb") as handle:
                head = handle.read(len(ZIP_MAGIC))
        except OSError as exc:
            raise OutputError(f"{path}: cannot read: {exc.strerror}") from None
        if head == ZIP_MAGIC:
            return
        what = "a file that is not a checkpoint (not a .npz archive)"
    raise OutputError(
        f"{path} is {what}: the checkpoint of this run goes there; move it away "
        f"first (taichi-slider sets aside only checkpoints it wrote)"
    )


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
        self._digest: str | None = None

    # ------------------------------------------------------------------ writing
    def write(self, engine: Any, record: dict[str, Any]) -> None:
        """Engine state and the record so far, in one ``.npz``, atomically: a
        temporary file is written and renamed; interrupted, it is removed."""
        arrays = {f"engine_{k}": v for k, v in engine_arrays(engine).items()}
        for name in RECORD_NAMES:
            arrays[f"record_{name}"] = np.array(record[name])
        meta = {
            **tag("checkpoint"),
            "scene": self.scene.to_dict(),
            "next_check": int(record["next_check"]),
            "stepping_seconds": float(record["stepping_seconds"]),
            "wall_seconds": float(record["wall_seconds"]),
            "initial_digest": self.initial_digest,
            "version": _version(),
        }
        arrays["meta"] = np.array(json.dumps(meta))
        with writing(self.path, suffix=".npz") as tmp:
            np.savez(tmp, **arrays)  # type: ignore[arg-type]

    @property
    def initial_digest(self) -> str:
        """What the run started from beyond its scene: the SHA-256 of the scene's
        ``initial_file`` (``initial = "file"``), else ``""``.  A checkpoint of the
        same scene whose file has changed since is another run's."""
        if self._digest is None:
            self._digest = initial_digest(self.scene)
        return self._digest

    # ------------------------------------------------------------------ reading
    def load(self, engine: Any, limit_steps: int | None) -> dict[str, Any] | None:
        """Restore ``engine`` from the checkpoint and return the record so far, or
        None when there is no usable checkpoint (none, or one set aside).

        ``limit_steps`` is the most steps the run may take (None: no cap); a
        checkpoint past it is inconsistent.
        """
        remove_stale_temporaries(self.path.parent, self.path.name)
        check_checkpoint_path(self.path)  # the user's is refused, not set aside
        if not self.path.exists():
            return None
        try:
            data, record, meta = self._read()
            self._check(data, record, meta, limit_steps)
            check_checkpoint(
                self.scene,
                engine_arrays(engine),
                data,
                record,
                values=getattr(engine, "checkpoint_values", None),
            )
            recorded = meta.get("initial_digest")
            if not isinstance(recorded, str):
                raise CheckpointError("metadata 'initial_digest' missing")
            if recorded != self.initial_digest:
                raise CheckpointError(
                    f"it was made from another initial file than "
                    f"{self.scene.initial_file!r} holds now"
                )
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
        if not self.path.is_file():
            raise CheckpointError("not a regular file")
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
        clock, steps and record agree with each other (the engine's entries in
        full: :func:`check_checkpoint`)."""
        scene = self.scene
        if not isinstance(meta, dict):
            raise CheckpointError("no metadata")
        if "written_by" in meta and not is_tagged(meta, "checkpoint"):
            # Untagged: written before the tag, judged by the checks that follow.
            raise CheckpointError("its metadata is not a checkpoint of taichi-slider's")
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


def check_checkpoint(
    scene: Scene,
    template: dict[str, np.ndarray],
    data: dict[str, np.ndarray],
    record: dict[str, Any] | None = None,
    values: dict[str, tuple] | None = None,
) -> None:
    """Raise :class:`CheckpointError` unless the engine entries ``data`` of a loaded
    checkpoint can be restored as they are.

    ``template`` is the engine's own :meth:`Solver.checkpoint` (of a fresh engine of
    ``scene``): ``data`` must have its keys (less :data:`OPTIONAL_ENTRIES` an
    earlier version lacked, and nothing more), each with its shape and dtype.  Every
    float entry is finite; an entry named in ``values`` (the engine's
    ``checkpoint_values``, such as the stick/slip flags) holds only the values given.
    Then the state must agree with itself: stored ``force`` within
    :data:`FORCE_TOLERANCE` of the applied force recomputed from ``x`` at the
    clock's time, and the last recorded energy of ``record`` within
    :data:`ENERGY_TOLERANCE` of the energy of ``x`` and ``v`` (eq. 10 and the plate's
    springs).
    """
    missing = sorted(set(template) - set(data) - OPTIONAL_ENTRIES)
    extra = sorted(set(data) - set(template))
    if missing or extra:
        raise CheckpointError(
            "entries "
            + "; ".join(
                part
                for part in (
                    f"missing: {', '.join(missing)}" if missing else "",
                    f"not the engine's: {', '.join(extra)}" if extra else "",
                )
                if part
            )
        )
    for name, value in data.items():
        expected = template[name]
        if value.dtype != expected.dtype or value.shape != expected.shape:
            raise CheckpointError(
                f"entry {name!r} is {value.dtype} of shape {value.shape}, expected "
                f"{expected.dtype} of shape {expected.shape}"
            )
        if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
            raise CheckpointError(f"entry {name!r} holds NaN or Inf")
        allowed = (values or {}).get(name)
        if allowed is not None and not np.all(np.isin(value, allowed)):
            bad = sorted(set(np.unique(value).tolist()) - set(allowed))[:3]
            raise CheckpointError(
                f"entry {name!r} holds {', '.join(map(str, bad))}, where only "
                f"{', '.join(map(str, allowed))} belong"
            )
    time = float(data["time"]) if "time" in data else 0.0
    if "force" in data and "x" in data:
        _check_forces(scene, data["x"], data["force"], time)
    if record is not None and record.get("energy") and "x" in data and "v" in data:
        last = np.asarray(record["energy"][-1], dtype=np.float64)
        _check_energy(scene, data["x"], data["v"], time, last, "the last recorded energy")


def _check_forces(scene: Scene, x: np.ndarray, stored: np.ndarray, time: float) -> None:
    recomputed = applied_force(x, scene, time)
    scale = max(1.0, float(np.max(np.abs(recomputed), initial=0.0)))
    off = float(np.max(np.abs(stored.astype(np.float64) - recomputed), initial=0.0))
    tolerance = FORCE_TOLERANCE.get(stored.dtype, 1e-6)
    if not off <= tolerance * scale:
        raise CheckpointError(
            f"its stored forces are off by {off:.3g} from those of its "
            f"displacements (at most {tolerance * scale:.3g})"
        )


def _check_energy(
    scene: Scene, x: np.ndarray, v: np.ndarray, time: float, energy: np.ndarray, what: str
) -> None:
    recomputed = scene_energy(x, v, scene, time)
    if energy.shape != recomputed.shape:
        raise CheckpointError(
            f"{what} has shape {energy.shape}, expected {recomputed.shape}"
        )
    off = np.abs(energy - recomputed)
    allowed = ENERGY_TOLERANCE * np.maximum(1.0, np.abs(recomputed))
    if not np.all(off <= allowed):
        r = int(np.argmax(off - allowed))
        raise CheckpointError(
            f"{what} of realization {r}, {float(energy[r]):.10g}, is not the energy "
            f"of the stored state, {float(recomputed[r]):.10g}"
        )


def finished_run_problem(run: Any) -> str | None:
    """Why a finished :class:`~taichi_slider.run.result.Run` read back from disk (a
    sweep's point) cannot be used, or None: its final state is not the scene's
    shape, dtype and finite values, or the last recorded energy is not that state's
    (the checks of :func:`check_checkpoint` that a finished run can have)."""
    scene = run.scene
    dtype = np.dtype(np.float32 if scene.dtype == "f32" else np.float64)
    state = run.state
    for name, value, kind in (
        ("x", state.x, dtype),
        ("v", state.v, dtype),
        ("slipping", state.slipping, np.dtype(bool)),
    ):
        value = np.asarray(value)
        if value.dtype != kind or value.shape != scene.shape:
            return (
                f"final {name!r} is {value.dtype} of shape {value.shape}, expected "
                f"{kind} of shape {scene.shape}"
            )
        if kind.kind == "f" and not np.all(np.isfinite(value)):
            return f"final {name!r} holds NaN or Inf"
    for name in ("t", "energy", "stuck_fraction"):
        if not np.all(np.isfinite(getattr(run, name))):
            return f"series {name!r} holds NaN or Inf"
    try:
        _check_energy(
            scene,
            state.x,
            state.v,
            float(run.t[-1]),
            np.asarray(run.energy[:, -1], dtype=np.float64),
            "the last recorded energy",
        )
    except CheckpointError as exc:
        return str(exc)
    return None


def initial_digest(scene: Scene) -> str:
    """SHA-256 of ``scene.initial_file`` (``initial = "file"``), else ``""``."""
    if scene.initial != "file" or not scene.initial_file:
        return ""
    digest = hashlib.sha256()
    try:
        with open(scene.initial_file, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return ""
    return digest.hexdigest()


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


__all__ = [
    "CheckpointError",
    "Checkpointer",
    "check_checkpoint",
    "check_checkpoint_path",
    "engine_arrays",
    "finished_run_problem",
    "initial_digest",
    "restore_engine",
]
