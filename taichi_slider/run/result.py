"""A run's record (:class:`Run`): its arrays, its metrics, its files.

A saved run is a directory with

``summary.json``
    the scene (every field), how and where it ran, and summary numbers (keys that
    other tools rely on: ``scene``, ``version``, ``stuck_fraction_final_mean``,
    ``stuck_fraction_final_std``, ``energy_relative_change``, ``wall_seconds``,
    ``block_updates_per_second``);
``series.npz``
    ``t`` (nT,), ``stuck_fraction`` (R, nT), ``energy`` (R, nT) (and ``work``,
    ``dissipated`` for scenes with a plate or friction);
``state.npz``
    the final ``x``, ``v``, ``slipping`` of shape (R, N) or (R, L, L).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.outputs import check_output, write_marker, writing
from ..model.clock import steps_in
from ..model.initial import State
from ..model.scene import Scene
from . import metrics
from .summary import summary_json

SUMMARY = "summary.json"
SERIES = "series.npz"
STATE = "state.npz"

__all__ = ["SERIES", "STATE", "SUMMARY", "Run", "RunFileError"]


def _version() -> str:
    from .._version import __version__

    return __version__


@dataclass
class Run:
    """The record of one simulation of an ensemble.

    Attributes
    ----------
    scene : Scene
    t : ndarray, shape (nT,)
        Recorded times (nondimensional), ``t[0] = 0`` and ``t[-1]`` the final time.
    stuck_fraction : ndarray, shape (R, nT)
        Fraction of stuck blocks ``Cs(T)`` per realization.
    energy : ndarray of float64, shape (R, nT)
        Total energy per realization (docs/MODEL.md's definition).
    state : State
        Final state.
    wall_seconds : float
        Whole run: engine set-up, compilation, stepping and recording.
    stepping_seconds : float
        Stepping alone (compilation and recording excluded).
    block_updates_per_second : float
        ``R * blocks * steps / stepping_seconds``.
    info : dict
        How the run was made: backend, stepping strategy, versions, date, command.
    work : ndarray of float64, shape (R, nT), optional
        Work done by the driver plate since T = 0 (scenes with a plate).
    dissipated : ndarray of float64, shape (R, nT), optional
        Energy dissipated by dynamic friction since T = 0 (scenes with friction).
    """

    scene: Scene
    t: np.ndarray
    stuck_fraction: np.ndarray
    energy: np.ndarray
    state: State
    wall_seconds: float
    stepping_seconds: float
    block_updates_per_second: float
    info: dict[str, Any] = field(default_factory=dict)
    work: np.ndarray | None = None
    dissipated: np.ndarray | None = None

    def __repr__(self) -> str:
        """One short line: the scene in brief, the shape, the final mean ``Cs`` and
        the energy change (the arrays are in the attributes)."""
        from .labelled import describe

        final = self.stuck_fraction[:, -1]
        return (
            f"<Run {describe(self.scene)}; R={final.size} x nT={self.t.size} to "
            f"T={self.t[-1]:g}; final Cs={final.mean():.4f}±{final.std():.4f}; "
            f"energy change {self.energy_relative_change:.2g}>"
        )

    # ------------------------------------------------------------------ summary
    @property
    def energy_relative_change(self) -> float:
        """Max over realizations of ``|E(t_end)/E(0) - 1|``
        (:func:`~taichi_slider.run.metrics.energy_change_end`)."""
        return metrics.energy_change_end(self)

    @property
    def energy_balance(self) -> np.ndarray:
        """``E(t) - E(0) - W(t) + D(t)`` per realization and sample, shape (R, nT):
        zero for exact dynamics (equal to ``E(t) - E(0)`` without plate or friction)."""
        return metrics.energy_balance(self)

    @property
    def energy_balance_error(self) -> float:
        """Max over realizations and samples of ``|balance| / E(0)``
        (:func:`~taichi_slider.run.metrics.energy_change_max`)."""
        return metrics.energy_change_max(self)

    @property
    def energy_relative_excursion(self) -> float:
        """Max over realizations and recorded times of ``|E(t)/E(0) - 1|``
        (:func:`~taichi_slider.run.metrics.energy_excursion`)."""
        return metrics.energy_excursion(self)

    @property
    def cs_f(self) -> np.ndarray:
        """``Cs_f`` per realization, shape (R,): from the steady time on where the
        run's steady-state criterion held, else over the last quarter of the record
        (:func:`taichi_slider.run.metrics.cs_f`, the one definition)."""
        return metrics.cs_f(self)

    @property
    def late_drift(self) -> dict[str, Any]:
        """What ``Cs`` still does at the end of the run: its slope per decade of T
        over the last half of the record, with the standard error, whether that is a
        drift, and the value at the horizon (:func:`taichi_slider.observe.late_drift`)."""
        from ..observe.steady import late_drift

        return late_drift(self.t, self.stuck_fraction)

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` content."""
        final = self.stuck_fraction[:, -1]
        cs_f = self.cs_f
        return {
            "scene": self.scene.to_dict(),
            "version": self.info.get("version", _version()),
            "stuck_fraction_final_mean": float(final.mean()),
            "stuck_fraction_final_std": float(final.std()),
            "cs_f_mean": float(cs_f.mean()),
            "cs_f_std": float(cs_f.std()),
            "cs_f_from": metrics.cs_f_from(self),
            "late_drift": self.late_drift,
            "accuracy": self.scene.accuracy_report,
            "energy_relative_change": self.energy_relative_change,
            "energy_relative_excursion": self.energy_relative_excursion,
            "energy_initial_mean": float(self.energy[:, 0].mean()),
            "energy_balance_error": self.energy_balance_error,
            "wall_seconds": self.wall_seconds,
            "stepping_seconds": self.stepping_seconds,
            "block_updates_per_second": self.block_updates_per_second,
            "steps": steps_in(self.t[-1], self.scene.dt, at_least=0),
            "t_final": float(self.t[-1]),
            **{k: v for k, v in self.info.items() if k != "version"},
        }

    def to_xarray(self):
        """The run as an :class:`xarray.Dataset`, labelled and with units.

        Coordinates ``time`` (nT,) and ``realization`` (R,), and ``block`` (N,) or
        ``row``, ``column`` (L,); variables ``stuck_fraction``, ``energy`` (and
        ``work``, ``dissipated``) of shape (R, nT), ``cs_f`` (R,), and the final
        ``displacement``, ``velocity``, ``slipping`` of shape (R, N) or (R, L, L);
        the scene and :meth:`summary` in the attributes (JSON text).  Needs xarray
        (``ImportError`` in one line otherwise); see
        :func:`taichi_slider.run.labelled.run_dataset`.
        """
        from .labelled import run_dataset

        return run_dataset(self)

    # ------------------------------------------------------------------ files
    def save(self, directory: str | os.PathLike, overwrite: bool = False) -> Path:
        """Write the run into ``directory``, with our mark (``.taichi-slider``);
        atomic (:func:`~taichi_slider.io.outputs.writing`): a temporary sibling
        directory is filled, then put in place, so no half-written run is ever left,
        and an old run being replaced goes only once the new one is complete.

        Raises :class:`~taichi_slider.io.outputs.OutputError` if ``directory`` exists
        (and is not an empty folder), unless ``overwrite``; even then only a run
        directory of ours is replaced (never a folder or file of the user's, ``.``,
        a parent of the working folder or a symbolic link).
        """
        directory = check_output(directory, overwrite=overwrite, kind="run")
        with writing(directory, folder=True) as tmp:
            write_marker(tmp, "run")
            (tmp / SUMMARY).write_text(summary_json(self.summary()))
            flows = {
                k: a
                for k, a in (("work", self.work), ("dissipated", self.dissipated))
                if a is not None
            }
            np.savez_compressed(
                tmp / SERIES,
                t=self.t,
                stuck_fraction=self.stuck_fraction,
                energy=self.energy,
                **flows,  # type: ignore[arg-type]
            )
            np.savez_compressed(
                tmp / STATE, x=self.state.x, v=self.state.v, slipping=self.state.slipping
            )
        return directory

    @classmethod
    def load(cls, directory: str | os.PathLike) -> Run:
        """Read a run written by :meth:`save`.

        Raises :class:`RunFileError` (a ``ValueError``) naming the file when one is
        missing, truncated or inconsistent.
        """
        directory = Path(directory)
        try:
            summary = json.loads((directory / SUMMARY).read_text())
            scene = Scene.from_record(summary["scene"], summary.get("accuracy"))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise RunFileError(
                f"{directory / SUMMARY}: cannot read: {type(exc).__name__}: {exc}"
            ) from None
        try:
            with np.load(directory / SERIES) as series:
                t, stuck, energy = series["t"], series["stuck_fraction"], series["energy"]
                work = series["work"] if "work" in series.files else None
                dissipated = series["dissipated"] if "dissipated" in series.files else None
        except Exception as exc:  # numpy raises several kinds for damaged files
            raise RunFileError(
                f"{directory / SERIES}: cannot read: {type(exc).__name__}: {exc}"
            ) from None
        try:
            with np.load(directory / STATE) as state:
                final = State(state["x"], state["v"], state["slipping"])
        except Exception as exc:
            raise RunFileError(
                f"{directory / STATE}: cannot read: {type(exc).__name__}: {exc}"
            ) from None
        n_t = len(t)
        if (
            stuck.shape != (scene.realizations, n_t)
            or energy.shape != stuck.shape
            or final.x.shape != scene.shape
        ):
            raise RunFileError(
                f"{directory}: the series and state do not fit the scene "
                f"(R = {scene.realizations}, shape {scene.shape})"
            )
        known = {
            "scene",
            "version",
            "stuck_fraction_final_mean",
            "stuck_fraction_final_std",
            "accuracy",
            "cs_f_mean",
            "cs_f_std",
            "cs_f_from",
            "energy_relative_change",
            "energy_relative_excursion",
            "energy_initial_mean",
            "energy_balance_error",
            "wall_seconds",
            "stepping_seconds",
            "block_updates_per_second",
            "steps",
            "t_final",
        }
        info = {k: v for k, v in summary.items() if k not in known}
        info["version"] = summary.get("version")
        return cls(
            scene=scene,
            t=t,
            stuck_fraction=stuck,
            energy=energy,
            state=final,
            wall_seconds=summary.get("wall_seconds") or 0.0,
            stepping_seconds=summary.get("stepping_seconds") or 0.0,
            block_updates_per_second=summary.get("block_updates_per_second") or 0.0,
            info=info,
            work=work,
            dissipated=dissipated,
        )


class RunFileError(ValueError):
    """A run directory whose files are missing, damaged or inconsistent."""
