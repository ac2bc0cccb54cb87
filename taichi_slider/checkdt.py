"""Is the time step small enough for this scene?  ``check_dt(scene)``.

The paper "tested different time steps with different Runge-Kutta schemes to ensure
no dependence on time discretization".  ``check_dt`` does that for any scene: it
runs paired ensembles (the same seeds, so the same initial states) at the scene's
``dt``, at ``dt / 2`` and, as a reference, with RK4 at ``dt / 4`` (or the exact
solver), over the scene's horizon.  For each quantity it reports the paired
differences (mean over realizations and its standard error) and a verdict:

``Cs_f``, transient length, mean cluster size per realization
    converged when both differences (``dt/2 - dt`` and ``reference - dt``) are
    within 2 standard errors of zero (or exactly zero);
largest energy balance ``max_t |E(t) - E(0) - W(t) + D(t)| / E(0)``
    (``max_t |E(t)/E(0) - 1|`` without plate or friction): converged when its mean
    over realizations stays below the bound of the scene's accuracy level
    (:data:`taichi_slider.model.methods.ACCURACY_LEVELS`): the energy's own convergence
    is known (dt^2, dt^4), what matters is whether it is small enough.

Each quantity is named as :mod:`taichi_slider.run.metrics` names it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .model.methods import ACCURACY_LEVELS
from .model.scene import Scene
from .run import metrics
from .run.result import Run
from .run.simulate import AccuracyWarning, simulate

#: The quantities judged, named as :mod:`taichi_slider.run.metrics` names them: the
#: pairs need one value per realization, so the mean cluster size is each
#: realization's own, and the energy is the largest balance over the record (the
#: accuracy bound is about excursions, which an end point can hide).
QUANTITIES = (
    "cs_f",
    "transient_length",
    "mean_cluster_size_per_realization",
    "energy_change_max",
)
LABELS = {
    "cs_f": "Cs_f",
    "transient_length": "transient length",
    "mean_cluster_size_per_realization": "mean cluster size (per realization)",
    "energy_change_max": "energy change (largest balance)",
}
#: Paired differences within this many standard errors of zero are converged.
SIGNIFICANCE = 2.0


@dataclass
class Verdict:
    """One quantity: its mean at each setting, the paired differences from the
    scene's ``dt`` (mean, standard error) and the verdict."""

    quantity: str
    means: dict[str, float]
    differences: dict[str, tuple[float, float]]
    converged: bool
    text: str


@dataclass
class DtCheck:
    """The result of :func:`check_dt`: settings, verdicts, and whether all converged."""

    scene: Scene
    settings: dict[str, dict[str, Any]]
    verdicts: list[Verdict] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        return all(v.converged for v in self.verdicts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (``null`` where a number is undefined), tagged
        ``"written_by": "taichi-slider", "kind": "check-dt"`` (what ``--overwrite``
        checks before replacing the file)."""
        from .io.outputs import json_safe, tag

        return json_safe(
            {
                **tag("check-dt"),
                "scene": self.scene.to_dict(),
                "settings": self.settings,
                "converged": self.converged,
                "significance_standard_errors": SIGNIFICANCE,
                "verdicts": [v.__dict__ for v in self.verdicts],
            }
        )

    def table(self) -> str:
        """The verdicts as a Markdown table."""
        names = [n for n in self.settings if n != "dt"]
        head = ["quantity", "at dt"] + [f"{n} - dt" for n in names] + ["verdict"]
        lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
        for v in self.verdicts:
            cells = [LABELS[v.quantity], _fmt(v.means["dt"])]
            cells += [
                f"{_fmt(v.differences[n][0])} +- {_fmt(v.differences[n][1])}" for n in names
            ]
            lines.append("| " + " | ".join(cells + [v.text]) + " |")
        return "\n".join(lines)


def _fmt(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.3g}"


def settings_of(scene: Scene, reference: str) -> dict[str, Scene]:
    """The scenes compared: the scene, ``dt / 2``, and the reference."""
    if scene.integrator == "exact":
        raise ValueError("check-dt compares time steps: the exact solver has none")
    scenes = {"dt": scene, "dt/2": scene.replace(dt=scene.dt / 2)}
    if reference == "rk4":
        scenes["rk4 dt/4"] = scene.replace(integrator="rk4", dt=scene.dt / 4)
    elif reference == "exact":
        if scene.has_plate or scene.has_friction:
            raise ValueError(
                "the exact solver covers the paper's model only: use "
                "reference = 'rk4' with k_plate or f_dynamic"
            )
        scenes["exact"] = scene.replace(integrator="exact", dtype="f64")
    elif reference != "none":
        raise ValueError(f"reference = {reference!r}: allowed: rk4, exact, none")
    return scenes


def per_realization(run: Run) -> dict[str, np.ndarray]:
    """Each quantity per realization, shape (R,), as :mod:`taichi_slider.run.metrics`
    defines it: ``Cs_f``, the transient length, the mean cluster size of each
    realization (:func:`~taichi_slider.run.metrics.mean_cluster_size_per_realization`:
    the pairs need one value per realization) and the largest energy balance over
    the record (:func:`~taichi_slider.run.metrics.energy_change_max_per_realization`)."""
    return {
        "cs_f": metrics.cs_f(run),
        "transient_length": metrics.transient_lengths(run),
        "mean_cluster_size_per_realization": metrics.mean_cluster_size_per_realization(run),
        "energy_change_max": metrics.energy_change_max_per_realization(run),
    }


def paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Mean of ``b - a`` over realizations where both are defined, and its standard
    error (0 for identical runs; nan with fewer than two pairs)."""
    d = (b - a)[np.isfinite(a) & np.isfinite(b)]
    if d.size == 0:
        return math.nan, math.nan
    if d.size == 1:
        return float(d[0]), math.nan
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(d.size))


