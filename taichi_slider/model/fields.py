"""The scene's fields, declared once.

One row per :class:`~taichi_slider.model.scene.Scene` field: its type, unit, default,
allowed values (choices or a simple range) and one line of help.  Everything else
that describes a field is derived from this table: ``Scene``'s validation of types,
choices and simple ranges (the rules between fields stay methods of ``Scene``) and
its docstring, the command line's flags and their help, the labelled data's
attributes (:data:`taichi_slider.run.labelled.SCENE_ATTRS`) and the site's field
table (:func:`markdown_table`, rendered into docs/site/scene-fields.md).

Units are the model's scaled ones (docs/MODEL.md, eq. 5): time in ``sqrt(m/k)``,
displacement in ``f_s/k``, velocity in ``f_s/sqrt(k m)``, energy in ``f_s^2/k``;
``1`` marks a pure number, and words have no unit.

Taichi-free: importing it starts nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .checks import Checks, is_int, is_number
from .methods import ACCURACY_LEVELS, DEFAULT_ACCURACY, METHODS

TIME = "sqrt(m/k)"
DISPLACEMENT = "f_s/k"
VELOCITY = "f_s/sqrt(k m)"
ENERGY = "f_s^2/k"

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
#: When a run that starts with verlet or rk4 hands over to the exact solver, besides
#: a time (``exact_from``): once the stuck fraction is steady (docs/STEADY.md).
SWITCH_WORDS = ("steady",)
#: Seeds are below 2^31: sweep tables and labelled data (``results.nc``) hold them
#: as 32-bit integers.
MAX_SEED = 2**31


class _FromLevel:
    """Marks a field left to the accuracy level (``Scene.accuracy``)."""

    def __repr__(self) -> str:
        return "<from the accuracy level>"


FROM_LEVEL: Any = _FromLevel()


class NumberOr:
    """The kind of a field that holds a number or one of a few words (``exact_from``:
    a time, or ``"steady"``).

    Called on a flag's text it gives the number the text reads as, or else the text
    unchanged, for the field's check to refuse with its message (so that a bad value
    on the command line reads as one from a file).  ``__name__`` is the type the
    ``Scene`` attribute is annotated with (``float | str``).
    """

    def __init__(self, *words: str) -> None:
        self.words = words
        self.__name__ = "float | str"
        self.text = "a number or " + " or ".join(repr(w) for w in words)

    def __call__(self, value: Any) -> Any:
        if isinstance(value, str) and value in self.words:
            return value
        try:
            return float(value)
        except (TypeError, ValueError):
            return value

    def __repr__(self) -> str:
        return f"NumberOr{self.words!r}"


#: Where a field's flag is offered: every command that takes a scene, or only
#: those that record a series (``run``, ``check-dt``).
EVERY_SCENE_COMMAND = "scene"
RECORDING_COMMANDS = "record"


@dataclass(frozen=True)
class Field:
    """One scene field.

    Attributes
    ----------
    name : str
        The ``Scene`` attribute, TOML key and sweep axis; its flag is ``--name``
        with ``-`` for ``_``.
    kind : {int, float, str} or NumberOr
        Type of a value (ints are accepted where floats are meant; a bool is
        never a number); a :class:`NumberOr`: a number (checked as a float field
        is) or one of its words.
    default : object
        Value when no source gives one; :data:`FROM_LEVEL` for the fields an
        accuracy level fills in.
    help : str
        One line: the flag's ``--help``, the labelled description, the field
        table's meaning.
    long_name : str
        Short label of plots and labelled data (default: the name).
    unit : str
        Unit (``1`` a pure number, ``""`` a word or choice).
    choices : tuple
        The allowed values (empty: any value of ``kind`` within the range).
    choices_text : str
        How a message lists the choices (default: comma-separated).
    minimum : float or None
        Lower bound; strict where ``above``.
    above : bool
    below : float or None
        Strict upper bound.
    why : str
        Said after a range's message, in parentheses.
    rule : str
        The allowed values where another field decides them (checked by
        ``Scene``'s methods), for the documentation only.
    optional : bool
        ``None`` is allowed (the field unused).
    flag : str
        ``"scene"``: a flag of every command taking a scene; ``"record"``: of
        the commands that record a series; ``""``: no flag (TOML and Python only).
    group : str
        The ``--help`` group of the flag (``""``: the command's options).
    doc : str
        The paragraph of ``Scene``'s docstring (default: ``help``).
    """

    name: str
    kind: Any  # a type, or a NumberOr
    default: Any
    help: str
    long_name: str = ""
    unit: str = ""
    choices: tuple = ()
    choices_text: str = ""
    minimum: float | None = None
    above: bool = False
    below: float | None = None
    why: str = ""
    rule: str = ""
    optional: bool = False
    flag: str = EVERY_SCENE_COMMAND
    group: str = ""
    doc: str = ""

    @property
    def label(self) -> str:
        """``long_name``, or the name."""
        return self.long_name or self.name

    @property
    def range_text(self) -> str:
        """The simple range, as the messages and the field table say it (``""``: none)."""
        if self.minimum is None and self.below is None:
            return ""
        low = (
            f"{_bound(self.minimum)} {'<' if self.above else '<='} "
            if self.minimum is not None
            else ""
        )
        if self.below is None:
            return f"{'>' if self.above else '>='} {_bound(self.minimum)}"
        return f"{low}{self.name} < {_bound(self.below)}"

    @property
    def allowed_text(self) -> str:
        """The allowed values in words: the choices, the range, or the rule."""
        if self.choices:
            return self.choices_text or ", ".join(map(str, self.choices))
        if isinstance(self.kind, NumberOr):
            return " or ".join([self.range_text or "a number", *map(repr, self.kind.words)])
        return self.range_text or self.rule

    def check(self, checks: Checks, value: Any) -> Any:
        """``value`` if it has this field's type, choices and range (a float for a
        float field); ``ValueError`` in ``checks``' form otherwise."""
        if value is None and self.optional:
            return None
        if self.choices:
            if not _has_kind(value, self.kind):  # True is not 1, nor 1.0
                checks.fail(self.name, value, f"allowed: {self.allowed_text}")
            checks.choice(self.name, value, self.choices, self.choices_text or None)
            return value
        if isinstance(self.kind, NumberOr):
            if isinstance(value, str) and value in self.kind.words:
                return value
            if not is_number(value):
                checks.fail(self.name, value, f"allowed: {self.allowed_text}")
            value = float(value)
        elif self.kind is float:
            if not is_number(value):
                checks.fail(self.name, value, "must be a finite number")
            value = float(value)
        elif not _has_kind(value, self.kind):
            what = "an integer" if self.kind is int else "a string"
            checks.fail(self.name, value, f"must be {what}")
        self._check_range(checks, value)
        return value

    def _check_range(self, checks: Checks, value: Any) -> None:
        low_ok = self.minimum is None or (
            value > self.minimum if self.above else value >= self.minimum
        )
        high_ok = self.below is None or value < self.below
        if not (low_ok and high_ok):
            verb = "satisfy" if self.below is not None else "be"
            why = f" ({self.why})" if self.why else ""
            checks.fail(self.name, value, f"must {verb} {self.range_text}{why}")


def _bound(value: float | None) -> str:
    """A bound as the messages write it: an int in full, a float in ``%g``."""
    return str(value) if is_int(value) else f"{value:g}"


def _has_kind(value: Any, kind: type) -> bool:
    if kind is int:
        return is_int(value)
    if kind is float:
        return is_number(value)
    return isinstance(value, kind)


def _field(*args: Any, **kwargs: Any) -> tuple[str, Field]:
    f = Field(*args, **kwargs)
    return f.name, f


RULES_GROUP = "the paper's rules read otherwise (to measure against; docs/LONG_TIME.md)"

#: The scene's fields, in ``Scene``'s order (that of its records).
FIELDS: dict[str, Field] = dict(
    (
        _field(
            "dim",
            int,
            1,
            "1: chain of N blocks, 2: L x L square array",
            "dimension",
            "1",
            choices=(1, 2),
            choices_text="1 (chain) or 2 (square array)",
            doc="1 for a chain of ``size`` blocks, 2 for a ``size x size`` square array.",
        ),
        _field(
            "size",
            int,
            4096,
            "N blocks (1D) or L for L x L (2D)",
            "size",
            "1",
            minimum=1,
            doc="N (1D) or L (2D), at least 1.",
        ),
        _field(
            "bc",
            str,
            "periodic",
            "boundary: periodic, fixed (virtual neighbour at X = 0) or free (no spring)",
            "boundary",
            choices=BOUNDARIES,
            doc="Boundary: the lattice wraps; a virtual neighbour at ``X = 0`` beyond "
            "each edge (the paper's Fig. 1); or no spring beyond the edge.",
        ),
        _field(
            "mu",
            float,
            2.0,
            "energy per block at T = 0 (eq. 10)",
            "μ",
            ENERGY,
            minimum=0.0,
            above=True,
            why="energy per block",
            doc="Energy per block at ``T = 0`` (eq. 10; eq. 22), all of it in the "
            "springs.  Must be > 0.",
        ),
        _field(
            "dt",
            float,
            FROM_LEVEL,
            "time step",
            "dt",
            TIME,
            rule="0 < dt < the integrator's stability limit",
            doc="Time step (nondimensional time, eq. 5), ``0 < dt < "
            "stability_limit``.  Default: the accuracy level's (figure, 1D: 0.025).",
        ),
        _field(
            "t_end",
            float,
            1000.0,
            "final time",
            "T_end",
            TIME,
            rule=">= dt",
            doc="Final time; the run takes ``round(t_end / dt)`` steps. ``t_end >= dt``.",
        ),
        _field(
            "realizations",
            int,
            1,
            "ensemble size R: realizations run together",
            "R",
            "1",
            minimum=1,
            doc="Ensemble size R: independent initial states advanced together.",
        ),
        _field(
            "seed",
            int,
            0,
            "realization r draws from numpy.random.default_rng([seed, r])",
            "seed",
            "1",
            minimum=0,
            below=MAX_SEED,
            why="a seed is recorded as a 32-bit integer",
            doc="Seed of the initial states (realization ``r`` uses ``[seed, r]``), "
            f"``0 <= seed < {MAX_SEED}``.",
        ),
        _field(
            "integrator",
            str,
            FROM_LEVEL,
            "time-stepping scheme: verlet, rk4 or exact (semianalytical, event driven)",
            "integrator",
            choices=INTEGRATORS,
            doc="Time-stepping scheme; both locate the turning point inside the "
            "step.  ``exact``: the semianalytical event-driven solver "
            "(:mod:`taichi_slider.solvers.exact.plain`), float64 only, no plate or "
            "friction; ``dt`` is then only the unit of recording.  Default: the "
            "accuracy level's (figure: verlet).",
        ),
        _field(
            "dtype",
            str,
            FROM_LEVEL,
            "precision of the state: f32 or f64 (energies always summed in f64)",
            "dtype",
            choices=DTYPES,
            doc="Precision of the state. Energies are accumulated in f64 regardless. "
            "Default: the accuracy level's (f64).",
        ),
        _field(
            "initial",
            str,
            "random",
            "initial condition: random (docs/MODEL.md's), mode (exact normal mode) or file",
            "initial condition",
            choices=INITIAL_CONDITIONS,
            flag="",
            doc="``random``: docs/MODEL.md's default (Gaussian X scaled to spring "
            "energy ``N * mu``, V = 0, blocks with ``|F| > 1`` slipping). ``mode``: "
            "the exact normal mode of a cluster of ``mode_size`` blocks (1D) or of a "
            "``mode_size x mode_size`` patch (2D) among stuck blocks at ``X = 0`` "
            "(``mu`` is then unused). ``file``: arrays ``x`` (and optionally ``v``, "
            "``slipping``) from the ``.npz``/``.npy`` file ``initial_file``.",
        ),
        _field(
            "mode_size",
            int,
            None,
            "cluster size n (2D: patch side m) of initial = mode",
            "mode size",
            "1",
            optional=True,
            rule=">= 1, with initial = mode",
            flag="",
            doc='Cluster size n (1D) or patch side m (2D) for ``initial = "mode"``.',
        ),
        _field(
            "mode_index",
            int,
            None,
            "mode number l (2D: p = q) of initial = mode; default n, the highest",
            "mode index",
            "1",
            optional=True,
            rule="1 .. mode_size",
            flag="",
            doc="Mode number l (1D) or p = q (2D), ``1 <= l <= n``; default the "
            "highest, n.",
        ),
        _field(
            "mode_amplitude",
            float,
            None,
            "amplitude of the mode; default C_n = 1/(2 sin(pi/(n+1)))",
            "mode amplitude",
            DISPLACEMENT,
            optional=True,
            rule="nonzero",
            flag="",
            doc="Amplitude; default docs/MODEL.md's ``C_n = 1/(2 sin(pi/(n+1)))``.",
        ),
        _field(
            "initial_file",
            str,
            None,
            ".npy (x) or .npz (x, v, slipping) file of initial = file",
            "initial file",
            optional=True,
            rule="a path, with initial = file",
            flag="",
            doc='Path of the initial state for ``initial = "file"``.',
        ),
        _field(
            "record_interval",
            float,
            1.0,
            "time between recorded samples",
            "record interval",
            TIME,
            minimum=0.0,
            above=True,
            flag=RECORDING_COMMANDS,
            doc="Time between recorded samples of stuck fraction and energy; rounded "
            "to a whole number of steps (at least one).",
        ),
        _field(
            "k_plate",
            float,
            0.0,
            "driver-plate spring stiffness (0: no plate; docs/EXTENSIONS.md)",
            "k_plate",
            "k",
            minimum=0.0,
            why="a spring stiffness; 0: no plate",
            doc="Driver plate (off at 0, the default): every block is tied to the "
            "plate by a spring of stiffness ``k_plate`` (nondimensional, in units of "
            "the lattice springs); the plate is at ``X_p = v_plate * T``.  Adds the "
            "force ``-k_plate (X_i - X_p)``.  ``>= 0``.",
        ),
        _field(
            "v_plate",
            float,
            0.0,
            "plate velocity",
            "v_plate",
            VELOCITY,
            rule="0 unless k_plate > 0",
            doc="Plate velocity; nonzero only with ``k_plate > 0``.",
        ),
        _field(
            "f_dynamic",
            float,
            0.0,
            "dynamic friction, 0 <= f < 1 (0: none; docs/EXTENSIONS.md)",
            "f_dynamic",
            "f_s",
            minimum=0.0,
            below=1.0,
            why="below the static threshold; 0: no dynamic friction",
            doc="Dynamic friction (off at 0, the default): a slipping block feels a "
            "force of magnitude ``f_dynamic`` against its velocity; ``0 <= f_dynamic "
            "< 1`` (below the static threshold).  See docs/EXTENSIONS.md.",
        ),
        _field(
            "accuracy",
            str,
            DEFAULT_ACCURACY,
            "accuracy level: sets integrator, dtype and dt where no source gives them",
            "accuracy",
            choices=tuple(ACCURACY_LEVELS),
            doc="Named accuracy level "
            "(:data:`taichi_slider.model.methods.ACCURACY_LEVELS`): sets "
            "``integrator``, ``dtype`` and ``dt`` where no source gives them "
            "(explicit values win; :attr:`accuracy_report` says which did).  ``dt`` "
            "follows ``dt * omega_max`` of the level, so 2D lattices and plates get "
            "smaller steps.  Default ``figure``.",
        ),
        _field(
            "stick_rule",
            str,
            "turning-point",
            "turning-point (default) or naive: V = 0 at the step's end, the paper's MD",
            "stick rule",
            choices=STICK_RULES,
            group=RULES_GROUP,
            doc="``turning-point`` (docs/MODEL.md): a block whose velocity passed "
            "through zero sticks if the force at the turning point is below 1, at "
            "the turning point's displacement.  ``naive``: the paper's MD rule as "
            "printed, ``V = 0`` where the block is at the end of the step, if "
            "``|F| < 1`` there (loses energy of order dt^2 per event); offered to "
            "measure against.",
        ),
        _field(
            "threshold",
            str,
            "absolute",
            "absolute (default): |F| vs 1; signed: F < 1 sticks, F > 1 slips, as printed",
            "threshold",
            choices=THRESHOLDS,
            group=RULES_GROUP,
            doc="``absolute`` (docs/MODEL.md): ``|F| < 1`` sticks, ``|F| > 1`` "
            "slips.  ``signed``: the paper's eqs. 8-9 as printed, ``F < 1`` sticks "
            "and ``F > 1`` slips (a block pushed to negative ``F`` never slips); "
            "offered to measure against.",
        ),
        _field(
            "random_distribution",
            str,
            "gaussian",
            "the random start's displacements before scaling to mu (default gaussian)",
            "random distribution",
            choices=RANDOM_DISTRIBUTIONS,
            group=RULES_GROUP,
            doc="Distribution of the i.i.d. displacements of ``initial = "
            '"random"`` before they are scaled to ``mu``: standard normal '
            "(docs/MODEL.md) or uniform on ``[-1, 1]``.",
        ),
        _field(
            "exact_from",
            NumberOr(*SWITCH_WORDS),
            None,
            "hand over from verlet/rk4 to the exact solver at this time, or once "
            "the stuck fraction is steady (1D; 2D's exact solver is slow)",
            "exact from",
            TIME,
            minimum=0.0,
            optional=True,
            doc="The hybrid (off by default): the scene's ``integrator`` (verlet or "
            "rk4, float64) runs from the start to this time, the exact event-driven "
            "solver from the state there on (:mod:`taichi_slider.solvers.hybrid`); "
            '``"steady"``: once the integrator\'s stuck fraction passes '
            "docs/STEADY.md's criterion (window 2000, 0.01 per decade), measured "
            "inside the solver at every ``record_interval``.  It keeps the bias of "
            "the time step's transient (``Cs_f`` 0.006 low at ``mu = 2`` with "
            "verlet dt 0.05 to T = 8000; docs/REPRODUCTION.md).  The exact solver's "
            "compiled loop is 1D; in 2D it runs in numpy, far slower.",
        ),
    )
)

#: The fields an accuracy level fills in where no source gives them.
LEVEL_FIELDS = tuple(n for n, f in FIELDS.items() if f.default is FROM_LEVEL)

#: Fields added after scenes were first recorded (checkpoints, sweep.json): absent in
#: an older record, they are their defaults (``Scene.same_as``).
ADDED = ("stick_rule", "threshold", "random_distribution", "exact_from")


def default(name: str) -> Any:
    """The default of field ``name`` (for ``Scene``'s class body)."""
    return FIELDS[name].default


def _type_text(f: Field) -> str:
    """The numpydoc type of a field: ``int``, ``{"f32", "f64"}``, ``int or None``."""
    if f.choices:
        text = "{" + ", ".join(repr(c).replace("'", '"') for c in f.choices) + "}"
    elif isinstance(f.kind, NumberOr):
        text = "float or {" + ", ".join(f'"{w}"' for w in f.kind.words) + "}"
    else:
        text = f.kind.__name__
    return f"{text} or None" if f.optional else text


def numpydoc_parameters(fields: Mapping[str, Field] | None = None) -> str:
    """The ``Parameters`` section of ``Scene``'s docstring, one entry per field."""
    import textwrap

    lines = ["Parameters", "----------"]
    for f in (FIELDS if fields is None else fields).values():
        lines.append(f"{f.name} : {_type_text(f)}")
        lines += textwrap.wrap(
            f.doc or f.help, 80, initial_indent="    ", subsequent_indent="    "
        )
    return "\n".join(lines) + "\n"


def _default_text(f: Field) -> str:
    if f.default is FROM_LEVEL:
        return "the accuracy level's"
    if f.default is None:
        return "-"
    return f"{f.default:g}" if isinstance(f.default, float) else str(f.default)


def markdown_table(fields: Mapping[str, Field] | None = None) -> str:
    """The table of scene fields, in Markdown (one row per field): the site's
    docs/site/scene-fields.md renders it."""
    rows = [
        "| field | meaning | unit | allowed | default |",
        "| --- | --- | --- | --- | --- |",
    ]
    for f in (FIELDS if fields is None else fields).values():
        unit = f"`{f.unit}`" if f.unit and f.unit != "1" else "-"
        allowed = (
            ", ".join(f"`{c}`" for c in f.choices) if f.choices else f.allowed_text or "-"
        )
        cells = (f"`{f.name}`", f.help, unit, allowed, _default_text(f))
        # A bar inside a cell would end it.
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(rows) + "\n"


def labelled_attrs(f: Field) -> dict[str, str]:
    """CF-style attributes of a field as a sweep axis or coordinate: ``units`` (not
    for words and choices without one), ``long_name``, ``description``."""
    units = {"units": f.unit} if f.unit else {}
    return {**units, "long_name": f.label, "description": f.help}


__all__ = [
    "ADDED",
    "BOUNDARIES",
    "DTYPES",
    "FIELDS",
    "FROM_LEVEL",
    "INITIAL_CONDITIONS",
    "INTEGRATORS",
    "LEVEL_FIELDS",
    "MAX_SEED",
    "RANDOM_DISTRIBUTIONS",
    "STICK_RULES",
    "SWITCH_WORDS",
    "THRESHOLDS",
    "Field",
    "NumberOr",
    "default",
    "labelled_attrs",
    "markdown_table",
    "numpydoc_parameters",
]
