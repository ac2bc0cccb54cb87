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
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, cast

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from .checks import Checks, is_int, is_number
from .clock import steps_in
from .methods import ACCURACY_LEVELS, DEFAULT_ACCURACY, METHODS

BOUNDARIES = ("periodic", "fixed", "free")
INTEGRATORS = tuple(METHODS)
DTYPES = ("f32", "f64")
INITIAL_CONDITIONS = ("random", "mode", "file")
#: Rules of the paper read otherwise, offered to measure against (docs/LONG_TIME.md):
#: the stick rule, the threshold's sign, and the distribution of the random start.
#: The first of each is docs/MODEL.md's and the default; the others are compiled
#: out of the step unless chosen.
STICK_RULES = ("turning-point", "naive")
THRESHOLDS = ("absolute", "signed")
RANDOM_DISTRIBUTIONS = ("gaussian", "uniform")
#: Fields added after scenes were first recorded (checkpoints, sweep.json): absent in
#: an older record, they are their defaults (:meth:`Scene.same_as`).
ADDED = ("stick_rule", "threshold", "random_distribution")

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


class _FromLevel:
    """Marks a field left to the accuracy level (``Scene.accuracy``)."""

    def __repr__(self) -> str:
        return "<from the accuracy level>"


FROM_LEVEL = _FromLevel()

#: The fields an accuracy level fills in where no source gives them.
LEVEL_FIELDS = ("integrator", "dtype", "dt")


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


