"""The scene: a frozen, validated description of one simulation.

A :class:`Scene` says *what* to simulate (lattice, boundary, energy, time step,
ensemble, initial condition, recording).  It never imports Taichi; how the scene is
run (backend, stepping strategy) is the engine's business.

Conventions follow ``docs/MODEL.md`` (nondimensional units of eq. 5 of
Morein & Turcotte 1998: static friction 1, spring constant 1, mass 1).
"""

from __future__ import annotations

import dataclasses
import math
import os
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, cast

from .checks import Checks, is_number
from .clock import steps_in
from .fields import (
    ADDED,
    BOUNDARIES,
    DTYPES,
    FIELDS,
    FROM_LEVEL,
    INITIAL_CONDITIONS,
    INTEGRATORS,
    LEVEL_FIELDS,
    RANDOM_DISTRIBUTIONS,
    STICK_RULES,
    THRESHOLDS,
    default,
    numpydoc_parameters,
)

# read_toml is importable from here too: the figure scripts import it from the scene.
from .files import did_you_mean, read_scene_file
from .files import read_toml as read_toml
from .lattice import Boundary, boundary_of
from .methods import ACCURACY_LEVELS, METHODS, hybrid_cost

#: Highest angular frequency of the linear lattice, per dimension (docs/MODEL.md,
#: "Time integration"): 2 in 1D and 2*sqrt(2) in 2D.  Free and small lattices
#: have a lower maximum; the bound is the conservative one for every size.
OMEGA_MAX = {1: 2.0, 2: 2.0 * math.sqrt(2.0)}

#: Stability of each scheme on the harmonic oscillator, as the largest stable
#: ``dt * omega`` (the integrator table, :data:`taichi_slider.model.methods.METHODS`).
STABILITY_DT_OMEGA = {name: m.stability_dt_omega for name, m in METHODS.items()}

#: One line per integrator, for ``--help`` and the docs.
INTEGRATOR_NOTES = {name: m.note for name, m in METHODS.items()}


def stability_limit(integrator: str, dim: int, k_plate: float = 0.0) -> float:
    """Largest stable time step of ``integrator`` on a ``dim``-dimensional lattice.

    Parameters
    ----------
    integrator : {"verlet", "rk4", "exact"}
    dim : {1, 2}
    k_plate : float
        Stiffness of the driver-plate springs: the highest frequency rises to
        ``sqrt(omega_max^2 + k_plate)``.

    Returns
    -------
    float
        ``dt_max`` (nondimensional time): ``dt`` must be strictly below it.
        Verlet: 1.0 in 1D, 0.7071 in 2D; RK4: 1.4142 in 1D, 1.0 in 2D.
    """
    return STABILITY_DT_OMEGA[integrator] / math.sqrt(OMEGA_MAX[dim] ** 2 + k_plate)


def level_settings(level: str, dim: int, k_plate: float = 0.0) -> dict[str, Any]:
    """``integrator``, ``dtype`` and ``dt`` of an accuracy level for a lattice of
    dimension ``dim`` with plate stiffness ``k_plate`` (the step shrinks with the
    plate's faster modes, to 4 significant digits)."""
    lv = ACCURACY_LEVELS[level]
    dt = lv.dt[dim]
    if k_plate > 0:
        dt = float(f"{dt * OMEGA_MAX[dim] / math.sqrt(OMEGA_MAX[dim] ** 2 + k_plate):.4g}")
    return {"integrator": lv.integrator, "dtype": lv.dtype, "dt": dt}


#: Most time steps a scene may ask for (t_end / dt): ~1 year of stepping at 10^4
#: steps/s; far beyond it is a typing error (dt = 1e-300), not a plan.
MAX_STEPS = 1e12
#: Most steps between recorded samples (one kernel launch takes at most 2^31 - 1).
MAX_RECORD_STEPS = 2**31 - 1
#: Largest mu in float32: sqrt(mu) displacements and mu energies stay far below
#: float32's 3.4e38 (and their squares and sums below overflow).
MAX_MU_F32 = 1e30


def from_fields(cls, data: Mapping[str, Any], what: str):
    """``cls(**data)`` for a dataclass, naming any unknown keys in a ``ValueError``."""
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(
            f"unknown {what} field(s): {', '.join(did_you_mean(n, known) for n in unknown)}"
            f"; known: {', '.join(sorted(known))}"
        )
    return cls(**dict(data))


