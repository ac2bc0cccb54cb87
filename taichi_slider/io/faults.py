"""A testing aid: faults injected where outputs are written and renamed
(docs/RELIABILITY.md, the fault-injection harness); unset, nothing.
"""

from __future__ import annotations

import errno
import os
import signal


def _fault_setting(text: str) -> tuple[str, int] | None:
    """``TAICHI_SLIDER_FAULT`` parsed: None (unset), ``("count", 0)``, ``("kill",
    N)`` or ``("enospc", N)``."""
    if not text:
        return None
    mode, _, number = text.partition(":")
    if mode == "count" and not number:
        return mode, 0
    if mode in ("kill", "enospc") and number.isdigit() and int(number) > 0:
        return mode, int(number)
    raise ValueError(
        f"TAICHI_SLIDER_FAULT={text!r}: must be 'count', 'kill:N' or 'enospc:N' (N >= 1)"
    )


#: A testing aid (docs/RELIABILITY.md, the fault-injection harness), read once: unset,
#: :func:`fault_point` does nothing.
_FAULT = _fault_setting(os.environ.get("TAICHI_SLIDER_FAULT", ""))
_FAULTS_SEEN = 0


def fault_point(what: str, path: str | os.PathLike) -> None:
    """A point where an output is written or renamed (``what`` happens to ``path``
    next).  With ``TAICHI_SLIDER_FAULT`` unset, nothing.  Set, the points are
    counted (and listed in ``TAICHI_SLIDER_FAULT_LOG``, a file, if given):
    ``kill:N`` sends this process SIGKILL at the N-th, ``enospc:N`` raises
    ``OSError(ENOSPC)`` naming ``path`` there (unless the point is after a rename,
    ``renamed``); ``count`` only counts (the count on
    stderr at exit when no log is given)."""
    if _FAULT is not None:
        _inject(_FAULT, what, path)


def _inject(setting: tuple[str, int], what: str, path: str | os.PathLike) -> None:
    global _FAULTS_SEEN
    _FAULTS_SEEN += 1
    log = os.environ.get("TAICHI_SLIDER_FAULT_LOG")
    if log:
        with open(log, "a") as handle:
            handle.write(f"{_FAULTS_SEEN}\t{what}\t{os.fspath(path)}\n")
    elif _FAULTS_SEEN == 1 and setting[0] == "count":
        import atexit
        import sys

        atexit.register(
            lambda: print(f"taichi-slider: fault points: {_FAULTS_SEEN}", file=sys.stderr)
        )
    mode, number = setting
    if mode == "count" or _FAULTS_SEEN != number or (mode, what) == ("enospc", "renamed"):
        return  # a disk cannot be full once the rename is done
    if mode == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), os.fspath(path))


__all__ = ["fault_point"]
