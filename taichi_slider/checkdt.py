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

A hybrid scene (``exact_from`` set) is checked as it runs: its runs at ``dt``,
``dt / 2`` and RK4 ``dt / 4`` are hybrids (the time-stepping part at that step, the
exact solver after the switch), so the check is of the step of the part before the
switch, whose bias the state carries over it; the exact reference is the exact
solver throughout (``exact_from`` unset).  Each run's switch time is in
:attr:`DtCheck.settings`.

The exact reference runs first, under a wall-clock limit (:data:`EXACT_LIMIT`, the
environment variable :data:`EXACT_LIMIT_ENV`, or check-dt's ``--exact-limit``, which
wins over both): before it, one realization's
pace over a few seconds (:func:`probe_exact`) is projected to the horizon and said in
one line; a projection or a run past the limit stops the check with a message
naming what to shrink (in 2D the exact solver's transient costs ten times MD or
more: docs/BENCHMARKS.md).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .model.methods import ACCURACY_LEVELS
from .model.scene import Scene
from .run import metrics
from .run.result import Run
from .run.simulate import AccuracyWarning, scene_label, simulate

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
#: The exact reference's wall-clock limit, seconds (without :data:`EXACT_LIMIT_ENV`).
EXACT_LIMIT = 1800.0
#: The environment variable that sets the limit: minutes, or ``off`` (none).
EXACT_LIMIT_ENV = "TAICHI_SLIDER_EXACT_LIMIT"
#: Seconds of one realization's exact run whose pace is projected before the run.
PROBE_SECONDS = 5.0


class ExactTooSlow(ValueError):
    """The exact reference would take, or took, longer than the limit."""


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
    """The scenes compared: the scene, ``dt / 2``, and the reference (a hybrid's
    runs at ``dt``, ``dt / 2`` and RK4 ``dt / 4`` keep ``exact_from``; the exact
    reference is exact throughout)."""
    if scene.integrator == "exact":
        raise ValueError("check-dt compares time steps: the exact solver has none")
    if scene.exact_from == 0:
        raise ValueError(
            "exact_from = 0 runs the exact solver throughout: check-dt compares time "
            "steps, and it has none"
        )
    scenes = {"dt": scene, "dt/2": scene.replace(dt=scene.dt / 2)}
    if reference == "rk4":
        scenes["rk4 dt/4"] = scene.replace(integrator="rk4", dt=scene.dt / 4)
    elif reference == "exact":
        if scene.has_plate or scene.has_friction:
            raise ValueError(
                "the exact solver covers the paper's model only: use "
                "reference = 'rk4' with k_plate or f_dynamic"
            )
        for name in ("stick_rule", "threshold"):
            default = getattr(Scene, name)
            if getattr(scene, name) != default:
                raise ValueError(
                    f"{name} = {getattr(scene, name)!r}: the exact solver uses "
                    f"{default!r} only: use reference = 'rk4'"
                )
        # The exact solver throughout: a hybrid's switch is not the reference's.
        scenes["exact"] = scene.replace(integrator="exact", dtype="f64", exact_from=None)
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


def exact_limit_from(text: str, source: str = EXACT_LIMIT_ENV) -> float | None:
    """A limit given as text (minutes, or ``off``) in seconds (None: none).

    Parameters
    ----------
    text : str
        A number of minutes above 0, or ``off``.
    source : str
        Where the text came from, for the error (the environment variable, or
        check-dt's ``--exact-limit``).

    Raises
    ------
    ValueError
        For anything else, naming ``source``.
    """
    text = text.strip()
    if text.lower() == "off":
        return None
    try:
        minutes = float(text)
    except ValueError:
        minutes = math.nan
    if not (math.isfinite(minutes) and minutes > 0):
        raise ValueError(f"{source}={text!r}: must be 'off' or a number of minutes above 0")
    return minutes * 60.0


def default_exact_limit() -> float | None:
    """The exact reference's wall-clock limit in seconds (None: none), from
    :data:`EXACT_LIMIT_ENV` (minutes, or ``off``) or :data:`EXACT_LIMIT`."""
    text = os.environ.get(EXACT_LIMIT_ENV, "").strip()
    if not text:
        return EXACT_LIMIT
    return exact_limit_from(text)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def probe_exact(scene: Scene, seconds: float | None = None) -> tuple[float, float]:
    """The exact reference's wall seconds, projected: one realization advanced a
    step at a time for :data:`PROBE_SECONDS` (one step at least; or to ``t_end``),
    its pace carried to ``t_end`` and the scene's realizations (1D: shared among the
    cores, as the compiled loop's threads share them); and the time the probe
    reached.  A transient's events come in bursts: the projection is a pace, not a
    bound (docs/BENCHMARKS.md, check-dt on 2D scenes)."""
    from .solvers.registry import make_engine

    budget = PROBE_SECONDS if seconds is None else seconds
    one = scene.replace(realizations=1)
    engine = make_engine(one)
    engine.compile()
    start = time.perf_counter()
    elapsed = 0.0
    while engine.steps_done < one.n_steps and (not engine.steps_done or elapsed < budget):
        engine.advance(1)
        elapsed = time.perf_counter() - start
    workers = 1 if scene.dim == 2 else min(scene.realizations, os.cpu_count() or 1)
    share = engine.time / scene.t_end
    return elapsed / share * scene.realizations / workers, engine.time


