"""Safe outputs: what is ours, atomic replacement, locks, damaged files.

The rules every writer (``run``, ``render``, ``sweep``, ``check-dt``, the viewer's
frames) follows, so that a user's data is never lost (docs/RELIABILITY.md lists the
cases tried):

* An output *of ours* carries a mark we wrote: a ``.taichi-slider`` file inside a run
  or sweep folder, ``"written_by": "taichi-slider"`` inside a PNG's text chunk, at
  the end of a GIF or MP4 (:mod:`.pictures`), in an animation's ``.json`` sidecar, a
  checkpoint's metadata or check-dt's JSON.  Outputs written before the mark
  existed are recognised by a full check of their contents, never by their names.
* An existing output is refused before any work starts, unless the caller asked to
  overwrite it; and even then only an output of ours is replaced, and a folder only
  when every file in it is one we wrote.  Never ``.``, a parent of the working
  folder, a folder or file of the user's, a symbolic link, a FIFO or a device.
* Every output goes through one write-then-rename helper (:func:`writing`): written
  in full under ``.<name>.tmp-<pid>[suffix]``, then renamed into place; a folder is
  swapped with the old one in one step (``renameat2``), or else the old one is
  renamed ``.<name>.old-<pid>`` first.
* Temporaries whose owner is gone are removed by the next writer of that output; an
  ``.<name>.old-<pid>`` of a dead owner with no ``<name>`` in place is put back.
* One process at a time writes an output: ``.<name>.lock`` beside it, locked with
  ``flock``, holding the pid; the file is kept (never unlinked) so that every writer
  locks the same file.
* A damaged or inconsistent file is set aside (renamed ``<name>.damaged-<stamp>``),
  never deleted, and named in one warning line.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import json
import math
import os
import re
import shutil
import stat
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .faults import fault_point
from .marks import (
    OutputError,
    OutputExists,
    OutputLocked,
    _is_file,
    _is_folder,
    _is_link,
    _json,
    _lstat_quiet,
    describe_mode,
    is_tagged,
    tag,
)
from .pictures import check_sidecar, is_our_picture

#: The files of a saved run (:meth:`taichi_slider.Run.save`).
RUN_FILES = ("summary.json", "series.npz", "state.npz")
#: The mark inside every output folder of ours.
MARKER = ".taichi-slider"
#: What a sweep directory holds (:func:`taichi_slider.sweep.run_sweep`).
SWEEP_MARKER = "sweep.json"
SWEEP_FILES = {
    "sweep.json",
    "results.csv",
    "results.nc",
    "cs_f.png",
    "cluster_size.png",
}
SWEEP_ENTRIES = SWEEP_FILES | {"points", "checkpoints"}
#: The keys of check-dt's JSON before it carried its tag.
CHECK_DT_KEYS = {
    "scene",
    "settings",
    "converged",
    "significance_standard_errors",
    "verdicts",
}
#: Bytes a name needs beside it for our temporaries, lock, checkpoint, set-asides.
NAME_RESERVE = 32

_TMP = re.compile(r"^\.(?P<name>.+?)\.(?P<tag>tmp|old)-(?P<pid>\d+)(?P<rest>.*)$")
_LOCK = re.compile(r"^\.(?P<name>.+)\.lock$")
#: What :func:`set_aside` names a damaged file: ``<name>.damaged-<stamp>``.
_DAMAGED = re.compile(r"^(?P<name>.+)\.damaged-\d{8}T\d{12}$")
_KINDS = {
    "run": "a run directory of taichi-slider",
    "sweep": "a sweep directory of taichi-slider",
    "picture": "a picture written by taichi-slider",
    "check-dt": "a check-dt result written by taichi-slider",
}
_FOLDER_KINDS = ("run", "sweep")


# ---------------------------------------------------------------------- marks
def write_marker(folder: Path, kind: str) -> None:
    """Mark ``folder`` as an output of ours of ``kind``."""
    from .._version import __version__

    text = json.dumps(dict(tag(kind), version=__version__)) + "\n"
    write_text_atomically(Path(folder) / MARKER, text)


def marked(folder: Path, kind: str) -> bool:
    """Whether ``folder`` holds our mark of ``kind`` (a regular file)."""
    return _is_file(folder / MARKER) and is_tagged(_json(folder / MARKER), kind)


def _is_zip(path: Path) -> bool:
    return _is_file(path) and zipfile.is_zipfile(path)


# ---------------------------------------------------------------------- recognition
def is_run_dir(path: Path) -> bool:
    """Whether ``path`` is a run directory of ours: a real folder with our mark, or
    (written before the mark) exactly the run files, each what a run writes:
    ``summary.json`` naming a scene, ``series.npz`` and ``state.npz`` zip files."""
    path = Path(path)
    if not _is_folder(path):
        return False
    if marked(path, "run"):
        return True
    names = {p.name for p in path.iterdir()}
    if names != set(RUN_FILES):
        return False
    summary = _json(path / "summary.json")
    return (
        _is_file(path / "summary.json")
        and isinstance(summary, dict)
        and isinstance(summary.get("scene"), dict)
        and _is_zip(path / "series.npz")
        and _is_zip(path / "state.npz")
    )


def is_sweep_dir(path: Path) -> bool:
    """Whether ``path`` is a sweep directory of ours: a real folder with our mark,
    or (written before the mark) a ``sweep.json`` that records its points, and
    nothing in the folder but what a sweep writes (each point a run of ours)."""
    path = Path(path)
    if not _is_folder(path):
        return False
    if marked(path, "sweep"):
        return True
    meta = _json(path / SWEEP_MARKER)
    return (
        _is_file(path / SWEEP_MARKER)
        and isinstance(meta, dict)
        and isinstance(meta.get("points"), list)
        and not foreign_entries(path, "sweep")
    )


def is_check_dt_result(path: Path) -> bool:
    """Whether ``path`` is a JSON file that ``check-dt`` wrote: tagged, or (written
    before the tag) exactly check-dt's keys."""
    path = Path(path)
    if not _is_file(path):
        return False
    data = _json(path)
    return is_tagged(data, "check-dt") or (
        isinstance(data, dict) and set(data) == CHECK_DT_KEYS
    )


