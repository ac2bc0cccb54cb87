"""What the benchmarks share: the machine's description, a stopwatch, and A/B rounds.

The benches import it as ``common`` (``bench/`` is the script's folder, so it is on
``sys.path`` when a bench runs as ``python bench/NAME.py``).  The provenance of a
simulation run is the library's (:func:`taichi_slider.run.simulate.provenance`); this is the
benches' own.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable
from typing import Any


def machine() -> str:
    """The machine in one line: ``"x86_64 2 cpus"``, plus the processor's name where
    the platform reports one (``"x86_64 16 cpus, Intel64 Family 6 ..."``)."""
    processor = platform.processor()
    return f"{platform.machine()} {os.cpu_count()} cpus" + (
        f", {processor}" if processor else ""
    )


def machine_info(**extra: Any) -> dict[str, Any]:
    """The machine and the software versions a timing depends on.

    Parameters
    ----------
    **extra
        Further entries (backend, thread count, other packages' versions), placed
        after ``machine`` and before the versions.

    Returns
    -------
    dict
        ``machine`` (:func:`machine`), the ``extra`` entries, then ``python``,
        ``taichi``, ``numpy`` and ``taichi_slider`` versions.
    """
    import numpy as np
    import taichi as ti

    import taichi_slider as ts

    return {
        "machine": machine(),
        **extra,
        "python": platform.python_version(),
        "taichi": ".".join(map(str, ti.__version__)),
        "numpy": np.__version__,
        "taichi_slider": ts.__version__,
    }


class Stopwatch:
    """Wall-clock seconds of a ``with`` block (:func:`time.perf_counter`).

    >>> with Stopwatch() as watch:
    ...     work()
    >>> watch.seconds
    """

    seconds: float = 0.0

    def __enter__(self) -> Stopwatch:
        self._start = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self._start


def interleaved(
    measures: dict[str, Callable[[], float]], rounds: int
) -> dict[str, list[float]]:
    """Run each measurement once per round, in turn (A B A B ...), so that slow
    drifts of the machine fall on all of them alike.

    Parameters
    ----------
    measures : dict of str to callable
        Name to a function returning one measurement (a rate, seconds...).
    rounds : int
        Rounds; each calls every function once, in the dict's order.

    Returns
    -------
    dict of str to list of float
        Per name, its ``rounds`` measurements in the order taken (reduce them with
        ``max`` for the best rate, ``min`` for the best time).
    """
    out: dict[str, list[float]] = {name: [] for name in measures}
    for _ in range(rounds):
        for name, measure in measures.items():
            out[name].append(measure())
    return out