class ExactPace:
    """The exact reference's limit: before the run, :func:`probe_exact`'s
    projection said in one line (through ``log``) and :class:`ExactTooSlow` where
    it passes ``limit`` seconds; during it (``simulate``'s ``on_record``),
    :class:`ExactTooSlow` once the time since its first sample passes ``limit``."""

    def __init__(self, scene: Scene, limit: float | None, log=None):
        self.scene, self.limit, self.log = scene, limit, log
        self.start: float | None = None

    def before(self) -> float:
        """Probe, say the projection, refuse past the limit; the projection."""
        scene = self.scene
        projected, reached = probe_exact(scene)
        line = (
            f"exact reference: about {_duration(projected)} for {scene_label(scene)}, "
            f"{scene.realizations} realizations to T = {scene.t_end:g} (at the pace of "
            f"one realization to T = {reached:g})"
        )
        if self.limit is not None and projected > self.limit:
            raise ExactTooSlow(f"{line}: {self._advice()}")  # the one line
        if self.log is not None:
            self.log(line)
        return projected

    def __call__(self, engine) -> None:
        now = time.perf_counter()
        if self.start is None:
            self.start = now
            return
        elapsed, t, t_end = now - self.start, engine.time, self.scene.t_end
        if self.limit is not None and elapsed > self.limit and t < t_end:
            raise ExactTooSlow(
                f"the exact reference was at T = {t:g} of {t_end:g} after "
                f"{elapsed:.0f} s: {self._advice()}"
            )

    def _advice(self) -> str:
        scene = self.scene
        assert self.limit is not None
        small = (
            "; in 2D the exact solver's transient costs ten times MD's or more "
            "(docs/BENCHMARKS.md)"
            if scene.dim == 2
            else ""
        )
        return (
            f"past check-dt's limit of {_duration(self.limit)}{small}: shorten t_end, "
            f"use fewer realizations or a smaller lattice, use --reference rk4, or give "
            f"--exact-limit (or {EXACT_LIMIT_ENV}; minutes, or off)"
        )


def check_dt(
    scene: Scene,
    *,
    reference: str = "rk4",
    progress: bool = False,
    log=None,
    exact_limit: float | None = None,
) -> DtCheck:
    """Paired ensembles at ``dt``, ``dt/2`` and a reference; a verdict per quantity.

    Parameters
    ----------
    scene : Scene
        A time-stepping scene (verlet or rk4, or a hybrid of either: module
        docstring); its ``realizations`` are the pairs (at least 2 for standard
        errors), its ``t_end`` the horizon.
    reference : {"rk4", "exact", "none"}
        The third setting: RK4 at ``dt / 4`` (default), the exact solver, or none.
    progress : bool
        Progress bars of the runs, each labelled with its setting.
    log : callable, optional
        Called with one line per finished run, and before the exact reference
        with its projected time (:class:`ExactPace`).
    exact_limit : float, optional
        The exact reference's wall-clock limit in seconds (``math.inf``: none);
        default :func:`default_exact_limit` (the environment's, or :data:`EXACT_LIMIT`).

    Returns
    -------
    DtCheck

    Raises
    ------
    ExactTooSlow
        The exact reference's projected or spent time passed the limit (it runs
        first, so that this comes before the other runs).
    """
    scenes = settings_of(scene, reference)
    limit = default_exact_limit() if exact_limit is None else exact_limit
    if limit is not None and not math.isfinite(limit):
        limit = None
    values: dict[str, dict[str, np.ndarray]] = {q: {} for q in QUANTITIES}
    settings: dict[str, dict[str, Any]] = {name: {} for name in scenes}
    for name in sorted(scenes, key=lambda n: n != "exact"):  # the exact one first
        sub = scenes[name]
        pace = ExactPace(sub, limit, log) if name == "exact" else None
        if pace is not None:
            settings[name]["projected_seconds"] = pace.before()
        label = f"{name}: {scene_label(sub)}" if progress else False
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AccuracyWarning)
            run = simulate(sub, progress=label, on_record=pace)
        for q, v in per_realization(run).items():
            values[q][name] = v
        settings[name] |= {
            "integrator": sub.integrator,
            "dt": sub.dt,
            "stepping_seconds": run.stepping_seconds,
        }
        if sub.hybrid:
            settings[name]["exact_from"] = sub.exact_from
            settings[name]["switch_time"] = run.info.get("switch_time")
        if log is not None:
            log(f"{name}: {_describe(sub, run)} done in {run.wall_seconds:.1f} s")
    bound = ACCURACY_LEVELS[scene.accuracy].energy_bound
    result = DtCheck(scene, settings)
    result.verdicts = [judge(q, values[q], bound) for q in QUANTITIES]
    return result


def _describe(scene: Scene, run: Run) -> str:
    """``verlet dt = 0.025``, and a hybrid's switch."""
    text = f"{scene.integrator} dt = {scene.dt:g}"
    if scene.hybrid:
        switch = run.info.get("switch_time")
        text += (
            f", exact from T = {switch:g}"
            if switch is not None
            else f", no switch before T = {scene.t_end:g}"
        )
    return text


__all__ = [
    "EXACT_LIMIT",
    "EXACT_LIMIT_ENV",
    "DtCheck",
    "ExactPace",
    "ExactTooSlow",
    "Verdict",
    "check_dt",
    "default_exact_limit",
    "exact_limit_from",
    "judge",
    "paired",
    "probe_exact",
]