def is_ours(path: Path, kind: str) -> bool:
    """Whether ``path`` is an output of ours of ``kind`` (run, sweep, picture,
    check-dt)."""
    recognise: dict[str, Callable[[Path], bool]] = {
        "run": is_run_dir,
        "sweep": is_sweep_dir,
        "picture": is_our_picture,
        "check-dt": is_check_dt_result,
    }
    return recognise[kind](Path(path))


def _our_temporary(name: str, targets: set[str] | None = None) -> bool:
    match = _TMP.match(name)
    if not match:
        return False
    return targets is None or _target_name(match) in targets


def _target_name(match: re.Match) -> str:
    """The output a temporary belongs to: ``.a.gif.tmp-7.gif`` and (as renders
    named them before) ``.a.tmp-7.gif`` both belong to ``a.gif``."""
    name, rest = match["name"], match["rest"]
    if rest and not name.endswith(rest) and "." not in rest[1:]:
        return name + rest
    return name


def _our_lock(name: str, targets: set[str]) -> bool:
    match = _LOCK.match(name)
    return match is not None and match["name"] in targets


def foreign_entries(path: Path, kind: str) -> list[str]:
    """What a folder output of ``kind`` holds that taichi-slider did not write
    (hidden files included), as paths relative to ``path``."""
    path = Path(path)
    found: list[str] = []
    if kind == "run":
        _foreign_in_run(path, "", found)
    elif kind == "sweep":
        _foreign_in_sweep(path, found)
    return found


def _foreign_in_run(path: Path, prefix: str, found: list[str]) -> None:
    allowed = set(RUN_FILES) | {MARKER}
    for entry in sorted(path.iterdir()):
        if not (entry.name in allowed and _is_file(entry)):
            found.append(prefix + entry.name)


