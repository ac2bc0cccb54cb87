"""taichi-slider: energy-conserving slider-block lattices (Morein & Turcotte 1998).

Importing the package has no side effects: call :func:`init` (or let
:func:`simulate` do it) to start Taichi.
"""

import os as _os

# Quiet by default: Taichi prints a banner when it is imported unless told not to
# (the user's own setting of the variable wins).
_os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "0")
# ... and, in a notebook, a "Graphical python shell detected" line: that is Taichi
# rerouting the print() of kernels (ours never print) into the notebook.
_os.environ.setdefault("TI_ENABLE_PYBUF", "0")

from ._version import __version__
from .checkdt import check_dt
from .live.notebook import view
from .model.initial import State, initial_state, mode_frequency, mode_shape
from .model.methods import METHODS
from .model.scene import INTEGRATOR_NOTES, Scene, stability_limit
from .run.record import UntilSteady
from .run.result import Run
from .run.simulate import AccuracyWarning, simulate
from .solvers.protocol import SimulationError, Solver
from .solvers.reference import ReferenceEngine
from .solvers.registry import SOLVERS, make_engine
from .solvers.taichi.engine import Engine
from .solvers.taichi.runtime import init

__all__ = [
    "INTEGRATOR_NOTES",
    "METHODS",
    "SOLVERS",
    "AccuracyWarning",
    "Engine",
    "ReferenceEngine",
    "Run",
    "Scene",
    "SimulationError",
    "Solver",
    "State",
    "UntilSteady",
    "__version__",
    "check_dt",
    "init",
    "initial_state",
    "make_engine",
    "mode_frequency",
    "mode_shape",
    "simulate",
    "stability_limit",
    "view",
]