def read_toml(path: str | Path) -> dict[str, Any]:
    """The tables of a TOML file; ``ValueError`` naming the file if it is malformed."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a folder, not a TOML file")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{path}: not UTF-8 text (byte {exc.start}): a TOML file is UTF-8"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: malformed TOML: {exc}") from None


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


def did_you_mean(name: str, known: Iterable[str], shown: str | None = None) -> str:
    """``name`` (or ``shown``), with the closest of ``known`` suggested (difflib)
    where there is one: ``"mue (did you mean mu?)"``."""
    import difflib

    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    shown = name if shown is None else shown
    return f"{shown} (did you mean {close[0]}?)" if close else shown


_CHECKS = Checks("Scene")
_fail = _CHECKS.fail


@dataclass(frozen=True)
class Scene:
    """A validated, immutable simulation set-up.

    Parameters
    ----------
    dim : int
        1 for a chain of ``size`` blocks, 2 for a ``size x size`` square array.
    size : int
        N (1D) or L (2D), at least 1.
    bc : {"periodic", "fixed", "free"}
        Boundary: the lattice wraps; a virtual neighbour at ``X = 0`` beyond each edge
        (the paper's Fig. 1); or no spring beyond the edge.
    mu : float
        Energy per block at ``T = 0`` (eq. 10; eq. 22), all of it in the springs.
        Must be > 0.
    dt : float
        Time step (nondimensional time, eq. 5), ``0 < dt < stability_limit``.
        Default: the accuracy level's (figure, 1D: 0.025).
    t_end : float
        Final time; the run takes ``round(t_end / dt)`` steps. ``t_end >= dt``.
    realizations : int
        Ensemble size R: independent initial states advanced together.
    seed : int
        Seed of the initial states (realization ``r`` uses ``[seed, r]``), >= 0.
    integrator : {"verlet", "rk4", "exact"}
        Time-stepping scheme; both locate the turning point inside the step.
        ``exact``: the semianalytical event-driven solver
        (:mod:`taichi_slider.solvers.exact.plain`),
        float64 only, no plate or friction; ``dt`` is then only the unit of
        recording.  Default: the accuracy level's (figure: verlet).
    dtype : {"f32", "f64"}
        Precision of the state. Energies are accumulated in f64 regardless.
        Default: the accuracy level's (f64).
    initial : {"random", "mode", "file"}
        ``random``: docs/MODEL.md's default (Gaussian X scaled to spring energy
        ``N * mu``, V = 0, blocks with ``|F| > 1`` slipping). ``mode``: the exact
        normal mode of a cluster of ``mode_size`` blocks (1D) or of a
        ``mode_size x mode_size`` patch (2D) among stuck blocks at ``X = 0``
        (``mu`` is then unused). ``file``: arrays ``x`` (and optionally ``v``,
        ``slipping``) from the ``.npz``/``.npy`` file ``initial_file``.
    mode_size : int or None
        Cluster size n (1D) or patch side m (2D) for ``initial = "mode"``.
    mode_index : int or None
        Mode number l (1D) or p = q (2D), ``1 <= l <= n``; default the highest, n.
    mode_amplitude : float or None
        Amplitude; default docs/MODEL.md's ``C_n = 1/(2 sin(pi/(n+1)))``.
    initial_file : str or None
        Path of the initial state for ``initial = "file"``.
    record_interval : float
        Time between recorded samples of stuck fraction and energy; rounded to a
        whole number of steps (at least one).
    k_plate : float
        Driver plate (off at 0, the default): every block is tied to the plate by a
        spring of stiffness ``k_plate`` (nondimensional, in units of the lattice
        springs); the plate is at ``X_p = v_plate * T``.  Adds the force
        ``-k_plate (X_i - X_p)``.  ``>= 0``.
    v_plate : float
        Plate velocity; nonzero only with ``k_plate > 0``.
    f_dynamic : float
        Dynamic friction (off at 0, the default): a slipping block feels a force of
        magnitude ``f_dynamic`` against its velocity; ``0 <= f_dynamic < 1`` (below
        the static threshold).  See docs/EXTENSIONS.md.
    accuracy : {"quick", "figure", "publication", "exact"}
        Named accuracy level (:data:`taichi_slider.model.methods.ACCURACY_LEVELS`): sets
        ``integrator``, ``dtype`` and ``dt`` where they are not given (explicit values
        win; :attr:`accuracy_report` says which did).  ``dt`` follows ``dt *
        omega_max`` of the level, so 2D lattices and plates get smaller steps.
        Default ``figure``.
    stick_rule : {"turning-point", "naive"}
        ``turning-point`` (docs/MODEL.md): a block whose velocity passed through zero
        sticks if the force at the turning point is below 1, at the turning point's
        displacement.  ``naive``: the paper's MD rule as printed, ``V = 0`` where the
        block is at the end of the step, if ``|F| < 1`` there (loses energy of order
        dt^2 per event); offered to measure against.
    threshold : {"absolute", "signed"}
        ``absolute`` (docs/MODEL.md): ``|F| < 1`` sticks, ``|F| > 1`` slips.
        ``signed``: the paper's eqs. 8-9 as printed, ``F < 1`` sticks and ``F > 1``
        slips (a block pushed to negative ``F`` never slips); offered to measure
        against.
    random_distribution : {"gaussian", "uniform"}
        Distribution of the i.i.d. displacements of ``initial = "random"`` before
        they are scaled to ``mu``: standard normal (docs/MODEL.md) or uniform on
        ``[-1, 1]``.
    """

    dim: int = 1
    size: int = 4096
    bc: str = "periodic"
    mu: float = 2.0
    # bench/accuracy.py's "figure" setting (docs/BENCHMARKS.md, Accuracy): velocity
    # Verlet, f64, dt = 0.025.
    dt: float = cast(float, FROM_LEVEL)
    t_end: float = 1000.0
    realizations: int = 1
    seed: int = 0
    integrator: str = cast(str, FROM_LEVEL)
    dtype: str = cast(str, FROM_LEVEL)
    initial: str = "random"
    mode_size: int | None = None
    mode_index: int | None = None
    mode_amplitude: float | None = None
    initial_file: str | None = None
    record_interval: float = 1.0
    k_plate: float = 0.0
    v_plate: float = 0.0
    f_dynamic: float = 0.0
    accuracy: str = DEFAULT_ACCURACY
    stick_rule: str = "turning-point"
    threshold: str = "absolute"
    random_distribution: str = "gaussian"

    def __post_init__(self) -> None:
        # Which of the level's fields no source gave: kept beside the fields (not one
        # of them, so records and equality hold values only) for ``replace``,
        # ``to_dict(explicit_only=True)`` and ``accuracy_report``.
        filled = frozenset(n for n in LEVEL_FIELDS if getattr(self, n) is FROM_LEVEL)
        object.__setattr__(self, "_level_filled", filled)
        self._apply_accuracy()
        # Normalise numbers first (ints are accepted where floats are meant).
        for name in (
            "mu",
            "dt",
            "t_end",
            "record_interval",
            "mode_amplitude",
            "k_plate",
            "v_plate",
            "f_dynamic",
        ):
            value = getattr(self, name)
            if value is None and name == "mode_amplitude":
                continue
            if not is_number(value):
                _fail(name, value, "must be a finite number")
            object.__setattr__(self, name, float(value))
        for name in ("dim", "size", "realizations", "seed", "mode_size", "mode_index"):
            value = getattr(self, name)
            if value is None and name in ("mode_size", "mode_index"):
                continue
            if not is_int(value):
                _fail(name, value, "must be an integer")
        self._validate()

    def _apply_accuracy(self) -> None:
        """Fill ``integrator``, ``dtype`` and ``dt`` left unset from the accuracy
        level (explicit values win; :attr:`accuracy_report` says which did)."""
        if self.accuracy not in ACCURACY_LEVELS:
            _fail("accuracy", self.accuracy, f"allowed: {', '.join(ACCURACY_LEVELS)}")
        if not (is_int(self.dim) and self.dim in (1, 2)):
            _fail("dim", self.dim, "allowed: 1 (chain) or 2 (square array)")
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
        value equals the level's."""
        level = ACCURACY_LEVELS[self.accuracy]
        settings = level_settings(self.accuracy, self.dim, self.k_plate)
        return {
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

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        """Every field against its allowed values; one ValueError naming the field."""
        self._validate_choices()
        self._validate_physics()
        self._validate_time()
        self._validate_counts()
        self._validate_initial()

    def _validate_choices(self) -> None:
        """The fields with a fixed set of values."""
        if self.dim not in (1, 2):
            _fail("dim", self.dim, "allowed: 1 (chain) or 2 (square array)")
        if self.size < 1:
            _fail("size", self.size, "must be >= 1")
        if self.bc not in BOUNDARIES:
            _fail("bc", self.bc, f"allowed: {', '.join(BOUNDARIES)}")
        if self.integrator not in INTEGRATORS:
            _fail("integrator", self.integrator, f"allowed: {', '.join(INTEGRATORS)}")
        if self.dtype not in DTYPES:
            _fail("dtype", self.dtype, f"allowed: {', '.join(DTYPES)}")
        if self.initial not in INITIAL_CONDITIONS:
            _fail("initial", self.initial, f"allowed: {', '.join(INITIAL_CONDITIONS)}")
        for name, allowed in (
            ("stick_rule", STICK_RULES),
            ("threshold", THRESHOLDS),
            ("random_distribution", RANDOM_DISTRIBUTIONS),
        ):
            if getattr(self, name) not in allowed:
                _fail(name, getattr(self, name), f"allowed: {', '.join(allowed)}")
        if self.integrator == "exact" and self.dtype != "f64":
            _fail(
                "dtype",
                self.dtype,
                "the exact integrator computes in float64: use dtype = 'f64'",
            )

    def _validate_physics(self) -> None:
        """mu, the plate, friction, and what the exact solver covers."""
        if self.mu <= 0:
            _fail("mu", self.mu, "must be > 0 (energy per block)")
        if self.k_plate < 0:
            _fail("k_plate", self.k_plate, "must be >= 0 (a spring stiffness; 0: no plate)")
        if self.v_plate != 0 and self.k_plate == 0:
            _fail(
                "v_plate",
                self.v_plate,
                "a moving plate needs its springs: set k_plate > 0, or v_plate = 0",
            )
        if not 0 <= self.f_dynamic < 1:
            _fail(
                "f_dynamic",
                self.f_dynamic,
                "must satisfy 0 <= f_dynamic < 1 (below "
                "the static threshold; 0: no dynamic friction)",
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
            _fail(
                "dt",
                self.dt,
                f"t_end / dt = {self.t_end / self.dt:.3g} steps: more "
                f"than {MAX_STEPS:.0e}; use a larger dt (or a shorter t_end)",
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
        """Ensemble size, seed, recording, and a lattice that can hold energy."""
        if self.realizations < 1:
            _fail("realizations", self.realizations, "must be >= 1")
        if self.seed < 0:
            _fail("seed", self.seed, "must be >= 0")
        if self.record_interval <= 0:
            _fail("record_interval", self.record_interval, "must be > 0")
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
            room = n if self.bc == "fixed" else n + 2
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
    def n_blocks(self) -> int:
        """Blocks per realization: N or L*L."""
        return self.size**self.dim

    @property
    def n_springs(self) -> int:
        """Springs of nonzero rest length per realization (wall springs included)."""
        n = self.size
        if self.bc == "periodic":
            per_line = n if n >= 2 else 0
        elif self.bc == "fixed":
            per_line = n + 1
        else:
            per_line = n - 1
        return per_line * n ** (self.dim - 1) * self.dim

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
        data = dataclasses.asdict(self)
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
    def from_toml(cls, path: str | Path) -> Scene:
        """Load a scene from a TOML file (top-level keys, or a ``[scene]`` table).

        A relative ``initial_file`` is resolved against the TOML file's folder.
        Raises ``ValueError`` for malformed TOML or bad values, ``FileNotFoundError``
        when the file is missing.
        """
        path = Path(path)
        data = read_toml(path)
        if not data:
            raise ValueError(
                f"{path}: empty scene file (no fields); leave the file out "
                f"to run the default scene"
            )
        if "scene" in data and isinstance(data["scene"], dict):
            data = data["scene"]
        else:
            # Other tables (``[render]``: what to picture) belong to other readers.
            data = {k: v for k, v in data.items() if not isinstance(v, dict)}
        if data.get("initial_file") and not Path(data["initial_file"]).is_absolute():
            data = dict(data, initial_file=str(path.parent / data["initial_file"]))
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