def _set_aside(entry: Path, names: set[str] | None = None) -> bool:
    """Whether ``entry`` is a file of ours that :func:`set_aside` renamed: named
    ``<name>.damaged-<stamp>``, ``<name>`` one of ``names`` (any, without), a
    regular file."""
    match = _DAMAGED.match(entry.name)
    return (
        match is not None and (names is None or match["name"] in names) and _is_file(entry)
    )


def _foreign_in_sweep(path: Path, found: list[str]) -> None:
    files = SWEEP_FILES | {MARKER}
    for entry in sorted(path.iterdir()):
        name = entry.name
        if (name in files and _is_file(entry)) or _set_aside(entry, files):
            continue
        if _our_temporary(name, files) and not _is_link(entry):
            continue
        if name == "points" and _is_folder(entry):
            for point in sorted(entry.iterdir()):
                if _is_link(point):
                    found.append(f"points/{point.name}")
                elif _our_temporary(point.name) or _our_lock(
                    point.name, {_strip(point.name)}
                ):
                    continue
                elif _is_folder(point) and is_run_dir(point):
                    _foreign_in_run(point, f"points/{point.name}/", found)
                elif _DAMAGED.match(point.name) and _is_folder(point):
                    # A damaged point set aside: what it holds must be a run's.
                    _foreign_in_run(point, f"points/{point.name}/", found)
                else:
                    found.append(f"points/{point.name}")
            continue
        if name == "checkpoints" and _is_folder(entry):
            for ck in sorted(entry.iterdir()):
                ours = (
                    (ck.suffix == ".npz" and not ck.name.startswith(".") and _is_file(ck))
                    or (_our_temporary(ck.name) and _is_file(ck))
                    or _set_aside(ck)
                )
                if not ours:
                    found.append(f"checkpoints/{ck.name}")
            continue
        found.append(name)


def _strip(lock_name: str) -> str:
    match = _LOCK.match(lock_name)
    return match["name"] if match else ""


def _names(found: list[str], most: int = 5) -> str:
    shown = ", ".join(found[:most])
    return shown + (f" and {len(found) - most} more" if len(found) > most else "")


# ---------------------------------------------------------------------- checks
def protected(path: Path) -> str | None:
    """Why ``path`` may never be replaced or removed, or None."""
    if _is_link(path):
        return "is a symbolic link (give the folder or file itself)"
    try:
        resolved = path.resolve()
    except (OSError, RuntimeError):  # a loop further up the path
        return "passes through a loop of symbolic links"
    cwd = Path.cwd().resolve()
    if resolved == cwd:
        return "is the working folder"
    if resolved in cwd.parents:
        return "is a parent of the working folder"
    if resolved == Path.home().resolve() or resolved == Path(resolved.anchor):
        return "is the home or root folder"
    return None


def check_path(path: str | os.PathLike, *, flag: str | None = None) -> Path:
    """Check that something could be written at ``path`` at all, before any work:
    a name, not too long for the file system (with room for our temporaries and
    lock beside it), through folders that exist or can be made, none of them a
    file, a FIFO or a loop of links, the nearest existing one writable.

    A leftover of a killed replacement (``.<name>.old-<pid>`` with no ``<name>``)
    is put back first.  Raises :class:`OutputError` in one line naming the path
    (and ``flag``, the option that gave it)."""
    text = os.fspath(path)
    given = f"{flag} {text!r}" if flag else repr(text)
    if text == "":
        raise OutputError(
            f"{flag or 'the output'} '': an empty path; give a name, or leave "
            f"{flag or 'it'} out for the default"
        )
    if "\0" in text:
        raise OutputError(f"{given}: a path cannot hold a NUL character")
    path = Path(text)
    parts = path.parts
    for i, part in enumerate(parts):
        if part == ".." and i:
            before = Path(*parts[:i])
            if not before.is_dir():
                raise OutputError(
                    f"{path}: goes through {before}, which is not an existing folder "
                    f"('..' after it is not resolved): give the path without it"
                )
    ancestor = _nearest_existing(path)
    name_max = _name_max(ancestor)
    for part in parts[:-1]:
        if len(os.fsencode(part)) > name_max:
            raise OutputError(
                f"{path}: the folder name {part[:20]}… is {len(os.fsencode(part))} "
                f"bytes: the file system allows at most {name_max}"
            )
    if parts and parts[-1] not in ("/", ".", ".."):
        size = len(os.fsencode(parts[-1]))
        if size > name_max - NAME_RESERVE:
            raise OutputError(
                f"{path}: the name is {size} bytes: at most "
                f"{name_max - NAME_RESERVE} (the file system allows {name_max}, less "
                f"{NAME_RESERVE} for the temporaries and lock beside it)"
            )
    try:
        os.stat(path)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OutputError(f"{path}: a loop of symbolic links") from None
        if exc.errno not in (errno.ENOENT, errno.ENOTDIR):
            raise OutputError(f"{path}: {exc.strerror}") from None
    recover(path)
    return path