def judge(quantity: str, values: dict[str, np.ndarray], bound: float) -> Verdict:
    """The verdict on one quantity (see the module docstring)."""
    base = values["dt"]
    means = {
        n: float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
        for n, v in values.items()
    }
    diffs = {n: paired(base, v) for n, v in values.items() if n != "dt"}
    if quantity == "energy_change_max":
        # The mean over realizations of each one's largest balance.
        typical = means["dt"]
        ok = math.isfinite(typical) and typical < bound
        text = (
            f"below the level's bound {bound:.0e}"
            if ok
            else f"{typical:.2g} exceeds the level's bound {bound:.0e}"
        )
        return Verdict(quantity, means, diffs, ok, text)
    if all(not math.isfinite(m) for m, _ in diffs.values()):
        return Verdict(quantity, means, diffs, True, "undefined in these runs (not judged)")
    bad = [
        (n, m, se)
        for n, (m, se) in diffs.items()
        if not (
            m == 0
            or (math.isfinite(m) and math.isfinite(se) and abs(m) <= SIGNIFICANCE * se)
        )
    ]
    if not bad:
        return Verdict(
            quantity, means, diffs, True, f"converged within {SIGNIFICANCE:g} SE"
        )
    name, m, se = max(
        bad, key=lambda b: abs(b[1]) / (b[2] or 1e-300) if math.isfinite(b[1]) else 0
    )
    return Verdict(
        quantity, means, diffs, False, f"dt-dependent by {_fmt(m)} +- {_fmt(se)} ({name})"
    )


def check_dt(
    scene: Scene, *, reference: str = "rk4", progress: bool = False, log=None
) -> DtCheck:
    """Paired ensembles at ``dt``, ``dt/2`` and a reference; a verdict per quantity.

    Parameters
    ----------
    scene : Scene
        A time-stepping scene (verlet or rk4); its ``realizations`` are the pairs
        (at least 2 for standard errors), its ``t_end`` the horizon.
    reference : {"rk4", "exact", "none"}
        The third setting: RK4 at ``dt / 4`` (default), the exact solver, or none.
    progress : bool
        Progress bars of the runs.
    log : callable, optional
        Called with one line per finished run.

    Returns
    -------
    DtCheck
    """
    scenes = settings_of(scene, reference)
    values: dict[str, dict[str, np.ndarray]] = {q: {} for q in QUANTITIES}
    settings = {}
    for name, sub in scenes.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AccuracyWarning)
            run = simulate(sub, progress=progress)
        for q, v in per_realization(run).items():
            values[q][name] = v
        settings[name] = {
            "integrator": sub.integrator,
            "dt": sub.dt,
            "stepping_seconds": run.stepping_seconds,
        }
        if log is not None:
            log(
                f"{name}: {sub.integrator} dt = {sub.dt:g} done in {run.wall_seconds:.1f} s"
            )
    bound = ACCURACY_LEVELS[scene.accuracy].energy_bound
    result = DtCheck(scene, settings)
    result.verdicts = [judge(q, values[q], bound) for q in QUANTITIES]
    return result


__all__ = ["DtCheck", "Verdict", "check_dt", "judge", "paired"]
