"""The ``taichi-slider`` command line: thin over the Python API.

Exit statuses: 0 success (also when standard output was a pipe closed early: the
outputs were written); 1 ``check-dt`` found the observables dt-dependent (its
table and JSON written); 2 bad input or an error of the file system (one line on
stderr naming the field or path; nothing half-written); 3 the simulation failed
(non-finite state); 4 a sweep lost the processes running its points (a pool
worker died, the Dask scheduler went away; finished points and checkpoints kept,
the same command resumes); 130 interrupted by Ctrl-C (SIGINT), 143 by SIGTERM,
129 by SIGHUP (one line; finished work and the last checkpoint kept, temporaries
removed).
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence

from .commands import (
    COMMANDS,
    default_check_dt_json,
    default_out,
    default_sweep_out,
)
from .errors import (
    CliError,
    Interrupted,
    QuietStdout,
    exit_code,
    on_sigterm,
    os_error,
    threading_is_main,
    unrecognized,
)
from .parser import build_parser
from .scene_args import as_flags, scene_file, scene_from_args

__all__ = [
    "CliError",
    "as_flags",
    "build_parser",
    "default_check_dt_json",
    "default_out",
    "default_sweep_out",
    "main",
    "scene_file",
    "scene_from_args",
]


def _configure_logging(args: argparse.Namespace):
    """Show the package's log records on stderr above the progress bars, at the
    level of ``-q`` (warnings), the default (info) or ``-v`` (debug); returns the
    function that undoes it."""
    from ..io.progress import TqdmHandler

    logger = logging.getLogger("taichi_slider")
    handler = TqdmHandler()
    before = (logger.level, logger.propagate)
    quiet, verbose = getattr(args, "quiet", False), getattr(args, "verbose", False)
    logger.setLevel(
        logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO
    )
    logger.propagate = False
    logger.addHandler(handler)

    def restore() -> None:
        logger.removeHandler(handler)
        logger.setLevel(before[0])
        logger.propagate = before[1]

    return restore


#: The options that name an output, and what each names.
OUTPUT_FLAGS = {"out": "--out", "out_dir": "--out-dir", "json": "--json"}
OUTPUT_FLAGS["frames_dir"] = "--frames-dir"


def check_output_flags(args: argparse.Namespace) -> None:
    """Every output path the command was given, checked before any work: an empty
    one refused (it is not the default), and each through
    :func:`~taichi_slider.io.outputs.check_path`; check-dt's JSON (given or the
    default) as an output of ours (:func:`~taichi_slider.io.outputs.check_output`)."""
    from pathlib import Path

    from ..io.outputs import check_output, check_path

    for name, flag in OUTPUT_FLAGS.items():
        value = getattr(args, name, None)
        if value is not None:
            check_path(value, flag=flag)
    if args.command == "check-dt":
        path = Path(args.json) if args.json else default_check_dt_json(args.scene)
        check_output(path, overwrite=args.overwrite, kind="check-dt")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command of ``argv`` (default: the process's arguments) and return
    its exit status (the module docstring lists them)."""
    import signal

    from ..io.outputs import one_line_warnings

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args, extra = parser.parse_known_args(argv)
    if extra:
        print(
            f"taichi-slider: error: {unrecognized(parser, args.command, extra)}",
            file=sys.stderr,
        )
        return 2
    args.argv = argv
    if args.quiet and hasattr(args, "progress"):
        args.progress = False
    one_line_warnings()
    restore_logging = _configure_logging(args)
    stops = (signal.SIGTERM, signal.SIGHUP)
    previous = (
        {s: signal.signal(s, on_sigterm) for s in stops} if threading_is_main() else {}
    )
    stdout = sys.stdout
    sys.stdout = QuietStdout(stdout)
    try:
        check_output_flags(args)
        return COMMANDS[args.command](args)
    except Interrupted as exc:
        print(f"taichi-slider: {exc}", file=sys.stderr)
        return exit_code(exc.signal_name)
    except KeyboardInterrupt as exc:
        name = getattr(exc, "signal_name", "SIGINT")
        print(f"taichi-slider: interrupted ({name})", file=sys.stderr)
        return exit_code(name)
    except (CliError, ValueError) as exc:
        message = " ".join(str(exc).split())
        print(f"taichi-slider: error: {message}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"taichi-slider: error: {os_error(exc)}", file=sys.stderr)
        return 2
    finally:
        sys.stdout.flush()
        sys.stdout = stdout
        restore_logging()
        for number, handler in previous.items():
            signal.signal(number, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
