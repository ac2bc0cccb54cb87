"""Progress bars and messages: labelled tqdm bars that suit a terminal and a notebook.

In a Jupyter kernel with ``ipywidgets`` installed a bar is tqdm's widget
(``tqdm.auto``); everywhere else, and in a notebook without ``ipywidgets``, it is
tqdm's plain text bar, without tqdm's "IProgress not found" warning.  Messages go
through :func:`write` (``tqdm.write``), above the bars rather than into them.

The package's messages are :mod:`logging` records of the ``taichi_slider`` logger;
the command line shows them through :class:`TqdmHandler` (``-q`` hides them and the
bars, ``-v`` adds the DEBUG ones).  Importing this module imports nothing else.
"""

from __future__ import annotations

import importlib.util
import logging
import sys
import warnings
from typing import Any

__all__ = ["TqdmHandler", "bar", "tqdm_class", "write"]


def tqdm_class() -> Any:
    """The tqdm class to use here: ``tqdm.auto.tqdm`` where ``ipywidgets`` can be
    imported (the widget in a notebook, the text bar elsewhere), else
    ``tqdm.std.tqdm``.  Raises ``ImportError`` without tqdm (the ``cli`` extra)."""
    try:
        widgets = importlib.util.find_spec("ipywidgets") is not None
    except ValueError:  # a module without a spec
        widgets = False
    if not widgets:
        from tqdm.std import tqdm

        _quiet_autonotebook()
        return tqdm
    from tqdm.auto import tqdm

    return tqdm


def _quiet_autonotebook() -> None:
    """Import ``tqdm.autonotebook`` with its "IProgress not found" warning silenced,
    so that a later ``tqdm.auto`` import (ours or the user's) finds the plain bar
    without printing it.  A no-op where it is imported already."""
    if "tqdm.autonotebook" in sys.modules:
        return
    from tqdm.std import TqdmExperimentalWarning, TqdmWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TqdmWarning)
        warnings.simplefilter("ignore", TqdmExperimentalWarning)
        import tqdm.autonotebook  # noqa: F401


def bar(
    total: float,
    *,
    desc: str | None = None,
    unit: str = "step",
    enabled: bool = True,
    leave: bool = True,
) -> Any:
    """A progress bar on stderr, or None (``enabled`` false, or tqdm missing: then
    one line says how to get one).

    Parameters
    ----------
    total : float
        Count at completion (steps, points, frames).
    desc : str, optional
        Label shown before the bar (a scene's or a sweep's name).
    unit : str
        What is counted, shown in the rate (``step/s``, ``point/s``).
    enabled : bool
        False gives None (no bar).
    leave : bool
        Keep the finished bar on screen.

    Returns
    -------
    tqdm or None
    """
    if not enabled:
        return None
    try:
        cls = tqdm_class()
    except ImportError:  # pragma: no cover - tqdm is in the cli extra
        print("(install tqdm, or taichi-slider[cli], for a progress bar)", file=sys.stderr)
        return None
    return cls(
        total=total,
        desc=desc,
        unit=unit,
        unit_scale=unit == "step",
        dynamic_ncols=True,
        leave=leave,
        file=sys.stderr,
    )


def write(line: str) -> None:
    """Print ``line`` on stderr above any progress bar (``tqdm.write``; a plain print
    without tqdm)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is in the cli extra
        print(line, file=sys.stderr)
        return
    tqdm.write(line, file=sys.stderr)


class TqdmHandler(logging.Handler):
    """A logging handler that writes each record in one line through :func:`write`
    (stderr, looked up when the record is written, above the progress bars)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            write(" ".join(self.format(record).split()))
        except Exception:  # pragma: no cover - logging's own convention
            self.handleError(record)