def _nearest_existing(path: Path) -> Path:
    """The nearest folder above ``path`` that exists; OutputError if one on the way
    is not a folder (a file, a FIFO, a device) or cannot be looked at."""
    for folder in [path.parent, *path.parent.parents]:
        try:
            st = os.stat(folder)
        except FileNotFoundError:
            continue
        except OSError as exc:
            if exc.errno == errno.ENOTDIR:
                continue  # a file further up: found on the way there
            why = "a loop of symbolic links" if exc.errno == errno.ELOOP else exc.strerror
            raise OutputError(f"{path}: {folder}: {why}") from None
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(
                f"{path}: {folder} is {describe_mode(st.st_mode)}, not a folder"
            )
        if not os.access(folder, os.W_OK | os.X_OK):
            read_only = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
            why = "Read-only file system" if read_only else "Permission denied"
            raise OutputError(f"{path}: cannot write in {folder}: {why}")
        return folder
    return Path(".")


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def check_output(path: str | os.PathLike, *, overwrite: bool, kind: str) -> Path:
    """Check that ``path`` may be written, before any work starts.

    Parameters
    ----------
    path : path
        The output: a run or sweep directory, a picture, or check-dt's JSON.
    overwrite : bool
        Whether the caller asked to replace an existing output.
    kind : {"run", "sweep", "picture", "check-dt"}
        What will be written; an existing output is replaced only if it is of this
        kind and ours (:func:`is_ours`), and a folder only if it holds nothing we
        did not write (:func:`foreign_entries`).  An existing sweep of ours is
        accepted without ``overwrite``: the sweep resumes it.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        One line naming the path and the reason.
    """
    path = check_path(path)
    why = protected(path)
    if why:
        raise OutputError(f"{path} {why}: refusing to write there")
    if kind == "picture":
        check_sidecar(path)  # an animation's sidecar is replaced with it
    st = _lstat_quiet(path)
    if st is None:
        return path
    folder = kind in _FOLDER_KINDS
    if folder and not stat.S_ISDIR(st.st_mode):
        raise OutputError(
            f"{path} is {describe_mode(st.st_mode)}, not a {kind} folder: refusing "
            f"to replace it"
        )
    if not folder and stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{path} is a folder: give a file name")
    if not folder and not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"{path} is {describe_mode(st.st_mode)}, not a file: refusing to write there"
        )
    if folder and all(_stale_temporary(e) for e in path.iterdir()):
        return path  # empty but for what a killed writer left: nothing to lose
    if not is_ours(path, kind):
        raise OutputError(
            f"{path} exists and is not {_KINDS[kind]}: --overwrite replaces only "
            f"those; refusing to touch it"
        )
    if kind == "sweep" and not overwrite:
        for name in sorted(SWEEP_ENTRIES - SWEEP_FILES):  # points/, checkpoints/
            inner = _lstat_quiet(path / name)
            if inner is not None and not stat.S_ISDIR(inner.st_mode):
                raise OutputError(
                    f"{path / name} is {describe_mode(inner.st_mode)}, where the sweep "
                    f"keeps its {name} (a folder): move it away first"
                )
        return path  # resumed by the sweep itself
    if not overwrite:
        raise OutputExists(f"{path} exists (use --overwrite to replace it)")
    strangers = foreign_entries(path, kind) if folder else []
    if strangers:
        raise OutputError(
            f"{path} holds files taichi-slider did not write ({_names(strangers)}): "
            f"move them away first; --overwrite replaces only what it wrote"
        )
    return path