_CHECKS = Checks("Scene")
_fail = _CHECKS.fail


@dataclass(frozen=True)
class Scene:
    """A validated, immutable simulation set-up.

    Built from keywords (``Scene(size=256, mu=2.5)``), a mapping
    (:meth:`from_dict`) or a TOML file (:meth:`from_toml`); every field is checked
    against the field table (:data:`taichi_slider.model.fields.FIELDS`, which also
    writes the ``Parameters`` below), then against the rules between fields.  The
    accuracy level fills ``integrator``, ``dtype`` and ``dt`` where no source gave
    them (:attr:`level_filled`).
    """

    dim: int = default("dim")
    size: int = default("size")
    bc: str = default("bc")
    mu: float = default("mu")
    dt: float = default("dt")
    t_end: float = default("t_end")
    realizations: int = default("realizations")
    seed: int = default("seed")
    integrator: str = default("integrator")
    dtype: str = default("dtype")
    initial: str = default("initial")
    mode_size: int | None = default("mode_size")
    mode_index: int | None = default("mode_index")
    mode_amplitude: float | None = default("mode_amplitude")
    initial_file: str | None = default("initial_file")
    record_interval: float = default("record_interval")
    k_plate: float = default("k_plate")
    v_plate: float = default("v_plate")
    f_dynamic: float = default("f_dynamic")
    accuracy: str = default("accuracy")
    stick_rule: str = default("stick_rule")
    threshold: str = default("threshold")
    random_distribution: str = default("random_distribution")
    exact_from: float | str | None = default("exact_from")

    def __post_init__(self) -> None:
        # Which of the level's fields no source gave: kept beside the fields (not one
        # of them, so records and equality hold values only) for ``replace``,
        # ``to_dict(explicit_only=True)`` and ``accuracy_report``.
        filled = frozenset(n for n in LEVEL_FIELDS if getattr(self, n) is FROM_LEVEL)
        object.__setattr__(self, "_level_filled", filled)
        if isinstance(self.initial_file, os.PathLike):
            # A pathlib.Path is a path as well as a str is: kept as the str it names,
            # so that records (checkpoints, summary.json, TOML) can hold it.
            object.__setattr__(self, "initial_file", os.fspath(self.initial_file))
        self._apply_accuracy()
        # Every field on its own (type, choices, simple range; floats normalised,
        # ints being accepted where floats are meant), then the rules between them.
        for name, field in FIELDS.items():
            object.__setattr__(self, name, field.check(_CHECKS, getattr(self, name)))
        self._validate()

    def _apply_accuracy(self) -> None:
        """Fill ``integrator``, ``dtype`` and ``dt`` left unset from the accuracy
        level (explicit values win; :attr:`accuracy_report` says which did)."""
        for name in ("accuracy", "dim"):  # what the level is read with
            FIELDS[name].check(_CHECKS, getattr(self, name))
        plate = self.k_plate if is_number(self.k_plate) and self.k_plate > 0 else 0.0
        for name, value in level_settings(self.accuracy, self.dim, plate).items():
            if name in self.level_filled:
                object.__setattr__(self, name, value)

    @property
    def level_filled(self) -> frozenset[str]:
        """The fields of :data:`LEVEL_FIELDS` that the accuracy level filled in
        because no source gave them (the others were given explicitly)."""
        return cast(frozenset, self.__dict__["_level_filled"])

    @property
    def accuracy_report(self) -> dict[str, Any]:
        """The level, its settings for this scene, and for ``integrator``, ``dtype``
        and ``dt`` whether the level's value or an explicit one is in force (for
        ``summary.json``): "explicit" where a source gave the field, even if its
        value equals the level's.  A hybrid's (``exact_from``) cost is the hybrid's:
        the level's before the switch, the exact solver's after
        (:func:`~taichi_slider.model.methods.hybrid_cost`, under ``"hybrid"``)."""
        level = ACCURACY_LEVELS[self.accuracy]
        settings = level_settings(self.accuracy, self.dim, self.k_plate)
        report = {
            "level": self.accuracy,
            "level_settings": settings,
            "in_force": {
                name: ("level" if name in self.level_filled else "explicit")
                for name in settings
            },
            "energy_bound": level.energy_bound,
            "cost_relative_to_figure": level.cost,
            "ns_per_block_update": level.ns_per_update,
        }
        if self.exact_from is not None:
            hybrid = hybrid_cost(
                self.accuracy, self.integrator, self.exact_from, self.t_end, self.dim
            )
            report["cost_relative_to_figure"] = hybrid["cost_relative_to_figure"]
            report["hybrid"] = hybrid
        return report

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        """The rules between fields (each field alone was checked against the
        field table); one ValueError naming the field."""
        self._validate_physics()
        self._validate_hybrid()
        self._validate_time()
        self._validate_counts()
        self._validate_initial()

    def _validate_physics(self) -> None:
        """Precision, the plate, and what the exact solver covers."""
        if self.integrator == "exact" and self.dtype != "f64":
            _fail(
                "dtype",
                self.dtype,
                "the exact integrator computes in float64: use dtype = 'f64'",
            )
        if self.v_plate != 0 and self.k_plate == 0:
            _fail(
                "v_plate",
                self.v_plate,
                "a moving plate needs its springs: set k_plate > 0, or v_plate = 0",
            )
        for name in ("stick_rule", "threshold"):
            default = getattr(type(self), name)
            if getattr(self, name) != default and self.integrator == "exact":
                _fail(name, getattr(self, name), f"the exact solver uses {default!r} only")
            if getattr(self, name) != default and self.has_friction:
                _fail(
                    name,
                    getattr(self, name),
                    f"offered for the paper's model only: use {default!r} with "
                    "f_dynamic > 0",
                )
        if self.integrator == "exact" and (self.has_plate or self.has_friction):
            _fail(
                "integrator",
                self.integrator,
                "the exact solver covers the paper's "
                "model only: use verlet or rk4 with k_plate or f_dynamic",
            )

    def _validate_hybrid(self) -> None:
        """``exact_from``: what the exact solver takes over from must be a scene it
        runs (the paper's rules, float64) after an integrator with a time step."""
        if self.exact_from is None:
            return
        if self.integrator == "exact":
            _fail(
                "exact_from",
                self.exact_from,
                "hands verlet or rk4 over to the exact solver: with integrator = "
                "'exact' leave it unset",
            )
        if self.dtype != "f64":
            _fail(
                "dtype",
                self.dtype,
                "exact_from hands the state to the exact solver, which computes in "
                "float64: use dtype = 'f64'",
            )
        for name in ("stick_rule", "threshold"):
            default = getattr(type(self), name)
            if getattr(self, name) != default:
                _fail(
                    name,
                    getattr(self, name),
                    f"the exact solver after exact_from uses {default!r} only",
                )
        if self.has_plate or self.has_friction:
            _fail(
                "exact_from",
                self.exact_from,
                "the exact solver covers the paper's model only: leave it unset "
                "with k_plate or f_dynamic",
            )

    @property
    def hybrid(self) -> bool:
        """Whether the run hands over to the exact solver (``exact_from`` set)."""
        return self.exact_from is not None

    def _validate_time(self) -> None:
        """The time step against the stability limit; the run's length; float32's range."""
        limit = self.stability_limit
        if not 0 < self.dt < limit:
            extra = f" with k_plate = {self.k_plate:g}" if self.has_plate else ""
            _fail(
                "dt",
                self.dt,
                f"must satisfy 0 < dt < {limit:.6g}, the stability "
                f"limit of {self.integrator} in {self.dim}D{extra}",
            )
        if self.t_end < self.dt:
            _fail("t_end", self.t_end, f"must be >= dt = {self.dt:g}")
        if self.t_end / self.dt > MAX_STEPS:
            # The field to blame: dt where it is far below the level's step (a typing
            # error such as 1e-300), else t_end (1e300 at a sound step).
            level_dt = level_settings(self.accuracy, self.dim, self.k_plate)["dt"]
            if self.dt < level_dt * 1e-3:
                _fail(
                    "dt",
                    self.dt,
                    f"t_end / dt = {self.t_end / self.dt:.3g} steps: more "
                    f"than {MAX_STEPS:.0e}; use a larger dt (or a shorter t_end)",
                )
            _fail(
                "t_end",
                self.t_end,
                f"t_end / dt = {self.t_end / self.dt:.3g} steps of dt = {self.dt:g}: "
                f"more than {MAX_STEPS:.0e}; use a shorter t_end",
            )
        if self.record_interval / self.dt > MAX_RECORD_STEPS:
            _fail(
                "record_interval",
                self.record_interval,
                f"{self.record_interval / self.dt:.3g} "
                f"steps between samples: at most {MAX_RECORD_STEPS}",
            )
        if self.dtype == "f32" and self.mu > MAX_MU_F32:
            _fail(
                "mu",
                self.mu,
                f"beyond float32's range (displacements ~ sqrt(mu), "
                f"energies ~ mu): at most {MAX_MU_F32:.0e} with dtype = 'f32'; use "
                f"dtype = 'f64'",
            )

    def _validate_counts(self) -> None:
        """A lattice that can hold energy."""
        if self.initial == "random" and self.n_springs == 0 and not self.has_plate:
            _fail(
                "size",
                self.size,
                f"a {self.bc} lattice of size {self.size} has no "
                "spring of nonzero length, so the random initial state cannot hold "
                "energy mu; use size >= 2 (periodic needs >= 2, free >= 2)",
            )

    def _validate_initial(self) -> None:
        """The fields of the initial condition: exact mode or file."""
        if self.initial == "mode":
            n = self.mode_size
            if n is None or n < 1:
                _fail("mode_size", n, "must be an integer >= 1 when initial = 'mode'")
            room = self.boundary.cluster_room(n)
            if self.size < room:
                _fail(
                    "mode_size",
                    n,
                    f"must leave stuck neighbours around the cluster: "
                    f"size must be >= {room} with bc = '{self.bc}'",
                )
            if self.mode_index is not None and not 1 <= self.mode_index <= n:
                _fail("mode_index", self.mode_index, f"allowed: 1 .. mode_size = {n}")
            if self.mode_amplitude is not None and self.mode_amplitude == 0:
                _fail("mode_amplitude", self.mode_amplitude, "must be nonzero")
        else:
            for name in ("mode_size", "mode_index", "mode_amplitude"):
                if getattr(self, name) is not None:
                    _fail(name, getattr(self, name), "only used with initial = 'mode'")
        if self.initial == "file":
            if not self.initial_file:
                _fail(
                    "initial_file",
                    self.initial_file,
                    "must name a .npz or .npy file when initial = 'file'",
                )
        elif self.initial_file is not None:
            _fail("initial_file", self.initial_file, "only used with initial = 'file'")

    # ------------------------------------------------------------------ derived
    @property
    def lattice_shape(self) -> tuple[int, ...]:
        """Shape of one realization: ``(N,)`` or ``(L, L)``."""
        return (self.size,) * self.dim

    @property
    def shape(self) -> tuple[int, ...]:
        """Shape of the ensemble state: ``(R, N)`` or ``(R, L, L)``."""
        return (self.realizations,) + self.lattice_shape

    @property
    def boundary(self) -> Boundary:
        """The boundary of ``bc``, as one object (:class:`.lattice.Boundary`)."""
        return boundary_of(self.bc)

    @property
    def n_blocks(self) -> int:
        """Blocks per realization: N or L*L."""
        return self.size**self.dim

    @property
    def n_springs(self) -> int:
        """Springs of nonzero rest length per realization (wall springs included)."""
        return self.boundary.n_springs(self.size, self.dim)

    @property
    def n_steps(self) -> int:
        """Number of time steps, ``round(t_end / dt)``."""
        return steps_in(self.t_end, self.dt)

    @property
    def record_steps(self) -> int:
        """Steps between recorded samples (at least 1)."""
        return steps_in(self.record_interval, self.dt)

    @property
    def stability_limit(self) -> float:
        """Largest stable ``dt`` of this scene's integrator, dimension and plate."""
        return stability_limit(self.integrator, self.dim, self.k_plate)

    @property
    def has_plate(self) -> bool:
        """Whether the driver plate is on (``k_plate > 0``)."""
        return self.k_plate > 0

    @property
    def has_friction(self) -> bool:
        """Whether dynamic friction is on (``f_dynamic > 0``)."""
        return self.f_dynamic > 0

    @property
    def conservative(self) -> bool:
        """No plate work and no friction: energy is conserved, not just balanced."""
        return not self.has_friction and self.v_plate == 0

    # ------------------------------------------------------------------ conversion
    def to_dict(self, explicit_only: bool = False) -> dict[str, Any]:
        """Every field, as plain Python values (JSON and TOML safe, None kept).

        With ``explicit_only``, the scene as given: the fields that the accuracy
        level filled in (:attr:`level_filled`) are left out, so that
        :meth:`from_dict` of it, merged with other sources first, resolves the
        level again (a record of every field reads as all explicit).
        """
        # Every field is a plain scalar (str, number, None): a shallow copy is
        # dataclasses.asdict's result, at a fraction of its cost (a sweep makes
        # one per point).
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        if explicit_only:
            for name in self.level_filled:
                del data[name]
        return data

    def same_as(self, recorded: Mapping[str, Any]) -> bool:
        """Whether ``recorded`` (a :meth:`to_dict` of an earlier version, in a
        checkpoint or sweep.json) is this scene: fields added since then count as
        their defaults."""
        defaults = {f.name: f.default for f in dataclasses.fields(self) if f.name in ADDED}
        return {**defaults, **recorded} == self.to_dict()

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Scene:
        """Build from a mapping; unknown keys raise ``ValueError`` naming them."""
        return from_fields(cls, data, "scene")

    @classmethod
    def from_record(
        cls, data: Mapping[str, Any], accuracy: Mapping[str, Any] | None = None
    ) -> Scene:
        """The scene of a record (:meth:`to_dict` of every field, as
        ``summary.json`` holds it), with what the level filled in remembered.

        ``accuracy`` is the record's :attr:`accuracy_report`: a field its
        ``in_force`` marks "level" is left to the level again when its recorded
        value is the level's, so that the record's ``in_force`` is this scene's.
        Without it (or where it does not fit), every field reads as explicit.
        """
        scene = cls.from_dict(data)
        in_force = accuracy.get("in_force") if isinstance(accuracy, Mapping) else None
        if not isinstance(in_force, Mapping):
            return scene
        settings = level_settings(scene.accuracy, scene.dim, scene.k_plate)
        filled = {
            n
            for n in LEVEL_FIELDS
            if in_force.get(n) == "level" and data.get(n) == settings[n]
        }
        return cls.from_dict({k: v for k, v in data.items() if k not in filled})

    @classmethod
    def from_toml(cls, path: str | Path) -> Scene:
        """Load a scene from a TOML file (top-level keys, or a ``[scene]`` table).

        Every table of the file is checked (:func:`.files.scene_tables`): an
        unknown table or key, or a table or array where a field's value belongs,
        is refused rather than left unread.  A relative ``initial_file`` is
        resolved against the TOML file's folder.  Raises ``ValueError`` (one line
        naming the file) for malformed TOML, unknown tables or keys and bad values,
        ``FileNotFoundError`` when the file is missing.
        """
        path = Path(path)
        data, tables = read_scene_file(path)
        if not tables:
            raise ValueError(
                f"{path}: empty scene file (no fields); leave the file out "
                f"to run the default scene"
            )
        initial_file = data.get("initial_file")
        if (
            isinstance(initial_file, str)
            and initial_file
            and not Path(initial_file).is_absolute()
        ):
            data = dict(data, initial_file=str(path.parent / initial_file))
        try:
            return cls.from_dict(data)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def replace(self, **changes: Any) -> Scene:
        """A copy with ``changes`` applied and validated.

        The changes are merged with the scene as given (:meth:`to_dict` with
        ``explicit_only``) and the accuracy level is resolved again: a field the
        level filled follows a new ``dim``, ``k_plate`` or ``accuracy``; a field
        given explicitly keeps its value.  Unknown names raise ``ValueError``.
        """
        return from_fields(
            type(self), {**self.to_dict(explicit_only=True), **changes}, "scene"
        )


# The Parameters come from the field table (no docstrings under python -OO).
if Scene.__doc__:
    Scene.__doc__ += "\n" + textwrap.indent(numpydoc_parameters(), "    ")

__all__ = [
    "BOUNDARIES",
    "DTYPES",
    "INITIAL_CONDITIONS",
    "INTEGRATORS",
    "INTEGRATOR_NOTES",
    "LEVEL_FIELDS",
    "RANDOM_DISTRIBUTIONS",
    "STICK_RULES",
    "THRESHOLDS",
    "Scene",
    "stability_limit",
]
