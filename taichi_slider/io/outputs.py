"""Safe outputs: what may be replaced, atomic replacement, locks, damaged files.

The rules every front door (``run``, ``render``, ``sweep``) follows, so that a user's
data is never lost (docs/RELIABILITY.md lists the cases tried):

* An existing output is refused before any work starts, unless the caller asked to
  overwrite it; and even then only an output *of ours* is replaced: a run directory
  (recognised by its files), a sweep directory, or a picture that carries our
  provenance.  Never ``.``, a parent of the working folder, a folder of the user's,
  a plain file, or a symbolic link (nor its target).
* A replacement is atomic: the new output is complete before the old one goes.
* Temporaries are named ``.<name>.tmp-<pid>...``; those of dead processes are removed.
* One process at a time writes an output: a lock file beside it names the holder.
* A damaged or inconsistent file is set aside (renamed ``<name>.damaged-<stamp>``),
  never deleted, and named in one warning line.
"""

from __future__ import annotations

import datetime as _dt
import errno
import json
import math
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: The files of a saved run (:meth:`taichi_slider.Run.save`).
RUN_FILES = ("summary.json", "series.npz", "state.npz")
#: What a sweep directory holds (:func:`taichi_slider.sweep.run_sweep`).
SWEEP_MARKER = "sweep.json"
SWEEP_ENTRIES = {
    "sweep.json",
    "points",
    "checkpoints",
    "results.csv",
    "results.nc",
    "cs_f.png",
    "cluster_size.png",
}

_TMP = re.compile(r"^\.(?P<name>.+)\.(?:tmp|old)-(?P<pid>\d+)")


class OutputError(ValueError):
    """An output that may not be written or replaced: one line, exit status 2."""


class OutputExists(OutputError, FileExistsError):
    """The output exists and the caller did not ask to replace it."""


class OutputLocked(OutputError):
    """Another live process holds the output's lock."""


# ---------------------------------------------------------------------- recognition
def is_run_dir(path: Path) -> bool:
    """Whether ``path`` is a run directory of ours: a real directory (no link) holding
    exactly the run files (``summary.json`` naming a scene, ``series.npz``,
    ``state.npz``) and nothing else but hidden files of ours."""
    if path.is_symlink() or not path.is_dir():
        return False
    names = {p.name for p in path.iterdir()}
    if not set(RUN_FILES) <= names or names - set(RUN_FILES):
        return False
    return _json_has(path / "summary.json", "scene")


def is_sweep_dir(path: Path) -> bool:
    """Whether ``path`` is a sweep directory of ours: ``sweep.json`` naming its points,
    and nothing but what a sweep writes."""
    if path.is_symlink() or not path.is_dir():
        return False
    names = {p.name for p in path.iterdir() if not p.name.startswith(".")}
    if not names or not names <= SWEEP_ENTRIES:
        return False
    if SWEEP_MARKER in names:
        return _json_has(path / SWEEP_MARKER, "points")
    return (path / "points").is_dir()  # a sweep interrupted before it wrote sweep.json


def is_our_picture(path: Path) -> bool:
    """Whether ``path`` is a picture that :mod:`taichi_slider.render` wrote: a PNG with
    our text chunk, or a GIF / MP4 with our ``.json`` sidecar."""
    if path.is_symlink() or not path.is_file():
        return False
    if path.suffix.lower() == ".png":
        try:
            from PIL import Image

            with Image.open(path) as image:
                return "taichi-slider" in image.info
        except Exception:  # not an image, or an unreadable one: not ours to replace
            return False
    return _json_has(Path(str(path) + ".json"), "scene")


def _json_has(path: Path, key: str) -> bool:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and key in data


# ---------------------------------------------------------------------- checks
def protected(path: Path) -> str | None:
    """Why ``path`` may never be replaced or removed, or None."""
    if path.is_symlink():
        return "is a symbolic link (give the folder or file itself)"
    resolved = path.resolve()
    cwd = Path.cwd().resolve()
    if resolved == cwd:
        return "is the working folder"
    if resolved in cwd.parents:
        return "is a parent of the working folder"
    if resolved == Path.home().resolve() or resolved == Path(resolved.anchor):
        return "is the home or root folder"
    return None


def check_output(path: str | os.PathLike, *, overwrite: bool, kind: str) -> Path:
    """Check that ``path`` may be written, before any work starts.

    Parameters
    ----------
    path : path
        The output: a run or sweep directory, or a picture file.
    overwrite : bool
        Whether the caller asked to replace an existing output.
    kind : {"run", "sweep", "picture"}
        What will be written; an existing output is replaced only if it is of this
        kind and ours.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        One line naming the path and the reason.
    """
    path = Path(path)
    why = protected(path)
    if why:
        raise OutputError(f"{path} {why}: refusing to write there")
    if not path.exists():
        parent = path.parent if str(path.parent) else Path(".")
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"{path}: {parent} is not a folder")
        return path
    recognise: dict[str, Callable[[Path], bool]] = {
        "run": is_run_dir,
        "sweep": is_sweep_dir,
        "picture": is_our_picture,
    }
    if kind in ("run", "sweep") and path.is_dir() and not any(path.iterdir()):
        return path  # an empty folder: nothing to lose
    if kind == "picture" and path.is_dir():
        raise OutputError(f"{path} is a folder: give a file name (.png, .gif, .mp4)")
    if kind in ("run", "sweep") and not path.is_dir():
        raise OutputError(f"{path} is a file, not a {kind} folder: refusing to replace it")
    if kind == "sweep" and is_sweep_dir(path):
        return path  # resumed or replaced by the sweep itself
    if not overwrite:
        raise OutputExists(f"{path} exists (use --overwrite to replace it)")
    if not recognise[kind](path):
        what = {
            "run": "a run directory of taichi-slider",
            "sweep": "a sweep directory of taichi-slider",
            "picture": "a picture written by taichi-slider",
        }[kind]
        raise OutputError(
            f"{path} exists and is not {what}: --overwrite replaces only "
            f"those; refusing to touch it"
        )
    return path


