"""Runs on other processes: a local spawn pool whose workers end with this process,
or a Dask distributed client (:mod:`taichi_slider.sweep`'s executors).

A task is any picklable object and ``work`` a module-level function of it (so that
it pickles by name); ``finished`` is called here with each result as it comes.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["WorkersLost", "init_worker", "run_on_dask", "run_on_pool"]


class WorkersLost(RuntimeError):
    """The processes running the points went away: a pool worker died (SIGKILL, the
    out-of-memory killer), or the Dask scheduler or its connection was lost.  One
    line naming what happened; the finished points stay."""


def init_worker(arch: str, parent: int) -> None:
    """A pool worker: ends with its parent (any signal, even SIGKILL), leaves Ctrl-C
    to the parent, prints warnings in one line, and starts Taichi."""
    from ..io.outputs import one_line_warnings
    from ..solvers.taichi.runtime import ensure_initialized

    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    one_line_warnings()
    ensure_initialized(arch)


def _die_with_parent(parent: int) -> None:
    """End this process when ``parent`` does: the kernel's parent-death signal where
    Linux has it, and a watchdog thread everywhere (it sees the parent change)."""
    import threading

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the watchdog alone
        pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="taichi-slider-watchdog").start()


def run_on_dask(
    work: Callable[[Any], dict],
    tasks: Sequence[Any],
    keys: Sequence[str],
    client: Any,
    finished: Callable[[dict], None],
) -> None:
    """Every task as a Dask future named by ``keys``; all cancelled if one fails or
    this process is interrupted."""
    from concurrent.futures import CancelledError

    from dask.distributed import as_completed
    from distributed import KilledWorker
    from distributed.comm.core import CommClosedError

    futures = client.map(work, tasks, pure=False, key=list(keys))
    try:
        for future in as_completed(futures):
            finished(future.result())
    except BaseException as error:
        with contextlib.suppress(Exception):  # the scheduler may be gone already
            client.cancel(futures)
        if isinstance(error, (CancelledError, CommClosedError)):
            raise WorkersLost(
                f"the Dask scheduler went away or cancelled the points ({_one_line(error)})"
            ) from None
        if isinstance(error, KilledWorker):
            raise WorkersLost(
                f"a point killed every Dask worker that ran it (out of memory?): "
                f"{_one_line(error)}"
            ) from None
        raise


def run_on_pool(
    work: Callable[[Any], dict],
    tasks: Sequence[Any],
    workers: int,
    arch: str,
    finished: Callable[[dict], None],
) -> None:
    """Every task on a local spawn pool of ``workers`` processes (Taichi started on
    ``arch`` in each) whose workers end with this process."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        workers, mp_context=context, initializer=init_worker, initargs=(arch, os.getpid())
    )
    futures = [pool.submit(work, t) for t in tasks]
    # The workers, kept here: a broken pool forgets them.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    try:
        for future in as_completed(futures):
            finished(future.result())
    except BaseException as error:
        dead = _dead_workers(processes)
        pool.shutdown(wait=False, cancel_futures=True)
        for child in multiprocessing.active_children():
            child.terminate()
        for child in multiprocessing.active_children():
            child.join(timeout=10)
        if isinstance(error, BrokenProcessPool):
            how = dead or "ended abruptly (killed, or out of memory?)"
            raise WorkersLost(
                f"a worker process of the pool {how}; the other workers were stopped"
            ) from None
        raise
    pool.shutdown(wait=True)


def _dead_workers(processes: list) -> str:
    """How the pool's dead workers ended, in words (``(pid N) was killed by
    SIGKILL``), or '' where that is not known; those the broken pool stopped itself
    (SIGTERM) left out."""
    said = []
    for process in processes:
        code = getattr(process, "exitcode", None)
        if code is None or code == -signal.SIGTERM:
            continue
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = f"signal {-code}"
            said.append(f"(pid {process.pid}) was killed by {name}")
        elif code:
            said.append(f"(pid {process.pid}) exited with status {code}")
    return ", ".join(said)


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__
