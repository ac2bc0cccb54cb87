"""How the command line fails: bad input, interruptions and errors of the file
system, each reported in one line with its exit code (``main``'s docstring)."""

from __future__ import annotations

import argparse


class CliError(Exception):
    """Bad input: reported in one line, exit code 2."""


class Interrupted(Exception):
    """Ctrl-C, SIGTERM or SIGHUP: reported in one line, exit 130, 143 or 129."""

    def __init__(self, signal_name: str, detail: str = ""):
        super().__init__(f"interrupted ({signal_name}){detail}")
        self.signal_name = signal_name


class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP), raised where the program is, so that cleanup runs as
    for Ctrl-C."""

    signal_name = "SIGTERM"

    def __init__(self, signal_name: str = "SIGTERM"):
        super().__init__(signal_name)
        self.signal_name = signal_name


#: The signals that stop the program as Ctrl-C does (one line, temporaries
#: removed), with their exit statuses (128 + the signal's number).
STOP_SIGNALS = {"SIGINT": 130, "SIGHUP": 129, "SIGTERM": 143}


def on_sigterm(signum, frame):
    """The SIGTERM and SIGHUP handler: :class:`Terminated` where the program is."""
    import signal

    raise Terminated(signal.Signals(signum).name)


def exit_code(signal_name: str) -> int:
    """The exit status of an interruption: 143 for SIGTERM, 129 for SIGHUP, 130 for
    SIGINT."""
    return STOP_SIGNALS.get(signal_name, 130)


class QuietStdout:
    """Standard output that a closed pipe (``taichi-slider run … | head``) does not
    turn into a failure: on the first ``BrokenPipeError`` the rest of the output
    goes to ``os.devnull`` (as Python's documentation of SIGPIPE recommends), and
    the command goes on to its own exit status."""

    def __init__(self, stream):
        self._stream = stream
        self.closed_pipe = False

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._to_devnull()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._to_devnull()

    def _to_devnull(self) -> None:
        import os

        self.closed_pipe = True
        try:
            fd = self._stream.fileno()
        except (OSError, ValueError, AttributeError):
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, fd)
        finally:
            os.close(devnull)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def os_error(exc: OSError) -> str:
    """One line for an error of the file system, naming the path."""
    where = exc.filename if exc.filename is not None else ""
    if exc.filename2 is not None:
        where = f"{where} -> {exc.filename2}"
    text = exc.strerror or str(exc)
    return f"{where}: {text}" if where else " ".join(text.split())


def unrecognized(parser: argparse.ArgumentParser, command: str, extra: list) -> str:
    """One line for arguments the command does not know, with the closest flag it
    does know ("did you mean")."""
    import difflib

    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    known = [o for a in sub.choices[command]._actions for o in a.option_strings]
    parts = []
    for word in extra:
        flag = word.split("=", 1)[0]
        close = (
            difflib.get_close_matches(flag, known, n=1, cutoff=0.5)
            if flag.startswith("-")
            else []
        )
        parts.append(f"{word} (did you mean {close[0]}?)" if close else word)
    return (
        f"{command}: unrecognized argument(s): {', '.join(parts)}; see "
        f"taichi-slider {command} --help"
    )


def threading_is_main() -> bool:
    """Signal handlers can only be set from the main thread."""
    import threading

    return threading.current_thread() is threading.main_thread()