def _stale_temporary(entry: Path) -> bool:
    """Whether ``entry`` is a temporary of ours whose writer is gone (a kill while
    the first file was being put into a new folder leaves only that)."""
    match = _TMP.match(entry.name)
    return (
        match is not None
        and not _is_link(entry)
        and _owner_gone(int(match["pid"]), entry.parent, _target_name(match))
    )


def check_replaceable(path: Path, *, folder: bool = False) -> None:
    """Refuse to put an output where a symbolic link, a FIFO, a device (or, for a
    file, a folder) is: the last check before a rename."""
    st = _lstat_quiet(path)
    if st is None:
        return
    if stat.S_ISDIR(st.st_mode) if folder else stat.S_ISREG(st.st_mode):
        return
    raise OutputError(
        f"{path} is {describe_mode(st.st_mode)}: refusing to replace it with "
        f"{'a folder' if folder else 'a file'}"
    )


# ---------------------------------------------------------------------- writing
def temporary_sibling(path: Path, tag: str = "tmp", suffix: str = "") -> Path:
    """``.<name>.<tag>-<pid><suffix>`` beside ``path``: what the next writer of
    ``path`` removes once its owner is gone."""
    path = Path(path)
    return path.parent / f".{path.name}.{tag}-{os.getpid()}{suffix}"


@contextlib.contextmanager
def writing(
    path: str | os.PathLike, *, folder: bool = False, suffix: str = ""
) -> Iterator[Path]:
    """The one way an output is written: yield a temporary sibling to fill (a
    folder if ``folder``; ``suffix`` for writers that go by the file's extension),
    then put it at ``path`` (:func:`replace_atomically`).  On any failure the
    temporary is removed and the old output, if any, stays; an ``OSError`` that
    names no file names ``path``.  Stale temporaries of ``path`` go first."""
    path = Path(path)
    check_replaceable(path, folder=folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path.parent, path.name)
    tmp = temporary_sibling(path, suffix=suffix)
    remove_path(tmp)
    try:
        if folder:
            tmp.mkdir()
        fault_point("write", tmp)
        yield tmp
        check_replaceable(path, folder=folder)
        replace_atomically(tmp, path)
    except OSError as exc:
        remove_path(tmp)
        if exc.filename is None:
            exc.filename = str(path)
        raise
    except BaseException:
        remove_path(tmp)
        raise


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` at ``path`` through :func:`writing`."""
    with writing(path) as tmp:
        tmp.write_text(text)


def replace_atomically(new: Path, path: Path) -> None:
    """Put the complete output ``new`` at ``path``; an old ``path`` goes only after.

    A file replaces the old one in one rename.  A folder is swapped with the old one
    in one step where the system can (``renameat2(RENAME_EXCHANGE)``: the old one is
    then at ``new``'s temporary name and removed); elsewhere the old one is renamed
    ``.<name>.old-<pid>``, the new one put in place, and the old one removed (a
    kill between the two renames leaves the ``.old-`` folder, which the next writer
    puts back).
    """
    new, path = Path(new), Path(path)
    fault_point("rename", path)
    st = _lstat_quiet(path)
    if st is None or not stat.S_ISDIR(st.st_mode):
        os.replace(new, path)
        fault_point("renamed", path)
        return
    if _exchange(new, path):
        fault_point("renamed", path)
        remove_path(new)
        return
    old = temporary_sibling(path, "old")
    os.replace(path, old)
    try:
        fault_point("rename", path)
        os.replace(new, path)
    except BaseException:
        os.replace(old, path)
        raise
    fault_point("renamed", path)
    remove_path(old)


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` in one step (Linux ``renameat2``); False where the
    system or the file system cannot."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        call = libc.renameat2
    except (OSError, AttributeError):
        return False
    call.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
    call.argtypes += [ctypes.c_uint]
    call.restype = ctypes.c_int
    at_fdcwd, rename_exchange = -100, 2
    if call(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(a), None, str(b))


