"""The one lock every writer of an output holds (``.<name>.lock``, ``flock``)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

from .outputs import _HELD, OutputLocked, check_replaceable, lock_file


class OutputLock:
    """The lock of an output: ``.<name>.lock`` beside it, one writer at a time.

    The file holds the holder's pid and is locked with ``flock`` (released by the
    kernel when the holder dies, so a stale file never blocks); a second process is
    refused at once with :class:`OutputLocked`, naming the holder's pid.  The file
    is never unlinked: a process that opened it before would otherwise hold a lock
    on a file that no longer stands for the output while a third takes a new one.
    """

    def __init__(self, path: str | os.PathLike):
        self.output = Path(path)
        self.path = lock_file(self.output)
        self._fd: int | None = None

    def acquire(self) -> OutputLock:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        check_replaceable(self.path)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            raise OutputLocked(
                f"{self.output} is being written by another taichi-slider process "
                f"(pid {self._holder()}, lock {self.path}): wait for it, or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        _HELD.add(os.path.abspath(self.path))
        return self

    def _holder(self) -> str:
        try:
            return self.path.read_text().strip() or "unknown"
        except OSError:
            return "unknown"

    def release(self) -> None:
        if self._fd is None:
            return
        _HELD.discard(os.path.abspath(self.path))
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


__all__ = ["OutputLock"]