# ---------------------------------------------------------------------- writing
def temporary_sibling(path: Path, tag: str = "tmp") -> Path:
    """``.<name>.<tag>-<pid>`` beside ``path`` (removed if a dead process left it)."""
    return path.parent / f".{path.name}.{tag}-{os.getpid()}"


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` to a temporary sibling, then rename it into place."""
    tmp = temporary_sibling(path)
    try:
        tmp.write_text(text)
        os.replace(tmp, path)
    except BaseException:
        remove_path(tmp)
        raise


def replace_atomically(new: Path, path: Path) -> None:
    """Put the complete output ``new`` at ``path``; an old ``path`` goes only after.

    The old output is renamed aside, the new one renamed into place, then the old one
    removed; if the second rename fails the old one is put back.
    """
    if not path.exists() and not path.is_symlink():
        os.replace(new, path)
        return
    old = temporary_sibling(path, "old")
    os.replace(path, old)
    try:
        os.replace(new, path)
    except BaseException:
        os.replace(old, path)
        raise
    remove_path(old)


def remove_path(path: Path) -> None:
    """Remove a file or a directory tree (ours: temporaries and replaced outputs)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(folder: Path, name: str | None = None) -> list[Path]:
    """Remove the temporaries (``.<name>.tmp-<pid>*``, ``.<name>.old-<pid>``) that
    processes no longer alive left in ``folder``; return what was removed."""
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    for entry in folder.iterdir():
        match = _TMP.match(entry.name)
        if not match or (name is not None and not match["name"].startswith(name)):
            continue
        pid = int(match["pid"])
        if pid == os.getpid() or not pid_alive(pid):
            remove_path(entry)
            removed.append(entry)
    return removed


def set_aside(path: Path, reason: str, warn: Callable[[str], None] | None = None) -> Path:
    """Rename a damaged file or folder to ``<name>.damaged-<stamp>`` and say so in one
    line (through ``warn``, default :func:`warnings.warn`)."""
    stamp = _dt.datetime.now().strftime("%Y%m%dT%H%M%S%f")
    target = path.with_name(f"{path.name}.damaged-{stamp}")
    os.replace(path, target)
    message = f"{path}: {reason}; set aside as {target.name}, starting it afresh"
    if warn is None:
        import warnings

        warnings.warn(message, DamagedFileWarning, stacklevel=2)
    else:
        warn(message)
    return target


class DamagedFileWarning(UserWarning):
    """A damaged or inconsistent file was set aside and its work restarted."""


# ---------------------------------------------------------------------- locks
class OutputLock:
    """A lock file ``.<name>.lock`` beside an output: one writer at a time.

    The file holds the holder's pid and is locked with ``flock`` (released by the
    kernel when the holder dies, so a stale file never blocks); a second process is
    refused at once with :class:`OutputLocked`, naming the holder's pid.
    """

    def __init__(self, path: str | os.PathLike):
        path = Path(path)
        self.path = path.parent / f".{path.name}.lock"
        self._fd: int | None = None

    def acquire(self) -> OutputLock:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            holder = self._holder()
            raise OutputLocked(
                f"{self.path.parent / self.path.name[1:-5]} is being "
                f"written by another taichi-slider process (pid "
                f"{holder}, lock {self.path}): wait for it, or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def _holder(self) -> str:
        try:
            return self.path.read_text().strip() or "unknown"
        except OSError:
            return "unknown"

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def one_line_warnings(prefix: str = "taichi-slider: warning: ") -> None:
    """Print this process's warnings as one line each (``prefix`` + message), the
    form the command line uses for everything it reports."""
    import sys
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        print(f"{prefix}{text}", file=file or sys.stderr)

    warnings.showwarning = show


# ---------------------------------------------------------------------- JSON
def json_safe(value: Any, reasons: dict[str, str] | None = None, where: str = "") -> Any:
    """``value`` with every non-finite float replaced by None (JSON has no NaN);
    each replaced key is named in ``reasons`` (filled in place)."""
    if isinstance(value, dict):
        return {
            k: json_safe(v, reasons, f"{where}.{k}" if where else str(k))
            for k, v in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [json_safe(v, reasons, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        if reasons is not None and where not in reasons:
            reasons[where] = f"not a finite number ({value!r})"
        return None
    return value


__all__ = [
    "DamagedFileWarning",
    "OutputError",
    "OutputExists",
    "OutputLock",
    "OutputLocked",
    "check_output",
    "is_our_picture",
    "is_run_dir",
    "is_sweep_dir",
    "json_safe",
    "one_line_warnings",
    "pid_alive",
    "protected",
    "remove_path",
    "remove_stale_temporaries",
    "replace_atomically",
    "set_aside",
    "temporary_sibling",
]