def remove_path(path: Path) -> None:
    """Remove a file or a directory tree (ours: temporaries and replaced outputs)."""
    path = Path(path)
    if _is_folder(path):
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


def _owner_gone(pid: int, folder: Path, name: str) -> bool:
    """Whether the writer that left a temporary of ``folder/name`` is gone: dead,
    this process (which is not writing it now), or, when this process holds the
    output's lock (or a lock over it), any other process (every writer holds it)."""
    if pid == os.getpid() or not pid_alive(pid):
        return True
    return holds_lock(folder / name)


def recover(path: Path) -> Path | None:
    """Put back the output a killed replacement left aside: if ``path`` is missing
    and a ``.<name>.old-<pid>`` of a gone owner is beside it, rename the newest such
    back to ``path``; return what was put back."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if _lstat_quiet(path) is not None or not _is_folder(folder):
        return None
    olds = []
    for entry in folder.iterdir():
        match = _TMP.match(entry.name)
        if (
            match
            and match["tag"] == "old"
            and not match["rest"]
            and match["name"] == path.name
            and _owner_gone(int(match["pid"]), folder, path.name)
        ):
            olds.append(entry)
    if not olds:
        return None
    newest = max(olds, key=lambda p: p.lstat().st_mtime)
    os.rename(newest, path)
    return newest


def remove_stale_temporaries(folder: Path, name: str | None = None) -> list[Path]:
    """Remove the temporaries (``.<name>.tmp-<pid>*``, ``.<name>.old-<pid>``) whose
    owner is gone (:func:`_owner_gone`) from ``folder`` (of the output ``name``, or
    of every output there); an ``.old-`` whose output is missing is put back first
    (:func:`recover`).  Returns what was removed.  Lock files are never removed."""
    folder = Path(folder)
    removed: list[Path] = []
    if not _is_folder(folder):
        return removed
    for entry in sorted(folder.iterdir()):
        match = _TMP.match(entry.name)
        if not match:
            continue
        target = _target_name(match)
        if name is not None and target != name:
            continue
        if match["tag"] == "old" and recover(folder / target) is not None:
            continue
        if _owner_gone(int(match["pid"]), folder, target) and _lstat_quiet(entry):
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
#: The lock files this process holds (absolute paths).
_HELD: set[str] = set()


def lock_file(path: str | os.PathLike) -> Path:
    """``.<name>.lock`` beside the output ``path``."""
    path = Path(path)
    return path.parent / f".{path.name}.lock"


def holds_lock(path: str | os.PathLike) -> bool:
    """Whether this process holds the lock of ``path`` or of a folder above it."""
    path = Path(os.path.abspath(path))
    return any(
        os.path.abspath(lock_file(p)) in _HELD for p in [path, *path.parents] if p.name
    )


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
    "MARKER",
    "DamagedFileWarning",
    "OutputError",
    "OutputExists",
    "OutputLocked",
    "check_output",
    "check_path",
    "check_replaceable",
    "describe_mode",
    "fault_point",
    "foreign_entries",
    "holds_lock",
    "is_check_dt_result",
    "is_our_picture",
    "is_ours",
    "is_run_dir",
    "is_sweep_dir",
    "is_tagged",
    "json_safe",
    "lock_file",
    "marked",
    "one_line_warnings",
    "pid_alive",
    "protected",
    "recover",
    "remove_path",
    "remove_stale_temporaries",
    "replace_atomically",
    "set_aside",
    "tag",
    "temporary_sibling",
    "write_marker",
    "write_text_atomically",
    "writing",
]
