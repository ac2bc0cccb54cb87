"""How the command line fails: bad input, interruptions and errors of the file
system, each reported in one line with its exit code (``main``'s docstring)."""

from __future__ import annotations

import argparse


class CliError(Exception):
    """Bad input: reported in one line, exit code 2."""


class Interrupted(Exception):
    """Ctrl-C or SIGTERM: reported in one line, exit 130 or 143."""

    def __init__(self, signal_name: str, detail: str = ""):
        super().__init__(f"interrupted ({signal_name}){detail}")
        self.signal_name = signal_name


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so that cleanup runs as for Ctrl-C."""

    signal_name = "SIGTERM"


def on_sigterm(signum, frame):
    """The SIGTERM handler: :class:`Terminated` where the program is."""
    raise Terminated()


def exit_code(signal_name: str) -> int:
    """The exit status of an interruption: 143 for SIGTERM, 130 for SIGINT."""
    return 143 if signal_name == "SIGTERM" else 130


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
